//! The daemon's own workers: [`InProcessWorkers`] (how many, how), [`spawn_in_process`], and
//! the running [`WorkerPool`], which hands the workers' jobs back when the daemon stops.

use std::path::Path;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use clock::Clock;

use super::claim::{Current, Worker};
use super::{WorkerConfig, WorkerError, default_name, lock};
use crate::client::Client;
use crate::source::JobSource;

/// The daemon's own workers (`dexrec serve --workers N`).
#[derive(Debug, Clone, PartialEq)]
pub struct InProcessWorkers {
    /// Workers (0: none).
    pub count: usize,
    /// Training threads of each.
    pub threads: usize,
    /// Nice value of their training threads (the 100 Hz loop stays at the daemon's).
    pub nice: i32,
    /// Lease, seconds.
    pub lease_s: f64,
    /// Wait between claims when idle, seconds.
    pub poll_s: f64,
}

impl Default for InProcessWorkers {
    fn default() -> Self {
        InProcessWorkers { count: 1, threads: default_in_process_threads(), nice: 10, lease_s: 30.0, poll_s: 2.0 }
    }
}

/// Every core but one (for the loop and the web side), at least one.
pub fn default_in_process_threads() -> usize {
    sim::threads::all_but_one()
}

/// Running in-process workers.
pub struct WorkerPool {
    stop: Arc<AtomicBool>,
    client: Arc<dyn JobSource>,
    workers: Vec<(Current, std::thread::JoinHandle<()>)>,
}

/// Starts `cfg.count` workers on threads of this process, claiming from the daemon at `base`;
/// their heartbeats and polls run on `clock`.
pub fn spawn_in_process(
    cfg: &InProcessWorkers,
    base: &str,
    token: &str,
    work_dir: &Path,
    clock: Arc<dyn Clock>,
) -> Result<WorkerPool, WorkerError> {
    let stop = Arc::new(AtomicBool::new(false));
    let client: Arc<dyn JobSource> = Arc::new(Client::new(base, token));
    let mut workers = Vec::new();
    for i in 0..cfg.count {
        let name = format!("{}-in-process-{}", default_name(), i + 1);
        let dir = work_dir.join(format!("in-process-{}", i + 1));
        std::fs::create_dir_all(&dir).map_err(WorkerError::io(&dir))?;
        let config = WorkerConfig {
            name,
            lease_s: cfg.lease_s,
            threads: cfg.threads,
            poll_s: cfg.poll_s,
            once: false,
            work_dir: dir,
            nice: Some(cfg.nice),
            progress_bars: false,
        };
        let worker = Worker::new(config, client.clone(), stop.clone(), clock.clone());
        let current = worker.current();
        let handle = std::thread::Builder::new()
            .name(format!("worker-{}", i + 1))
            .spawn(move || {
                if let Err(e) = worker.run(|_| {}) {
                    tracing::error!("in-process worker stopped: {e}");
                }
            })
            .map_err(WorkerError::io(work_dir))?;
        workers.push((current, handle));
    }
    Ok(WorkerPool { stop, client, workers })
}

impl WorkerPool {
    /// Stops the workers and hands their jobs back to the queue (call while the daemon still
    /// serves). Training stops at the next iteration.
    pub fn stop(&self) {
        self.stop.store(true, Ordering::Relaxed);
        for (current, _) in &self.workers {
            let held = lock(current).clone();
            if let Some((id, lease)) = held {
                match self.client.release(id, &lease) {
                    Ok(_) => tracing::info!(job = id, "job released for the next start"),
                    Err(e) => tracing::warn!(job = id, "could not release the job (its lease will expire): {e}"),
                }
            }
        }
    }

    /// Waits up to `timeout` (of real time: the daemon's shutdown grace) for the worker
    /// threads; a thread still in an iteration is left to finish on its own (its job was
    /// released).
    pub fn join(self, timeout: Duration) {
        let until = Instant::now() + timeout;
        for (_, handle) in self.workers {
            while !handle.is_finished() && Instant::now() < until {
                std::thread::sleep(Duration::from_millis(20));
            }
            if handle.is_finished() {
                let _ = handle.join();
            } else {
                tracing::warn!("an in-process worker is still finishing an iteration; not waiting for it");
            }
        }
    }
}
