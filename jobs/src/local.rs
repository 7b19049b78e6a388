//! [`LocalJobs`]: the job queue of one machine — jobs in the SQLite index file beside the demo
//! store ([`crate::db`]), their files under `<data>/jobs/`, claimed by workers under a lease.
//!
//! A worker (`dexrec worker`, or the daemon's in-process one, see [`crate::worker`]) claims the
//! oldest claimable job — queued, or running with an expired lease — in one transaction that
//! counts the attempt and hands out a fresh random lease token. Every later call of that worker
//! carries the token; a call with a stale token (the job was claimed again, cancelled or
//! finished) is refused with 409 and the worker drops the job. The worker uploads its results
//! into a directory of its own attempt, and `complete` moves them into place and marks the job
//! done in one step under the index lock, so a job finishes exactly once whatever its workers do.
//!
//! Files under `<data>/jobs/<id>/`: `attempt-<n>/` (uploads of attempt n), `result/` (the
//! completed attempt's files), `checkpoint.json` (the newest checkpoint, a [`JobCheckpoint`]: a
//! re-claimed job resumes from it, so a dead worker costs at most `checkpoint_every`
//! iterations).

use std::path::{Path, PathBuf};
use std::sync::Arc;

use tokio::sync::broadcast;
use train::{Algorithm, TrainConfig};

use crate::db::JobDb;
use crate::error::JobError;
use crate::model::{
    Claim, ClaimRequest, FailRequest, Job, JobCheckpoint, JobRequest, JobState, LEASE_RANGE_S, LeaseReply,
    ProgressReport, RESULT_FILES, parse_config,
};
use crate::queue::{DemoCatalog, DemoProblem, JobQueue};

/// The jobs service of one machine: the queue in the SQLite index plus the result files, and a
/// broadcast of every change as a websocket `job` message.
pub struct LocalJobs {
    db: JobDb,
    demos: Arc<dyn DemoCatalog>,
    dir: PathBuf,
    changed: broadcast::Sender<Arc<str>>,
}

impl std::fmt::Debug for LocalJobs {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("LocalJobs").field("db", &self.db).field("dir", &self.dir).finish_non_exhaustive()
    }
}

/// A random 128-bit lease token, hex.
fn lease_token() -> Result<String, JobError> {
    use std::io::Read;
    let mut buf = [0u8; 16];
    let path = Path::new("/dev/urandom");
    std::fs::File::open(path).and_then(|mut f| f.read_exact(&mut buf)).map_err(|e| JobError::io(path, e))?;
    Ok(hex::encode(buf))
}

impl LocalJobs {
    /// The queue in `db_path` (the SQLite index file, shared with the demo store), job files under
    /// `dir` (`<data>/jobs`); `demos` answers whether a job's demos can be trained from.
    pub fn open(db_path: &Path, dir: PathBuf, demos: Arc<dyn DemoCatalog>) -> Result<Self, JobError> {
        std::fs::create_dir_all(&dir).map_err(|e| JobError::io(&dir, e))?;
        let db = JobDb::open(db_path)?;
        let (changed, _) = broadcast::channel(64);
        Ok(LocalJobs { db, demos, dir, changed })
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

    /// The demo exists, its file matches its checksum, and it loads as training input.
    fn check_demo(&self, i: usize, id: i64) -> Result<(), JobError> {
        match self.demos.check_trainable(id) {
            Ok(()) => Ok(()),
            Err(DemoProblem::Missing) => Err(JobError::NotFound(format!(
                "demos[{i}]: there is no demo {id} (GET /api/demos lists the stored demos)"
            ))),
            Err(DemoProblem::Damaged(e)) => {
                Err(JobError::Invalid(format!("demos[{i}]: demo {id} is damaged: {e}; leave it out")))
            }
            Err(DemoProblem::Untrainable(e)) => {
                Err(JobError::Invalid(format!("demos[{i}]: demo {id} cannot be trained from: {e}; leave it out")))
            }
            Err(DemoProblem::Unavailable(e)) => Err(JobError::Internal(format!("demo store: {e}"))),
        }
    }
}

impl JobQueue for LocalJobs {
    fn subscribe(&self) -> broadcast::Receiver<Arc<str>> {
        self.changed.subscribe()
    }

    /// Checks a request and queues the job.
    fn create(&self, req: JobRequest, now_us: i64) -> Result<Job, JobError> {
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
        let id = self.db.insert(&name, now_us, &req.demos, &config)?;
        let job = self.get(id)?;
        self.notify(&job);
        Ok(job)
    }

