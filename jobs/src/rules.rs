//! What every queue checks, whatever keeps its jobs: a job request (config, demos, name; a
//! ranking job's configuration and its policy job), a claim request, a checkpoint, an uploaded
//! result, and a complete set of results of either kind. Every
//! [`crate::JobQueue`] backend calls these, so a request one backend refuses, any other refuses
//! with the same words.

use std::path::Path;

use train::{Algorithm, TrainConfig};

use crate::error::JobError;
use crate::model::{
    ClaimRequest, Job, JobCheckpoint, JobKind, JobRequest, JobState, LEASE_RANGE_S, POLICY_FILE, RANKING_FILE,
    RankConfig, Ranking, RankingSummary, parse_config,
};
use crate::queue::{DemoCatalog, DemoProblem};

/// A job request that passed every check.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct CheckedRequest {
    /// The full configuration (a ranking job's: its policy's).
    pub config: TrainConfig,
    /// The display name (given or derived).
    pub name: String,
    /// The demos, in order, each listed once (none for a ranking job).
    pub demos: Vec<i64>,
    /// A ranking job's configuration (`None`: a training job).
    pub rank: Option<RankConfig>,
}

impl CheckedRequest {
    /// The job it queues as `id`.
    pub fn into_job(self, id: i64, now_us: i64) -> Job {
        match self.rank {
            Some(rank) => Job::queued_rank(id, self.name, rank, self.config, now_us),
            None => Job::queued(id, self.name, self.demos, self.config, now_us),
        }
    }
}

/// Checks a `POST /api/jobs` request: for training, the config and its values, the demos (each
/// once, each trainable); for ranking, the rank configuration and its policy job (`job` looks a
/// job up); the name.
pub(crate) fn check_request(
    req: JobRequest,
    catalog: &dyn DemoCatalog,
    job: &dyn Fn(i64) -> Result<Job, JobError>,
) -> Result<CheckedRequest, JobError> {
    match (req.kind, req.rank) {
        (JobKind::Rank, Some(rank)) => return check_rank_request(rank, req.demos, &req.config, req.name, job),
        (JobKind::Rank, None) => {
            return Err(JobError::Invalid(
                "rank: a `rank` job needs its configuration: \"rank\": {\"policy_job\": <id of a done training \
                 job>, \"eval\": {\"space\": \"full\", \"count\": 1000, \"seed\": 0}, \"worst\": <K>}"
                    .into(),
            ));
        }
        (JobKind::Train, Some(_)) => {
            return Err(JobError::Invalid(
                "rank: only a ranking job takes `rank`; set \"kind\": \"rank\", or leave `rank` out to train".into(),
            ));
        }
        (JobKind::Train, None) => {}
    }
    let config = parse_config(&req.config)?;
    config.validate().map_err(|e| JobError::Invalid(format!("{e}; change that field in `config`")))?;
    crate::bounds::check_config(&config)?;
    if config.algorithm.uses_bc() && req.demos.is_empty() {
        return Err(JobError::Invalid(format!(
            "demos: the `{}` algorithm starts with behaviour cloning and needs at least one demo; list store ids \
             from GET /api/demos in `demos`, or set config.algorithm to \"npg\"",
            config.algorithm.name()
        )));
    }
    for (i, id) in req.demos.iter().enumerate() {
        if let Some(j) = req.demos[..i].iter().position(|d| d == id) {
            return Err(JobError::Invalid(format!("demos[{i}]: demo {id} is already listed at demos[{j}]")));
        }
    }
    for (i, &id) in req.demos.iter().enumerate() {
        check_demo(catalog, i, id)?;
    }
    let name = check_name(req.name.as_deref(), || default_name(&config, req.demos.len()))?;
    Ok(CheckedRequest { config, name, demos: req.demos, rank: None })
}

