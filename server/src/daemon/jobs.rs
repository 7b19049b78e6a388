//! Training jobs: a queue in the store's SQLite index that workers claim under a lease.
//!
//! A job is a selection of stored demos plus a [`train::TrainConfig`]. A worker (`dexrec
//! worker`, or the daemon's in-process one, see [`crate::worker`]) claims the oldest claimable
//! job — queued, or running with an expired lease — in one transaction that counts the attempt
//! and hands out a fresh random lease token. Every later call of that worker carries the token;
//! a call with a stale token (the job was claimed again, cancelled or finished) is refused with
//! 409 and the worker drops the job. The worker uploads its results into a directory of its own
//! attempt, and `complete` moves them into place and marks the job done in one step under the
//! index lock, so a job finishes exactly once whatever its workers do.
//!
//! Files under `<data>/jobs/<id>/`: `attempt-<n>/` (uploads of attempt n), `result/` (the
//! completed attempt's files), `checkpoint.json` (the newest checkpoint, a [`JobCheckpoint`]: a
//! re-claimed job resumes from it, so a dead worker costs at most `checkpoint_every`
//! iterations).
//!
//! # Layout
//!
//! - this module: the types the HTTP API and the worker share ([`Job`], [`JobRequest`],
//!   [`ClaimRequest`], [`Claim`], [`ProgressReport`], [`JobCheckpoint`], ...), [`JobError`], and
//!   [`Jobs`], the service the handlers call (blocking: use from `spawn_blocking`).
//! - [`db`]: the SQL (tables in [`super::store`]'s schema).
//! - [`api`]: the HTTP handlers and their routes.

pub mod api;
pub mod db;

use std::path::{Path, PathBuf};
use std::sync::Arc;

use serde::{Deserialize, Serialize};
use serde_json::Value;
use tokio::sync::broadcast;
use train::trainer::{BcSummary, Checkpoint, IterationRecord, TrainerState};
use train::{Algorithm, TrainConfig};

use super::store::{Store, StoreError};

/// The files a worker uploads before `complete`, all required.
pub const RESULT_FILES: [&str; 4] = ["policy.json", "log.jsonl", "log.csv", "success.svg"];

/// A job whose lease expires this many times (its workers died or lost the network) fails.
pub const MAX_LOST_LEASES: u32 = 3;

/// Shortest and longest lease a worker may ask for, seconds.
pub const LEASE_RANGE_S: (f64, f64) = (1.0, 86_400.0);

/// Format tag of [`JobCheckpoint`] documents.
pub const CHECKPOINT_FORMAT: &str = "dexrec-job-checkpoint-v1";

/// Where a job is in its life. `done`, `failed` and `cancelled` are final.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum JobState {
    /// Waiting for a worker.
    Queued,
    /// Claimed by a worker whose lease is (or was, if expired) current.
    Running,
    /// Finished; results stored.
    Done,
    /// The worker reported an error, or the lease expired too often.
    Failed,
    /// Cancelled by a user.
    Cancelled,
}

impl JobState {
    /// The name stored and sent.
    pub fn as_str(self) -> &'static str {
        match self {
            JobState::Queued => "queued",
            JobState::Running => "running",
            JobState::Done => "done",
            JobState::Failed => "failed",
            JobState::Cancelled => "cancelled",
        }
    }

    /// Parses a stored name.
    pub fn parse(s: &str) -> Option<JobState> {
        Some(match s {
            "queued" => JobState::Queued,
            "running" => JobState::Running,
            "done" => JobState::Done,
            "failed" => JobState::Failed,
            "cancelled" => JobState::Cancelled,
            _ => return None,
        })
    }

    /// Whether nothing more happens to the job.
    pub fn is_final(self) -> bool {
        matches!(self, JobState::Done | JobState::Failed | JobState::Cancelled)
    }
}

