//! `dexrec train`: demonstrations (episode MCAP files or DAPG pickles) → BC → DAPG, with
//! checkpoints, logs and a success plot in the output directory.

use anyhow::Context;
use indicatif::ProgressBar;
use train::{Observer, Progress, RunDir, TrainConfig, TrainError};

use crate::cli::TrainArgs;
use train::progress;

struct Bars {
    bc: ProgressBar,
    rl: ProgressBar,
}

impl Observer for Bars {
    fn progress(&self, event: &Progress<'_>) {
        match event {
            Progress::BcEpoch { epoch, epochs, loss } => {
                self.bc.set_length(*epochs as u64);
                self.bc.set_position(*epoch as u64 + 1);
                self.bc.set_message(format!("BC loss {loss:.4}"));
            }
            Progress::BcDone(_) => self.bc.finish_and_clear(),
            Progress::Iteration(rec) => {
                self.rl.inc(1);
                tracing::info!("{}", serde_json::to_string(rec).unwrap_or_default());
            }
            _ => {}
        }
    }
}

/// The configuration `args` ask for: `--config` (a partial one, read as a job's `config` is, so
/// the two have the same defaults), then each flag given.
/// `--task` is applied as the config's `task` field before the config is read, so a config
/// without `horizon` takes the task's.
pub fn config_of(args: &TrainArgs) -> anyhow::Result<TrainConfig> {
    let with_task = |mut value: serde_json::Value| {
        if let (Some(task), serde_json::Value::Object(fields)) = (args.task, &mut value) {
            fields.insert("task".into(), serde_json::json!(task));
        }
        value
    };
    let mut cfg: TrainConfig = match &args.config {
        Some(p) => {
            let text = std::fs::read_to_string(p).with_context(|| format!("reading {}", p.display()))?;
            let value: serde_json::Value =
                serde_json::from_str(&text).map_err(|e| anyhow::anyhow!("{}: not JSON: {e}", p.display()))?;
            jobs::parse_config(&with_task(value)).map_err(|e| anyhow::anyhow!("{}: {e}", p.display()))?
        }
        None => jobs::parse_config(&with_task(serde_json::json!({})))?,
    };
    if let Some(space) = args.space {
        cfg.space = space;
    }
    if let Some(n) = args.iterations {
        cfg.iterations = n;
    }
    if let Some(seed) = args.seed {
        cfg.seed = seed;
    }
    cfg.threads = sim::threads::from_flag(args.threads);
    if let Some(e) = args.bc_epochs {
        cfg.bc.epochs = e;
    }
    if let Some(t) = args.traj_per_iter {
        cfg.traj_per_iter = t;
    }
    if let Some(k) = args.checkpoint_every {
        cfg.checkpoint_every = k;
    }
    cfg.validate().map_err(|e| anyhow::anyhow!("{e}"))?;
    Ok(cfg)
}

/// The run directory `--out`: with `--resume` or `--force` as it is (the latter is cleared once
/// the demos have loaded), otherwise refused if it already holds a run.
fn run_dir(args: &TrainArgs) -> anyhow::Result<RunDir> {
    if args.resume || args.force {
        return Ok(RunDir::create(&args.out)?);
    }
    RunDir::create_new(&args.out).map_err(|e| match e {
        TrainError::RunExists { path, files } => anyhow::anyhow!(
            "{} already holds a training run ({}): pass --resume to continue it, or --force to delete its \
             files and start a new run",
            path.display(),
            files.join(", ")
        ),
        other => other.into(),
    })
}