/// The given name, trimmed, or `default` when none is given.
fn check_name(given: Option<&str>, default: impl FnOnce() -> String) -> Result<String, JobError> {
    match given.map(str::trim) {
        Some("") | None => Ok(default()),
        Some(n) if n.chars().count() > 200 => Err(JobError::BadRequest("name: longer than 200 characters".into())),
        Some(n) => Ok(n.to_string()),
    }
}

/// Checks a ranking job's request: no demos, no training config, the bounds of its states and
/// K, and its policy job — a done training job with a policy.
fn check_rank_request(
    rank: RankConfig,
    demos: Vec<i64>,
    config: &serde_json::Value,
    name: Option<String>,
    job: &dyn Fn(i64) -> Result<Job, JobError>,
) -> Result<CheckedRequest, JobError> {
    if !demos.is_empty() {
        return Err(JobError::Invalid(
            "demos: a ranking job trains nothing and takes no demos; leave `demos` out (its policy comes from \
             rank.policy_job)"
                .into(),
        ));
    }
    if !(config.is_null() || config.as_object().is_some_and(|o| o.is_empty())) {
        return Err(JobError::Invalid(
            "config: a ranking job trains nothing and takes no training configuration; leave `config` out (the \
             policy's is its policy job's)"
                .into(),
        ));
    }
    crate::bounds::check_rank(&rank)?;
    let policy = check_policy_job(rank.policy_job, job)?;
    let name = check_name(name.as_deref(), || {
        format!(
            "rank · policy of job {} · {} {} states · {} worst",
            rank.policy_job, rank.eval.count, rank.eval.space, rank.worst
        )
    })?;
    Ok(CheckedRequest { config: policy.config, name, demos, rank: Some(rank) })
}

/// The job a ranking job takes its policy from: it exists, trains, is done, and has a policy.
fn check_policy_job(id: i64, job: &dyn Fn(i64) -> Result<Job, JobError>) -> Result<Job, JobError> {
    let policy = match job(id) {
        Ok(j) => j,
        Err(JobError::NotFound(_)) => {
            return Err(JobError::Invalid(format!(
                "rank.policy_job: there is no job {id}; give the id of a done training job (GET /api/jobs lists them)"
            )));
        }
        Err(e) => return Err(e),
    };
    if policy.kind != JobKind::Train {
        return Err(JobError::Invalid(format!(
            "rank.policy_job: job {id} is a {} job and has no policy; give the id of a done training job",
            policy.kind.as_str()
        )));
    }
    match policy.state {
        JobState::Done => {}
        JobState::Queued | JobState::Running => {
            return Err(JobError::Conflict(format!(
                "rank.policy_job: job {id} is {}; queue the ranking when it is done",
                policy.state.as_str()
            )));
        }
        JobState::Failed | JobState::Cancelled => {
            return Err(JobError::Invalid(format!(
                "rank.policy_job: job {id} is {} and has no policy; give the id of a done training job (or retry \
                 that one)",
                policy.state.as_str()
            )));
        }
    }
    if !policy.files.iter().any(|f| f == POLICY_FILE) {
        return Err(JobError::Invalid(format!(
            "rank.policy_job: job {id} is done but has no `{POLICY_FILE}`; give the id of a done training job"
        )));
    }
    Ok(policy)
}

/// The demo exists, its file matches its checksum, and it loads as training input.
fn check_demo(catalog: &dyn DemoCatalog, i: usize, id: i64) -> Result<(), JobError> {
    match catalog.check_trainable(id) {
        Ok(()) => Ok(()),
        Err(DemoProblem::Missing) => Err(JobError::NotFound(format!(
            "demos[{i}]: there is no demo {id} (GET /api/demos lists the stored demos)"
        ))),
        Err(DemoProblem::Damaged(e)) => {
            Err(JobError::Invalid(format!("demos[{i}]: demo {id} is damaged: {e}; leave it out")))
        }
        Err(DemoProblem::Untrainable(e)) => {
            Err(JobError::Invalid(format!("demos[{i}]: demo {id} cannot be trained from: {e}; leave it out")))
        }
        Err(DemoProblem::Excluded) => Err(JobError::Invalid(format!(
            "demos[{i}]: demo {id} is excluded from training (tagged `{}`); leave it out, or remove the tag \
             (PATCH /api/demos/{id})",
            protocol::SystemTag::Excluded
        ))),
        Err(DemoProblem::Unavailable(e)) => Err(JobError::Internal(format!("demo store: {e}"))),
    }
}

