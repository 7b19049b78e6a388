//! [`SimError`]: everything the simulation crate can refuse, with the values that were wrong;
//! [`PolicyError`] (a policy document), [`InitStatesError`] (a list of initial states) and
//! [`UnknownSpace`] (a space's name), the parsers' errors it wraps with the file.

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
    #[error("{field} = {} is outside [{lo}, {hi}] ({reason})", readable(*value))]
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
    /// A file could not be written as JSON (serialisation failed).
    #[error("{}: {source}", path.display())]
    Format {
        /// The file.
        path: PathBuf,
        /// serde_json's error.
        source: serde_json::Error,
    },
    /// A policy file is not a `dapg-gaussian-mlp-v1` policy.
    #[error("{}: {source}", path.display())]
    Policy {
        /// The file.
        path: PathBuf,
        /// What was wrong, naming the field (boxed: it keeps every `Result` of this crate small).
        source: Box<PolicyError>,
    },
    /// A file of initial states could not be used.
    #[error("{}: {source}", path.display())]
    InitStates {
        /// The file.
        path: PathBuf,
        /// What was wrong, naming the entry.
        source: InitStatesError,
    },
    /// An initial state of a list handed in is out of range.
    #[error("initial state {index}: {source}")]
    InitState {
        /// Its position in the list.
        index: usize,
        /// What was wrong with it.
        source: Box<SimError>,
    },
    /// A state (or an environment) of one task handed to an environment of another.
    #[error("a {state} state was handed to a {env} environment: use a state of the {env} task")]
    WrongTask {
        /// The environment's task (`Task::name`).
        env: &'static str,
        /// The state's task.
        state: &'static str,
    },
    /// A policy whose input or output size is not the task's.
    #[error(
        "the policy maps {policy_obs} observations to {policy_act} actions; the {task} task has {task_obs} observations \
         and {task_act} actions: use a policy trained on {task}"
    )]
    PolicyTask {
        /// The task (`Task::name`).
        task: &'static str,
        /// The policy's input size.
        policy_obs: usize,
        /// The policy's output size.
        policy_act: usize,
        /// The task's observation dimension.
        task_obs: usize,
        /// The task's action dimension.
        task_act: usize,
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

/// Why a document is not a `dapg-gaussian-mlp-v1` policy ([`crate::GaussianMlpPolicy::from_json`]),
/// naming the field.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum PolicyError {
    /// Not JSON at all.
    #[error("not valid JSON: {0}")]
    Json(serde_json::Error),
    /// Another format's tag.
    #[error("field `format` is `{found}`; this reader takes `{expected}`")]
    WrongFormat {
        /// The tag the document has.
        found: String,
        /// The tag this reader takes (`dapg-gaussian-mlp-v1`).
        expected: &'static str,
    },
    /// No `format` tag.
    #[error("field `format` is missing; a policy file says \"format\": \"{expected}\"")]
    MissingFormat {
        /// The tag this reader takes (`dapg-gaussian-mlp-v1`).
        expected: &'static str,
    },
    /// A field is missing or of the wrong type (serde's message names it).
    #[error("{0}")]
    Shape(serde_json::Error),
    /// A vector has the wrong number of values.
    #[error("field `{field}` has {got} values; expected {expected}")]
    Length {
        /// The field, e.g. `in_shift` or `layers[1].bias`.
        field: String,
        /// Values given.
        got: usize,
        /// Values required.
        expected: usize,
    },
    /// A value is NaN or infinite.
    #[error("field `{field}` is not a finite number")]
    NotFinite {
        /// The field and index, e.g. `log_std[3]` or `layers[0].weight[2][5]`.
        field: String,
        /// The value.
        value: f64,
    },
    /// `layers` is empty.
    #[error("field `layers` is empty; expected at least one dense layer")]
    NoLayers,
    /// A layer's weight matrix has no rows.
    #[error("field `layers[{layer}].weight` has no rows")]
    NoRows {
        /// The layer.
        layer: usize,
    },
    /// A weight row's width differs from the previous layer's output.
    #[error(
        "field `layers[{layer}].weight[{row}]` has {got} columns; expected {expected} (the previous layer's width)"
    )]
    Columns {
        /// The layer.
        layer: usize,
        /// The row.
        row: usize,
        /// Columns given.
        got: usize,
        /// The previous layer's width.
        expected: usize,
    },
    /// The policy's sizes are not the task's ([`crate::GaussianMlpPolicy::check_task`]).
    #[error("{0}")]
    Task(Box<SimError>),
    /// The last layer's width is not the action dimension.
    #[error("the last layer has {got} outputs; expected {expected} (one per actuator)")]
    Outputs {
        /// The last layer's width.
        got: usize,
        /// The action dimension (30).
        expected: usize,
    },
}

/// Why a text is not a list of initial states ([`crate::spaces::parse_init_states`]), naming the
/// entry.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum InitStatesError {
    /// Not JSON at all.
    #[error("not valid JSON: {0}")]
    Json(serde_json::Error),
    /// JSON, but neither an array nor an object.
    #[error("expected a JSON array of initial states (objects with obj_pos and target_pos)")]
    NotAList,
    /// An entry is not an initial state (serde's message names the field).
    #[error("entry {index}: {source}")]
    Entry {
        /// Its position in the list.
        index: usize,
        /// serde_json's error.
        source: serde_json::Error,
    },
    /// An entry is out of range ([`crate::InitState::validate`]).
    #[error("entry {index}: {source}")]
    Invalid {
        /// Its position in the list.
        index: usize,
        /// What was wrong with it.
        source: Box<SimError>,
    },
}

/// A name that is not one of the initial-state spaces.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("unknown space `{name}`: use original, restrictive or full")]
pub struct UnknownSpace {
    /// The name given.
    pub name: String,
}

/// A number as an error shows it: plainly, or in exponent form when it is huge or tiny (1e308
/// rather than 309 digits).
fn readable(v: f64) -> String {
    if v != 0.0 && !(1e-6..1e9).contains(&v.abs()) { format!("{v:e}") } else { format!("{v}") }
}
