//! [`StudyError`]: why a study stopped, naming the run, set or file at fault.

use std::path::PathBuf;

/// What ended a study early.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum StudyError {
    /// A number of the plan is out of range (the flag is named).
    #[error(transparent)]
    Plan(#[from] crate::plan::PlanError),
    /// The simulator refused (model, policy, states).
    #[error("{what}: {source}")]
    Sim {
        /// What was being done.
        what: String,
        /// The simulator's error.
        source: sim::SimError,
    },
    /// A demonstrator refused (its options, the states, the model).
    #[error("{what}: {source}")]
    Demo {
        /// What was being done.
        what: String,
        /// The demonstrators' error.
        source: demonstrators::DemoError,
    },
    /// A training run failed.
    #[error("{what}: {source}")]
    Train {
        /// The run (name, seed, directory).
        what: String,
        /// The trainer's error.
        source: train::TrainError,
    },
    /// The worker pool refused or could not be reached.
    #[error("{what}: {source}")]
    Pool {
        /// What was being done.
        what: String,
        /// The client's error.
        source: jobs::ClientError,
    },
    /// A file could not be read or written.
    #[error("{}: {source}", path.display())]
    Io {
        /// The file or directory.
        path: PathBuf,
        /// The OS error.
        source: std::io::Error,
    },
    /// A document did not encode or decode.
    #[error("{what}: {source}")]
    Json {
        /// Which document.
        what: String,
        /// serde_json's error.
        source: serde_json::Error,
    },
    /// The study's own bookkeeping does not add up (a run's demos, a pool's answer); the text
    /// says what.
    #[error("{0}")]
    Inconsistent(String),
}

impl StudyError {
    pub(crate) fn sim(what: impl Into<String>) -> impl FnOnce(sim::SimError) -> StudyError {
        let what = what.into();
        move |source| StudyError::Sim { what, source }
    }

    pub(crate) fn demo(what: impl Into<String>) -> impl FnOnce(demonstrators::DemoError) -> StudyError {
        let what = what.into();
        move |source| StudyError::Demo { what, source }
    }

    pub(crate) fn io(path: impl Into<PathBuf>) -> impl FnOnce(std::io::Error) -> StudyError {
        let path = path.into();
        move |source| StudyError::Io { path, source }
    }

    pub(crate) fn pool(what: impl Into<String>) -> impl FnOnce(jobs::ClientError) -> StudyError {
        let what = what.into();
        move |source| StudyError::Pool { what, source }
    }
}

/// A study result.
pub type Result<T> = std::result::Result<T, StudyError>;