fn default_name(config: &TrainConfig, demos: usize) -> String {
    let what = match config.algorithm {
        Algorithm::Npg => "npg".to_string(),
        a if config.iterations == 0 => format!("bc ({})", a.name()),
        a => a.name().to_string(),
    };
    let plural = |n: usize, one: &str, many: &str| format!("{n} {}", if n == 1 { one } else { many });
    format!(
        "{what} · {} · {} · {} space",
        plural(demos, "demo", "demos"),
        plural(config.iterations, "iteration", "iterations"),
        config.space
    )
}

/// Checks a claim request; returns the worker's name, trimmed.
pub(crate) fn check_claim(req: &ClaimRequest) -> Result<&str, JobError> {
    let worker = req.worker.trim();
    if worker.is_empty() || worker.chars().count() > 100 {
        return Err(JobError::BadRequest("worker: give a name of 1 to 100 characters".into()));
    }
    let (lo, hi) = LEASE_RANGE_S;
    if !(req.lease_s.is_finite() && (lo..=hi).contains(&req.lease_s)) {
        return Err(JobError::BadRequest(format!("lease_s: {} is not within [{lo}, {hi}] seconds", req.lease_s)));
    }
    Ok(worker)
}

/// Checks an uploaded checkpoint against its job; returns the RL iterations it holds.
pub(crate) fn check_checkpoint(job: &Job, bytes: &[u8]) -> Result<usize, JobError> {
    let ck = JobCheckpoint::parse(bytes).map_err(|e| JobError::Invalid(format!("checkpoint: {e}")))?;
    let differences = job.config.resume_differences(&ck.state.config);
    if !differences.is_empty() {
        let named: Vec<String> =
            differences.iter().map(|d| format!("{}: checkpoint {}, job {}", d.field, d.checkpoint, d.now)).collect();
        return Err(JobError::Invalid(format!(
            "checkpoint: it was trained with other hyperparameters than this job's config: {}",
            named.join("; ")
        )));
    }
    Ok(ck.state.completed_iterations)
}

/// Checks the name of an uploaded result of a job of `kind`.
pub(crate) fn check_result_name(kind: JobKind, name: &str) -> Result<(), JobError> {
    let files = kind.result_files();
    if files.contains(&name) {
        Ok(())
    } else {
        Err(JobError::BadRequest(format!(
            "`{name}` is not a result file of a {} job; upload {}",
            kind.as_str(),
            files.join(", ")
        )))
    }
}

/// The uploaded results of `job` are all there (`read` gives each one's bytes) and usable: a
/// training job's policy loads and its log has every iteration; a ranking job's ranking is a
/// [`Ranking`] of its states and K. Returns the ranking's summary for a ranking job.
pub(crate) fn check_results(
    job: &Job,
    read: impl Fn(&str) -> Result<Option<Vec<u8>>, JobError>,
) -> Result<Option<RankingSummary>, JobError> {
    match (job.kind, &job.rank) {
        (JobKind::Train, _) => check_train_results(read, job.config.iterations).map(|()| None),
        (JobKind::Rank, Some(rank)) => check_ranking(read, rank).map(Some),
        (JobKind::Rank, None) => {
            Err(JobError::Internal(format!("job {} is a ranking job without its rank configuration", job.id)))
        }
    }
}

