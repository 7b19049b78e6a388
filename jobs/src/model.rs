//! The job model and its wire types: what a job is ([`Job`], its [`JobKind`], [`JobState`],
//! [`JobProgress`], its success [`Curve`]), a ranking job's configuration ([`RankConfig`],
//! [`EvalStates`]) and result ([`Ranking`], [`RankedState`], [`RankingSummary`]), the request and
//! answer bodies of the jobs API ([`JobRequest`],
//! [`ClaimRequest`], [`Claim`], [`ProgressReport`], [`LeaseReply`], [`LeaseRequest`],
//! [`FailRequest`]), the checkpoint document ([`JobCheckpoint`], refused as a
//! [`CheckpointError`]), and the checked parsing of request bodies ([`parse_body`],
//! [`parse_config`]). The same types go over HTTP (`docs/protocol.md`, "Training jobs") and into
//! every queue implementation.

use serde::{Deserialize, Serialize};
use serde_json::Value;
use sim::{InitSpace, InitState};
use train::TrainConfig;
use train::trainer::{BcSummary, Checkpoint, IterationRecord, TrainerState};

use crate::error::JobError;

/// The files a worker uploads before completing a training job, all required.
pub const RESULT_FILES: [&str; 4] = ["policy.json", "log.jsonl", "log.csv", "success.svg"];

/// The result file of a ranking job (a [`Ranking`]).
pub const RANKING_FILE: &str = "ranking.json";

/// The files a worker uploads before completing a ranking job.
pub const RANK_RESULT_FILES: [&str; 1] = [RANKING_FILE];

/// The policy file of a done training job, which a ranking job rolls out.
pub const POLICY_FILE: &str = "policy.json";

/// A job whose lease expires this many times (its workers died or lost the network) fails.
pub const MAX_LOST_LEASES: u32 = 3;

/// Shortest and longest lease a worker may ask for, seconds.
pub const LEASE_RANGE_S: (f64, f64) = (1.0, 86_400.0);

/// Format tag of [`JobCheckpoint`] documents.
pub const CHECKPOINT_FORMAT: &str = "dexrec-job-checkpoint-v1";

/// Where a job is in its life. `done`, `failed` and `cancelled` are final.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum JobState {
    /// Waiting for a worker.
    Queued,
    /// Claimed by a worker whose lease is (or was, if expired) current.
    Running,
    /// Finished; results stored.
    Done,
    /// The worker reported an error, or the lease expired too often.
    Failed,
    /// Cancelled by a user.
    Cancelled,
}

impl JobState {
    /// The name stored and sent.
    pub fn as_str(self) -> &'static str {
        match self {
            JobState::Queued => "queued",
            JobState::Running => "running",
            JobState::Done => "done",
            JobState::Failed => "failed",
            JobState::Cancelled => "cancelled",
        }
    }

    /// Parses a stored name.
    pub fn parse(s: &str) -> Option<JobState> {
        Some(match s {
            "queued" => JobState::Queued,
            "running" => JobState::Running,
            "done" => JobState::Done,
            "failed" => JobState::Failed,
            "cancelled" => JobState::Cancelled,
            _ => return None,
        })
    }

    /// Whether nothing more happens to the job.
    pub fn is_final(self) -> bool {
        matches!(self, JobState::Done | JobState::Failed | JobState::Cancelled)
    }
}

/// What a job does: train a policy, or rank a trained policy's failures.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum JobKind {
    /// Behaviour cloning and RL on demos ([`train::TrainConfig`]); results [`RESULT_FILES`].
    #[default]
    Train,
    /// Roll a done training job's policy out on evaluation states and rank its failures
    /// ([`RankConfig`]); result [`RANKING_FILE`].
    Rank,
}

