//! Sessions: one protocol of the paper (corrective or random extras) run from the page, stage by
//! stage. [`SessionRequest`] is what `POST /api/sessions` takes (checked as it is parsed:
//! [`SessionRequest::parse`], every refusal naming its field); [`SessionRecord`] is what the
//! daemon keeps of a session with the demos; [`SessionView`] is what `GET /api/sessions/{id}`
//! answers and the websocket's `session` message carries; [`Stage`] is where a session is.
//!
//! The initial states of a session follow from its request alone
//! ([`SessionRequest::original_states`], [`SessionRequest::random_extra_states`],
//! [`SessionRequest::eval_seed`]), drawn as `dexrec experiment` draws them (`study::plan`):
//! originals `Restrictive.sample_n(originals, seed)`, random extras
//! `Full.sample_n(extras, seed + 1)`, the evaluation states the first `eval_states` of the fixed
//! full-space set `Full.sample_n(1000, 0)` (its prefix; up to [`MAX_SESSION_EVAL_STATES`]).

use serde::{Deserialize, Serialize};
use serde_json::Value;
use sim::{InitSpace, InitState};

/// Most originals a session may ask for (the paper's is 10; a person records each by hand).
pub const MAX_SESSION_ORIGINALS: usize = 1_000;
/// Most extras a session may ask for (the paper's is 20).
pub const MAX_SESSION_EXTRAS: usize = 1_000;
/// Most evaluation states (the paper's set has 1000; each is a 200-step rollout of π0 and of the
/// final policy on a worker).
pub const MAX_SESSION_EVAL_STATES: usize = 10_000;
/// Largest seed: the page is JavaScript, whose numbers hold integers exactly up to 2^53 − 1.
pub const MAX_SESSION_SEED: u64 = (1 << 53) - 1;
/// The seed of the evaluation states: the fixed full-space set every session (and
/// `dexrec experiment`) evaluates on.
pub const SESSION_EVAL_SEED: u64 = 0;

/// Which of the paper's protocols a session runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum SessionProtocol {
    /// Extras at π0's worst states on the evaluation set (Condition A).
    Corrective,
    /// Extras at seeded full-space states.
    Random,
}

impl SessionProtocol {
    /// The name on the wire.
    pub fn as_str(self) -> &'static str {
        match self {
            SessionProtocol::Corrective => "corrective",
            SessionProtocol::Random => "random",
        }
    }
}

fn default_originals() -> usize {
    10
}
fn default_extras() -> usize {
    20
}
fn default_eval_states() -> usize {
    1000
}
fn empty_object() -> Value {
    Value::Object(Default::default())
}

/// `POST /api/sessions`' body. Every field but `protocol` has a default: the paper's 10 + 20,
/// the 1000-state evaluation set, seed 0, hand_dapg's training (`train`: a partial
/// `train::TrainConfig`, checked by the daemon against the jobs' bounds).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SessionRequest {
    /// Corrective or random extras.
    pub protocol: SessionProtocol,
    /// Original demos, from the restrictive space (1 to [`MAX_SESSION_ORIGINALS`]).
    #[serde(default = "default_originals")]
    pub originals: usize,
    /// Extra demos (1 to [`MAX_SESSION_EXTRAS`]; corrective: at most `eval_states`).
    #[serde(default = "default_extras")]
    pub extras: usize,
    /// Evaluation states: the first N of the fixed full-space set (1 to
    /// [`MAX_SESSION_EVAL_STATES`]).
    #[serde(default = "default_eval_states")]
    pub eval_states: usize,
    /// Seed of the originals (and the random extras); at most [`MAX_SESSION_SEED`].
    #[serde(default)]
    pub seed: u64,
    /// A partial `train::TrainConfig` for both trainings (absent fields: hand_dapg's).
    #[serde(default = "empty_object")]
    pub train: Value,
}

/// Why a session request was refused.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[non_exhaustive]
pub enum SessionRequestError {
    /// Not JSON (HTTP 400).
    #[error("the session request is not JSON: {0}")]
    NotJson(String),
    /// A field is unknown, of the wrong type or out of range (HTTP 422); `field` names it.
    #[error("{}{message}", if field.is_empty() { String::new() } else { format!("{field}: ") })]
    Field {
        /// The field at fault (`originals`, `train.bc.epochs`, ...; empty for the body itself).
        field: String,
        /// What is wrong and the fix.
        message: String,
    },
}

impl SessionRequestError {
    fn field(field: &str, message: impl Into<String>) -> Self {
        SessionRequestError::Field { field: field.into(), message: message.into() }
    }

    /// The field at fault, if the body was JSON.
    pub fn field_name(&self) -> Option<&str> {
        match self {
            SessionRequestError::Field { field, .. } => Some(field),
            SessionRequestError::NotJson(_) => None,
        }
    }
}

