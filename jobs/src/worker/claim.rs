//! [`Worker`]: the claim loop — claim, run the job to its end (a training job: download and
//! check the demos, train or resume, upload the results, complete; a ranking job: see
//! `super::rank`), say how it ended — and the wait between claims when nothing is queued, on the
//! worker's clock.

use std::path::Path;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::Duration;

use clock::Clock;
use train::RunDir;

use super::observer::JobObserver;
use super::orphans::{release_orphans, write_lease};
use super::report::{Shared, report_loop};
use super::retry::{sleep_unless, with_retry};
use super::{JobOutcome, WorkerConfig, WorkerError, lock};
use crate::client::ClientError;
use crate::model::{Claim, JobCheckpoint, JobKind, JobPhase, ProgressReport, RESULT_FILES};
use crate::priority::lower_thread_priority;
use crate::source::JobSource;

/// The job a worker holds, for [`super::WorkerPool::stop`] to release.
pub(super) type Current = Arc<Mutex<Option<(i64, String)>>>;

/// A worker: the claim loop around [`Worker::run_job`].
pub struct Worker {
    pub(super) config: WorkerConfig,
    pub(super) client: Arc<dyn JobSource>,
    pub(super) stop: Arc<AtomicBool>,
    current: Current,
    pub(super) clock: Arc<dyn Clock>,
}

impl Worker {
    /// A worker of the jobs `client` hands out; `stop` ends it (between jobs, or at the next
    /// iteration of a job, which is then released). Heartbeats, backoff and the wait between
    /// claims are measured on `clock`.
    pub fn new(
        config: WorkerConfig,
        client: Arc<dyn JobSource>,
        stop: Arc<AtomicBool>,
        clock: Arc<dyn Clock>,
    ) -> Worker {
        Worker { config, client, stop, current: Arc::default(), clock }
    }

    /// The job this worker holds now, shared (for its pool to release at a stop).
    pub(super) fn current(&self) -> Current {
        self.current.clone()
    }

    /// Claims and runs jobs until stopped (or after one with `once`); `on_job` sees each outcome.
    pub fn run(&self, mut on_job: impl FnMut(&JobOutcome)) -> Result<Vec<JobOutcome>, WorkerError> {
        if let Some(nice) = self.config.nice {
            match lower_thread_priority(nice) {
                Ok(()) => tracing::debug!(nice, "training thread priority lowered"),
                Err(e) => tracing::warn!("could not lower the worker's CPU priority to nice {nice}: {e}"),
            }
        }
        let c = &self.config;
        release_orphans(&c.work_dir, self.client.as_ref(), &self.stop, self.clock.as_ref());
        for dir in crashsafe::leftovers::remove_stale(&c.work_dir, "run-") {
            tracing::warn!(dir = %dir.display(), "removed a killed worker's job directory");
        }
        tracing::info!(worker = %c.name, threads = c.threads, lease_s = c.lease_s, jobs = %self.client.origin(), "worker started");
        let mut outcomes = Vec::new();
        while !self.stop.load(Ordering::Relaxed) {
            let claim = match with_retry("claim", &self.stop, &|| false, self.clock.as_ref(), || {
                self.client.claim(&c.name, c.lease_s)
            }) {
                Ok(claim) => claim,
                Err(WorkerError::Stopped) => break,
                Err(e) => return Err(e),
            };
            match claim {
                Some(claim) => {
                    let outcome = self.run_job(claim);
                    on_job(&outcome);
                    outcomes.push(outcome);
                    if c.once {
                        break;
                    }
                }
                None if c.once => {
                    tracing::info!("no job queued");
                    break;
                }
                None => sleep_unless(self.clock.as_ref(), &self.stop, Duration::from_secs_f64(c.poll_s)),
            }
        }
        Ok(outcomes)
    }