/// What the worker of a running job is doing.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum JobPhase {
    /// Downloading and checking the demos.
    Demos,
    /// Behaviour cloning.
    Bc,
    /// RL (DAPG / NPG) iterations.
    Rl,
    /// Uploading the results.
    Upload,
}

/// A running job's progress (as the worker last reported it).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct JobProgress {
    /// Current phase; `null` until the worker reports one.
    pub phase: Option<JobPhase>,
    /// Behaviour-cloning epochs done.
    pub bc_epoch: Option<usize>,
    /// Behaviour-cloning epochs in all.
    pub bc_epochs: Option<usize>,
    /// RL iterations done (records received).
    pub iteration: usize,
    /// RL iterations configured.
    pub iterations: usize,
    /// The newest iteration record.
    pub last: Option<IterationRecord>,
}

/// One point of a job's success curve.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CurvePoint {
    /// 0-based RL iteration (the point is plotted at `iteration + 1` iterations done).
    pub iteration: usize,
    /// Success fraction of the iteration's sampled trajectories.
    pub sampled_success_rate: f64,
    /// Mean-action success fraction on the evaluation set, when evaluated this iteration.
    pub eval_success_rate: Option<f64>,
}

/// A job's success curve, for a live plot.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Curve {
    /// Mean-action success of the behaviour-cloned policy (plotted at 0 iterations).
    pub bc_eval_success_rate: Option<f64>,
    /// One point per RL iteration received, in order.
    pub points: Vec<CurvePoint>,
}

/// A job as the API shows it. The lease token is never shown.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Job {
    /// Job id.
    pub id: i64,
    /// Display name.
    pub name: String,
    /// When it was queued, µs since the Unix epoch.
    pub created_wall_us: i64,
    /// Store ids of the demos it trains from, in order.
    pub demos: Vec<i64>,
    /// The full training configuration (defaults filled in).
    pub config: TrainConfig,
    /// Where it is.
    pub state: JobState,
    /// Times it was claimed.
    pub attempts: u32,
    /// Times a worker's lease expired on it.
    pub lost_leases: u32,
    /// The worker of the current (or last) attempt.
    pub worker: Option<String>,
    /// The lease of the current attempt, seconds.
    pub lease_s: Option<f64>,
    /// When the current lease expires, µs since the Unix epoch (`null` unless running).
    pub lease_expires_wall_us: Option<i64>,
    /// When it was first claimed.
    pub started_wall_us: Option<i64>,
    /// When it reached a final state.
    pub finished_wall_us: Option<i64>,
    /// The worker's progress.
    pub progress: JobProgress,
    /// Behaviour cloning's summary (loss, evaluation), once done.
    pub bc: Option<BcSummary>,
    /// Success against iteration.
    pub curve: Curve,
    /// Why it failed (or was cancelled).
    pub error: Option<String>,
    /// Result files, downloadable from `/api/jobs/{id}/files/{name}` once done.
    pub files: Vec<String>,
    /// RL iterations in the newest uploaded checkpoint.
    pub checkpoint_iterations: Option<usize>,
    /// Iterations the current attempt resumed from (`null`: it started from scratch).
    pub resumed_from: Option<usize>,
    /// `worker (attempt n)` of the completion.
    pub completed_by: Option<String>,
    /// Completions accepted (0 or 1).
    pub completions: u32,
}

/// `POST /api/jobs` body.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct JobRequest {
    /// Store ids of the demos.
    pub demos: Vec<i64>,
    /// A partial `train::TrainConfig` (absent fields take their defaults).
    #[serde(default)]
    pub config: Value,
    /// Display name (default: derived from the algorithm and demos).
    #[serde(default)]
    pub name: Option<String>,
}

/// `POST /api/jobs/claim` body.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ClaimRequest {
    /// The worker's name (shown in the job).
    pub worker: String,
    /// Lease length; the worker must report within it to keep the job.
    pub lease_s: f64,
}

