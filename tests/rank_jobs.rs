//! Ranking jobs (issue 34): a done training job's policy rolled out by a worker on fixed
//! evaluation states, its failures ranked by return, the K worst (filled up with the
//! lowest-return successes when there are fewer failures) in `ranking.json` — exactly what
//! `train::rank_failures` gives on the same policy and states. Run by `dexrec worker --server`,
//! by the daemon's in-process worker after a restart, and by `dexrec worker --nats` on a real
//! `nats-server`; refused requests name the field at fault.

mod common;

use std::process::{Command, Stdio};
use std::sync::Arc;
use std::time::Duration;

use clock::SystemClock;
use common::nats::NatsServer;
use common::{Daemon, NoDemos, TOKEN};
use jobs::{
    ClaimRequest, EvalStates, JobKind, JobQueue, JobRequest, JobState, NatsJobs, RankConfig, Ranking, RankingSummary,
};
use serde_json::{Value, json};
use sim::{AdroitModel, Evaluator, GaussianMlpPolicy, InitSpace};

/// The evaluation states of every test: 20 of the full space.
const EVAL: EvalStates = EvalStates { space: InitSpace::Full, count: 20, seed: 0 };

/// A training job small enough to take a second: NPG (no demos), one tiny iteration.
fn tiny_npg() -> Value {
    json!({"demos": [], "config": {"algorithm": "npg", "iterations": 1, "traj_per_iter": 4, "horizon": 40,
           "eval": {"episodes": 0}, "value": {"hidden": [16, 16]}}})
}

fn rank_body(policy_job: i64, worst: usize) -> Value {
    json!({"kind": "rank", "rank": {"policy_job": policy_job, "eval": EVAL, "worst": worst}})
}

/// Runs `dexrec worker --once` (`source`: `--server URL --token T` or `--nats URL`): one job.
fn worker_once(source: &[&str], work: &std::path::Path) {
    let out = Command::new(env!("CARGO_BIN_EXE_dexrec-e2e"))
        .arg("worker")
        .args(source)
        .args(["--once", "--json", "--threads", "1", "--name", "ranker", "--log", "warn", "--work-dir"])
        .arg(work)
        .stderr(Stdio::inherit())
        .output()
        .expect("run dexrec worker");
    assert!(out.status.success(), "dexrec worker failed");
    let line = String::from_utf8_lossy(&out.stdout);
    let outcome: Value = serde_json::from_str(line.trim()).unwrap_or_else(|e| panic!("{e}: {line}"));
    assert_eq!(outcome["outcome"], "done", "{outcome}");
}

/// What `train::rank_failures` (the ranking of `dexrec failures`) says of a policy on [`EVAL`],
/// and every episode's result.
struct Expected {
    report: train::FailureReport,
    all: Vec<sim::EpisodeResult>,
}

fn expected(policy: &GaussianMlpPolicy) -> Expected {
    let evaluator = Evaluator::new(AdroitModel::load().unwrap(), 2);
    let states = EVAL.states();
    let report = train::rank_failures(&evaluator, policy, &states, None, || {}).unwrap();
    let all = evaluator.evaluate(policy, &states, sim::rollout::ActionMode::Mean, || {}).unwrap();
    Expected { report, all }
}

/// `ranking` is the ranking of the policy with `worst` entries: the failures in
/// `rank_failures`' order and returns (to 1e-9), then the lowest-return successes filling up.
fn assert_ranks(ranking: &Ranking, expected: &Expected, worst: usize) {
    let Expected { report, all } = expected;
    assert_eq!(ranking.episodes, EVAL.count);
    assert_eq!(ranking.successes, EVAL.count - report.failures);
    assert_eq!(ranking.success_rate, ranking.successes as f64 / EVAL.count as f64);
    let listed_failures = report.failures.min(worst);
    let mut successes: Vec<&sim::EpisodeResult> = all.iter().filter(|e| e.success).collect();
    successes.sort_by(|a, b| a.total_return.total_cmp(&b.total_return).then(a.index.cmp(&b.index)));
    let want: Vec<&sim::EpisodeResult> =
        report.ranked.iter().take(listed_failures).chain(successes).take(worst.min(EVAL.count)).collect();
    assert_eq!(ranking.entries.len(), want.len());
    assert_eq!(ranking.filled_with_successes, want.len() - listed_failures);
    for (i, (got, want)) in ranking.entries.iter().zip(want).enumerate() {
        assert_eq!((got.rank, got.index, got.success), (i + 1, want.index, want.success), "entry {i}");
        assert_eq!(got.init, want.init, "entry {i}");
        assert!((got.episode_return - want.total_return).abs() < 1e-9, "entry {i}: {got:?} vs {want:?}");
    }
}