/// A ranking job's `ranking.json` is there and ranks its states as [`train::correction_queue`]
/// does: every state run, min(K, states) entries ranked 1, 2, …, failures before the successes
/// that fill up, each failure group and fill group by return ascending.
fn check_ranking(
    read: impl Fn(&str) -> Result<Option<Vec<u8>>, JobError>,
    rank: &RankConfig,
) -> Result<RankingSummary, JobError> {
    let Some(bytes) = read(RANKING_FILE)? else {
        return Err(JobError::Invalid(format!(
            "result `{RANKING_FILE}` was not uploaded: PUT /api/jobs/{{id}}/files/{RANKING_FILE}?lease=... before \
             completing"
        )));
    };
    let bad = |why: String| JobError::Invalid(format!("result {RANKING_FILE}: {why}"));
    let r: Ranking = serde_json::from_slice(&bytes).map_err(|e| bad(e.to_string()))?;
    let count = rank.eval.count;
    if r.episodes != count {
        return Err(bad(format!("{} episodes; the job ranks {count} states", r.episodes)));
    }
    if r.successes > r.episodes || (r.success_rate - r.successes as f64 / count.max(1) as f64).abs() > 1e-12 {
        return Err(bad(format!("{} successes of {} episodes at rate {}", r.successes, r.episodes, r.success_rate)));
    }
    let want = rank.worst.min(count);
    if r.entries.len() != want {
        return Err(bad(format!("{} entries; the job asks for {want}", r.entries.len())));
    }
    let filled = r.entries.iter().filter(|e| e.success).count();
    let failures_listed = want - filled;
    if filled != r.filled_with_successes
        || (filled > 0 && failures_listed != count - r.successes)
        || r.entries[..failures_listed].iter().any(|e| e.success)
    {
        return Err(bad(format!(
            "filled_with_successes is {} but {filled} entries are successes, or they are not after the failures",
            r.filled_with_successes
        )));
    }
    for (i, e) in r.entries.iter().enumerate() {
        if e.rank != i + 1 || e.index >= count || !e.episode_return.is_finite() {
            return Err(bad(format!("entries[{i}]: rank {}, index {}, return {}", e.rank, e.index, e.episode_return)));
        }
        if i > 0 && r.entries[i - 1].success == e.success && r.entries[i - 1].episode_return > e.episode_return {
            return Err(bad(format!("entries[{i}]: not ordered by return ascending")));
        }
    }
    Ok(r.summary())
}

/// A training job's results: every file, a loadable policy, a log of every iteration.
fn check_train_results(
    read: impl Fn(&str) -> Result<Option<Vec<u8>>, JobError>,
    iterations: usize,
) -> Result<(), JobError> {
    let mut files = Vec::new();
    for name in JobKind::Train.result_files() {
        let Some(bytes) = read(name)? else {
            return Err(JobError::Invalid(format!(
                "result `{name}` was not uploaded: PUT /api/jobs/{{id}}/files/{name}?lease=... before completing"
            )));
        };
        files.push(bytes);
    }
    let text = |i: usize| String::from_utf8_lossy(&files[i]).into_owned();
    sim::GaussianMlpPolicy::from_json(&text(0)).map_err(|e| JobError::Invalid(format!("result policy.json: {e}")))?;
    let lines = text(1).lines().filter(|l| !l.trim().is_empty()).count();
    if lines != iterations {
        return Err(JobError::Invalid(format!(
            "result log.jsonl has {lines} iterations; the job's config asks for {iterations}"
        )));
    }
    Ok(())
}

/// Refuses a result download of a job that is not done or has no such file.
pub(crate) fn check_result_available(job: &Job, name: &str) -> Result<(), JobError> {
    let id = job.id;
    if job.state != JobState::Done {
        return Err(JobError::NotFound(format!(
            "job {id} has no results: it is {} (results appear when it is done)",
            job.state.as_str()
        )));
    }
    if !job.files.iter().any(|f| f == name) {
        return Err(JobError::NotFound(format!("job {id} has no file `{name}`; it has {}", job.files.join(", "))));
    }
    Ok(())
}