/// `POST /api/jobs/claim` answer: the job and its lease.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Claim {
    /// The job (state `running`).
    pub job: Job,
    /// The lease token every later call for this job carries.
    pub lease: String,
    /// Attempt number (= `job.attempts`).
    pub attempt: u32,
    /// When the lease expires unless extended.
    pub lease_expires_wall_us: i64,
    /// Iterations of the checkpoint to resume from (`GET /api/jobs/{id}/checkpoint`), if any.
    pub resume_from: Option<usize>,
}

/// `POST /api/jobs/{id}/progress` body: a heartbeat, with whatever is new.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ProgressReport {
    /// The lease token.
    pub lease: String,
    /// Current phase.
    #[serde(default)]
    pub phase: Option<JobPhase>,
    /// Behaviour-cloning epochs done.
    #[serde(default)]
    pub bc_epoch: Option<usize>,
    /// Behaviour-cloning epochs in all.
    #[serde(default)]
    pub bc_epochs: Option<usize>,
    /// Behaviour cloning's summary, once.
    #[serde(default)]
    pub bc: Option<BcSummary>,
    /// Iteration records not sent before (a record sent again replaces the stored one).
    #[serde(default)]
    pub records: Vec<IterationRecord>,
}

impl ProgressReport {
    /// Whether it carries anything beyond the heartbeat.
    pub fn has_news(&self) -> bool {
        self.phase.is_some() || self.bc_epoch.is_some() || self.bc.is_some() || !self.records.is_empty()
    }

    /// Folds a newer report into this one (records appended, newer values win).
    pub fn absorb(&mut self, newer: ProgressReport) {
        self.phase = newer.phase.or(self.phase);
        self.bc_epoch = newer.bc_epoch.or(self.bc_epoch);
        self.bc_epochs = newer.bc_epochs.or(self.bc_epochs);
        self.bc = newer.bc.or(self.bc.take());
        self.records.extend(newer.records);
    }
}

/// Answer to a progress report.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LeaseReply {
    /// Always `running` (any other state is a 409).
    pub state: JobState,
    /// The extended expiry.
    pub lease_expires_wall_us: i64,
}

/// Body of `complete` and `release`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LeaseRequest {
    /// The lease token.
    pub lease: String,
}

/// Body of `fail`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FailRequest {
    /// The lease token.
    pub lease: String,
    /// What went wrong (kept as the job's `error`).
    pub error: String,
}

/// A checkpoint as uploaded to `PUT /api/jobs/{id}/checkpoint`: the policy file and the
/// trainer state, enough for `train::resume`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct JobCheckpoint {
    /// [`CHECKPOINT_FORMAT`].
    pub format: String,
    /// The policy (`dapg-gaussian-mlp-v1`).
    pub policy: sim::policy::PolicyFile,
    /// Baseline, log, configuration.
    pub state: TrainerState,
}

impl JobCheckpoint {
    /// The document of a trainer checkpoint.
    pub fn of(c: &Checkpoint) -> JobCheckpoint {
        JobCheckpoint { format: CHECKPOINT_FORMAT.into(), policy: c.policy.to_file(), state: c.state.clone() }
    }

    /// Parses and checks a document.
    pub fn parse(bytes: &[u8]) -> Result<Checkpoint, String> {
        let doc: JobCheckpoint = serde_json::from_slice(bytes).map_err(|e| format!("not a job checkpoint: {e}"))?;
        if doc.format != CHECKPOINT_FORMAT {
            return Err(format!("field `format` is `{}`; expected `{CHECKPOINT_FORMAT}`", doc.format));
        }
        let policy = sim::GaussianMlpPolicy::from_file(doc.policy).map_err(|e| format!("policy: {e}"))?;
        if doc.state.log.len() != doc.state.completed_iterations {
            return Err(format!(
                "state: the log holds {} iterations but completed_iterations is {}",
                doc.state.log.len(),
                doc.state.completed_iterations
            ));
        }
        Ok(Checkpoint { policy, state: doc.state })
    }
}