impl JobKind {
    /// The name stored and sent.
    pub fn as_str(self) -> &'static str {
        match self {
            JobKind::Train => "train",
            JobKind::Rank => "rank",
        }
    }

    /// Parses a stored name.
    pub fn parse(s: &str) -> Option<JobKind> {
        Some(match s {
            "train" => JobKind::Train,
            "rank" => JobKind::Rank,
            _ => return None,
        })
    }

    /// Whether it is [`JobKind::Train`] (a request leaves the default kind out).
    pub fn is_train(&self) -> bool {
        *self == JobKind::Train
    }

    /// The files a job of this kind uploads before it completes, all required.
    pub fn result_files(self) -> &'static [&'static str] {
        match self {
            JobKind::Train => &RESULT_FILES,
            JobKind::Rank => &RANK_RESULT_FILES,
        }
    }
}

/// A fixed list of evaluation states: `space.sample_n(count, seed)`. State `i` is the same for
/// every `count > i` (the states are drawn one after the other from one seeded stream), so the
/// first N of a 1000-state list are the 20-state list of the same space and seed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EvalStates {
    /// Space the states are drawn from (`original`, `restrictive`, `full`).
    pub space: InitSpace,
    /// How many.
    pub count: usize,
    /// Seed of the draw.
    pub seed: u64,
}

impl EvalStates {
    /// The states, in order.
    pub fn states(&self) -> Vec<InitState> {
        self.space.sample_n(self.count, self.seed)
    }
}

/// What a ranking job ranks: the policy of a done training job, on fixed evaluation states.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RankConfig {
    /// The done training job whose `policy.json` is rolled out (mean action).
    pub policy_job: i64,
    /// The states it is rolled out from.
    pub eval: EvalStates,
    /// K: how many states the ranking lists (failures lowest return first, then the
    /// lowest-return successes when there are fewer failures); 0 evaluates only.
    pub worst: usize,
}

/// A done ranking job's figures, shown in the job without downloading [`RANKING_FILE`].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct RankingSummary {
    /// Episodes run (= the evaluation states).
    pub episodes: usize,
    /// Episodes that succeeded.
    pub successes: usize,
    /// successes / episodes: the policy's mean-action success on the states.
    pub success_rate: f64,
}

/// One state of a [`Ranking`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RankedState {
    /// 1-based place in the ranking.
    pub rank: usize,
    /// 0-based position of the state in the evaluation list ([`EvalStates::states`]).
    pub index: usize,
    /// The state.
    pub init: InitState,
    /// The episode's return (sum of rewards) from it.
    pub episode_return: f64,
    /// Whether the episode succeeded (only the fill-up entries do).
    pub success: bool,
}

/// `ranking.json`, a ranking job's result: the policy's figures on the evaluation states and the
/// states to correct, in order — the failed episodes lowest return first (ties: by index), at
/// most `worst`; when there are fewer failures than `worst`, the lowest-return successes after
/// them (`filled_with_successes` of them) until `worst` are listed or every state is.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Ranking {
    /// Episodes run.
    pub episodes: usize,
    /// Episodes that succeeded.
    pub successes: usize,
    /// successes / episodes.
    pub success_rate: f64,
    /// The ranked states.
    pub entries: Vec<RankedState>,
    /// How many of `entries` (the last ones) are successes filling up.
    pub filled_with_successes: usize,
}

impl Ranking {
    /// The ranking of a correction queue ([`train::correction_queue`]).
    pub fn of(queue: &train::CorrectionQueue) -> Ranking {
        Ranking {
            episodes: queue.episodes,
            successes: queue.successes,
            success_rate: queue.successes as f64 / queue.episodes.max(1) as f64,
            entries: queue
                .entries
                .iter()
                .enumerate()
                .map(|(i, e)| RankedState {
                    rank: i + 1,
                    index: e.index,
                    init: e.init.clone(),
                    episode_return: e.total_return,
                    success: e.success,
                })
                .collect(),
            filled_with_successes: queue.filled_with_successes,
        }
    }

    /// The figures shown in the job.
    pub fn summary(&self) -> RankingSummary {
        RankingSummary { episodes: self.episodes, successes: self.successes, success_rate: self.success_rate }
    }
}

