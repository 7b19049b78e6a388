//! [`JobObserver`]: what the worker plugs into training — it hands progress and checkpoints to
//! the reporter thread's outbox, draws the progress bars, and stops training when the lease is
//! lost or the worker is stopped.

use std::sync::atomic::{AtomicBool, Ordering};

use indicatif::ProgressBar;
use train::{Observer, Progress, TrainError};

use super::report::Shared;
use crate::model::{JobCheckpoint, JobPhase, ProgressReport};

/// The training observer: hands progress and checkpoints to the reporter, draws bars, and stops
/// training when the lease is lost or the worker is stopped.
pub(super) struct JobObserver<'a> {
    pub(super) id: i64,
    pub(super) shared: &'a Shared,
    pub(super) stop: &'a AtomicBool,
    pub(super) bars: Option<&'a (ProgressBar, ProgressBar)>,
}

impl Observer for JobObserver<'_> {
    fn progress(&self, event: &Progress<'_>) {
        let news = match event {
            Progress::BcEpoch { epoch, epochs, loss } => {
                if let Some((bc, _)) = self.bars {
                    bc.set_length(*epochs as u64);
                    bc.set_position(*epoch as u64 + 1);
                    bc.set_message(format!("BC loss {loss:.4}"));
                }
                ProgressReport {
                    phase: Some(JobPhase::Bc),
                    bc_epoch: Some(epoch + 1),
                    bc_epochs: Some(*epochs),
                    ..Default::default()
                }
            }
            Progress::BcDone(summary) => {
                tracing::info!(
                    job = self.id,
                    loss = summary.report.loss_after,
                    eval_success = ?summary.eval.as_ref().map(|e| e.success_rate),
                    "behaviour cloning done"
                );
                ProgressReport { bc: Some((*summary).clone()), ..Default::default() }
            }
            Progress::IterationStart { .. } => ProgressReport { phase: Some(JobPhase::Rl), ..Default::default() },
            Progress::Iteration(rec) => {
                if let Some((_, rl)) = self.bars {
                    rl.set_position(rec.iteration as u64 + 1);
                }
                tracing::info!(
                    job = self.id,
                    iteration = rec.iteration,
                    sampled_success = rec.sampled_success_rate,
                    eval_success = ?rec.eval_success_rate,
                    "iteration done"
                );
                ProgressReport { records: vec![(*rec).clone()], ..Default::default() }
            }
            _ => return,
        };
        self.shared.update(news);
    }

    fn checkpoint(&self, checkpoint: &train::Checkpoint) -> Result<(), TrainError> {
        match serde_json::to_vec(&JobCheckpoint::of(checkpoint)) {
            Ok(bytes) => self.shared.set_checkpoint(bytes),
            Err(e) => tracing::warn!(job = self.id, "checkpoint not uploaded: {e}"),
        }
        Ok(())
    }

    fn should_stop(&self) -> bool {
        self.shared.lost.load(Ordering::Relaxed) || self.stop.load(Ordering::Relaxed)
    }
}