fn in_range(field: &str, value: usize, max: usize, why: &str) -> Result<(), SessionRequestError> {
    if (1..=max).contains(&value) {
        Ok(())
    } else {
        Err(SessionRequestError::field(field, format!("{value} is outside 1..={max} ({why})")))
    }
}

impl SessionRequest {
    /// Parses and checks a body: unknown fields, wrong types and numbers out of range are
    /// refused naming the field. `train` is only checked to be an object here; the daemon checks
    /// it as a job's configuration.
    pub fn parse(body: &[u8]) -> Result<SessionRequest, SessionRequestError> {
        let value: Value = serde_json::from_slice(body).map_err(|e| SessionRequestError::NotJson(e.to_string()))?;
        let request: SessionRequest = match serde_path_to_error::deserialize(&value) {
            Ok(r) => r,
            Err(e) => {
                let field = e.path().to_string();
                let field = if field == "." { String::new() } else { field };
                return Err(SessionRequestError::Field { field, message: e.into_inner().to_string() });
            }
        };
        request.check()?;
        Ok(request)
    }

    /// Checks the numbers (see each field).
    pub fn check(&self) -> Result<(), SessionRequestError> {
        in_range("originals", self.originals, MAX_SESSION_ORIGINALS, "π0 trains on at least one demo")?;
        in_range("extras", self.extras, MAX_SESSION_EXTRAS, "a session records at least one extra")?;
        in_range(
            "eval_states",
            self.eval_states,
            MAX_SESSION_EVAL_STATES,
            "the first N states of the fixed full-space evaluation set",
        )?;
        if self.protocol == SessionProtocol::Corrective && self.extras > self.eval_states {
            return Err(SessionRequestError::field(
                "extras",
                format!(
                    "{} is more than eval_states ({}): a corrective session's extras are π0's worst states among \
                     the evaluation states; ask for fewer extras or more eval_states",
                    self.extras, self.eval_states
                ),
            ));
        }
        if self.seed > MAX_SESSION_SEED {
            return Err(SessionRequestError::field(
                "seed",
                format!(
                    "{} is over {MAX_SESSION_SEED} (2^53 − 1, the largest integer the page holds exactly)",
                    self.seed
                ),
            ));
        }
        if !self.train.is_object() {
            return Err(SessionRequestError::field(
                "train",
                format!(
                    "expected an object (a partial train::TrainConfig such as {{\"iterations\": 10}}), got {}",
                    self.train
                ),
            ));
        }
        Ok(())
    }

    /// The originals' states, in the order they are asked for.
    pub fn original_states(&self) -> Vec<InitState> {
        InitSpace::Restrictive.sample_n(self.originals, self.seed)
    }

    /// A random session's extras' states, in the order they are asked for.
    pub fn random_extra_states(&self) -> Vec<InitState> {
        InitSpace::Full.sample_n(self.extras, self.seed.wrapping_add(1))
    }

    /// The seed of the evaluation states (`InitSpace::Full`, the first `eval_states` of it).
    pub fn eval_seed(&self) -> u64 {
        SESSION_EVAL_SEED
    }

    /// The evaluation states.
    pub fn eval_states_list(&self) -> Vec<InitState> {
        InitSpace::Full.sample_n(self.eval_states, self.eval_seed())
    }
}

/// Where a session is.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Stage {
    /// Recording the originals.
    Originals,
    /// π0 trains on the originals.
    TrainingPi0,
    /// π0 is rolled out on the evaluation states and its failures ranked (corrective).
    Ranking,
    /// Recording the extras (and any original deleted or excluded since).
    Extras,
    /// The final policy trains on originals + extras (and is evaluated).
    TrainingFinal,
    /// Finished: both success rates known, the final policy downloadable.
    Done,
    /// A job failed (`error` says which and why); `retry` queues it again.
    Failed,
    /// Cancelled.
    Cancelled,
}

impl Stage {
    /// The name on the wire.
    pub fn as_str(self) -> &'static str {
        match self {
            Stage::Originals => "originals",
            Stage::TrainingPi0 => "training_pi0",
            Stage::Ranking => "ranking",
            Stage::Extras => "extras",
            Stage::TrainingFinal => "training_final",
            Stage::Done => "done",
            Stage::Failed => "failed",
            Stage::Cancelled => "cancelled",
        }
    }

    /// Whether the session still occupies its station (every stage but `done` and `cancelled`;
    /// a failed one waits for `retry` or `cancel`).
    pub fn is_active(self) -> bool {
        !matches!(self, Stage::Done | Stage::Cancelled)
    }
}