/// Refuses a call under `token` unless the job is running under exactly that lease.
pub(crate) fn check_lease(
    id: i64,
    state: JobState,
    attempts: u32,
    worker: &str,
    current: Option<&str>,
    token: &str,
) -> Result<(), JobError> {
    if state != JobState::Running {
        return Err(JobError::Conflict(format!(
            "job {id} is {}: this lease is no longer valid; stop working on it",
            state.as_str()
        )));
    }
    if current != Some(token) {
        return Err(JobError::Conflict(format!(
            "job {id} was claimed again (attempt {attempts}, worker `{worker}`): this lease is stale; stop working \
             on it"
        )));
    }
    Ok(())
}

/// Why a job whose lease expired `lost` times (more than [`crate::MAX_LOST_LEASES`]) fails.
pub(crate) fn lost_leases_error(lost: u32, last_worker: &str) -> String {
    format!("the lease expired {lost} times (last worker `{last_worker}`): its workers died or lost the network")
}

/// Why a cancelled job stopped.
pub(crate) const CANCELLED: &str = "cancelled by a user";

/// Refuses to cancel a job that already ended.
pub(crate) fn check_cancellable(id: i64, state: JobState) -> Result<(), JobError> {
    if state.is_final() {
        return Err(JobError::Conflict(format!("job {id} is already {}; nothing to cancel", state.as_str())));
    }
    Ok(())
}

/// The error kept by a job whose worker failed it without saying why.
pub(crate) fn fail_message(error: &str) -> String {
    if error.trim().is_empty() { "the worker reported an error".into() } else { error.to_string() }
}