/// What the worker of a running job is doing.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum JobPhase {
    /// Downloading and checking the demos.
    Demos,
    /// Behaviour cloning.
    Bc,
    /// RL (DAPG / NPG) iterations.
    Rl,
    /// Rolling a policy out on the evaluation states (a ranking job).
    Rank,
    /// Uploading the results.
    Upload,
}

/// A running job's progress (as the worker last reported it).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct JobProgress {
    /// Current phase; `null` until the worker reports one.
    pub phase: Option<JobPhase>,
    /// Behaviour-cloning epochs done.
    pub bc_epoch: Option<usize>,
    /// Behaviour-cloning epochs in all.
    pub bc_epochs: Option<usize>,
    /// RL iterations done (records received).
    pub iteration: usize,
    /// RL iterations configured.
    pub iterations: usize,
    /// The newest iteration record.
    pub last: Option<IterationRecord>,
    /// A ranking job's episodes done (`null` until its worker reports one, and for training).
    #[serde(default)]
    pub episodes_done: Option<usize>,
    /// A ranking job's episodes in all (`null` for training).
    #[serde(default)]
    pub episodes: Option<usize>,
}

/// One point of a job's success curve.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CurvePoint {
    /// 0-based RL iteration (the point is plotted at `iteration + 1` iterations done).
    pub iteration: usize,
    /// Success fraction of the iteration's sampled trajectories.
    pub sampled_success_rate: f64,
    /// Mean-action success fraction on the evaluation set, when evaluated this iteration.
    pub eval_success_rate: Option<f64>,
}

/// A job's success curve, for a live plot.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Curve {
    /// Mean-action success of the behaviour-cloned policy (plotted at 0 iterations).
    pub bc_eval_success_rate: Option<f64>,
    /// One point per RL iteration received, in order.
    pub points: Vec<CurvePoint>,
}

/// A job as the API shows it. The lease token is never shown.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Job {
    /// Job id.
    pub id: i64,
    /// Display name.
    pub name: String,
    /// Train or rank (`train` for every job stored before ranking jobs existed).
    #[serde(default)]
    pub kind: JobKind,
    /// A ranking job's configuration (`null` for training).
    #[serde(default)]
    pub rank: Option<RankConfig>,
    /// A done ranking job's figures (`null` otherwise); the states are in [`RANKING_FILE`].
    #[serde(default)]
    pub ranking: Option<RankingSummary>,
    /// When it was queued, µs since the Unix epoch.
    pub created_wall_us: i64,
    /// Store ids of the demos it trains from, in order (none for a ranking job).
    pub demos: Vec<i64>,
    /// The full training configuration (defaults filled in); for a ranking job, the one its
    /// policy was trained with (nothing is trained).
    pub config: TrainConfig,
    /// Where it is.
    pub state: JobState,
    /// Times it was claimed.
    pub attempts: u32,
    /// Times a worker's lease expired on it.
    pub lost_leases: u32,
    /// The worker of the current (or last) attempt.
    pub worker: Option<String>,
    /// The lease of the current attempt, seconds.
    pub lease_s: Option<f64>,
    /// When the current lease expires, µs since the Unix epoch (`null` unless running).
    pub lease_expires_wall_us: Option<i64>,
    /// When it was first claimed.
    pub started_wall_us: Option<i64>,
    /// When it reached a final state.
    pub finished_wall_us: Option<i64>,
    /// The worker's progress.
    pub progress: JobProgress,
    /// Behaviour cloning's summary (loss, evaluation), once done.
    pub bc: Option<BcSummary>,
    /// Success against iteration.
    pub curve: Curve,
    /// Why it failed (or was cancelled).
    pub error: Option<String>,
    /// Result files, downloadable from `/api/jobs/{id}/files/{name}` once done.
    pub files: Vec<String>,
    /// RL iterations in the newest uploaded checkpoint.
    pub checkpoint_iterations: Option<usize>,
    /// Iterations the current attempt resumed from (`null`: it started from scratch).
    pub resumed_from: Option<usize>,
    /// `worker (attempt n)` of the completion.
    pub completed_by: Option<String>,
    /// Completions accepted (0 or 1).
    pub completions: u32,
}

