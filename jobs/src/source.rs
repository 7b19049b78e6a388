//! [`JobSource`]: what a worker needs of whatever hands out jobs — claim, heartbeat,
//! checkpoint, upload, complete, fail, release, the demos a job trains from, and the result
//! files of other jobs (a ranking job's policy). Two
//! implementations, one worker:
//!
//! - [`crate::Client`], a daemon's HTTP lease routes (`dexrec worker --server URL`, and the
//!   daemon's own in-process workers over loopback);
//! - [`QueueSource`], a [`JobQueue`] called directly (`dexrec worker --nats URL` on
//!   [`crate::NatsJobs`]), with the demos from a [`DemoFiles`].
//!
//! Both speak [`ClientError`], the worker's vocabulary for "retry", "the lease is gone" and
//! "refused": a queue's 409 becomes [`ClientError::LeaseLost`], its 503 (the NATS server
//! unreachable) a [`ClientError::Transport`] the worker retries.

use std::sync::Arc;

use crate::client::{Client, ClientError};
use crate::error::JobError;
use crate::model::{Claim, ClaimRequest, FailRequest, Job, LeaseReply, ProgressReport};
use crate::queue::JobQueue;

/// Where a worker gets jobs and sends what it makes of them. Every call blocks.
pub trait JobSource: Send + Sync {
    /// The oldest claimable job, or `None`.
    fn claim(&self, worker: &str, lease_s: f64) -> Result<Option<Claim>, ClientError>;
    /// A heartbeat with progress.
    fn progress(&self, id: i64, report: &ProgressReport) -> Result<LeaseReply, ClientError>;
    /// Stores a checkpoint of the current attempt.
    fn put_checkpoint(&self, id: i64, lease: &str, bytes: &[u8]) -> Result<(), ClientError>;
    /// The newest checkpoint.
    fn checkpoint(&self, id: i64) -> Result<Vec<u8>, ClientError>;
    /// Stores one result file.
    fn put_file(&self, id: i64, lease: &str, name: &str, bytes: &[u8]) -> Result<(), ClientError>;
    /// Marks the job done.
    fn complete(&self, id: i64, lease: &str) -> Result<Job, ClientError>;
    /// Gives up with an error.
    fn fail(&self, id: i64, lease: &str, error: &str) -> Result<Job, ClientError>;
    /// Hands the job back.
    fn release(&self, id: i64, lease: &str) -> Result<Job, ClientError>;
    /// A stored demo's episode file (MCAP).
    fn demo_file(&self, id: i64) -> Result<Vec<u8>, ClientError>;
    /// Result file `name` of done job `id` (a ranking job's policy: `policy.json` of its
    /// policy job).
    fn job_file(&self, id: i64, name: &str) -> Result<Vec<u8>, ClientError>;
    /// Where the jobs come from, for logs (`http://…`, `nats://…`).
    fn origin(&self) -> String;
}

impl JobSource for Client {
    fn claim(&self, worker: &str, lease_s: f64) -> Result<Option<Claim>, ClientError> {
        Client::claim(self, worker, lease_s)
    }
    fn progress(&self, id: i64, report: &ProgressReport) -> Result<LeaseReply, ClientError> {
        Client::progress(self, id, report)
    }
    fn put_checkpoint(&self, id: i64, lease: &str, bytes: &[u8]) -> Result<(), ClientError> {
        Client::put_checkpoint(self, id, lease, bytes)
    }
    fn checkpoint(&self, id: i64) -> Result<Vec<u8>, ClientError> {
        Client::checkpoint(self, id)
    }
    fn put_file(&self, id: i64, lease: &str, name: &str, bytes: &[u8]) -> Result<(), ClientError> {
        Client::put_file(self, id, lease, name, bytes)
    }
    fn complete(&self, id: i64, lease: &str) -> Result<Job, ClientError> {
        Client::complete(self, id, lease)
    }
    fn fail(&self, id: i64, lease: &str, error: &str) -> Result<Job, ClientError> {
        Client::fail(self, id, lease, error)
    }
    fn release(&self, id: i64, lease: &str) -> Result<Job, ClientError> {
        Client::release(self, id, lease)
    }
    fn demo_file(&self, id: i64) -> Result<Vec<u8>, ClientError> {
        Client::demo_file(self, id)
    }
    fn job_file(&self, id: i64, name: &str) -> Result<Vec<u8>, ClientError> {
        Client::result_file(self, id, name)
    }
    fn origin(&self) -> String {
        self.base().to_string()
    }
}