    /// Runs one claimed job (training or ranking) to its end (done, failed, lost or released).
    pub fn run_job(&self, claim: Claim) -> JobOutcome {
        let id = claim.job.id;
        let lease = claim.lease.clone();
        match claim.job.kind {
            JobKind::Train => tracing::info!(
                job = id,
                attempt = claim.attempt,
                resume_from = ?claim.resume_from,
                "claimed job `{}` ({} demos, {} iterations)",
                claim.job.name,
                claim.job.demos.len(),
                claim.job.config.iterations
            ),
            JobKind::Rank => {
                tracing::info!(job = id, attempt = claim.attempt, "claimed ranking job `{}`", claim.job.name)
            }
        }
        *lock(&self.current) = Some((id, lease.clone()));
        // Named after this process, so the next worker on this directory can tell a killed
        // worker's leftovers from a live one's (see `run`).
        let dir = self.config.work_dir.join(format!("run-{}-job-{id}-attempt-{}", std::process::id(), claim.attempt));
        if let Err(e) = write_lease(&dir, id, &lease) {
            // Only the hand-back after a crash needs it: the lease then runs out instead.
            tracing::warn!(dir = %dir.display(), "could not keep the lease in the job's directory: {e}");
        }
        let shared = Arc::new(Shared::default());
        let granted_s = claim.job.lease_s.filter(|s| *s > 0.0).unwrap_or(self.config.lease_s);
        let heartbeat = Duration::from_secs_f64(granted_s / 3.0);
        let reporter = {
            let (client, shared, stop, lease) = (self.client.clone(), shared.clone(), self.stop.clone(), lease.clone());
            let clock = self.clock.clone();
            std::thread::Builder::new()
                .name(format!("job-{id}-reporter"))
                .spawn(move || report_loop(client.as_ref(), id, &lease, heartbeat, &shared, &stop, clock.as_ref()))
        };
        let result = match (&reporter, claim.job.kind) {
            (Ok(_), JobKind::Train) => self.train_job(&claim, &dir, &shared),
            (Ok(_), JobKind::Rank) => self.rank_job(&claim, &shared),
            (Err(e), _) => Err(JobEnd::Failed(format!("cannot start the reporter thread: {e}"))),
        };
        let outcome = self.finish(id, &lease, result);
        shared.quit();
        if let Ok(h) = reporter {
            let _ = h.join();
        }
        *lock(&self.current) = None;
        if let Err(e) = std::fs::remove_dir_all(&dir)
            && e.kind() != std::io::ErrorKind::NotFound
        {
            tracing::warn!("could not remove {}: {e}", dir.display());
        }
        match &outcome {
            JobOutcome::Done { .. } => tracing::info!(job = id, "job done"),
            JobOutcome::Failed { error, .. } => tracing::warn!(job = id, "job failed: {error}"),
            JobOutcome::Lost { reason, .. } => tracing::warn!(job = id, "job dropped: {reason}"),
            JobOutcome::Released { .. } => tracing::info!(job = id, "job released"),
        }
        outcome
    }

    /// Reports how a job ended (fail/release) and names the outcome.
    fn finish(&self, id: i64, lease: &str, result: Result<(), JobEnd>) -> JobOutcome {
        let never = || false;
        match result {
            Ok(()) => JobOutcome::Done { job: id },
            Err(JobEnd::Lost(reason)) => JobOutcome::Lost { job: id, reason },
            Err(JobEnd::Stopped) => {
                let _ = self.client.release(id, lease);
                JobOutcome::Released { job: id }
            }
            Err(JobEnd::Failed(error)) => {
                match with_retry("fail", &self.stop, &never, self.clock.as_ref(), || {
                    self.client.fail(id, lease, &error)
                }) {
                    Ok(_) => JobOutcome::Failed { job: id, error },
                    Err(WorkerError::Client(ClientError::LeaseLost { message, .. })) => {
                        JobOutcome::Lost { job: id, reason: message }
                    }
                    Err(e) => JobOutcome::Lost { job: id, reason: format!("could not report the failure: {e}") },
                }
            }
        }
    }