impl Job {
    /// A training job just queued: nothing claimed, run or stored yet.
    pub fn queued(id: i64, name: String, demos: Vec<i64>, config: train::TrainConfig, now_us: i64) -> Job {
        Job {
            id,
            name,
            kind: JobKind::Train,
            rank: None,
            ranking: None,
            created_wall_us: now_us,
            demos,
            progress: JobProgress { iterations: config.iterations, ..Default::default() },
            config,
            state: JobState::Queued,
            attempts: 0,
            lost_leases: 0,
            worker: None,
            lease_s: None,
            lease_expires_wall_us: None,
            started_wall_us: None,
            finished_wall_us: None,
            bc: None,
            curve: Curve::default(),
            error: None,
            files: vec![],
            checkpoint_iterations: None,
            resumed_from: None,
            completed_by: None,
            completions: 0,
        }
    }

    /// A ranking job just queued; `config` is the policy's training configuration.
    pub fn queued_rank(id: i64, name: String, rank: RankConfig, config: train::TrainConfig, now_us: i64) -> Job {
        let mut job = Job::queued(id, name, vec![], config, now_us);
        job.kind = JobKind::Rank;
        job.rank = Some(rank);
        job.progress = JobProgress::of_rank(&rank);
        job
    }
}

impl JobProgress {
    /// A ranking job's progress before its worker reports: no RL iterations, `eval.count`
    /// episodes to run.
    pub fn of_rank(rank: &RankConfig) -> JobProgress {
        JobProgress { episodes: Some(rank.eval.count), ..Default::default() }
    }
}

/// `POST /api/jobs` body.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct JobRequest {
    /// Store ids of the demos (training; must be empty for a ranking job).
    #[serde(default)]
    pub demos: Vec<i64>,
    /// A partial `train::TrainConfig` (absent fields take their defaults); a ranking job takes
    /// none (absent or `null`).
    #[serde(default)]
    pub config: Value,
    /// Display name (default: derived from the algorithm and demos, or the ranking).
    #[serde(default)]
    pub name: Option<String>,
    /// `train` (the default; left out when sent) or `rank`.
    #[serde(default, skip_serializing_if = "JobKind::is_train")]
    pub kind: JobKind,
    /// What a ranking job ranks; required for `rank`, refused for `train` (left out when absent).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub rank: Option<RankConfig>,
}

impl JobRequest {
    /// A training job of `demos` with a partial `config`.
    pub fn train(demos: Vec<i64>, config: Value) -> JobRequest {
        JobRequest { demos, config, ..Default::default() }
    }

    /// A ranking job.
    pub fn rank(rank: RankConfig) -> JobRequest {
        JobRequest { kind: JobKind::Rank, rank: Some(rank), ..Default::default() }
    }
}

/// `POST /api/jobs/claim` body.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ClaimRequest {
    /// The worker's name (shown in the job).
    pub worker: String,
    /// Lease length; the worker must report within it to keep the job.
    pub lease_s: f64,
}

/// `POST /api/jobs/claim` answer: the job and its lease.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Claim {
    /// The job (state `running`).
    pub job: Job,
    /// The lease token every later call for this job carries.
    pub lease: String,
    /// Attempt number (= `job.attempts`).
    pub attempt: u32,
    /// When the lease expires unless extended.
    pub lease_expires_wall_us: i64,
    /// Iterations of the checkpoint to resume from (`GET /api/jobs/{id}/checkpoint`), if any.
    pub resume_from: Option<usize>,
}

/// `POST /api/jobs/{id}/progress` body: a heartbeat, with whatever is new.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ProgressReport {
    /// The lease token.
    pub lease: String,
    /// Current phase.
    #[serde(default)]
    pub phase: Option<JobPhase>,
    /// Behaviour-cloning epochs done.
    #[serde(default)]
    pub bc_epoch: Option<usize>,
    /// Behaviour-cloning epochs in all.
    #[serde(default)]
    pub bc_epochs: Option<usize>,
    /// Behaviour cloning's summary, once.
    #[serde(default)]
    pub bc: Option<BcSummary>,
    /// Iteration records not sent before (a record sent again replaces the stored one).
    #[serde(default)]
    pub records: Vec<IterationRecord>,
    /// A ranking job's episodes done (left out when absent, so a training worker's reports are
    /// what they were before ranking jobs).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub episodes_done: Option<usize>,
}

