//! The training worker: claims jobs under a lease, trains them, streams progress and uploads
//! the results. Used by `dexrec worker` and by the daemon's in-process workers
//! ([`spawn_in_process`]), which talk to their own daemon over loopback HTTP: one code path,
//! whatever hands out the jobs (a [`JobSource`]: a daemon's HTTP routes, or a queue such as
//! [`crate::NatsJobs`] called directly).
//!
//! One job: claim → download the demos into a work directory → check them
//! ([`recordings::load_demos`]) → train ([`train::train`], or [`train::resume`] from the
//! job's checkpoint when it was claimed before) → upload `policy.json`, `log.jsonl`, `log.csv`,
//! `success.svg` → complete. A reporter thread beside the training sends each iteration's record
//! and every checkpoint, and heartbeats at a third of the lease so long iterations keep it; when
//! the source answers 409 (the lease is stale: the job was claimed again or cancelled) training
//! stops at the next iteration and the job is dropped. Network errors are retried with backoff.
//! Heartbeats follow the lease the claim granted (a JetStream queue grants its consumer's ack
//! wait, whatever was asked).

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Condvar, Mutex};
use std::time::{Duration, Instant};

use indicatif::ProgressBar;
use serde::Serialize;
use train::{Observer, Progress, RunDir, TrainError};

use crate::client::{Client, ClientError};
use crate::model::{Claim, JobCheckpoint, JobPhase, ProgressReport, RESULT_FILES};
use crate::priority::lower_thread_priority;
use crate::source::JobSource;

/// Longest wait between retries of a failed request.
const MAX_BACKOFF: Duration = Duration::from_secs(10);
/// A 5xx answer is retried this many times before the call fails.
const SERVER_ERROR_RETRIES: u32 = 5;
/// Progress is sent at most this often (heartbeats aside).
const MIN_REPORT_INTERVAL: Duration = Duration::from_millis(250);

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

/// Sleeps `d`, waking early when `stop` is set.
fn sleep_unless(stop: &AtomicBool, d: Duration) {
    let until = Instant::now() + d;
    while !stop.load(Ordering::Relaxed) {
        let now = Instant::now();
        if now >= until {
            break;
        }
        std::thread::sleep((until - now).min(Duration::from_millis(100)));
    }
}

