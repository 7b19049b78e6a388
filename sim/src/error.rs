//! [`SimError`]: everything the simulation crate can refuse, with the values that were wrong.

use std::path::PathBuf;

/// Errors of the `sim` crate. Each names what was wrong and, where there is one, the file.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum SimError {
    /// MuJoCo refused the model.
    #[error("MuJoCo could not load the Adroit model: {0}")]
    Model(String),
    /// The loaded model is not the relocate model this crate implements.
    #[error("the Adroit model has no {kind} named `{name}`")]
    MissingName {
        /// `body`, `site` or `joint`.
        kind: &'static str,
        /// The name looked up.
        name: String,
    },
    /// A vector had the wrong length.
    #[error("{what}: expected {expected} values, got {got}")]
    Length {
        /// What the vector was (`action`, `qpos`, field name...).
        what: String,
        /// Required length.
        expected: usize,
        /// Length given.
        got: usize,
    },
    /// A value was NaN or infinite.
    #[error("{what}[{index}] is {value}, not a finite number")]
    NotFinite {
        /// What the vector was.
        what: String,
        /// First bad index.
        index: usize,
        /// The bad value.
        value: f64,
    },
    /// An initial state outside the region the task is defined on.
    #[error("{field} = {value} is outside [{lo}, {hi}] ({reason})")]
    OutOfRange {
        /// Field, e.g. `obj_pos[0]`.
        field: String,
        /// Its value.
        value: f64,
        /// Lower bound.
        lo: f64,
        /// Upper bound.
        hi: f64,
        /// Why the bound exists.
        reason: &'static str,
    },
    /// A file could not be read or written.
    #[error("{}: {source}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// The OS error.
        source: std::io::Error,
    },
    /// A file was not valid JSON of the expected shape.
    #[error("{}: {message}", path.display())]
    Format {
        /// The file (or `<input>` for in-memory data).
        path: PathBuf,
        /// What was wrong, naming the field.
        message: String,
    },
    /// The model's joint table is not the Adroit's 30 joints as `retarget` knows them.
    #[error("MuJoCo could not load the Adroit model: joint table: {0}")]
    Limits(#[from] retarget::LimitsError),
}

impl SimError {
    /// A [`SimError::Length`] for `what`.
    pub fn length(what: impl Into<String>, expected: usize, got: usize) -> Self {
        SimError::Length { what: what.into(), expected, got }
    }

    /// Checks that every value is finite.
    pub fn check_finite(what: &str, values: &[f64]) -> Result<(), SimError> {
        match values.iter().position(|v| !v.is_finite()) {
            Some(index) => Err(SimError::NotFinite { what: what.to_string(), index, value: values[index] }),
            None => Ok(()),
        }
    }
}