impl ProgressReport {
    /// Whether it carries anything beyond the heartbeat.
    pub fn has_news(&self) -> bool {
        self.phase.is_some()
            || self.bc_epoch.is_some()
            || self.bc.is_some()
            || !self.records.is_empty()
            || self.episodes_done.is_some()
    }

    /// Folds a newer report into this one (records appended, newer values win).
    pub fn absorb(&mut self, newer: ProgressReport) {
        self.phase = newer.phase.or(self.phase);
        self.bc_epoch = newer.bc_epoch.or(self.bc_epoch);
        self.bc_epochs = newer.bc_epochs.or(self.bc_epochs);
        self.bc = newer.bc.or(self.bc.take());
        self.records.extend(newer.records);
        self.episodes_done = newer.episodes_done.or(self.episodes_done);
    }
}

/// Answer to a progress report.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LeaseReply {
    /// Always `running` (any other state is a 409).
    pub state: JobState,
    /// The extended expiry.
    pub lease_expires_wall_us: i64,
}

/// Body of `complete` and `release`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LeaseRequest {
    /// The lease token.
    pub lease: String,
}

/// Body of `fail`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FailRequest {
    /// The lease token.
    pub lease: String,
    /// What went wrong (kept as the job's `error`).
    pub error: String,
}

/// Why a document is not a usable [`JobCheckpoint`].
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum CheckpointError {
    /// Not the JSON of a checkpoint.
    #[error("not a job checkpoint: {0}")]
    NotACheckpoint(#[source] serde_json::Error),
    /// A checkpoint of another format.
    #[error("field `format` is `{found}`; expected `{CHECKPOINT_FORMAT}`")]
    Format {
        /// The format it names.
        found: String,
    },
    /// The policy does not form a usable network (the error names the field).
    #[error("policy: {0}")]
    Policy(sim::PolicyError),
    /// The trainer state disagrees with itself.
    #[error("state: the log holds {logged} iterations but completed_iterations is {completed}")]
    Log {
        /// Iterations in the log.
        logged: usize,
        /// `completed_iterations`.
        completed: usize,
    },
}

/// A checkpoint as uploaded to `PUT /api/jobs/{id}/checkpoint`: the policy file and the
/// trainer state, enough for `train::resume`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct JobCheckpoint {
    /// [`CHECKPOINT_FORMAT`].
    pub format: String,
    /// The policy (`dapg-gaussian-mlp-v1`).
    pub policy: sim::policy::PolicyFile,
    /// Baseline, log, configuration.
    pub state: TrainerState,
}

impl JobCheckpoint {
    /// The document of a trainer checkpoint.
    pub fn of(c: &Checkpoint) -> JobCheckpoint {
        JobCheckpoint { format: CHECKPOINT_FORMAT.into(), policy: c.policy.to_file(), state: c.state.clone() }
    }

    /// Parses and checks a document.
    pub fn parse(bytes: &[u8]) -> Result<Checkpoint, CheckpointError> {
        let doc: JobCheckpoint = serde_json::from_slice(bytes).map_err(CheckpointError::NotACheckpoint)?;
        if doc.format != CHECKPOINT_FORMAT {
            return Err(CheckpointError::Format { found: doc.format });
        }
        let policy = sim::GaussianMlpPolicy::from_file(doc.policy).map_err(CheckpointError::Policy)?;
        if doc.state.log.len() != doc.state.completed_iterations {
            return Err(CheckpointError::Log {
                logged: doc.state.log.len(),
                completed: doc.state.completed_iterations,
            });
        }
        Ok(Checkpoint { policy, state: doc.state })
    }
}