fn refused(d: &Daemon, body: &Value) -> (u16, String) {
    let (code, v) = d.post_json("/api/jobs", body);
    (code, v["error"].as_str().unwrap_or_default().to_string())
}

#[test]
fn a_rank_job_ranks_a_trained_policys_failures_as_dexrec_failures_does() {
    let dir = tempfile::tempdir().unwrap();
    let data = dir.path().join("data");
    let d = Daemon::start(&data, &["--workers", "0"]);
    let server = ["--server", d.base.as_str(), "--token", TOKEN];
    let work = dir.path().join("work");

    let (code, e) = refused(&d, &json!({"kind": "rank"}));
    assert_eq!(code, 422, "{e}");
    assert!(e.starts_with("rank: a `rank` job needs its configuration"), "{e}");
    let (code, e) = refused(&d, &rank_body(99, 5));
    assert_eq!(
        (code, e.as_str()),
        (422, "rank.policy_job: there is no job 99; give the id of a done training job (GET /api/jobs lists them)")
    );
    let (code, e) = refused(&d, &json!({"kind": "rank", "rank": {"policy_job": 1, "eval": EVAL}}));
    assert_eq!(code, 400, "{e}");
    assert!(e.starts_with("job request: rank: missing field `worst`"), "{e}");

    let (code, train) = d.post_json("/api/jobs", &tiny_npg());
    assert_eq!(code, 201, "{train}");
    let train_id = train["id"].as_i64().unwrap();
    assert_eq!(train["kind"], "train");
    let (code, e) = refused(&d, &rank_body(train_id, 5));
    assert_eq!(
        (code, e),
        (409, format!("rank.policy_job: job {train_id} is queued; queue the ranking when it is done"))
    );
    worker_once(&server, &work);
    let (code, e) = refused(&d, &rank_body(train_id, 21));
    assert_eq!(code, 422, "{e}");
    assert!(e.starts_with("rank.worst = 21: at most rank.eval.count (20)"), "{e}");

    let (code, job) = d.post_json("/api/jobs", &rank_body(train_id, 5));
    assert_eq!(code, 201, "{job}");
    let rank_id = job["id"].as_i64().unwrap();
    assert_eq!((job["kind"].as_str(), job["state"].as_str()), (Some("rank"), Some("queued")));
    assert_eq!(job["rank"], json!({"policy_job": train_id, "eval": EVAL, "worst": 5}));
    assert_eq!((job["demos"].clone(), job["ranking"].clone()), (json!([]), Value::Null));
    let (code, e) = refused(&d, &rank_body(rank_id, 5));
    assert_eq!(code, 422, "{e}");
    assert!(e.starts_with(&format!("rank.policy_job: job {rank_id} is a rank job")), "{e}");
    worker_once(&server, &work);

    let done = d.client().job(rank_id).unwrap();
    assert_eq!((done.kind, done.state, done.completions), (JobKind::Rank, JobState::Done, 1));
    assert_eq!(done.files, ["ranking.json"]);
    let ranking = d.client().ranking(rank_id).expect("ranking.json of the done job");
    let summary = RankingSummary { episodes: 20, successes: ranking.successes, success_rate: ranking.success_rate };
    assert_eq!(done.ranking, Some(summary));
    let policy = d.client().result_file(train_id, "policy.json").unwrap();
    let policy = GaussianMlpPolicy::from_json(std::str::from_utf8(&policy).unwrap()).unwrap();
    let expected = expected(&policy);
    assert_ranks(&ranking, &expected, 5);
    let (code, _) = d.get(&format!("/api/jobs/{train_id}/files/ranking.json"));
    assert_eq!(code, 404, "a training job has no ranking");

    // Cancel works as for training.
    let (_, queued) = d.post_json("/api/jobs", &rank_body(train_id, 0));
    let cancelled = d.post_json(&format!("/api/jobs/{}/cancel", queued["id"]), &json!({})).1;
    assert_eq!(cancelled["state"], "cancelled", "{cancelled}");
    drop(d);

    // After a restart the jobs are there; the daemon's own worker ranks the next one: K = every
    // state, so the successes (if any) fill up after the failures.
    let d = Daemon::start(&data, &["--workers", "1", "--worker-threads", "1"]);
    assert_eq!(d.client().job(rank_id).unwrap(), done, "a ranking job survives a restart as it was");
    let (code, job) = d.post_json("/api/jobs", &rank_body(train_id, 20));
    assert_eq!(code, 201, "{job}");
    let all_id = job["id"].as_i64().unwrap();
    let path = format!("/api/jobs/{all_id}");
    let v = d.wait_json(&path, "the in-process worker to rank", Duration::from_secs(120), |v| {
        v["state"] != "queued" && v["state"] != "running"
    });
    assert_eq!(v["state"], "done", "{v}");
    let all = d.client().ranking(all_id).unwrap();
    assert_eq!(all.entries[..5], ranking.entries[..], "the same policy on the same states ranks the same");
    assert_ranks(&all, &expected, 20);
}