/// Runs `f` until it succeeds or fails for good: network errors are retried with backoff
/// (forever, until `give_up`), 5xx answers a few times.
fn with_retry<T>(
    what: &str,
    stop: &AtomicBool,
    give_up: &dyn Fn() -> bool,
    mut f: impl FnMut() -> Result<T, ClientError>,
) -> Result<T, WorkerError> {
    let mut delay = Duration::from_millis(250);
    let mut server_errors = 0;
    loop {
        match f() {
            Err(e) if e.is_transient() => {
                if matches!(e, ClientError::Http { .. }) {
                    server_errors += 1;
                    if server_errors > SERVER_ERROR_RETRIES {
                        return Err(e.into());
                    }
                }
                if stop.load(Ordering::Relaxed) || give_up() {
                    return Err(WorkerError::Stopped);
                }
                tracing::warn!("{what}: {e}; retrying in {:.1} s", delay.as_secs_f64());
                sleep_unless(stop, delay);
                delay = (delay * 2).min(MAX_BACKOFF);
            }
            other => return other.map_err(WorkerError::from),
        }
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
    /// a killed worker's are removed when the next worker starts on this directory).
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

/// The job a worker holds, for [`WorkerPool::stop`] to release.
type Current = Arc<Mutex<Option<(i64, String)>>>;

/// A worker: the claim loop around [`Worker::run_job`].
pub struct Worker {
    config: WorkerConfig,
    client: Arc<dyn JobSource>,
    stop: Arc<AtomicBool>,
    current: Current,
}

impl Worker {
    /// A worker of the jobs `client` hands out; `stop` ends it (between jobs, or at the next
    /// iteration of a job, which is then released).
    pub fn new(config: WorkerConfig, client: Arc<dyn JobSource>, stop: Arc<AtomicBool>) -> Worker {
        Worker { config, client, stop, current: Arc::default() }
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
        for dir in crashsafe::leftovers::remove_stale(&c.work_dir, "run-") {
            tracing::warn!(dir = %dir.display(), "removed a killed worker's job directory (the daemon hands its job out again when the lease expires)");
        }
        tracing::info!(worker = %c.name, threads = c.threads, lease_s = c.lease_s, jobs = %self.client.origin(), "worker started");
        let mut outcomes = Vec::new();
        while !self.stop.load(Ordering::Relaxed) {
            let claim = match with_retry("claim", &self.stop, &|| false, || self.client.claim(&c.name, c.lease_s)) {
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
                None => sleep_unless(&self.stop, Duration::from_secs_f64(c.poll_s)),
            }
        }
        Ok(outcomes)
    }

    /// Trains one claimed job to its end (done, failed, lost or released).
    pub fn run_job(&self, claim: Claim) -> JobOutcome {
        let id = claim.job.id;
        let lease = claim.lease.clone();
        tracing::info!(
            job = id,
            attempt = claim.attempt,
            resume_from = ?claim.resume_from,
            "claimed job `{}` ({} demos, {} iterations)",
            claim.job.name,
            claim.job.demos.len(),
            claim.job.config.iterations
        );
        *lock(&self.current) = Some((id, lease.clone()));
        // Named after this process, so the next worker on this directory can tell a killed
        // worker's leftovers from a live one's (see `run`).
        let dir = self.config.work_dir.join(format!("run-{}-job-{id}-attempt-{}", std::process::id(), claim.attempt));
        let shared = Arc::new(Shared::default());
        let granted_s = claim.job.lease_s.filter(|s| *s > 0.0).unwrap_or(self.config.lease_s);
        let heartbeat = Duration::from_secs_f64(granted_s / 3.0);
        let reporter = {
            let (client, shared, stop, lease) = (self.client.clone(), shared.clone(), self.stop.clone(), lease.clone());
            std::thread::Builder::new()
                .name(format!("job-{id}-reporter"))
                .spawn(move || report_loop(client.as_ref(), id, &lease, heartbeat, &shared, &stop))
        };
        let result = match &reporter {
            Ok(_) => self.train_job(&claim, &dir, &shared),
            Err(e) => Err(JobEnd::Failed(format!("cannot start the reporter thread: {e}"))),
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
                match with_retry("fail", &self.stop, &never, || self.client.fail(id, lease, &error)) {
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
            with_retry(what, &self.stop, &lost, f).map_err(|e| self.end(shared, e))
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
        let demos = recordings::load_demos(&paths).map_err(|e| JobEnd::Failed(format!("{e:#}")))?;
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
    fn end(&self, shared: &Shared, e: WorkerError) -> JobEnd {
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
enum JobEnd {
    Failed(String),
    Lost(String),
    Stopped,
}

fn lock<T>(m: &Mutex<T>) -> std::sync::MutexGuard<'_, T> {
    m.lock().unwrap_or_else(|p| p.into_inner())
}

/// What the training thread hands the reporter thread.
#[derive(Default)]
struct Shared {
    state: Mutex<Outbox>,
    wake: Condvar,
    lost: AtomicBool,
    lost_reason: Mutex<String>,
}

#[derive(Default)]
struct Outbox {
    report: ProgressReport,
    checkpoint: Option<Vec<u8>>,
    in_flight: bool,
    quit: bool,
}

impl Outbox {
    fn pending(&self) -> bool {
        self.report.has_news() || self.checkpoint.is_some() || self.in_flight
    }
}

impl Shared {
    fn update(&self, news: ProgressReport) {
        lock(&self.state).report.absorb(news);
        self.wake.notify_all();
    }

    fn set_checkpoint(&self, bytes: Vec<u8>) {
        lock(&self.state).checkpoint = Some(bytes);
        self.wake.notify_all();
    }

    fn mark_lost(&self, reason: String) {
        *lock(&self.lost_reason) = reason;
        self.lost.store(true, Ordering::Relaxed);
        self.wake.notify_all();
    }

    fn lost_reason(&self) -> String {
        lock(&self.lost_reason).clone()
    }

    fn quit(&self) {
        lock(&self.state).quit = true;
        self.wake.notify_all();
    }

    /// Waits until everything handed over has been sent.
    fn flush(&self, stop: &AtomicBool) -> Result<(), WorkerError> {
        let mut st = lock(&self.state);
        loop {
            if self.lost.load(Ordering::Relaxed) {
                return Err(WorkerError::Lost(self.lost_reason()));
            }
            if stop.load(Ordering::Relaxed) {
                return Err(WorkerError::Stopped);
            }
            if !st.pending() {
                return Ok(());
            }
            st = self
                .wake
                .wait_timeout(st, Duration::from_millis(200))
                .map(|r| r.0)
                .unwrap_or_else(|p| p.into_inner().0);
        }
    }
}

/// The reporter thread: sends progress as it comes (at most every [`MIN_REPORT_INTERVAL`]) and a
/// heartbeat every `heartbeat`, then checkpoints; retries network errors; marks the job lost on
/// a 409.
fn report_loop(client: &dyn JobSource, id: i64, lease: &str, heartbeat: Duration, shared: &Shared, stop: &AtomicBool) {
    let mut next_beat = Instant::now() + heartbeat;
    let mut next_allowed = Instant::now();
    let mut delay = Duration::from_millis(250);
    loop {
        let (report, checkpoint) = {
            let mut st = lock(&shared.state);
            loop {
                let now = Instant::now();
                if stop.load(Ordering::Relaxed) || shared.lost.load(Ordering::Relaxed) {
                    return;
                }
                let news = st.report.has_news() || st.checkpoint.is_some();
                if st.quit && !news {
                    return;
                }
                if (news && now >= next_allowed) || now >= next_beat {
                    break;
                }
                let until = if news { next_allowed } else { next_beat };
                let wait = until.saturating_duration_since(now).min(Duration::from_millis(200));
                st = shared.wake.wait_timeout(st, wait).map(|r| r.0).unwrap_or_else(|p| p.into_inner().0);
            }
            st.in_flight = true;
            let mut report = std::mem::take(&mut st.report);
            report.lease = lease.to_string();
            (report, st.checkpoint.take())
        };
        let sent = client.progress(id, &report).and_then(|_| match &checkpoint {
            Some(bytes) => client.put_checkpoint(id, lease, bytes),
            None => Ok(()),
        });
        let now = Instant::now();
        let mut st = lock(&shared.state);
        st.in_flight = false;
        match sent {
            Ok(()) => {
                delay = Duration::from_millis(250);
                next_beat = now + heartbeat;
                next_allowed = now + MIN_REPORT_INTERVAL;
            }
            Err(ClientError::LeaseLost { message, .. }) => {
                drop(st);
                tracing::warn!(job = id, "lease lost: {message}");
                shared.mark_lost(message);
                return;
            }
            Err(e) if e.is_transient() => {
                tracing::warn!(job = id, "progress report: {e}; retrying in {:.1} s", delay.as_secs_f64());
                // Put it back in front of anything newer.
                let newer = std::mem::replace(&mut st.report, report);
                st.report.absorb(newer);
                if st.checkpoint.is_none() {
                    st.checkpoint = checkpoint;
                }
                next_allowed = now + delay;
                next_beat = now + delay;
                delay = (delay * 2).min(MAX_BACKOFF);
            }
            Err(e) => {
                tracing::error!(job = id, "progress report refused: {e}");
                next_beat = now + heartbeat;
                next_allowed = now + MIN_REPORT_INTERVAL;
            }
        }
        drop(st);
        shared.wake.notify_all();
    }
}

/// The training observer: hands progress and checkpoints to the reporter, draws bars, and stops
/// training when the lease is lost or the worker is stopped.
struct JobObserver<'a> {
    id: i64,
    shared: &'a Shared,
    stop: &'a AtomicBool,
    bars: Option<&'a (ProgressBar, ProgressBar)>,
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

/// Starts `cfg.count` workers on threads of this process, claiming from the daemon at `base`.
pub fn spawn_in_process(
    cfg: &InProcessWorkers,
    base: &str,
    token: &str,
    work_dir: &Path,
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
        let worker = Worker::new(config, client.clone(), stop.clone());
        let current = worker.current.clone();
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

    /// Waits up to `timeout` for the worker threads; a thread still in an iteration is left
    /// to finish on its own (its job was released).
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
