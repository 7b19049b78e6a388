//! `dexrec replay --headless`: the whole pipeline on a recording, no server, no pacing.

use recordings::{EpisodeReader, FrameReader, ReadMode};
use retarget::RetargetConfig;

use crate::cli::ReplayArgs;
use crate::headless;

/// Runs the command.
pub fn run(args: &ReplayArgs) -> anyhow::Result<()> {
    let frames = FrameReader::open_with(&args.file, ReadMode::Strict)?.into_frames();
    let init = match &args.init {
        Some(p) => {
            let text = std::fs::read_to_string(p).map_err(|e| anyhow::anyhow!("{}: {e}", p.display()))?;
            let mut v = sim::spaces::parse_init_states(&text).map_err(|e| anyhow::anyhow!("{}: {e}", p.display()))?;
            anyhow::ensure!(v.len() == 1, "{}: expected one initial state, found {}", p.display(), v.len());
            v.remove(0)
        }
        None => match EpisodeReader::open_with(&args.file, ReadMode::Recover) {
            Ok(ep) => ep.meta.init_state,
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
    let (episode, summary) = headless::replay(&model, &frames, &init, cfg, &format!("replay:{}", args.file.display()))?;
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