#[test]
fn dexrec_worker_nats_ranks_and_fills_up_with_successes_when_failures_are_fewer_than_k() {
    let server = NatsServer::start();
    let bus = Arc::new(natsbus::Bus::connect(natsbus::NatsOptions::new(server.url(), "test")).unwrap());
    let q = NatsJobs::open(bus, 30.0, Arc::new(NoDemos), Arc::new(SystemClock)).unwrap();
    // A done training job whose policy is the expert's (succeeds on most states, not all).
    let train = q.create(JobRequest::train(vec![], json!({"algorithm": "npg", "iterations": 1}))).unwrap();
    let claim = q.claim(&ClaimRequest { worker: "test".into(), lease_s: 30.0 }).unwrap().expect("the job");
    let expert = sim::expert::EXPERT_POLICY_JSON;
    for (name, bytes) in
        [("policy.json", expert.as_bytes()), ("log.jsonl", b"{}\n"), ("log.csv", b"i\n"), ("success.svg", b"<svg/>")]
    {
        q.put_file(train.id, &claim.lease, name, bytes).unwrap();
    }
    q.complete(train.id, &claim.lease).unwrap();

    let policy = GaussianMlpPolicy::from_json(expert).unwrap();
    let expected = expected(&policy);
    let failures = expected.report.failures;
    assert!(failures + 2 <= EVAL.count, "the expert fails {failures} of 20");
    let worst = failures + 2;
    let rank = RankConfig { policy_job: train.id, eval: EVAL, worst };
    let job = q.create(JobRequest::rank(rank)).unwrap();
    assert_eq!((job.kind, job.rank, job.progress.episodes), (JobKind::Rank, Some(rank), Some(20)));
    let work = tempfile::tempdir().unwrap();
    worker_once(&["--nats", &server.url()], work.path());

    let done = q.get(job.id).unwrap();
    assert_eq!((done.state, done.completions, done.files.clone()), (JobState::Done, 1, vec!["ranking.json".into()]));
    let ranking: Ranking = serde_json::from_slice(&q.result_file(job.id, "ranking.json").unwrap()).unwrap();
    assert_eq!(ranking.filled_with_successes, 2, "{ranking:?}");
    assert_eq!(
        done.ranking,
        Some(RankingSummary { episodes: 20, successes: 20 - failures, success_rate: ranking.success_rate })
    );
    assert_ranks(&ranking, &expected, worst);
}
