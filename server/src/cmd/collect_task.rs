//! `dexrec collect --task door|hammer|pen --demonstrator expert`: the task's expert (its bundled
//! DAPG policy, or `--policy` of the task's sizes) acting with its mean actions from `--n` draws
//! of the task's v0 reset distribution ([`sim::task::sample_v0_n`], `--seed`), each episode
//! stepped on [`sim::TaskEnv`] for the task's horizon (or `--horizon`, if shorter; pen stops
//! when the pen drops, as mjrl's sampler) and stored through the same recorder as a take of the
//! daemon: an episode of its task, tagged `simulated`, `expert`. The other demonstrators are
//! relocate's and are refused with another task, as are relocate's state options.

use anyhow::Context;
use demonstrators::{DemoOptions, Demonstrator};
use protocol::ResetMode;
use serde::Serialize;
use sim::{Task, TaskEnv, TaskModel};

use capture::pipeline::{StepRecord, StopReason};
use clock::Clock;

use super::collect::Collector;
use crate::cli::collect::{CollectArgs, DemonstratorKind};

/// One episode's figures (`--json`).
#[derive(Debug, Serialize)]
struct TaskEpisode {
    id: Option<i64>,
    steps: usize,
    goal_steps: usize,
    success: bool,
    #[serde(rename = "return")]
    total_return: f64,
    /// The env ended it (pen dropped).
    done: bool,
}

/// What a task collect did (`--json`).
#[derive(Debug, Serialize)]
struct TaskCollectSummary {
    task: Task,
    demonstrator: &'static str,
    policy: String,
    mode: ResetMode,
    dry_run: bool,
    n: usize,
    successes: usize,
    success_rate: f64,
    ids: Vec<i64>,
    episodes: Vec<TaskEpisode>,
}

/// Refuses what only relocate takes, naming the flag.
fn check_args(args: &CollectArgs) -> anyhow::Result<usize> {
    let task = args.task;
    anyhow::ensure!(
        args.demonstrator == DemonstratorKind::Expert,
        "--demonstrator {}: the simulated person and the scripted demonstrator demonstrate relocate only; \
         --task {task} takes --demonstrator expert (its bundled DAPG expert)",
        demonstrator_name(args.demonstrator)
    );
    let relocate_only = [
        ("--space", args.space.is_some()),
        ("--init-states", args.init_states.is_some()),
        ("--through-retarget", args.through_retarget),
        ("--noise", args.noise.is_some()),
        ("--skill", args.skill.is_some()),
        ("--nats", args.nats.nats.is_some()),
    ];
    if let Some((flag, _)) = relocate_only.iter().find(|(_, given)| *given) {
        anyhow::bail!(
            "{flag} is relocate's in collect; --task {task} draws its v0 reset states (--n, --seed), acts directly \
             and stores into --data"
        );
    }
    anyhow::ensure!(args.horizon > 0, "--horizon 0: an episode needs at least one step");
    match args.n {
        Some(0) => anyhow::bail!("--n 0: nothing to collect; give --n 1 or more"),
        Some(n) => Ok(n),
        None => anyhow::bail!("--task {task} needs --n (how many v0 reset draws to demonstrate from)"),
    }
}

fn demonstrator_name(kind: DemonstratorKind) -> &'static str {
    match kind {
        DemonstratorKind::Expert => "expert",
        DemonstratorKind::Scripted => "scripted",
        DemonstratorKind::Human => "human",
    }
}

/// One expert episode from `init`: the steps (obs and state before each action, DAPG's), and
/// whether the env ended it.
fn episode(
    env: &mut TaskEnv,
    policy: &sim::GaussianMlpPolicy,
    init: &sim::TaskState,
    horizon: usize,
    clock: &dyn Clock,
) -> anyhow::Result<(sim::TaskState, Vec<StepRecord>, bool)> {
    let mut obs = env.reset(init)?;
    let start = env.env_state().as_init_state();
    let wall0 = clock.wall_us();
    let mut steps = Vec::with_capacity(horizon);
    for t in 0..horizon {
        let state = env.env_state();
        let action = policy.mean_action_vec(&obs);
        let out = env.step(&action)?;
        let t_us = 10_000 * t as i64;
        steps.push(StepRecord {
            step: t as u32,
            obs: std::mem::replace(&mut obs, out.obs),
            action,
            reward: out.reward,
            goal_achieved: out.goal_achieved,
            state,
            host_time_us: t_us,
            wall_time_us: wall0 + t_us,
            device_time_us: None,
            frame_id: None,
        });
        if out.done {
            return Ok((start, steps, true));
        }
    }
    Ok((start, steps, false))
}

/// Runs `collect` for door, hammer or pen.
pub fn run(args: &CollectArgs) -> anyhow::Result<()> {
    let task = args.task;
    let n = check_args(args)?;
    let source = sim::expert::PolicySource::file_or_expert(args.policy.clone());
    let policy = source.load_for(task).with_context(|| format!("--policy for {task}"))?;
    let model = TaskModel::load(task).with_context(|| format!("loading the {task} model"))?;
    let horizon = args.horizon.min(task.spec().horizon);
    let operator = args.operator.clone().unwrap_or_else(|| "expert".to_string());
    let station = args.station.clone().unwrap_or_else(capture::store::default_station);
    let mode = ResetMode::Original;
    let collector = match args.dry_run {
        true => None,
        // The local store (--nats is refused above).
        false => Some(Collector::open(
            &args.data,
            &station,
            None,
            &Demonstrator::Expert(policy.clone()),
            &DemoOptions::default(),
            mode,
            &operator,
            &[],
        )?),
    };
    let clock = clock::SystemClock;
    let mut env = TaskEnv::new(&model);
    let mut episodes = Vec::with_capacity(n);
    for (i, init) in sim::task::sample_v0_n(task, n, args.seed).iter().enumerate() {
        let (start, steps, done) =
            episode(&mut env, &policy, init, horizon, &clock).with_context(|| format!("{task} episode {i}"))?;
        let goal_steps = steps.iter().filter(|s| s.goal_achieved).count();
        let total_return = steps.iter().map(|s| s.reward).sum();
        let len = steps.len();
        let reason = if done { StopReason::EnvDone } else { StopReason::MaxSteps };
        let id = match &collector {
            Some(c) => Some(c.store_task(start, steps, reason).with_context(|| format!("storing episode {i}"))?.id),
            None => None,
        };
        episodes.push(TaskEpisode {
            id,
            steps: len,
            goal_steps,
            success: goal_steps > task.spec().success_min_goal_steps,
            total_return,
            done,
        });
    }
    if let Some(c) = collector {
        c.finish()?;
    }
    let successes = episodes.iter().filter(|e| e.success).count();
    let summary = TaskCollectSummary {
        task,
        demonstrator: "expert",
        policy: source.label_for(task),
        mode,
        dry_run: args.dry_run,
        n: episodes.len(),
        successes,
        success_rate: successes as f64 / episodes.len().max(1) as f64,
        ids: episodes.iter().filter_map(|e| e.id).collect(),
        episodes,
    };
    if args.json {
        println!("{}", serde_json::to_string(&summary)?);
    } else {
        println!(
            "{task}: {} expert episodes from v0 resets (seed {}), {} successful ({:.0}%){}",
            summary.n,
            args.seed,
            successes,
            100.0 * summary.success_rate,
            if args.dry_run {
                ", nothing stored (--dry-run)".to_string()
            } else {
                format!(", stored in {}", args.data.display())
            }
        );
    }
    Ok(())
}
