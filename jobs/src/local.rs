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
//! completed attempt's files), `checkpoint.json` (the newest checkpoint, a
//! [`JobCheckpoint`](crate::JobCheckpoint): a re-claimed job resumes from it, so a dead worker
//! costs at most `checkpoint_every` iterations).

use std::path::{Path, PathBuf};
use std::sync::Arc;

use clock::Clock;
use tokio::sync::broadcast;

use crate::db::JobDb;
use crate::error::JobError;
use crate::model::{Claim, ClaimRequest, FailRequest, Job, JobRequest, JobState, LeaseReply, ProgressReport};
use crate::queue::{DemoCatalog, JobQueue};
use crate::rules;

/// The jobs service of one machine: the queue in the SQLite index plus the result files, and a
/// broadcast of every change as a websocket `job` message.
pub struct LocalJobs {
    db: JobDb,
    demos: Arc<dyn DemoCatalog>,
    dir: PathBuf,
    changed: broadcast::Sender<Arc<str>>,
    clock: Arc<dyn Clock>,
}

impl std::fmt::Debug for LocalJobs {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("LocalJobs").field("db", &self.db).field("dir", &self.dir).finish_non_exhaustive()
    }
}

impl LocalJobs {
    /// The queue in `db_path` (the SQLite index file, shared with the demo store), job files under
    /// `dir` (`<data>/jobs`); `demos` answers whether a job's demos can be trained from. Jobs are
    /// stamped, and leases granted and expired, by `clock`'s wall time.
    pub fn open(
        db_path: &Path,
        dir: PathBuf,
        demos: Arc<dyn DemoCatalog>,
        clock: Arc<dyn Clock>,
    ) -> Result<Self, JobError> {
        std::fs::create_dir_all(&dir).map_err(|e| JobError::io(&dir, e))?;
        let db = JobDb::open(db_path)?;
        let (changed, _) = broadcast::channel(64);
        Ok(LocalJobs { db, demos, dir, changed, clock })
    }

    fn notify(&self, job: &Job) {
        if self.changed.receiver_count() > 0 {
            let _ = self.changed.send(crate::queue::job_message(job));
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
}

impl JobQueue for LocalJobs {
    fn subscribe(&self) -> broadcast::Receiver<Arc<str>> {
        self.changed.subscribe()
    }

    /// Checks a request and queues the job.
    fn create(&self, req: JobRequest) -> Result<Job, JobError> {
        let now_us = self.clock.wall_us();
        let checked = rules::check_request(req, self.demos.as_ref(), &|id| self.get(id))?;
        let id = self.db.insert(&checked.name, now_us, &checked.demos, &checked.config, checked.rank.as_ref())?;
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
    fn claim(&self, req: &ClaimRequest) -> Result<Option<Claim>, JobError> {
        let now_us = self.clock.wall_us();
        let worker = rules::check_claim(req)?;
        let token = rules::random_token()?;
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
    fn progress(&self, id: i64, report: ProgressReport) -> Result<LeaseReply, JobError> {
        let now_us = self.clock.wall_us();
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
        let iterations = rules::check_checkpoint(&job, bytes)?;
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
        self.db.set_checkpoint(id, lease, iterations, || tmp.commit_to(&path).map_err(|e| JobError::io(&path, e)))?;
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
        rules::check_result_name(self.get(id)?.kind, name)?;
        let attempt = self.db.check_lease(id, lease)?;
        let dir = self.attempt_dir(id, attempt);
        std::fs::create_dir_all(&dir).map_err(|e| JobError::io(&dir, e))?;
        let dst = dir.join(name);
        crashsafe::write_atomic(&dst, bytes).map_err(|e| JobError::io(&dst, e))
    }

    /// Checks the uploaded results, moves them into place and marks the job done — once.
    fn complete(&self, id: i64, lease: &str) -> Result<Job, JobError> {
        let now_us = self.clock.wall_us();
        let job = self.get(id)?;
        let result = self.result_dir(id);
        let job_dir = self.job_dir(id);
        self.db.complete(id, lease, now_us, job.kind.result_files(), |attempt| {
            let src = self.attempt_dir(id, attempt);
            let ranking = rules::check_results(&job, |name| {
                let path = src.join(name);
                match std::fs::read(&path) {
                    Ok(bytes) => Ok(Some(bytes)),
                    Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(None),
                    Err(e) => Err(JobError::io(&path, e)),
                }
            })?;
            // A `result/` left by a completion whose commit failed (the job is still running).
            if result.exists() {
                std::fs::remove_dir_all(&result).map_err(|e| JobError::io(&result, e))?;
            }
            std::fs::rename(&src, &result).map_err(|e| JobError::io(&src, e))?;
            let undo: Box<dyn FnOnce()> = Box::new(move || {
                let _ = std::fs::rename(&result, &src);
            });
            Ok((undo, ranking))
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
    fn fail(&self, id: i64, req: &FailRequest) -> Result<Job, JobError> {
        let now_us = self.clock.wall_us();
        let message = rules::fail_message(&req.error);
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
    fn cancel(&self, id: i64) -> Result<Job, JobError> {
        let now_us = self.clock.wall_us();
        self.db.cancel(id, now_us)?;
        let job = self.get(id)?;
        self.notify(&job);
        Ok(job)
    }

    /// A result file of a done job.
    fn result_file(&self, id: i64, name: &str) -> Result<Vec<u8>, JobError> {
        let job = self.get(id)?;
        rules::check_result_available(&job, name)?;
        let path = self.result_dir(id).join(name);
        std::fs::read(&path).map_err(|e| JobError::io(&path, e))
    }
}
