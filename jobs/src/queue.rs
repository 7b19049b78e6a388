//! [`JobQueue`]: what the daemon's HTTP layer and the page need of a job queue, whatever keeps it
//! ([`crate::LocalJobs`], SQLite and files on one machine; [`crate::NatsJobs`], JetStream), and
//! [`DemoCatalog`]: what a queue needs of the demo store when a job is queued. Every call
//! blocks: async code runs them with `spawn_blocking`. A queue reads the time it stamps jobs
//! and leases with from the [`clock::Clock`] it was opened with.

use std::sync::Arc;

use tokio::sync::broadcast;

use crate::error::JobError;
use crate::model::{Claim, ClaimRequest, FailRequest, Job, JobRequest, LeaseReply, ProgressReport};

/// The websocket `job` message of `job` ([`protocol::ServerMessage::Job`]) as JSON text, made once
/// for every viewer.
pub fn job_message(job: &Job) -> Arc<str> {
    match serde_json::to_string(&protocol::ServerMessage::Job { job }) {
        Ok(text) => text.into(),
        // A job always serializes; were one not to, viewers refetch the list.
        Err(_) => job_changed_message(),
    }
}

/// The websocket `jobs_changed` message ([`protocol::ServerMessage::JobsChanged`]): some `job`
/// messages were dropped, refetch the list.
pub fn job_changed_message() -> Arc<str> {
    let message: protocol::ServerMessage = protocol::ServerMessage::JobsChanged;
    serde_json::to_string(&message).unwrap_or_default().into()
}

/// A training-job queue with leases (`docs/protocol.md`, "Training jobs", says what each call
/// accepts and refuses; every refusal is a [`JobError`] with its HTTP status).
pub trait JobQueue: Send + Sync {
    /// Websocket `job` messages ([`job_message`]: JSON text, serialized once for every viewer),
    /// one per change of any job.
    fn subscribe(&self) -> broadcast::Receiver<Arc<str>>;
    /// Checks a request (config, demos) and queues the job.
    fn create(&self, req: JobRequest) -> Result<Job, JobError>;
    /// Every job, newest first.
    fn list(&self) -> Result<Vec<Job>, JobError>;
    /// One job.
    fn get(&self, id: i64) -> Result<Job, JobError>;
    /// Claims the oldest claimable job for `req.worker`; `None` when there is none.
    fn claim(&self, req: &ClaimRequest) -> Result<Option<Claim>, JobError>;
    /// A heartbeat with progress: extends the lease and stores what is new.
    fn progress(&self, id: i64, report: ProgressReport) -> Result<LeaseReply, JobError>;
    /// Stores a checkpoint of the current attempt (replacing the previous one).
    fn put_checkpoint(&self, id: i64, lease: &str, bytes: &[u8]) -> Result<Job, JobError>;
    /// The newest checkpoint's document.
    fn checkpoint(&self, id: i64) -> Result<Vec<u8>, JobError>;
    /// Stores one result file of the current attempt.
    fn put_file(&self, id: i64, lease: &str, name: &str, bytes: &[u8]) -> Result<(), JobError>;
    /// Checks the uploaded results and marks the job done — once, whatever its workers do.
    fn complete(&self, id: i64, lease: &str) -> Result<Job, JobError>;
    /// The worker gives up with an error: the job fails and keeps the message.
    fn fail(&self, id: i64, req: &FailRequest) -> Result<Job, JobError>;
    /// The worker hands the job back (e.g. shutting down): queued again at once.
    fn release(&self, id: i64, lease: &str) -> Result<Job, JobError>;
    /// Cancels a queued or running job; its worker's next call is refused.
    fn cancel(&self, id: i64) -> Result<Job, JobError>;
    /// A result file of a done job.
    fn result_file(&self, id: i64, name: &str) -> Result<Vec<u8>, JobError>;
}

/// Why a demo cannot go into a job.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum DemoProblem {
    /// No demo has this id.
    Missing,
    /// Its file does not match its checksum (the text says which and how).
    Damaged(String),
    /// It does not load as training input (the text names the file and field).
    Untrainable(String),
    /// The demonstrator excluded it from training (tag `excluded`).
    Excluded,
    /// The store itself failed (not the demo's fault).
    Unavailable(String),
}

/// What a job queue asks of the demo store.
pub trait DemoCatalog: Send + Sync {
    /// Ok when demo `id` exists, matches its checksum and loads as training input.
    fn check_trainable(&self, id: i64) -> Result<(), DemoProblem>;
}