/// Parses a JSON request body; the error names the path of the field at fault
/// (`config.bc.epochs`) and, for a number JSON cannot hold (`NaN`, `Infinity`), says so.
pub fn parse_body<T: serde::de::DeserializeOwned>(body: &[u8], what: &str) -> Result<T, JobError> {
    let mut de = serde_json::Deserializer::from_slice(body);
    let parsed = serde_path_to_error::deserialize::<_, T>(&mut de);
    let (path, e) = match parsed {
        // Nothing but white space may follow the value.
        Ok(value) => match de.end() {
            Ok(()) => return Ok(value),
            Err(e) => (String::new(), e),
        },
        Err(e) => (at_path(e.path()), e.into_inner()),
    };
    let hint = match non_json_number(body, &e) {
        Some(token) => format!(" (found `{token}`: JSON has no NaN or Infinity: send a finite number)"),
        None => String::new(),
    };
    Err(JobError::BadRequest(format!("{what}: {path}{e}{hint}")))
}

/// `config.bc.epochs: ` for an error inside the body's value, nothing for one at its root.
fn at_path(path: &serde_path_to_error::Path) -> String {
    if path.iter().next().is_none() { String::new() } else { format!("{path}: ") }
}

/// The token a syntax error stopped at when it is one of the numbers JavaScript and Python
/// write but JSON has no literal for (`NaN`, `Infinity`, `-Infinity`).
fn non_json_number<'a>(body: &'a [u8], e: &serde_json::Error) -> Option<&'a str> {
    if e.classify() != serde_json::error::Category::Syntax || e.line() == 0 {
        return None;
    }
    // serde_json counts lines from 1 and columns from 1 up to the byte it stopped at.
    let line_start: usize = body.split(|b| *b == b'\n').take(e.line() - 1).map(|l| l.len() + 1).sum();
    let at = line_start + e.column().saturating_sub(1);
    let start = body[..at.min(body.len())]
        .iter()
        .rposition(|b| !(b.is_ascii_alphanumeric() || *b == b'-' || *b == b'+'))
        .map_or(0, |i| i + 1);
    let len = body[start..].iter().take_while(|b| b.is_ascii_alphanumeric() || **b == b'-' || **b == b'+').count();
    let token = std::str::from_utf8(&body[start..start + len]).ok()?;
    ["NaN", "Infinity", "-Infinity", "+Infinity", "-NaN"].contains(&token).then_some(token)
}

/// Whether `path` names a field of [`TrainConfig`]: the default configuration serialises every
/// field (none is skipped), so a key it lacks is one the type does not have. A path into a list
/// is a field's value.
fn is_config_field(path: &serde_path_to_error::Path) -> bool {
    let defaults = serde_json::to_value(TrainConfig::default()).unwrap_or_default();
    let mut at = &defaults;
    for segment in path.iter() {
        match segment {
            serde_path_to_error::Segment::Map { key } => match at.get(key) {
                Some(inner) => at = inner,
                None => return false,
            },
            _ => return true,
        }
    }
    true
}

