//! [`JobError`]: what the job service refuses or runs into, each with its HTTP status, and
//! [`DbError`], a failure of the job tables.

use std::path::{Path, PathBuf};

/// A failure of the job index (SQLite).
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum DbError {
    /// SQLite refused.
    #[error("job index {path}: {source}")]
    Sql {
        /// The database file.
        path: PathBuf,
        /// SQLite's error.
        source: rusqlite::Error,
    },
    /// A stored row did not parse.
    #[error("job index: job {id}: {reason}")]
    Corrupt {
        /// Job id.
        id: i64,
        /// What was wrong.
        reason: String,
    },
}

/// What the jobs API refuses; each maps to one HTTP status ([`JobError::status`]).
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
    /// The job index failed (500).
    #[error(transparent)]
    Db(#[from] DbError),
    /// A job file could not be read or written (500).
    #[error("{}: {source}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// The OS error.
        source: std::io::Error,
    },
    /// The NATS JetStream backend failed or is unreachable (503); the text names the server,
    /// stream or bucket.
    #[error(transparent)]
    Bus(#[from] natsbus::BusError),
    /// Something on the daemon's side failed that is not the request's fault, e.g. the demo store
    /// or a task that panicked (500); the text says what.
    #[error("{0}")]
    Internal(String),
}

impl JobError {
    /// The HTTP status.
    pub fn status(&self) -> u16 {
        match self {
            JobError::BadRequest(_) => 400,
            JobError::NotFound(_) => 404,
            JobError::Conflict(_) => 409,
            JobError::Invalid(_) => 422,
            JobError::Db(_) | JobError::Io { .. } | JobError::Internal(_) => 500,
            JobError::Bus(_) => 503,
        }
    }

    /// 404 for a job id that does not exist.
    pub fn no_job(id: i64) -> JobError {
        JobError::NotFound(format!("there is no job {id} (GET /api/jobs lists them)"))
    }

    pub(crate) fn io(path: &Path, source: std::io::Error) -> JobError {
        JobError::Io { path: path.to_path_buf(), source }
    }
}