/// A random 128-bit token, hex.
pub(crate) fn random_token() -> Result<String, JobError> {
    use std::io::Read;
    let mut buf = [0u8; 16];
    let path = Path::new("/dev/urandom");
    std::fs::File::open(path).and_then(|mut f| f.read_exact(&mut buf)).map_err(|e| JobError::io(path, e))?;
    Ok(hex::encode(buf))
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde_json::Value;

    /// Demos 1 and 2 are stored; 3 is stored but its file no longer matches its checksum; 4 the
    /// demonstrator excluded.
    struct Shelf;

    impl DemoCatalog for Shelf {
        fn check_trainable(&self, id: i64) -> Result<(), DemoProblem> {
            match id {
                1 | 2 => Ok(()),
                3 => Err(DemoProblem::Damaged("sha256 differs from the index".into())),
                4 => Err(DemoProblem::Excluded),
                _ => Err(DemoProblem::Missing),
            }
        }
    }

    /// Job 1 is a done training job with a policy, 2 is running, 3 failed, 4 is a done ranking
    /// job, 5 is done without a policy; no other job exists.
    fn jobs(id: i64) -> Result<Job, JobError> {
        let mut job =
            Job::queued(id, format!("job {id}"), vec![1], TrainConfig { iterations: 7, ..Default::default() }, 0);
        job.state = JobState::Done;
        job.files = crate::model::RESULT_FILES.iter().map(|f| f.to_string()).collect();
        match id {
            1 => {}
            2 => job.state = JobState::Running,
            3 => job.state = JobState::Failed,
            4 => job.kind = JobKind::Rank,
            5 => job.files.clear(),
            _ => return Err(JobError::no_job(id)),
        }
        Ok(job)
    }

    fn request(demos: Vec<i64>, config: serde_json::Value, name: Option<&str>) -> JobRequest {
        JobRequest { demos, config, name: name.map(str::to_string), ..Default::default() }
    }

    #[test]
    fn a_request_is_checked_field_by_field_and_named_from_its_config() {
        let ok = check_request(request(vec![2, 1], serde_json::json!({"iterations": 3}), None), &Shelf, &jobs).unwrap();
        assert_eq!(ok.demos, vec![2, 1]);
        assert_eq!(ok.config.iterations, 3);
        assert_eq!(ok.name, format!("dapg · 2 demos · 3 iterations · {} space", ok.config.space));
        let bc =
            check_request(request(vec![1], serde_json::json!({"iterations": 0}), Some("  ")), &Shelf, &jobs).unwrap();
        assert!(bc.name.starts_with("bc (dapg) · 1 demo · 0 iterations"), "{}", bc.name);
        let named = check_request(request(vec![1], Value::Null, Some(" mine ")), &Shelf, &jobs).unwrap();
        assert_eq!(named.name, "mine");

        let dup = check_request(request(vec![1, 2, 1], Value::Null, None), &Shelf, &jobs).unwrap_err();
        assert_eq!(dup.to_string(), "demos[2]: demo 1 is already listed at demos[0]");
        let missing = check_request(request(vec![1, 9], Value::Null, None), &Shelf, &jobs).unwrap_err();
        assert_eq!(missing.status(), 404);
        assert!(missing.to_string().starts_with("demos[1]: there is no demo 9"), "{missing}");
        let damaged = check_request(request(vec![3], Value::Null, None), &Shelf, &jobs).unwrap_err();
        assert_eq!(damaged.status(), 422);
        assert!(damaged.to_string().contains("sha256 differs"), "{damaged}");
        let excluded = check_request(request(vec![1, 4], Value::Null, None), &Shelf, &jobs).unwrap_err();
        assert_eq!(excluded.status(), 422);
        assert!(excluded.to_string().starts_with("demos[1]: demo 4 is excluded from training"), "{excluded}");
        let none = check_request(request(vec![], Value::Null, None), &Shelf, &jobs).unwrap_err();
        assert!(none.to_string().contains("needs at least one demo"), "{none}");
        let npg = check_request(request(vec![], serde_json::json!({"algorithm": "npg"}), None), &Shelf, &jobs).unwrap();
        assert!(npg.name.starts_with("npg · 0 demos"), "{}", npg.name);
        let long = "x".repeat(201);
        let e = check_request(request(vec![1], Value::Null, Some(&long)), &Shelf, &jobs).unwrap_err();
        assert_eq!(e.status(), 400);
    }

    #[test]
    fn a_claim_needs_a_worker_name_and_a_lease_in_range() {
        let claim = |worker: &str, lease_s: f64| ClaimRequest { worker: worker.into(), lease_s };
        assert_eq!(check_claim(&claim("  pc-7 ", 60.0)).unwrap(), "pc-7");
        assert!(check_claim(&claim(" ", 60.0)).unwrap_err().to_string().starts_with("worker:"));
        let (lo, hi) = LEASE_RANGE_S;
        assert!(check_claim(&claim("w", lo)).is_ok() && check_claim(&claim("w", hi)).is_ok());
        for bad in [lo / 2.0, hi * 2.0, f64::NAN, f64::INFINITY] {
            let e = check_claim(&claim("w", bad)).unwrap_err();
            assert!(e.to_string().starts_with("lease_s:"), "{bad}: {e}");
        }
    }

    #[test]
    fn a_checkpoint_of_other_hyperparameters_is_refused_naming_each_with_both_values() {
        let job_config = TrainConfig { iterations: 10, ..TrainConfig::default() };
        let job = Job::queued(1, "j".into(), vec![1], job_config.clone(), 0);
        let checkpoint = |config: TrainConfig| {
            let baseline = train::baseline::ValueBaseline::new(&config.value, &mut sim::Rng::seed_from(0)).state();
            let state = train::trainer::TrainerState {
                format: train::trainer::STATE_FORMAT.into(),
                completed_iterations: 0,
                config,
                baseline,
                running_score: None,
                demo_rows: 0,
                demo_digest: String::new(),
                bc: None,
                log: Vec::new(),
            };
            let c = train::Checkpoint { policy: sim::expert::expert_policy(), state };
            serde_json::to_vec(&JobCheckpoint::of(&c)).unwrap()
        };
        // Iterations (and threads, checkpoint period, evaluation) may differ.
        let same = TrainConfig { iterations: 3, threads: 2, ..job_config.clone() };
        assert_eq!(check_checkpoint(&job, &checkpoint(same)).unwrap(), 0);
        let mut other = TrainConfig { seed: 7, ..job_config };
        other.bc.epochs = 9;
        let e = check_checkpoint(&job, &checkpoint(other)).unwrap_err();
        assert_eq!(e.status(), 422);
        assert_eq!(
            e.to_string(),
            "checkpoint: it was trained with other hyperparameters than this job's config: \
             bc.epochs: checkpoint 9, job 5; seed: checkpoint 7, job 123"
        );
    }

    #[test]
    fn results_must_all_be_there_with_a_loadable_policy_and_every_iteration_logged() {
        let files = |log: &'static str, policy: Option<&'static str>| {
            move |name: &str| -> Result<Option<Vec<u8>>, JobError> {
                Ok(match name {
                    "policy.json" => policy.map(|p| p.as_bytes().to_vec()),
                    "log.jsonl" => Some(log.as_bytes().to_vec()),
                    _ => Some(b"x".to_vec()),
                })
            }
        };
        let expert = sim::expert::EXPERT_POLICY_JSON;
        assert!(check_train_results(files("{}\n{}\n\n", Some(expert)), 2).is_ok());
        let e = check_train_results(files("{}\n", Some(expert)), 2).unwrap_err();
        assert_eq!(e.to_string(), "result log.jsonl has 1 iterations; the job's config asks for 2");
        let e = check_train_results(files("", None), 0).unwrap_err();
        assert!(e.to_string().starts_with("result `policy.json` was not uploaded"), "{e}");
        let e = check_train_results(files("", Some("{\"format\": 1}")), 0).unwrap_err();
        assert!(e.to_string().starts_with("result policy.json: "), "{e}");
        assert!(check_result_name(JobKind::Train, "log.csv").is_ok());
        assert_eq!(check_result_name(JobKind::Train, "../etc").unwrap_err().status(), 400);
    }

    fn rank_request(policy_job: i64, count: usize, worst: usize) -> JobRequest {
        let eval = crate::model::EvalStates { space: sim::InitSpace::Full, count, seed: 0 };
        JobRequest::rank(RankConfig { policy_job, eval, worst })
    }

    fn refusal(req: JobRequest) -> (u16, String) {
        let e = check_request(req, &Shelf, &jobs).unwrap_err();
        (e.status(), e.to_string())
    }

    #[test]
    fn a_rank_request_needs_a_done_training_job_with_a_policy_and_names_what_is_wrong() {
        let ok = check_request(rank_request(1, 20, 5), &Shelf, &jobs).unwrap();
        assert_eq!(ok.name, "rank · policy of job 1 · 20 full states · 5 worst");
        assert_eq!((ok.config.iterations, ok.demos.len()), (7, 0), "the policy's config, no demos");
        let job = ok.into_job(8, 99);
        assert_eq!((job.kind, job.rank.map(|r| r.worst), job.progress.episodes), (JobKind::Rank, Some(5), Some(20)));

        let (status, e) = refusal(rank_request(9, 20, 5));
        assert_eq!(status, 422);
        assert!(e.starts_with("rank.policy_job: there is no job 9"), "{e}");
        let (status, e) = refusal(rank_request(2, 20, 5));
        assert_eq!((status, e.as_str()), (409, "rank.policy_job: job 2 is running; queue the ranking when it is done"));
        let (status, e) = refusal(rank_request(3, 20, 5));
        assert!(status == 422 && e.starts_with("rank.policy_job: job 3 is failed and has no policy"), "{e}");
        let (status, e) = refusal(rank_request(4, 20, 5));
        assert!(status == 422 && e.starts_with("rank.policy_job: job 4 is a rank job"), "{e}");
        let (status, e) = refusal(rank_request(5, 20, 5));
        assert!(status == 422 && e.contains("has no `policy.json`"), "{e}");

        let (status, e) = refusal(JobRequest { kind: JobKind::Rank, ..Default::default() });
        assert!(status == 422 && e.starts_with("rank: a `rank` job needs its configuration"), "{e}");
        let train_with_rank = JobRequest { kind: JobKind::Train, ..rank_request(1, 20, 5) };
        let (status, e) = refusal(train_with_rank);
        assert!(status == 422 && e.starts_with("rank: only a ranking job takes `rank`"), "{e}");
        let (status, e) = refusal(JobRequest { demos: vec![1], ..rank_request(1, 20, 5) });
        assert!(status == 422 && e.starts_with("demos: a ranking job trains nothing"), "{e}");
        let (status, e) =
            refusal(JobRequest { config: serde_json::json!({"iterations": 3}), ..rank_request(1, 20, 5) });
        assert!(status == 422 && e.starts_with("config: a ranking job trains nothing"), "{e}");
        let empty = JobRequest { config: serde_json::json!({}), ..rank_request(1, 20, 5) };
        assert!(check_request(empty, &Shelf, &jobs).is_ok(), "an empty config is no config");
        let (status, e) = refusal(rank_request(1, 0, 0));
        assert!(status == 422 && e.starts_with("rank.eval.count = 0"), "{e}");
        let (status, e) = refusal(rank_request(1, 20, 21));
        assert!(status == 422 && e.starts_with("rank.worst = 21: at most rank.eval.count (20)"), "{e}");
        assert!(check_request(rank_request(1, 20, 0), &Shelf, &jobs).is_ok(), "K = 0 only evaluates");
        assert_eq!(check_result_name(JobKind::Rank, "ranking.json").ok(), Some(()));
        let (status, e) = {
            let e = check_result_name(JobKind::Rank, "policy.json").unwrap_err();
            (e.status(), e.to_string())
        };
        assert_eq!(
            (status, e.as_str()),
            (400, "`policy.json` is not a result file of a rank job; upload ranking.json")
        );
    }

    #[test]
    fn a_ranking_must_rank_the_jobs_states_as_the_correction_queue_does() {
        let eps: Vec<sim::EpisodeResult> = [(-3.0, false), (5.0, true), (-1.0, false), (2.0, true)]
            .iter()
            .enumerate()
            .map(|(index, &(ret, success))| sim::EpisodeResult {
                index,
                init: sim::InitState::new([0.0, 0.0], [0.0, 0.0, 0.2]),
                total_return: ret,
                goal_steps: if success { 50 } else { 0 },
                success,
                steps: 200,
            })
            .collect();
        let job = |worst: usize| {
            let req = rank_request(1, 4, worst);
            check_request(req, &Shelf, &jobs).unwrap().into_job(8, 0)
        };
        let bytes = |worst: usize| serde_json::to_vec(&Ranking::of(&train::correction_queue(&eps, worst))).unwrap();
        let read = |b: Vec<u8>| move |name: &str| Ok((name == RANKING_FILE).then(|| b.clone()));
        let summary = check_results(&job(3), read(bytes(3))).unwrap().unwrap();
        assert_eq!((summary.episodes, summary.successes, summary.success_rate), (4, 2, 0.5));
        let e = check_results(&job(2), read(bytes(3))).unwrap_err().to_string();
        assert_eq!(e, "result ranking.json: 3 entries; the job asks for 2");
        let mut r = Ranking::of(&train::correction_queue(&eps, 3));
        r.entries.swap(0, 1);
        let e = check_results(&job(3), read(serde_json::to_vec(&r).unwrap())).unwrap_err().to_string();
        assert!(e.starts_with("result ranking.json: entries[0]: rank 2"), "{e}");
        let e = check_results(&job(3), |_: &str| Ok(None)).unwrap_err().to_string();
        assert!(e.starts_with("result `ranking.json` was not uploaded"), "{e}");
        let e = check_results(&job(3), read(b"{}".to_vec())).unwrap_err().to_string();
        assert!(e.starts_with("result ranking.json: missing field"), "{e}");
    }
}