/// What the jobs API refuses; each maps to one HTTP status.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum JobError {
    /// Malformed request (400).
    #[error("{0}")]
    BadRequest(String),
    /// No such job, demo or file (404).
    #[error("{0}")]
    NotFound(String),
    /// The lease is stale or the job is in the wrong state (409).
    #[error("{0}")]
    Conflict(String),
    /// Well-formed but unusable: bad config value, damaged demo, missing result (422).
    #[error("{0}")]
    Invalid(String),
    /// The store failed (500).
    #[error(transparent)]
    Store(#[from] StoreError),
}

impl JobError {
    /// The HTTP status.
    pub fn status(&self) -> u16 {
        match self {
            JobError::BadRequest(_) => 400,
            JobError::NotFound(_) => 404,
            JobError::Conflict(_) => 409,
            JobError::Invalid(_) => 422,
            JobError::Store(_) => 500,
        }
    }

    fn io(path: &Path, source: std::io::Error) -> JobError {
        JobError::Store(StoreError::Io { path: path.to_path_buf(), source })
    }
}

/// The jobs service: the queue in the store plus the result files, and a broadcast of every
/// change as a websocket `job` message.
#[derive(Debug)]
pub struct Jobs {
    store: Arc<Store>,
    dir: PathBuf,
    changed: broadcast::Sender<Arc<str>>,
}

/// A random 128-bit lease token, hex.
fn lease_token() -> Result<String, JobError> {
    use std::io::Read;
    let mut buf = [0u8; 16];
    let path = Path::new("/dev/urandom");
    std::fs::File::open(path).and_then(|mut f| f.read_exact(&mut buf)).map_err(|e| JobError::io(path, e))?;
    Ok(hex::encode(buf))
}

/// Parses a JSON request body, with a hint for the usual mistakes.
pub fn parse_body<T: serde::de::DeserializeOwned>(body: &[u8], what: &str) -> Result<T, JobError> {
    serde_json::from_slice(body).map_err(|e| {
        let text = String::from_utf8_lossy(body);
        let hint = if ["NaN", "Infinity"].iter().any(|w| text.contains(w)) {
            " (JSON has no NaN or Infinity: send a finite number)"
        } else {
            ""
        };
        JobError::BadRequest(format!("{what}: {e}{hint}"))
    })
}

/// The path (`config.bc.epochs`) of the field that makes `value` fail to parse as `T`: the
/// first key that fails on its own, descending into objects.
fn failing_path<T: serde::de::DeserializeOwned>(value: &Value, wrap: &dyn Fn(Value) -> Value) -> Option<String> {
    let Value::Object(map) = value else { return None };
    for (k, v) in map {
        let single = |inner: Value| wrap(Value::Object([(k.clone(), inner)].into_iter().collect()));
        if serde_json::from_value::<T>(single(v.clone())).is_err() {
            let deeper = failing_path::<T>(v, &single);
            return Some(match deeper {
                Some(rest) => format!("{k}.{rest}"),
                None => k.clone(),
            });
        }
    }
    None
}

/// Reads a partial `TrainConfig`; errors name the field (`config.bc.epochs`) and what to do.
pub fn parse_config(value: &Value) -> Result<TrainConfig, JobError> {
    let value = match value {
        Value::Null => Value::Object(Default::default()),
        Value::Object(_) => value.clone(),
        other => {
            return Err(JobError::BadRequest(format!(
                "config: expected a JSON object (a partial train::TrainConfig such as {{\"iterations\": 10}}), \
                 got {other}"
            )));
        }
    };
    serde_json::from_value::<TrainConfig>(value.clone()).map_err(|e| {
        let at = failing_path::<TrainConfig>(&value, &|v| v).map(|p| format!("config.{p}")).unwrap_or("config".into());
        let e = e.to_string();
        let fix = if e.contains("unknown field") {
            "remove or rename that field"
        } else {
            "fix that value (see train::TrainConfig for each field's type)"
        };
        JobError::BadRequest(format!("{at}: {e}; {fix}"))
    })
}