/// The demo files a [`QueueSource`]'s jobs train from.
pub trait DemoFiles: Send + Sync {
    /// Demo `id`'s episode file (MCAP), checked against its checksum.
    fn demo_file(&self, id: i64) -> Result<Vec<u8>, JobError>;
}

/// A [`JobQueue`] used by a worker directly, without HTTP.
pub struct QueueSource {
    queue: Arc<dyn JobQueue>,
    demos: Arc<dyn DemoFiles>,
    origin: String,
}

impl QueueSource {
    /// Jobs from `queue`, demos from `demos`; `origin` names them in logs and errors.
    pub fn new(queue: Arc<dyn JobQueue>, demos: Arc<dyn DemoFiles>, origin: impl Into<String>) -> Self {
        QueueSource { queue, demos, origin: origin.into() }
    }

    fn err(&self, what: &str, job: Option<i64>, e: JobError) -> ClientError {
        as_client_error(&self.origin, what, job, e)
    }
}

/// A queue's error in the client's vocabulary: a 409 on job `job` is [`ClientError::LeaseLost`],
/// a 503 (the server behind the queue unreachable) a [`ClientError::Transport`] to retry, the
/// rest [`ClientError::Http`] with the status the daemon would answer. `origin` and `what` name
/// the queue and the call.
pub fn as_client_error(origin: &str, what: &str, job: Option<i64>, e: JobError) -> ClientError {
    let url = format!("{origin} ({what})");
    match (e.status(), job) {
        (409, Some(job)) => ClientError::LeaseLost { job, message: e.to_string() },
        (503, _) => ClientError::Transport { url, message: e.to_string() },
        (status, _) => ClientError::Http { url, status, message: e.to_string() },
    }
}

impl JobSource for QueueSource {
    fn claim(&self, worker: &str, lease_s: f64) -> Result<Option<Claim>, ClientError> {
        let req = ClaimRequest { worker: worker.to_string(), lease_s };
        self.queue.claim(&req).map_err(|e| self.err("claim", None, e))
    }
    fn progress(&self, id: i64, report: &ProgressReport) -> Result<LeaseReply, ClientError> {
        self.queue.progress(id, report.clone()).map_err(|e| self.err("progress", Some(id), e))
    }
    fn put_checkpoint(&self, id: i64, lease: &str, bytes: &[u8]) -> Result<(), ClientError> {
        self.queue.put_checkpoint(id, lease, bytes).map(|_| ()).map_err(|e| self.err("checkpoint", Some(id), e))
    }
    fn checkpoint(&self, id: i64) -> Result<Vec<u8>, ClientError> {
        self.queue.checkpoint(id).map_err(|e| self.err("checkpoint", None, e))
    }
    fn put_file(&self, id: i64, lease: &str, name: &str, bytes: &[u8]) -> Result<(), ClientError> {
        self.queue.put_file(id, lease, name, bytes).map_err(|e| self.err(name, Some(id), e))
    }
    fn complete(&self, id: i64, lease: &str) -> Result<Job, ClientError> {
        self.queue.complete(id, lease).map_err(|e| self.err("complete", Some(id), e))
    }
    fn fail(&self, id: i64, lease: &str, error: &str) -> Result<Job, ClientError> {
        let req = FailRequest { lease: lease.to_string(), error: error.to_string() };
        self.queue.fail(id, &req).map_err(|e| self.err("fail", Some(id), e))
    }
    fn release(&self, id: i64, lease: &str) -> Result<Job, ClientError> {
        self.queue.release(id, lease).map_err(|e| self.err("release", Some(id), e))
    }
    fn demo_file(&self, id: i64) -> Result<Vec<u8>, ClientError> {
        self.demos.demo_file(id).map_err(|e| self.err(&format!("demo {id}"), None, e))
    }
    fn job_file(&self, id: i64, name: &str) -> Result<Vec<u8>, ClientError> {
        self.queue.result_file(id, name).map_err(|e| self.err(&format!("job {id} {name}"), None, e))
    }
    fn origin(&self) -> String {
        self.origin.clone()
    }
}
