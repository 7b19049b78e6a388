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
pub fn config_of(args: &TrainArgs) -> anyhow::Result<TrainConfig> {
    let mut cfg: TrainConfig = match &args.config {
        Some(p) => {
            let text = std::fs::read_to_string(p).with_context(|| format!("reading {}", p.display()))?;
            let value: serde_json::Value =
                serde_json::from_str(&text).map_err(|e| anyhow::anyhow!("{}: not JSON: {e}", p.display()))?;
            jobs::parse_config(&value).map_err(|e| anyhow::anyhow!("{}: {e}", p.display()))?
        }
        None => jobs::parse_config(&serde_json::Value::Null)?,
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
    let demos = recordings::load_demos(&args.demos)?.relocate_trajectories()?;
    let steps: usize = demos.iter().map(|d| d.actions.len()).sum();
    tracing::info!(demos = demos.len(), steps, "demonstrations loaded and checked");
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
        train::resume(&cfg, &demos, ckpt, &observer)?
    } else {
        train::train(&cfg, &demos, &observer)?
    };
    bars.rl.finish_and_clear();
    let last = outcome.checkpoint.state.log.last();
    println!(
        "{}: policy {}{}",
        args.out.display(),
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
}
