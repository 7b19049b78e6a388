//! [`TrainError`]: everything training refuses, naming the demo, field, value, hyperparameter or
//! file at fault;
//! [`UnknownAlgorithm`], an algorithm name that is none of hand_dapg's.
//! Input is checked before any training starts.

use std::path::PathBuf;

use crate::config_diff::ConfigDifference;

fn join(differences: &[ConfigDifference]) -> String {
    differences.iter().map(ToString::to_string).collect::<Vec<_>>().join("; ")
}

/// Errors of the `train` crate.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum TrainError {
    /// A demonstration is unusable.
    #[error("demo {demo}: {field}: {reason}")]
    Demo {
        /// Index of the demonstration in the list given.
        demo: usize,
        /// The field (`observations[12][3]`, `actions`, ...).
        field: String,
        /// What is wrong with it.
        reason: String,
    },
    /// A demonstration is of another task than the run's.
    #[error(
        "demo {demo} is a {demo_task} demonstration; this run trains {task}: give {task} demonstrations, \
         or train the {demo_task} task"
    )]
    DemoTask {
        /// Index of the demonstration in the list given.
        demo: usize,
        /// The demonstration's task.
        demo_task: sim::Task,
        /// The run's task.
        task: sim::Task,
    },
    /// The algorithm needs demonstrations and none were given.
    #[error("{algorithm} needs at least one demonstration; none were given")]
    NoDemos {
        /// The algorithm configured.
        algorithm: &'static str,
    },
    /// A configuration value is out of its range.
    #[error("config `{field}` = {value}: {reason}")]
    Config {
        /// Field path, e.g. `bc.batch_size`.
        field: &'static str,
        /// The value given.
        value: String,
        /// Why it is refused.
        reason: &'static str,
    },
    /// A policy's layers do not form an obs_dim → … → act_dim network (39 → … → 30 for relocate).
    #[error("policy: {0}")]
    Policy(String),
    /// A checkpoint does not fit the run it is resumed into.
    #[error("checkpoint: {0}")]
    Checkpoint(String),
    /// A checkpoint was trained with other result-determining hyperparameters than the
    /// configuration it is resumed with; each one is named with both values.
    #[error(
        "checkpoint: it was trained with different hyperparameters: {} (give the checkpoint's values; \
         only threads, iterations, checkpoint_every and eval may change on resume)",
        join(differences)
    )]
    Hyperparameters {
        /// The fields that differ, sorted by path.
        differences: Vec<ConfigDifference>,
    },
    /// A run's output directory already holds a run, and neither resuming nor clearing it was
    /// asked for.
    #[error(
        "{} already holds a training run ({}): resume it, or clear its files first to start a new one",
        path.display(),
        files.join(", ")
    )]
    RunExists {
        /// The directory.
        path: PathBuf,
        /// The run's files found there (relative to it; the first few).
        files: Vec<String>,
    },
    /// The numbers went bad (a non-finite gradient, step or loss): training stops rather than
    /// write a broken policy.
    #[error("numerical failure at iteration {iteration}: {what} is {value}")]
    Numerics {
        /// Iteration (0-based RL iteration; `usize::MAX` during BC).
        iteration: usize,
        /// What was computed.
        what: &'static str,
        /// Its value.
        value: f64,
    },
    /// The simulation refused something (a bad initial state, a policy file...).
    #[error(transparent)]
    Sim(#[from] sim::SimError),
    /// A file could not be read or written.
    #[error("{}: {source}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// The OS error.
        source: std::io::Error,
    },
    /// A file is not of the expected format.
    #[error("{}: {message}", path.display())]
    Format {
        /// The file.
        path: PathBuf,
        /// What was wrong, naming the field.
        message: String,
    },
}

/// An algorithm name that is none of `dapg`, `bcrl`, `npg` ([`crate::Algorithm`]'s `FromStr`).
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("unknown algorithm `{given}`: use dapg, bcrl or npg")]
pub struct UnknownAlgorithm {
    /// The name given.
    pub given: String,
}

impl TrainError {
    pub(crate) fn io(path: impl Into<PathBuf>) -> impl FnOnce(std::io::Error) -> TrainError {
        let path = path.into();
        move |source| TrainError::Io { path, source }
    }

    pub(crate) fn config(field: &'static str, value: impl ToString, reason: &'static str) -> TrainError {
        TrainError::Config { field, value: value.to_string(), reason }
    }
}