impl Jobs {
    /// The service over `store`, keeping job files under `dir` (`<data>/jobs`).
    pub fn new(store: Arc<Store>, dir: PathBuf) -> Result<Self, JobError> {
        std::fs::create_dir_all(&dir).map_err(|e| JobError::io(&dir, e))?;
        let (changed, _) = broadcast::channel(64);
        Ok(Jobs { store, dir, changed })
    }

    /// Websocket `job` messages (the JSON text, serialized once for every viewer).
    pub fn subscribe(&self) -> broadcast::Receiver<Arc<str>> {
        self.changed.subscribe()
    }

    fn notify(&self, job: &Job) {
        if self.changed.receiver_count() > 0 {
            let text = serde_json::json!({ "type": "job", "job": job }).to_string();
            let _ = self.changed.send(text.into());
        }
    }

    fn job_dir(&self, id: i64) -> PathBuf {
        self.dir.join(id.to_string())
    }

    fn attempt_dir(&self, id: i64, attempt: u32) -> PathBuf {
        self.job_dir(id).join(format!("attempt-{attempt}"))
    }

    fn result_dir(&self, id: i64) -> PathBuf {
        self.job_dir(id).join("result")
    }

    fn checkpoint_path(&self, id: i64) -> PathBuf {
        self.job_dir(id).join("checkpoint.json")
    }

    /// Checks a request and queues the job.
    pub fn create(&self, req: JobRequest, now_us: i64) -> Result<Job, JobError> {
        let config = parse_config(&req.config)?;
        config.validate().map_err(|e| JobError::Invalid(format!("{e}; change that field in `config`")))?;
        if config.algorithm.uses_bc() && req.demos.is_empty() {
            return Err(JobError::Invalid(format!(
                "demos: the `{}` algorithm starts with behaviour cloning and needs at least one demo; list store ids \
                 from GET /api/demos in `demos`, or set config.algorithm to \"npg\"",
                config.algorithm.name()
            )));
        }
        for (i, id) in req.demos.iter().enumerate() {
            if let Some(j) = req.demos[..i].iter().position(|d| d == id) {
                return Err(JobError::Invalid(format!("demos[{i}]: demo {id} is already listed at demos[{j}]")));
            }
        }
        for (i, &id) in req.demos.iter().enumerate() {
            self.check_demo(i, id)?;
        }
        let name = match req.name.as_deref().map(str::trim) {
            Some("") | None => default_name(&config, req.demos.len()),
            Some(n) if n.chars().count() > 200 => {
                return Err(JobError::BadRequest("name: longer than 200 characters".into()));
            }
            Some(n) => n.to_string(),
        };
        let id = self.store.job_insert(&name, now_us, &req.demos, &config)?;
        let job = self.get(id)?;
        self.notify(&job);
        Ok(job)
    }

    /// The demo exists, its file matches its checksum, and it loads as training input.
    fn check_demo(&self, i: usize, id: i64) -> Result<(), JobError> {
        let rec = self.store.get(id)?.ok_or_else(|| {
            JobError::NotFound(format!("demos[{i}]: there is no demo {id} (GET /api/demos lists the stored demos)"))
        })?;
        if let Err(e) = self.store.read_verified(&rec)? {
            return Err(JobError::Invalid(format!("demos[{i}]: demo {id} is damaged: {e}; leave it out")));
        }
        recordings::load_demos(&[self.store.path_of(&rec)]).map_err(|e| {
            JobError::Invalid(format!("demos[{i}]: demo {id} cannot be trained from: {e:#}; leave it out"))
        })?;
        Ok(())
    }

    /// Every job, newest first.
    pub fn list(&self) -> Result<Vec<Job>, JobError> {
        self.store.job_ids()?.into_iter().map(|id| self.get(id)).collect()
    }

    /// One job.
    pub fn get(&self, id: i64) -> Result<Job, JobError> {
        self.store.job_get(id)?.ok_or_else(|| no_job(id))
    }