/// Runs the command.
pub fn run(args: &TrainArgs) -> anyhow::Result<()> {
    super::priority::lower_process(args.nice, "train");
    let cfg = config_of(args)?;
    let dir = run_dir(args)?;
    let loaded = recordings::load_demos(&args.demos)?;
    let demos = loaded.task_trajectories();
    train::demos::check_task(&demos, cfg.task)?;
    let steps: usize = demos.iter().map(|d| d.actions.len()).sum();
    tracing::info!(task = %cfg.task, demos = demos.len(), steps, "demonstrations loaded and checked");
    if args.force {
        let old = dir.run_files()?.len();
        dir.clear()?;
        if old > 0 {
            tracing::info!(files = old, dir = %args.out.display(), "--force: the previous run's files were deleted");
        }
    }
    let bars = Bars { bc: progress::bar(cfg.bc.epochs as u64, "BC"), rl: progress::bar(cfg.iterations as u64, "DAPG") };
    let observer = dir.observer(&bars);
    let outcome = if args.resume {
        let ckpt = dir
            .latest_checkpoint()?
            .ok_or_else(|| anyhow::anyhow!("--resume: no checkpoint in {}", args.out.display()))?;
        train::resume_from(&cfg, &demos, ckpt, &observer)?
    } else {
        train::train_from(&cfg, &demos, &observer)?
    };
    bars.rl.finish_and_clear();
    let last = outcome.checkpoint.state.log.last();
    println!(
        "{}: {} policy {}{}",
        args.out.display(),
        cfg.task,
        dir.policy_path().display(),
        last.map(|r| format!(
            ", last iteration {} sampled success {:.1}%",
            r.iteration,
            100.0 * r.sampled_success_rate
        ))
        .unwrap_or_default()
    );
    Ok(())
}

#[cfg(test)]
mod tests {
    use clap::Parser;

    use crate::cli::{Cli, Command};

    fn args(extra: &[&str]) -> crate::cli::TrainArgs {
        let argv = ["dexrec", "train", "--demos", "d", "--out", "o"].iter().chain(extra);
        match Cli::try_parse_from(argv).expect("parse").command {
            Command::Train(a) => a,
            _ => unreachable!(),
        }
    }

    #[test]
    fn train_without_flags_trains_what_a_job_with_an_empty_config_trains() {
        let mut ours = super::config_of(&args(&[])).unwrap();
        let job = jobs::parse_config(&serde_json::json!({})).unwrap();
        ours.threads = job.threads; // each worker's own --threads; results do not depend on it
        assert_eq!(ours, job);
        assert_eq!((ours.space, ours.seed, ours.iterations), (sim::InitSpace::Original, 123, 100), "hand_dapg's");
    }

    #[test]
    fn flags_override_the_config_file_and_only_when_given() {
        let dir = tempfile::tempdir().unwrap();
        let file = dir.path().join("c.json");
        std::fs::write(&file, r#"{"space": "restrictive", "seed": 7, "iterations": 3}"#).unwrap();
        let f = file.to_str().unwrap();
        let from_file = super::config_of(&args(&["--config", f])).unwrap();
        assert_eq!((from_file.space, from_file.seed, from_file.iterations), (sim::InitSpace::Restrictive, 7, 3));
        let flagged = super::config_of(&args(&["--config", f, "--space", "full", "--seed", "1"])).unwrap();
        assert_eq!((flagged.space, flagged.seed, flagged.iterations), (sim::InitSpace::Full, 1, 3));
        std::fs::write(&file, r#"{"iteratons": 3}"#).unwrap();
        let e = super::config_of(&args(&["--config", f])).unwrap_err().to_string();
        assert!(e.contains("iteratons") && e.contains("c.json"), "{e}");
    }

    #[test]
    fn task_picks_the_horizon_unless_the_config_gives_one_and_refuses_relocate_spaces() {
        let pen = super::config_of(&args(&["--task", "pen"])).unwrap();
        assert_eq!((pen.task, pen.horizon), (sim::Task::Pen, 100));
        let door = super::config_of(&args(&["--task", "door"])).unwrap();
        assert_eq!((door.task, door.horizon, door.space), (sim::Task::Door, 200, sim::InitSpace::Original));
        let dir = tempfile::tempdir().unwrap();
        let file = dir.path().join("c.json");
        std::fs::write(&file, r#"{"task": "hammer", "horizon": 40}"#).unwrap();
        let f = file.to_str().unwrap();
        let hammer = super::config_of(&args(&["--config", f])).unwrap();
        assert_eq!((hammer.task, hammer.horizon), (sim::Task::Hammer, 40));
        let pen = super::config_of(&args(&["--config", f, "--task", "pen"])).unwrap();
        assert_eq!((pen.task, pen.horizon), (sim::Task::Pen, 40), "--task overrides the file's task only");
        let e = super::config_of(&args(&["--task", "door", "--space", "full"])).unwrap_err().to_string();
        assert!(e.contains("`space` = full") && e.contains("v0 reset"), "{e}");
        assert!(Cli::try_parse_from(["dexrec", "train", "--demos", "d", "--out", "o", "--task", "drawer"]).is_err());
    }
}
