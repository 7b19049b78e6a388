//! What every queue checks, whatever keeps its jobs: a job request (config, demos, name), a
//! claim request, a checkpoint, an uploaded result, and a complete set of results. Every
//! [`crate::JobQueue`] backend calls these, so a request one backend refuses, any other refuses
//! with the same words.

use std::path::Path;

use train::{Algorithm, TrainConfig};

use crate::error::JobError;
use crate::model::{ClaimRequest, Job, JobCheckpoint, JobRequest, JobState, LEASE_RANGE_S, RESULT_FILES, parse_config};
use crate::queue::{DemoCatalog, DemoProblem};

/// A job request that passed every check.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct CheckedRequest {
    /// The full configuration.
    pub config: TrainConfig,
    /// The display name (given or derived).
    pub name: String,
    /// The demos, in order, each listed once.
    pub demos: Vec<i64>,
}

/// Checks a `POST /api/jobs` request: the config and its values, the demos (each once, each
/// trainable), the name.
pub(crate) fn check_request(req: JobRequest, catalog: &dyn DemoCatalog) -> Result<CheckedRequest, JobError> {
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
    let name = match req.name.as_deref().map(str::trim) {
        Some("") | None => default_name(&config, req.demos.len()),
        Some(n) if n.chars().count() > 200 => {
            return Err(JobError::BadRequest("name: longer than 200 characters".into()));
        }
        Some(n) => n.to_string(),
    };
    Ok(CheckedRequest { config, name, demos: req.demos })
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

/// Checks the name of an uploaded result.
pub(crate) fn check_result_name(name: &str) -> Result<(), JobError> {
    if RESULT_FILES.contains(&name) {
        Ok(())
    } else {
        Err(JobError::BadRequest(format!("`{name}` is not a result file; upload {}", RESULT_FILES.join(", "))))
    }
}

/// The uploaded results are all there (`read` gives each one's bytes), the policy loads and the
/// log has every iteration.
pub(crate) fn check_results(
    read: impl Fn(&str) -> Result<Option<Vec<u8>>, JobError>,
    iterations: usize,
) -> Result<(), JobError> {
    let mut files = Vec::new();
    for name in RESULT_FILES {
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

    fn request(demos: Vec<i64>, config: serde_json::Value, name: Option<&str>) -> JobRequest {
        JobRequest { demos, config, name: name.map(str::to_string), ..Default::default() }
    }

    #[test]
    fn a_request_is_checked_field_by_field_and_named_from_its_config() {
        let ok = check_request(request(vec![2, 1], serde_json::json!({"iterations": 3}), None), &Shelf).unwrap();
        assert_eq!(ok.demos, vec![2, 1]);
        assert_eq!(ok.config.iterations, 3);
        assert_eq!(ok.name, format!("dapg · 2 demos · 3 iterations · {} space", ok.config.space));
        let bc = check_request(request(vec![1], serde_json::json!({"iterations": 0}), Some("  ")), &Shelf).unwrap();
        assert!(bc.name.starts_with("bc (dapg) · 1 demo · 0 iterations"), "{}", bc.name);
        let named = check_request(request(vec![1], Value::Null, Some(" mine ")), &Shelf).unwrap();
        assert_eq!(named.name, "mine");

        let dup = check_request(request(vec![1, 2, 1], Value::Null, None), &Shelf).unwrap_err();
        assert_eq!(dup.to_string(), "demos[2]: demo 1 is already listed at demos[0]");
        let missing = check_request(request(vec![1, 9], Value::Null, None), &Shelf).unwrap_err();
        assert_eq!(missing.status(), 404);
        assert!(missing.to_string().starts_with("demos[1]: there is no demo 9"), "{missing}");
        let damaged = check_request(request(vec![3], Value::Null, None), &Shelf).unwrap_err();
        assert_eq!(damaged.status(), 422);
        assert!(damaged.to_string().contains("sha256 differs"), "{damaged}");
        let excluded = check_request(request(vec![1, 4], Value::Null, None), &Shelf).unwrap_err();
        assert_eq!(excluded.status(), 422);
        assert!(excluded.to_string().starts_with("demos[1]: demo 4 is excluded from training"), "{excluded}");
        let none = check_request(request(vec![], Value::Null, None), &Shelf).unwrap_err();
        assert!(none.to_string().contains("needs at least one demo"), "{none}");
        let npg = check_request(request(vec![], serde_json::json!({"algorithm": "npg"}), None), &Shelf).unwrap();
        assert!(npg.name.starts_with("npg · 0 demos"), "{}", npg.name);
        let long = "x".repeat(201);
        let e = check_request(request(vec![1], Value::Null, Some(&long)), &Shelf).unwrap_err();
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
        assert!(check_results(files("{}\n{}\n\n", Some(expert)), 2).is_ok());
        let e = check_results(files("{}\n", Some(expert)), 2).unwrap_err();
        assert_eq!(e.to_string(), "result log.jsonl has 1 iterations; the job's config asks for 2");
        let e = check_results(files("", None), 0).unwrap_err();
        assert!(e.to_string().starts_with("result `policy.json` was not uploaded"), "{e}");
        let e = check_results(files("", Some("{\"format\": 1}")), 0).unwrap_err();
        assert!(e.to_string().starts_with("result policy.json: "), "{e}");
        assert!(check_result_name("log.csv").is_ok());
        assert_eq!(check_result_name("../etc").unwrap_err().status(), 400);
    }
}