    /// Claims the oldest claimable job for `req.worker`; `None` when there is none.
    pub fn claim(&self, req: &ClaimRequest, now_us: i64) -> Result<Option<Claim>, JobError> {
        let worker = req.worker.trim();
        if worker.is_empty() || worker.chars().count() > 100 {
            return Err(JobError::BadRequest("worker: give a name of 1 to 100 characters".into()));
        }
        let (lo, hi) = LEASE_RANGE_S;
        if !(req.lease_s.is_finite() && (lo..=hi).contains(&req.lease_s)) {
            return Err(JobError::BadRequest(format!("lease_s: {} is not within [{lo}, {hi}] seconds", req.lease_s)));
        }
        let token = lease_token()?;
        let outcome = self.store.job_claim(worker, req.lease_s, &token, now_us)?;
        for id in &outcome.failed {
            self.notify(&self.get(*id)?);
        }
        let Some(id) = outcome.claimed else { return Ok(None) };
        let job = self.get(id)?;
        self.notify(&job);
        Ok(Some(Claim {
            lease: token,
            attempt: job.attempts,
            lease_expires_wall_us: job.lease_expires_wall_us.unwrap_or(now_us),
            resume_from: job.resumed_from,
            job,
        }))
    }

    /// A heartbeat with progress: extends the lease and stores what is new.
    pub fn progress(&self, id: i64, report: ProgressReport, now_us: i64) -> Result<LeaseReply, JobError> {
        let news = report.has_news();
        let expires = self.store.job_progress(id, &report, now_us)?;
        if news {
            self.notify(&self.get(id)?);
        }
        Ok(LeaseReply { state: JobState::Running, lease_expires_wall_us: expires })
    }

    /// Stores a checkpoint of the current attempt (replacing the previous one).
    pub fn put_checkpoint(&self, id: i64, lease: &str, bytes: &[u8]) -> Result<Job, JobError> {
        let job = self.get(id)?;
        let ck = JobCheckpoint::parse(bytes).map_err(|e| JobError::Invalid(format!("checkpoint: {e}")))?;
        if ck.state.config.result_fingerprint() != job.config.result_fingerprint() {
            return Err(JobError::Invalid(
                "checkpoint: it was trained with other hyperparameters than this job's config".into(),
            ));
        }
        let dir = self.job_dir(id);
        std::fs::create_dir_all(&dir).map_err(|e| JobError::io(&dir, e))?;
        let path = self.checkpoint_path(id);
        let write = || -> std::io::Result<crashsafe::AtomicFile> {
            let mut tmp = crashsafe::AtomicFile::for_path(&path)?;
            std::io::Write::write_all(tmp.file(), bytes)?;
            Ok(tmp)
        };
        let tmp = write().map_err(|e| JobError::io(&path, e))?;
        // Dropped uncommitted (the lease check failed), the temporary file goes away.
        self.store.job_set_checkpoint(id, lease, ck.state.completed_iterations, || {
            tmp.commit_to(&path).map_err(|e| JobError::io(&path, e))
        })?;
        let job = self.get(id)?;
        self.notify(&job);
        Ok(job)
    }

    /// The newest checkpoint's document.
    pub fn checkpoint(&self, id: i64) -> Result<Vec<u8>, JobError> {
        let job = self.get(id)?;
        if job.checkpoint_iterations.is_none() {
            return Err(JobError::NotFound(format!("job {id} has no checkpoint yet")));
        }
        let path = self.checkpoint_path(id);
        std::fs::read(&path).map_err(|e| JobError::io(&path, e))
    }

    /// Stores one result file of the current attempt.
    pub fn put_file(&self, id: i64, lease: &str, name: &str, bytes: &[u8]) -> Result<(), JobError> {
        if !RESULT_FILES.contains(&name) {
            return Err(JobError::BadRequest(format!(
                "`{name}` is not a result file; upload {}",
                RESULT_FILES.join(", ")
            )));
        }
        let attempt = self.store.job_check_lease(id, lease)?;
        let dir = self.attempt_dir(id, attempt);
        std::fs::create_dir_all(&dir).map_err(|e| JobError::io(&dir, e))?;
        let dst = dir.join(name);
        crashsafe::write_atomic(&dst, bytes).map_err(|e| JobError::io(&dst, e))
    }