/// Reads a partial `TrainConfig`; errors name the field (`config.bc.epochs`) and what to do.
pub fn parse_config(value: &Value) -> Result<TrainConfig, JobError> {
    let empty = Value::Object(Default::default());
    let value = match value {
        Value::Null => &empty,
        Value::Object(_) => value,
        other => {
            return Err(JobError::BadRequest(format!(
                "config: expected a JSON object (a partial train::TrainConfig such as {{\"iterations\": 10}}), \
                 got {other}"
            )));
        }
    };
    serde_path_to_error::deserialize::<_, TrainConfig>(value).map_err(|e| {
        let fix = if is_config_field(e.path()) {
            "fix that value (see train::TrainConfig for each field's type)"
        } else {
            "remove or rename that field"
        };
        let at = e.path().iter().fold("config".to_string(), |at, segment| match segment {
            serde_path_to_error::Segment::Seq { index } => format!("{at}[{index}]"),
            other => format!("{at}.{other}"),
        });
        JobError::BadRequest(format!("{at}: {}; {fix}", e.inner()))
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn config_errors_name_the_nested_field() {
        let e = parse_config(&serde_json::json!({"iterations": 3, "bc": {"epochs": 2, "epoch": 1}})).unwrap_err();
        assert!(e.to_string().starts_with("config.bc.epoch: unknown field `epoch`"), "{e}");
        let e = parse_config(&serde_json::json!({"eval": {"episodes": "two"}})).unwrap_err();
        assert!(e.to_string().starts_with("config.eval.episodes: invalid type"), "{e}");
        assert_eq!(e.status(), 400);
        let c = parse_config(&serde_json::json!({"bc": {"epochs": 7}})).unwrap();
        assert_eq!((c.bc.epochs, c.bc.batch_size, c.iterations), (7, 32, TrainConfig::default().iterations));
        assert_eq!(parse_config(&Value::Null).unwrap(), TrainConfig::default());
        assert!(parse_config(&serde_json::json!([1])).unwrap_err().to_string().contains("JSON object"));
    }

    #[test]
    fn a_config_error_in_a_list_or_an_enum_asks_to_fix_the_value() {
        let e = parse_config(&serde_json::json!({"policy": {"hidden": [32, 32, "x"]}})).unwrap_err().to_string();
        assert!(e.starts_with("config.policy.hidden[2]: invalid type: string \"x\""), "{e}");
        assert!(e.ends_with("fix that value (see train::TrainConfig for each field's type)"), "{e}");
        let e = parse_config(&serde_json::json!({"algorithm": "ppo"})).unwrap_err().to_string();
        assert!(e.starts_with("config.algorithm: unknown variant `ppo`") && e.contains("fix that value"), "{e}");
        let e = parse_config(&serde_json::json!({"eval": {"every": 1, "sed": 3}})).unwrap_err().to_string();
        assert!(
            e.starts_with("config.eval.sed: unknown field `sed`") && e.ends_with("remove or rename that field"),
            "{e}"
        );
    }

    #[test]
    fn body_errors_name_the_path_and_numbers_json_cannot_hold() {
        let e = parse_body::<ClaimRequest>(br#"{"worker": "w", "lease_s": "ten"}"#, "claim request").unwrap_err();
        assert_eq!(e.status(), 400);
        let e = e.to_string();
        assert!(e.starts_with("claim request: lease_s: invalid type: string \"ten\", expected f64"), "{e}");
        let body = "{\"demos\": [1],\n \"config\": {\"lam_0\": NaN}}";
        let e = parse_body::<JobRequest>(body.as_bytes(), "job request").unwrap_err().to_string();
        assert_eq!(
            e,
            "job request: config.lam_0: expected value at line 2 column 22 \
             (found `NaN`: JSON has no NaN or Infinity: send a finite number)"
        );
        let e = parse_body::<ClaimRequest>(br#"{"worker": "w", "lease_s": -Infinity}"#, "claim").unwrap_err();
        assert!(e.to_string().contains("lease_s: ") && e.to_string().contains("found `-Infinity`"), "{e}");
        // A name that happens to be NaN is data, not a number JSON lacks.
        let r: JobRequest = parse_body(br#"{"demos": [], "name": "NaN"}"#, "job request").unwrap();
        assert_eq!(r.name.as_deref(), Some("NaN"));
        let e = parse_body::<JobRequest>(br#"{"demos": [], "name": 3}"#, "job request").unwrap_err().to_string();
        assert!(e.starts_with("job request: name: invalid type: integer `3`") && !e.contains("NaN"), "{e}");
        let e = parse_body::<LeaseRequest>(br#"{"lease": "a"} x"#, "release request").unwrap_err().to_string();
        assert!(e.starts_with("release request: trailing characters at line 1 column 16"), "{e}");
        let e = parse_body::<LeaseRequest>(b"please release", "release request").unwrap_err().to_string();
        assert!(e.starts_with("release request: expected value at line 1 column 1"), "{e}");
    }

    #[test]
    fn a_checkpoint_is_refused_by_kind() {
        assert!(matches!(JobCheckpoint::parse(b"[]"), Err(CheckpointError::NotACheckpoint(_))));
        let e = JobCheckpoint::parse(b"{").unwrap_err();
        assert!(e.to_string().starts_with("not a job checkpoint: "), "{e}");
    }

    #[test]
    fn a_report_put_back_keeps_its_records_before_newer_ones() {
        let rec = |i: usize| IterationRecord { iteration: i, ..Default::default() };
        let mut old = ProgressReport { phase: Some(JobPhase::Bc), records: vec![rec(0)], ..Default::default() };
        old.absorb(ProgressReport { phase: Some(JobPhase::Rl), records: vec![rec(1)], ..Default::default() });
        assert_eq!(old.phase, Some(JobPhase::Rl));
        assert_eq!(old.records.iter().map(|r| r.iteration).collect::<Vec<_>>(), vec![0, 1]);
        assert!(old.has_news());
        assert!(!ProgressReport::default().has_news());
    }

    #[test]
    fn a_job_stored_before_ranking_jobs_loads_as_a_training_job() {
        let job = Job::queued(3, "old".into(), vec![1], TrainConfig::default(), 5);
        let mut stored = serde_json::to_value(&job).unwrap();
        for field in ["kind", "rank", "ranking"] {
            stored.as_object_mut().unwrap().remove(field);
        }
        stored["progress"].as_object_mut().unwrap().remove("episodes_done");
        stored["progress"].as_object_mut().unwrap().remove("episodes");
        let loaded: Job = serde_json::from_value(stored).unwrap();
        assert_eq!(loaded, job);
        assert_eq!((loaded.kind, loaded.rank, loaded.ranking), (JobKind::Train, None, None));
        assert_eq!(serde_json::to_value(JobKind::Rank).unwrap(), "rank");
        assert_eq!(JobKind::parse("rank"), Some(JobKind::Rank));
        assert_eq!(JobKind::Rank.result_files(), ["ranking.json"]);
        assert_eq!(JobKind::Train.result_files(), RESULT_FILES);
    }

    #[test]
    fn a_rank_request_parses_and_its_states_are_a_prefix_of_any_longer_list() {
        let body = br#"{"kind": "rank", "rank": {"policy_job": 4, "eval": {"space": "full", "count": 20, "seed": 0}, "worst": 5}}"#;
        let r: JobRequest = parse_body(body, "job request").unwrap();
        let rank =
            RankConfig { policy_job: 4, eval: EvalStates { space: InitSpace::Full, count: 20, seed: 0 }, worst: 5 };
        assert_eq!(r, JobRequest::rank(rank));
        assert!(r.demos.is_empty() && r.config.is_null());
        let twenty = rank.eval.states();
        let thousand = EvalStates { count: 1000, ..rank.eval }.states();
        assert_eq!(twenty.len(), 20);
        assert_eq!(twenty[..], thousand[..20]);
        let job = Job::queued_rank(9, "r".into(), rank, TrainConfig::default(), 0);
        assert_eq!((job.kind, job.progress.iterations, job.progress.episodes), (JobKind::Rank, 0, Some(20)));
        let e = parse_body::<JobRequest>(br#"{"kind": "score"}"#, "job request").unwrap_err().to_string();
        assert!(e.starts_with("job request: kind: unknown variant `score`"), "{e}");
        let e = parse_body::<JobRequest>(br#"{"kind": "rank", "rank": {"policy_job": 1, "worst": 2}}"#, "job request")
            .unwrap_err()
            .to_string();
        assert!(e.starts_with("job request: rank: missing field `eval`"), "{e}");
    }

    #[test]
    fn states_round_trip_and_final_ones_are_final() {
        for s in [JobState::Queued, JobState::Running, JobState::Done, JobState::Failed, JobState::Cancelled] {
            assert_eq!(JobState::parse(s.as_str()), Some(s));
            assert_eq!(serde_json::to_value(s).unwrap(), s.as_str());
        }
        assert!(JobState::Done.is_final() && !JobState::Running.is_final());
    }
}
