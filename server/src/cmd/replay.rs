//! `dexrec replay --headless`: the whole pipeline on a recording, no server, no pacing; or, for
//! an episode without hand frames (a simulated demo, a DAPG pickle's episode), its recorded
//! actions replayed from its first state and checked against its recorded observations.

use anyhow::Context;
use clock::SystemClock;
use recordings::{Episode, EpisodeReader, FrameReader, ReadMode};
use retarget::RetargetConfig;
use serde::Serialize;

use crate::cli::ReplayArgs;
use capture::headless;

/// What replaying an episode's own actions gave (`--json`: one object, each key once).
#[derive(Debug, Serialize)]
struct ActionReplaySummary {
    /// Always `actions`: the recorded actions, not hand frames, drove the simulator.
    mode: &'static str,
    /// Steps replayed.
    steps: usize,
    goal_steps: usize,
    success: bool,
    final_obj_target_m: f64,
    final_obj_z_m: f64,
    #[serde(rename = "return")]
    total_return: f64,
    /// Whether the replay reproduced the recorded observations and rewards.
    reproduced: bool,
    /// Recorded steps compared with the replay ([`recordings::ReplayCheck::steps`]).
    compared_steps: usize,
    /// See [`recordings::ReplayCheck::max_obs_error`].
    max_obs_error: f64,
    /// See [`recordings::ReplayCheck::max_reward_error`].
    max_reward_error: f64,
    /// See [`recordings::ReplayCheck::first_divergent_step`].
    first_divergent_step: Option<usize>,
}

/// Runs the command.
pub fn run(args: &ReplayArgs) -> anyhow::Result<()> {
    if let Ok(ep) = EpisodeReader::open_with(&args.file, ReadMode::Recover)
        && ep.frames.is_empty()
        && !ep.steps.is_empty()
    {
        return replay_actions(args, &ep);
    }
    let frames = FrameReader::open_with(&args.file, ReadMode::Strict)?.into_frames();
    let init = match &args.init {
        Some(p) => {
            let text = std::fs::read_to_string(p).map_err(|e| anyhow::anyhow!("{}: {e}", p.display()))?;
            let mut v = sim::spaces::parse_init_states(&text).map_err(|e| anyhow::anyhow!("{}: {e}", p.display()))?;
            anyhow::ensure!(v.len() == 1, "{}: expected one initial state, found {}", p.display(), v.len());
            v.remove(0)
        }
        None => match EpisodeReader::open_with(&args.file, ReadMode::Recover) {
            Ok(ep) => ep.meta.relocate_init()?.clone(),
            Err(_) => sim::InitSpace::Restrictive.sample_n(1, 0).remove(0),
        },
    };
    let mut cfg = match &args.retarget_config {
        Some(p) => crate::cmd::serve::read_retarget_config(p)?,
        None => RetargetConfig::default(),
    };
    if args.no_filter {
        cfg.filter.enabled = false;
    }
    let model = sim::AdroitModel::load()?;
    let source = format!("replay:{}", args.file.display());
    let (episode, summary) = headless::replay(&model, &frames, &init, cfg, &source, &SystemClock)?;
    if let Some(out) = &args.out {
        recordings::write_episode_file(&episode, out, &recordings::WriterOptions::default())?;
    }
    if args.json {
        println!("{}", serde_json::to_string(&summary)?);
    } else {
        println!(
            "{} frames → {} steps: {} goal steps ({}), ball {:.3} m from the target at the end",
            summary.frames,
            summary.steps,
            summary.goal_steps,
            if summary.success { "success" } else { "no success" },
            summary.final_obj_target_m
        );
    }
    Ok(())
}

/// Replays an episode's actions from its first step's state (an episode without hand frames).
fn replay_actions(args: &ReplayArgs, ep: &Episode) -> anyhow::Result<()> {
    let file = args.file.display();
    anyhow::ensure!(
        args.init.is_none(),
        "--init: {file} has no hand frames, so its recorded actions are replayed from its own first state"
    );
    anyhow::ensure!(
        args.out.is_none() && args.retarget_config.is_none() && !args.no_filter,
        "--out/--retarget-config/--no-filter: {file} has no hand frames to retarget; its recorded actions are replayed"
    );
    let model = sim::AdroitModel::load()?;
    let (replay, check) =
        recordings::check_episode_replay(model.task_model(), ep).with_context(|| format!("replaying {file}"))?;
    let last = replay.observations.last().cloned().unwrap_or_else(|| vec![0.0; sim::OBS_DIM]);
    let d = last.get(36..39).unwrap_or(&[0.0; 3]);
    let goal_steps = replay.goal_achieved.iter().filter(|g| **g).count();
    let summary = ActionReplaySummary {
        mode: "actions",
        steps: replay.rewards.len(),
        goal_steps,
        success: goal_steps > sim::SUCCESS_MIN_GOAL_STEPS,
        final_obj_target_m: (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt(),
        final_obj_z_m: replay
            .states
            .last()
            .and_then(|s| recordings::StepStateExt::as_relocate(s))
            .map_or(0.0, |s| s.obj_pos[2]),
        total_return: replay.rewards.iter().sum(),
        reproduced: check.reproduced(),
        compared_steps: check.steps,
        max_obs_error: check.max_obs_error,
        max_reward_error: check.max_reward_error,
        first_divergent_step: check.first_divergent_step,
    };
    if args.json {
        println!("{}", serde_json::to_string(&summary)?);
    } else {
        println!(
            "{} recorded actions (no hand frames) → {} goal steps ({}), ball {:.3} m from the target at the end; {}",
            summary.steps,
            summary.goal_steps,
            if summary.success { "success" } else { "no success" },
            summary.final_obj_target_m,
            check.describe()
        );
    }
    Ok(())
}