    /// Checks the uploaded results, moves them into place and marks the job done — once.
    pub fn complete(&self, id: i64, lease: &str, now_us: i64) -> Result<Job, JobError> {
        let job = self.get(id)?;
        let result = self.result_dir(id);
        let job_dir = self.job_dir(id);
        self.store.job_complete(id, lease, now_us, &RESULT_FILES, |attempt| {
            let src = self.attempt_dir(id, attempt);
            check_results(&src, job.config.iterations)?;
            // A `result/` left by a completion whose commit failed (the job is still running).
            if result.exists() {
                std::fs::remove_dir_all(&result).map_err(|e| JobError::io(&result, e))?;
            }
            std::fs::rename(&src, &result).map_err(|e| JobError::io(&src, e))?;
            Ok(Box::new(move || {
                let _ = std::fs::rename(&result, &src);
            }))
        })?;
        // Uploads of other (stale) attempts.
        if let Ok(entries) = std::fs::read_dir(&job_dir) {
            for e in entries.flatten() {
                if e.file_name().to_string_lossy().starts_with("attempt-") {
                    let _ = std::fs::remove_dir_all(e.path());
                }
            }
        }
        let job = self.get(id)?;
        self.notify(&job);
        Ok(job)
    }

    /// The worker gives up with an error: the job fails and keeps the message.
    pub fn fail(&self, id: i64, req: &FailRequest, now_us: i64) -> Result<Job, JobError> {
        let message =
            if req.error.trim().is_empty() { "the worker reported an error".into() } else { req.error.clone() };
        self.store.job_fail(id, &req.lease, &message, now_us)?;
        let job = self.get(id)?;
        self.notify(&job);
        Ok(job)
    }

    /// The worker hands the job back (e.g. shutting down): queued again at once.
    pub fn release(&self, id: i64, lease: &str) -> Result<Job, JobError> {
        self.store.job_release(id, lease)?;
        let job = self.get(id)?;
        self.notify(&job);
        Ok(job)
    }

    /// Cancels a queued or running job; its worker's next call gets 409.
    pub fn cancel(&self, id: i64, now_us: i64) -> Result<Job, JobError> {
        self.store.job_cancel(id, now_us)?;
        let job = self.get(id)?;
        self.notify(&job);
        Ok(job)
    }

    /// A result file of a done job.
    pub fn result_file(&self, id: i64, name: &str) -> Result<Vec<u8>, JobError> {
        let job = self.get(id)?;
        if job.state != JobState::Done {
            return Err(JobError::NotFound(format!(
                "job {id} has no results: it is {} (results appear when it is done)",
                job.state.as_str()
            )));
        }
        if !job.files.iter().any(|f| f == name) {
            return Err(JobError::NotFound(format!("job {id} has no file `{name}`; it has {}", job.files.join(", "))));
        }
        let path = self.result_dir(id).join(name);
        std::fs::read(&path).map_err(|e| JobError::io(&path, e))
    }
}

fn no_job(id: i64) -> JobError {
    JobError::NotFound(format!("there is no job {id} (GET /api/jobs lists them)"))
}

fn default_name(config: &TrainConfig, demos: usize) -> String {
    let what = match config.algorithm {
        Algorithm::Npg => "npg".to_string(),
        a if config.iterations == 0 => format!("bc ({})", a.name()),
        a => a.name().to_string(),
    };
    let plural = |n: usize, one: &str, many: &str| format!("{n} {}", if n == 1 { one } else { many });
    format!(
        "{what} · {} · {} · {} space",
        plural(demos, "demo", "demos"),
        plural(config.iterations, "iteration", "iterations"),
        config.space
    )
}