/// The session's jobs (`null` until submitted).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct SessionJobs {
    /// π0's training job (originals).
    pub pi0: Option<i64>,
    /// The ranking job: π0 rolled out on the evaluation states (corrective: its worst states are
    /// the queue; random: worst 0, π0's success only).
    pub ranking: Option<i64>,
    /// The final policy's training job (originals + extras).
    #[serde(rename = "final")]
    pub final_: Option<i64>,
    /// The final policy rolled out on the evaluation states (a ranking job, worst 0).
    pub final_eval: Option<i64>,
}

/// How many times each job was submitted (a retry submits it again under a new name).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct SessionAttempts {
    /// π0's.
    pub pi0: u32,
    /// The ranking's.
    pub ranking: u32,
    /// The final training's.
    #[serde(rename = "final")]
    pub final_: u32,
    /// The final evaluation's.
    pub final_eval: u32,
}

/// One state of a corrective session's queue: π0's rank-th worst state on the evaluation set.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SessionQueueEntry {
    /// 1 = π0's worst.
    pub rank: usize,
    /// The state.
    pub init: InitState,
    /// π0's return from it (mean action).
    pub pi0_return: f64,
    /// Whether π0 succeeded there (only when the failures ran out and successes filled up).
    pub pi0_succeeded: bool,
    /// The demo that answered it, once saved (not excluded).
    pub answered_by: Option<i64>,
}

/// What a session keeps between events and across restarts (with the demos: SQLite locally,
/// the demo KV bucket on NATS). The demos it has are found by their tags; everything else it
/// knows is here.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SessionRecord {
    /// Session id.
    pub id: i64,
    /// When it was created, µs since the Unix epoch.
    pub created_wall_us: i64,
    /// The request, with `train` the whole configuration the jobs train with.
    pub request: SessionRequest,
    /// The stage last computed.
    pub stage: Stage,
    /// Its jobs.
    pub jobs: SessionJobs,
    /// Submissions of each job.
    pub attempts: SessionAttempts,
    /// Corrective: the ranking's states in rank order, once it is done.
    pub queue: Vec<SessionQueueEntry>,
    /// Whether π0 failed on fewer states than `extras` and successes filled the queue up.
    pub queue_filled_with_successes: bool,
    /// π0's success fraction on the evaluation states, once known.
    pub pi0_success: Option<f64>,
    /// The final policy's, once known.
    pub final_success: Option<f64>,
    /// Why the session failed (a job's error), when it did.
    pub error: Option<String>,
    /// Cancelled by a user.
    pub cancelled: bool,
    /// Why the daemon could not queue the next job (a demo damaged, the store unreachable):
    /// the session is failed until `retry`.
    #[serde(default)]
    pub submit_error: Option<String>,
}

impl SessionRecord {
    /// A session just created.
    pub fn new(id: i64, request: SessionRequest, created_wall_us: i64) -> SessionRecord {
        SessionRecord {
            id,
            created_wall_us,
            request,
            stage: Stage::Originals,
            jobs: SessionJobs::default(),
            attempts: SessionAttempts::default(),
            queue: vec![],
            queue_filled_with_successes: false,
            pi0_success: None,
            final_success: None,
            error: None,
            cancelled: false,
            submit_error: None,
        }
    }
}

/// Demos recorded for one part of a session.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct SessionProgress {
    /// States answered.
    pub done: usize,
    /// States asked for.
    pub of: usize,
    /// The demos that answered them, in the states' order.
    pub demos: Vec<i64>,
}

/// Which list a session's state is from (the tag its demo gets).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum SlotKind {
    /// An original (restrictive space).
    Original,
    /// An extra (a queue entry, or a random full-space state).
    Extra,
}

impl SlotKind {
    /// The name on the wire and in labels.
    pub fn as_str(self) -> &'static str {
        match self {
            SlotKind::Original => "original",
            SlotKind::Extra => "extra",
        }
    }
}

/// The state a `reset` in mode `session` arms next.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SessionNext {
    /// Original or extra.
    pub kind: SlotKind,
    /// 0-based place in its list.
    pub index: usize,
    /// Length of its list.
    pub of: usize,
    /// What the page shows: `original 3 of 10`, `extra 2 of 20`.
    pub label: String,
    /// The queue rank, for a corrective extra.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub rank: Option<usize>,
    /// The state.
    pub init: InitState,
}

impl SessionNext {
    /// The label of the `index`-th (0-based) of `of` states of `kind`.
    pub fn label_of(kind: SlotKind, index: usize, of: usize) -> String {
        format!("{} {} of {of}", kind.as_str(), index + 1)
    }
}

