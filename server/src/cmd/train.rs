//! `dexrec train`: demonstrations (episode MCAP files or DAPG pickles) → BC → DAPG, with
//! checkpoints, logs and a success plot in the output directory.

use anyhow::Context;
use indicatif::ProgressBar;
use train::{Observer, Progress, RunDir, TrainConfig};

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

/// Runs the command.
pub fn run(args: &TrainArgs) -> anyhow::Result<()> {
    super::priority::lower_process(args.nice, "train");
    let mut cfg: TrainConfig = match &args.config {
        Some(p) => {
            serde_json::from_str(&std::fs::read_to_string(p).with_context(|| format!("reading {}", p.display()))?)
                .map_err(|e| anyhow::anyhow!("{}: {e}", p.display()))?
        }
        None => TrainConfig::default(),
    };
    cfg.space = args.space;
    cfg.iterations = args.iterations;
    cfg.seed = args.seed;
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
    let demos = recordings::load_demos(&args.demos)?;
    let steps: usize = demos.iter().map(|d| d.actions.len()).sum();
    tracing::info!(demos = demos.len(), steps, "demonstrations loaded and checked");
    let dir = RunDir::create(&args.out)?;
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