/// The uploaded results are all there, the policy loads and the log has every iteration.
fn check_results(dir: &Path, iterations: usize) -> Result<(), JobError> {
    for name in RESULT_FILES {
        if !dir.join(name).is_file() {
            return Err(JobError::Invalid(format!(
                "result `{name}` was not uploaded: PUT /api/jobs/{{id}}/files/{name}?lease=... before completing"
            )));
        }
    }
    sim::GaussianMlpPolicy::load(&dir.join("policy.json"))
        .map_err(|e| JobError::Invalid(format!("result policy.json: {e}")))?;
    let log = dir.join("log.jsonl");
    let text = std::fs::read_to_string(&log).map_err(|e| JobError::io(&log, e))?;
    let lines = text.lines().filter(|l| !l.trim().is_empty()).count();
    if lines != iterations {
        return Err(JobError::Invalid(format!(
            "result log.jsonl has {lines} iterations; the job's config asks for {iterations}"
        )));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn config_errors_name_the_nested_field() {
        let e = parse_config(&serde_json::json!({"iterations": 3, "bc": {"epochs": 2, "epoch": 1}})).unwrap_err();
        assert!(e.to_string().starts_with("config.bc.epoch: unknown field `epoch`"), "{e}");
        let e = parse_config(&serde_json::json!({"eval": {"episodes": "two"}})).unwrap_err();
        assert!(e.to_string().starts_with("config.eval.episodes: invalid type"), "{e}");
        assert_eq!(e.status(), 400);
        let c = parse_config(&serde_json::json!({"bc": {"epochs": 7}})).unwrap();
        assert_eq!((c.bc.epochs, c.bc.batch_size, c.iterations), (7, 32, TrainConfig::default().iterations));
        assert_eq!(parse_config(&Value::Null).unwrap(), TrainConfig::default());
        assert!(parse_config(&serde_json::json!([1])).unwrap_err().to_string().contains("JSON object"));
    }

    #[test]
    fn a_report_put_back_keeps_its_records_before_newer_ones() {
        let rec = |i: usize| {
            let mut r: IterationRecord = serde_json::from_value(serde_json::json!({
                "iteration": 0, "sampled_success_rate": 0.0, "sampled_mean_return": 0.0, "sampled_std_return": 0.0,
                "sampled_min_return": 0.0, "sampled_max_return": 0.0, "running_score": 0.0,
                "eval_success_rate": null, "eval_mean_return": null, "kl": 0.0, "alpha": 0.0, "delta": 0.0,
                "surr_improvement": 0.0, "cg_iterations": 0, "demo_advantage": null, "vf_error_before": 0.0,
                "vf_error_after": 0.0, "samples": 0, "time_sampling_s": 0.0, "time_advantages_s": 0.0,
                "time_npg_s": 0.0, "time_vf_s": 0.0, "time_eval_s": 0.0
            }))
            .unwrap();
            r.iteration = i;
            r
        };
        let mut old = ProgressReport { phase: Some(JobPhase::Bc), records: vec![rec(0)], ..Default::default() };
        old.absorb(ProgressReport { phase: Some(JobPhase::Rl), records: vec![rec(1)], ..Default::default() });
        assert_eq!(old.phase, Some(JobPhase::Rl));
        assert_eq!(old.records.iter().map(|r| r.iteration).collect::<Vec<_>>(), vec![0, 1]);
        assert!(old.has_news());
        assert!(!ProgressReport::default().has_news());
    }

    #[test]
    fn states_round_trip_and_final_ones_are_final() {
        for s in [JobState::Queued, JobState::Running, JobState::Done, JobState::Failed, JobState::Cancelled] {
            assert_eq!(JobState::parse(s.as_str()), Some(s));
            assert_eq!(serde_json::to_value(s).unwrap(), s.as_str());
        }
        assert!(JobState::Done.is_final() && !JobState::Running.is_final());
    }
}
