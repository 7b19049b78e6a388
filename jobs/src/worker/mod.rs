//! The worker: claims jobs under a lease, trains them (or ranks a policy's failures: a ranking
//! job), streams progress and uploads the results. Used by `dexrec worker` and by the daemon's in-process workers
//! ([`spawn_in_process`]), which talk to their own daemon over loopback HTTP: one code path,
//! whatever hands out the jobs (a [`JobSource`](crate::JobSource): a daemon's HTTP routes, or a
//! queue such as [`crate::NatsJobs`] called directly).
//!
//! One job: claim → download the demos into a work directory → check them
//! ([`recordings::load_demos`]) → train ([`train::train`], or [`train::resume`] from the
//! job's checkpoint when it was claimed before) → upload `policy.json`, `log.jsonl`, `log.csv`,
//! `success.svg` → complete. A ranking job: claim → download its policy job's `policy.json` →
//! roll it out on the evaluation states → upload `ranking.json` → complete. A reporter thread beside the training sends each iteration's record
//! and every checkpoint, and heartbeats at a third of the lease so long iterations keep it; when
//! the source answers 409 (the lease is stale: the job was claimed again or cancelled) training
//! stops at the next iteration and the job is dropped. Network errors are retried with backoff.
//! Heartbeats follow the lease the claim granted (a JetStream queue grants its consumer's ack
//! wait, whatever was asked).
//!
//! Time: the heartbeat cadence, the report rate limit, the retry backoff and the wait between
//! claims are measured on the [`clock::Clock`] the worker is given ([`clock::SystemClock`] in
//! `dexrec`; a [`clock::ManualClock`] lets a test step through them). Every wait also looks at
//! the stop flag at least every few hundred milliseconds of real time.
//!
//! # Layout
//!
//! - here: [`WorkerConfig`], [`JobOutcome`], [`WorkerError`], [`default_name`].
//! - `claim`: [`Worker`], the claim loop and one job from claim to its end.
//! - `rank`: a ranking job from claim to its end.
//! - `report`: the reporter thread and the outbox the training thread fills for it.
//! - `observer`: the training observer (progress, checkpoints, progress bars, stopping).
//! - `orphans`: the lease kept in each attempt's directory, and a killed worker's jobs handed
//!   back by the next worker on the same work directory.
//! - `retry`: retries with backoff, and waits that a stop ends early.
//! - `pool`: in-process workers ([`InProcessWorkers`], [`spawn_in_process`], [`WorkerPool`]).

mod claim;
mod observer;
mod orphans;
mod pool;
mod rank;
mod report;
mod retry;

use std::path::{Path, PathBuf};
use std::sync::Mutex;

use serde::Serialize;

pub use self::claim::Worker;
pub use self::pool::{InProcessWorkers, WorkerPool, default_in_process_threads, spawn_in_process};
use crate::client::ClientError;

/// What the worker runs into.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum WorkerError {
    /// A call to the daemon failed (after retries, where worth retrying).
    #[error(transparent)]
    Client(#[from] ClientError),
    /// The lease went stale while results were being handed over.
    #[error("{0}")]
    Lost(String),
    /// A local file operation failed.
    #[error("{}: {source}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// The OS error.
        source: std::io::Error,
    },
    /// The worker was asked to stop.
    #[error("stopped")]
    Stopped,
}

impl WorkerError {
    fn io(path: &Path) -> impl FnOnce(std::io::Error) -> WorkerError + '_ {
        move |source| WorkerError::Io { path: path.to_path_buf(), source }
    }
}

/// The default worker name: host name and process id.
pub fn default_name() -> String {
    let host = std::fs::read_to_string("/proc/sys/kernel/hostname")
        .ok()
        .map(|h| h.trim().to_string())
        .filter(|h| !h.is_empty())
        .or_else(|| std::env::var("HOSTNAME").ok())
        .unwrap_or_else(|| "worker".into());
    format!("{host}-{}", std::process::id())
}

/// How a worker runs.
#[derive(Debug, Clone)]
pub struct WorkerConfig {
    /// Name shown in the jobs it claims.
    pub name: String,
    /// Lease asked for, seconds (heartbeats go out at a third of it).
    pub lease_s: f64,
    /// Training threads.
    pub threads: usize,
    /// Wait between claims when no job is queued, seconds.
    pub poll_s: f64,
    /// Stop after one job (or none queued).
    pub once: bool,
    /// Where demos are downloaded and runs written (one subdirectory per attempt, removed after;
    /// a killed worker's are removed, and its job handed back, when the next worker starts on
    /// this directory).
    pub work_dir: PathBuf,
    /// Lower the training thread's CPU priority to this nice value.
    pub nice: Option<i32>,
    /// Draw progress bars (on a terminal).
    pub progress_bars: bool,
}

/// How one job ended for this worker.
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(tag = "outcome", rename_all = "snake_case")]
pub enum JobOutcome {
    /// Completed; results stored.
    Done {
        /// The job.
        job: i64,
    },
    /// Reported as failed.
    Failed {
        /// The job.
        job: i64,
        /// Why.
        error: String,
    },
    /// Dropped: the lease went stale (claimed again, cancelled).
    Lost {
        /// The job.
        job: i64,
        /// The daemon's explanation.
        reason: String,
    },
    /// Handed back because the worker was stopped.
    Released {
        /// The job.
        job: i64,
    },
}

fn lock<T>(m: &Mutex<T>) -> std::sync::MutexGuard<'_, T> {
    m.lock().unwrap_or_else(|p| p.into_inner())
}