    /// Every job, newest first.
    fn list(&self) -> Result<Vec<Job>, JobError> {
        self.db.ids()?.into_iter().map(|id| self.get(id)).collect()
    }

    /// One job.
    fn get(&self, id: i64) -> Result<Job, JobError> {
        self.db.get(id)?.ok_or_else(|| JobError::no_job(id))
    }

    /// Claims the oldest claimable job for `req.worker`; `None` when there is none.
    fn claim(&self, req: &ClaimRequest, now_us: i64) -> Result<Option<Claim>, JobError> {
        let worker = req.worker.trim();
        if worker.is_empty() || worker.chars().count() > 100 {
            return Err(JobError::BadRequest("worker: give a name of 1 to 100 characters".into()));
        }
        let (lo, hi) = LEASE_RANGE_S;
        if !(req.lease_s.is_finite() && (lo..=hi).contains(&req.lease_s)) {
            return Err(JobError::BadRequest(format!("lease_s: {} is not within [{lo}, {hi}] seconds", req.lease_s)));
        }
        let token = lease_token()?;
        let outcome = self.db.claim(worker, req.lease_s, &token, now_us)?;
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
    fn progress(&self, id: i64, report: ProgressReport, now_us: i64) -> Result<LeaseReply, JobError> {
        let news = report.has_news();
        let expires = self.db.progress(id, &report, now_us)?;
        if news {
            self.notify(&self.get(id)?);
        }
        Ok(LeaseReply { state: JobState::Running, lease_expires_wall_us: expires })
    }

    /// Stores a checkpoint of the current attempt (replacing the previous one).
    fn put_checkpoint(&self, id: i64, lease: &str, bytes: &[u8]) -> Result<Job, JobError> {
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
        self.db.set_checkpoint(id, lease, ck.state.completed_iterations, || {
            tmp.commit_to(&path).map_err(|e| JobError::io(&path, e))
        })?;
        let job = self.get(id)?;
        self.notify(&job);
        Ok(job)
    }

    /// The newest checkpoint's document.
    fn checkpoint(&self, id: i64) -> Result<Vec<u8>, JobError> {
        let job = self.get(id)?;
        if job.checkpoint_iterations.is_none() {
            return Err(JobError::NotFound(format!("job {id} has no checkpoint yet")));
        }
        let path = self.checkpoint_path(id);
        std::fs::read(&path).map_err(|e| JobError::io(&path, e))
    }

    /// Stores one result file of the current attempt.
    fn put_file(&self, id: i64, lease: &str, name: &str, bytes: &[u8]) -> Result<(), JobError> {
        if !RESULT_FILES.contains(&name) {
            return Err(JobError::BadRequest(format!(
                "`{name}` is not a result file; upload {}",
                RESULT_FILES.join(", ")
            )));
        }
        let attempt = self.db.check_lease(id, lease)?;
        let dir = self.attempt_dir(id, attempt);
        std::fs::create_dir_all(&dir).map_err(|e| JobError::io(&dir, e))?;
        let dst = dir.join(name);
        crashsafe::write_atomic(&dst, bytes).map_err(|e| JobError::io(&dst, e))
    }

    /// Checks the uploaded results, moves them into place and marks the job done — once.
    fn complete(&self, id: i64, lease: &str, now_us: i64) -> Result<Job, JobError> {
        let job = self.get(id)?;
        let result = self.result_dir(id);
        let job_dir = self.job_dir(id);
        self.db.complete(id, lease, now_us, &RESULT_FILES, |attempt| {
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
    fn fail(&self, id: i64, req: &FailRequest, now_us: i64) -> Result<Job, JobError> {
        let message =
            if req.error.trim().is_empty() { "the worker reported an error".into() } else { req.error.clone() };
        self.db.fail(id, &req.lease, &message, now_us)?;
        let job = self.get(id)?;
        self.notify(&job);
        Ok(job)
    }

    /// The worker hands the job back (e.g. shutting down): queued again at once.
    fn release(&self, id: i64, lease: &str) -> Result<Job, JobError> {
        self.db.release(id, lease)?;
        let job = self.get(id)?;
        self.notify(&job);
        Ok(job)
    }

    /// Cancels a queued or running job; its worker's next call gets 409.
    fn cancel(&self, id: i64, now_us: i64) -> Result<Job, JobError> {
        self.db.cancel(id, now_us)?;
        let job = self.get(id)?;
        self.notify(&job);
        Ok(job)
    }

    /// A result file of a done job.
    fn result_file(&self, id: i64, name: &str) -> Result<Vec<u8>, JobError> {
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