    fn train_job(&self, claim: &Claim, dir: &Path, shared: &Arc<Shared>) -> Result<(), JobEnd> {
        let id = claim.job.id;
        let lease = claim.lease.as_str();
        let lost = || shared.lost.load(Ordering::Relaxed);
        let retry = |what: &str, f: &mut dyn FnMut() -> Result<(), ClientError>| -> Result<(), JobEnd> {
            with_retry(what, &self.stop, &lost, self.clock.as_ref(), f).map_err(|e| self.end(shared, e))
        };
        shared.update(ProgressReport { phase: Some(JobPhase::Demos), ..Default::default() });

        let demo_dir = dir.join("demos");
        std::fs::create_dir_all(&demo_dir).map_err(|e| JobEnd::Failed(format!("{}: {e}", demo_dir.display())))?;
        let mut paths = Vec::new();
        for (i, demo) in claim.job.demos.iter().enumerate() {
            let mut bytes = Vec::new();
            retry(&format!("downloading demo {demo}"), &mut || {
                bytes = self.client.demo_file(*demo)?;
                Ok(())
            })
            .map_err(|e| match e {
                JobEnd::Failed(m) => JobEnd::Failed(format!("demo {demo} (demos[{i}]) could not be downloaded: {m}")),
                other => other,
            })?;
            let path = demo_dir.join(format!("{i:04}-demo-{demo}.mcap"));
            std::fs::write(&path, &bytes).map_err(|e| JobEnd::Failed(format!("{}: {e}", path.display())))?;
            paths.push(path);
        }
        let demos = recordings::load_demos(&paths)
            .and_then(|d| d.relocate_trajectories())
            .map_err(|e| JobEnd::Failed(format!("{e:#}")))?;
        tracing::info!(job = id, demos = demos.len(), "demonstrations downloaded and checked");

        let mut config = claim.job.config.clone();
        config.threads = self.config.threads;
        let run = RunDir::create(dir.join("run")).map_err(|e| JobEnd::Failed(e.to_string()))?;
        let bars = self.config.progress_bars.then(|| {
            (train::progress::bar(config.bc.epochs as u64, "BC"), train::progress::bar(config.iterations as u64, "RL"))
        });
        let observer = JobObserver { id, shared, stop: &self.stop, bars: bars.as_ref() };
        let dir_observer = run.observer(&observer);
        let trained = match claim.resume_from {
            Some(k) => {
                let mut bytes = Vec::new();
                retry("downloading the checkpoint", &mut || {
                    bytes = self.client.checkpoint(id)?;
                    Ok(())
                })?;
                let checkpoint = JobCheckpoint::parse(&bytes)
                    .map_err(|e| JobEnd::Failed(format!("the job's checkpoint is unusable: {e}")))?;
                tracing::info!(job = id, iterations = k, "resuming from the job's checkpoint");
                if let Some((_, rl)) = &bars {
                    rl.set_position(k as u64);
                }
                train::resume(&config, &demos, checkpoint, &dir_observer)
            }
            None => train::train(&config, &demos, &dir_observer),
        };
        if let Some((bc, rl)) = &bars {
            bc.finish_and_clear();
            rl.finish_and_clear();
        }
        if lost() {
            return Err(JobEnd::Lost(shared.lost_reason()));
        }
        let outcome = trained.map_err(|e| JobEnd::Failed(e.to_string()))?;
        if !outcome.finished {
            return Err(if lost() { JobEnd::Lost(shared.lost_reason()) } else { JobEnd::Stopped });
        }

        shared.update(ProgressReport { phase: Some(JobPhase::Upload), ..Default::default() });
        shared.flush(&self.stop).map_err(|e| self.end(shared, e))?;
        for name in RESULT_FILES {
            let path = run.path().join(name);
            let bytes = std::fs::read(&path).map_err(|e| JobEnd::Failed(format!("{}: {e}", path.display())))?;
            retry(&format!("uploading {name}"), &mut || self.client.put_file(id, lease, name, &bytes))?;
        }
        retry("completing", &mut || self.client.complete(id, lease).map(|_| ()))
    }

    /// What a failed call means for the job.
    pub(super) fn end(&self, shared: &Shared, e: WorkerError) -> JobEnd {
        match e {
            WorkerError::Client(ClientError::LeaseLost { message, .. }) | WorkerError::Lost(message) => {
                JobEnd::Lost(message)
            }
            WorkerError::Stopped if shared.lost.load(Ordering::Relaxed) => JobEnd::Lost(shared.lost_reason()),
            WorkerError::Stopped => JobEnd::Stopped,
            other => JobEnd::Failed(other.to_string()),
        }
    }
}

/// Why a job ended early.
pub(super) enum JobEnd {
    Failed(String),
    Lost(String),
    Stopped,
}