/// A session as `GET /api/sessions/{id}` answers it and the websocket's `session` message
/// carries it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SessionView {
    /// Session id.
    pub id: i64,
    /// Corrective or random.
    pub protocol: SessionProtocol,
    /// Where it is.
    pub stage: Stage,
    /// When it was created, µs since the Unix epoch.
    pub created_wall_us: i64,
    /// The originals recorded.
    pub originals: SessionProgress,
    /// The extras recorded.
    pub extras: SessionProgress,
    /// Its jobs.
    pub jobs: SessionJobs,
    /// Corrective: the states π0 did worst on, in rank order (empty until ranked; random: empty).
    pub queue: Vec<SessionQueueEntry>,
    /// Whether π0 failed on fewer states than `extras` and its lowest-return successes filled the
    /// queue up (the page says so).
    pub queue_filled_with_successes: bool,
    /// π0's success fraction on the evaluation states (`null` until known).
    pub pi0_success: Option<f64>,
    /// The final policy's (`null` until known).
    pub final_success: Option<f64>,
    /// Why the session failed, when it did.
    pub error: Option<String>,
    /// The state a reset in mode `session` arms now (`null`: nothing to record now).
    pub next: Option<SessionNext>,
    /// What the session was asked for (`train`: the whole configuration).
    pub request: SessionRequest,
}

#[cfg(test)]
mod tests {
    use serde_json::json;

    use super::*;

    fn refused(body: Value) -> (String, String) {
        match SessionRequest::parse(body.to_string().as_bytes()) {
            Err(SessionRequestError::Field { field, message }) => (field, message),
            other => panic!("{other:?}"),
        }
    }

    #[test]
    fn a_request_takes_the_papers_defaults() {
        let r = SessionRequest::parse(br#"{"protocol": "corrective"}"#).unwrap();
        assert_eq!((r.originals, r.extras, r.eval_states, r.seed), (10, 20, 1000, 0));
        assert_eq!(r.train, json!({}));
        assert_eq!(r.original_states(), InitSpace::Restrictive.sample_n(10, 0));
        assert_eq!(r.eval_states_list()[..5], InitSpace::Full.sample_n(1000, 0)[..5]);
        assert_eq!(r.random_extra_states(), InitSpace::Full.sample_n(20, 1));
    }

    #[test]
    fn bad_numbers_are_refused_naming_the_field() {
        let (f, m) = refused(json!({"protocol": "corrective", "originals": 0}));
        assert_eq!((f.as_str(), m.as_str()), ("originals", "0 is outside 1..=1000 (π0 trains on at least one demo)"));
        let (f, m) = refused(json!({"protocol": "corrective", "extras": 30, "eval_states": 20}));
        assert_eq!(f, "extras");
        assert!(m.starts_with("30 is more than eval_states (20)"), "{m}");
        // A random session's extras are not drawn from the evaluation states.
        assert!(SessionRequest::parse(br#"{"protocol": "random", "extras": 30, "eval_states": 20}"#).is_ok());
        let (f, m) = refused(json!({"protocol": "sideways"}));
        assert_eq!(f, "protocol");
        assert!(m.contains("unknown variant `sideways`"), "{m}");
        assert_eq!(refused(json!({"protocol": "random", "eval_states": 10_001})).0, "eval_states");
        assert_eq!(refused(json!({"protocol": "random", "seed": MAX_SESSION_SEED + 1})).0, "seed");
        assert_eq!(refused(json!({"protocol": "random", "train": [1]})).0, "train");
        assert_eq!(refused(json!({"protocol": "random", "orignals": 3})).0, "orignals");
        assert!(refused(json!({"protocol": "random", "orignals": 3})).1.contains("unknown field `orignals`"));
        assert_eq!(refused(json!({"protocol": "random", "extras": -1})).0, "extras");
        assert_eq!(refused(json!({})).1, "missing field `protocol`");
        let e = SessionRequest::parse(b"{}").unwrap_err().to_string();
        assert_eq!(e, "missing field `protocol`");
        let e = SessionRequest::parse(br#"{"protocol": "random", "originals": 0}"#).unwrap_err().to_string();
        assert!(e.starts_with("originals: 0 is outside"), "{e}");
        assert!(matches!(SessionRequest::parse(b"{"), Err(SessionRequestError::NotJson(_))));
    }

    #[test]
    fn stages_and_labels_have_one_spelling() {
        for s in [
            Stage::Originals,
            Stage::TrainingPi0,
            Stage::Ranking,
            Stage::Extras,
            Stage::TrainingFinal,
            Stage::Done,
            Stage::Failed,
            Stage::Cancelled,
        ] {
            assert_eq!(serde_json::to_value(s).unwrap(), s.as_str());
        }
        assert_eq!(SessionNext::label_of(SlotKind::Original, 2, 10), "original 3 of 10");
        let jobs = SessionJobs { pi0: Some(1), ..Default::default() };
        assert_eq!(
            serde_json::to_value(jobs).unwrap(),
            json!({"pi0": 1, "ranking": null, "final": null, "final_eval": null})
        );
    }
}
