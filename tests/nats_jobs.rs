//! `jobs::NatsJobs` against a real `nats-server` (JetStream, started per test on free ports):
//! jobs flow through the work-queue stream and the KV bucket as they do through the SQLite
//! queue — claim, progress, results, exactly one completion when two daemons race, the lease
//! as JetStream's ack wait (kept by heartbeats, lost to redelivery, fatal after too many
//! losses), release and cancel — and messages or entries that are not a job's are refused
//! without stopping the queue.

mod common;

use std::sync::Arc;
use std::time::{Duration, Instant};

use clock::SystemClock;
use common::NoDemos;
use common::nats::NatsServer;
use jobs::{ClaimRequest, FailRequest, JobQueue, JobRequest, JobState, NatsJobs, ProgressReport};
use natsbus::{Bus, NatsOptions};
use serde_json::json;

fn bus(server: &NatsServer, name: &str) -> Arc<Bus> {
    Arc::new(Bus::connect(NatsOptions::new(server.url(), name)).expect("connect to the test nats-server"))
}

/// How long a test waits for the server before it fails (a hang guard, not a timing: the
/// waits it bounds take a few ack waits).
const HANG_GUARD: Duration = Duration::from_secs(60);

fn queue(bus: &Arc<Bus>, lease_s: f64) -> NatsJobs {
    NatsJobs::open(bus.clone(), lease_s, Arc::new(NoDemos), Arc::new(SystemClock)).expect("open the job queue")
}

fn npg(iterations: usize) -> JobRequest {
    JobRequest {
        demos: vec![],
        config: json!({"algorithm": "npg", "iterations": iterations}),
        name: None,
        ..Default::default()
    }
}

fn claim_req(worker: &str) -> ClaimRequest {
    ClaimRequest { worker: worker.into(), lease_s: 30.0 }
}

fn beat(lease: &str) -> ProgressReport {
    ProgressReport { lease: lease.into(), ..Default::default() }
}

fn record(iteration: usize) -> train::trainer::IterationRecord {
    train::trainer::IterationRecord { iteration, sampled_success_rate: 0.25, ..Default::default() }
}

/// Uploads a complete set of results for a job of `iterations` iterations.
fn upload_results(q: &NatsJobs, id: i64, lease: &str, iterations: usize) {
    q.put_file(id, lease, "policy.json", sim::expert::EXPERT_POLICY_JSON.as_bytes()).unwrap();
    q.put_file(id, lease, "log.jsonl", "{}\n".repeat(iterations).as_bytes()).unwrap();
    q.put_file(id, lease, "log.csv", b"iteration\n").unwrap();
    q.put_file(id, lease, "success.svg", b"<svg/>").unwrap();
}

/// Messages still in the job stream (a work queue drops a message when it is acknowledged).
fn messages_left(bus: &Bus) -> u64 {
    bus.block_on(async {
        let mut stream = bus.jetstream().get_stream("dexrec_jobs").await.unwrap();
        stream.info().await.unwrap().state.messages
    })
}

#[test]
fn jobs_are_claimed_in_order_and_complete_exactly_once_when_two_daemons_race() {
    let server = NatsServer::start();
    let (bus_a, bus_b) = (bus(&server, "daemon-a"), bus(&server, "daemon-b"));
    let (a, b) = (queue(&bus_a, 30.0), queue(&bus_b, 30.0));
    let mut events = a.subscribe();

    let j1 = a.create(npg(2)).unwrap();
    let j2 = b.create(npg(2)).unwrap();
    let j3 = a.create(npg(2)).unwrap();
    assert_eq!((j1.id, j2.id, j3.id), (1, 2, 3), "ids come from one counter, whichever daemon queues");
    assert_eq!(j1.state, JobState::Queued);
    assert!(j1.name.starts_with("npg · 0 demos · 2 iterations"), "{}", j1.name);
    let refused =
        a.create(JobRequest { demos: vec![5], config: json!({}), name: None, ..Default::default() }).unwrap_err();
    assert_eq!(refused.status(), 404, "{refused}");
    let listed: Vec<i64> = b.list().unwrap().iter().map(|j| j.id).collect();
    assert_eq!(listed, [3, 2, 1], "every daemon lists every job, newest first");

    // The page's feed comes from a watch of the bucket: it sees the job daemon b queued.
    let deadline = Instant::now() + Duration::from_secs(10);
    let mut seen = std::collections::BTreeSet::new();
    while seen.len() < 3 && Instant::now() < deadline {
        if let Ok(text) = events.try_recv() {
            let v: serde_json::Value = serde_json::from_str(&text).unwrap();
            assert_eq!(v["type"], "job");
            seen.insert(v["job"]["id"].as_i64().unwrap());
        } else {
            std::thread::sleep(Duration::from_millis(20));
        }
    }
    assert_eq!(seen.into_iter().collect::<Vec<_>>(), [1, 2, 3]);

    let c1 = a.claim(&claim_req("w1")).unwrap().expect("job 1 is claimable");
    let c2 = b.claim(&claim_req("w2")).unwrap().expect("job 2 is claimable");
    assert_eq!((c1.job.id, c1.attempt, c1.job.state), (1, 1, JobState::Running));
    assert_eq!(c2.job.id, 2, "claims take the oldest job first");
    assert!(c1.lease.starts_with("$JS.ACK.dexrec_jobs.workers."), "the lease is the delivery: {}", c1.lease);
    assert_eq!(c1.job.lease_s, Some(30.0));
    assert_eq!(b.get(1).unwrap().worker.as_deref(), Some("w1"));

    let mut report = beat(&c1.lease);
    report.records = vec![record(0)];
    let reply = b.progress(1, report).unwrap();
    assert_eq!(reply.state, JobState::Running);
    let j = a.get(1).unwrap();
    assert_eq!((j.progress.iteration, j.curve.points.len()), (1, 1));
    assert_eq!(j.curve.points[0].sampled_success_rate, 0.25);
    let stale = a.progress(1, beat(&c2.lease)).unwrap_err();
    assert_eq!(stale.status(), 409, "another delivery's lease is not job 1's: {stale}");

    assert_eq!(a.put_file(1, &c1.lease, "../x", b"").unwrap_err().status(), 400);
    let early = a.complete(1, &c1.lease).unwrap_err();
    assert!(early.to_string().starts_with("result `policy.json` was not uploaded"), "{early}");
    upload_results(&a, 1, &c1.lease, 1);
    let short = a.complete(1, &c1.lease).unwrap_err();
    assert!(short.to_string().contains("has 1 iterations"), "{short}");
    upload_results(&a, 1, &c1.lease, 2);
    let done = b.complete(1, &c1.lease).unwrap();
    assert_eq!((done.state, done.completions, done.files.len()), (JobState::Done, 1, 4));
    assert_eq!(done.completed_by.as_deref(), Some("w1 (attempt 1)"));
    assert_eq!(a.result_file(1, "policy.json").unwrap(), sim::expert::EXPERT_POLICY_JSON.as_bytes());
    assert_eq!(a.complete(1, &c1.lease).unwrap_err().status(), 409);
    assert_eq!(a.result_file(2, "policy.json").unwrap_err().status(), 404, "job 2 is not done");

    // Two daemons complete job 2 under the same lease at once: the compare-and-set lets one in.
    upload_results(&b, 2, &c2.lease, 2);
    let (a, b) = (Arc::new(a), Arc::new(b));
    let racers: Vec<_> = [a.clone(), b.clone()]
        .into_iter()
        .map(|q| {
            let lease = c2.lease.clone();
            std::thread::spawn(move || q.complete(2, &lease).map(|j| j.completions))
        })
        .collect();
    let outcomes: Vec<_> = racers.into_iter().map(|t| t.join().unwrap()).collect();
    let wins = outcomes.iter().filter(|o| o.is_ok()).count();
    assert_eq!(wins, 1, "exactly one completion: {outcomes:?}");
    assert!(outcomes.iter().all(|o| o.as_ref().map_or_else(|e| e.status() == 409, |n| *n == 1)), "{outcomes:?}");
    assert_eq!(a.get(2).unwrap().completions, 1);

    // Completed jobs' messages are acknowledged: only job 3's is left.
    assert_eq!(messages_left(&bus_a), 1);
}

#[test]
fn the_lease_is_the_ack_wait_kept_by_heartbeats_and_lost_to_redelivery() {
    let server = NatsServer::start();
    let bus = bus(&server, "daemon");
    let q = queue(&bus, 2.0);
    assert_eq!(q.lease_s(), 2.0);
    let job = q.create(npg(3)).unwrap();

    let first = q.claim(&claim_req("w1")).unwrap().expect("claimable");
    // The lease is the server's ack wait, on the server's clock: no test clock drives it, so
    // these steps wait for what the server does. A claim that finds nothing waits up to half a
    // second (a quarter of the ack wait) for a message: that is the pace of the heartbeats here.
    let ack_wait = Duration::from_secs_f64(q.lease_s());
    // Heartbeats keep the lease well past the ack wait: beat, try to claim, for two ack waits.
    let claimed = Instant::now();
    while claimed.elapsed() < 2 * ack_wait + ack_wait / 4 {
        q.progress(job.id, beat(&first.lease)).unwrap();
        assert!(q.claim(&claim_req("w2")).unwrap().is_none(), "the heartbeat keeps the lease");
    }
    // Silence: the ack wait passes and the job is redelivered to the next claim.
    let silent = Instant::now();
    let second = loop {
        if let Some(c) = q.claim(&claim_req("w2")).unwrap() {
            break c;
        }
        assert!(
            silent.elapsed() < HANG_GUARD,
            "not redelivered after {HANG_GUARD:?} of silence (the ack wait is {ack_wait:?})"
        );
    };
    assert_eq!((second.job.id, second.attempt, second.job.lost_leases), (job.id, 2, 1));
    assert_ne!(second.lease, first.lease);
    let err = q.progress(job.id, beat(&first.lease)).unwrap_err();
    assert!(err.to_string().contains("was claimed again (attempt 2, worker `w2`)"), "{err}");

    // Workers that keep dying: after more than MAX_LOST_LEASES losses the job fails.
    let mut attempts = vec![second.attempt];
    let dying = Instant::now();
    loop {
        match q.claim(&claim_req("w3")).unwrap() {
            Some(c) => attempts.push(c.attempt),
            None if q.get(job.id).unwrap().state == JobState::Failed => break,
            None => assert!(
                dying.elapsed() < HANG_GUARD,
                "the job neither came back nor failed within {HANG_GUARD:?}: attempts {attempts:?}"
            ),
        }
    }
    assert_eq!(attempts, [2, 3, 4]);
    let failed = q.get(job.id).unwrap();
    assert_eq!((failed.lost_leases, failed.attempts), (jobs::MAX_LOST_LEASES + 1, 4));
    assert!(failed.error.unwrap_or_default().contains("expired 4 times (last worker `w3`)"));
    assert_eq!(messages_left(&bus), 0, "the failed job's message is ended");
}

#[test]
fn release_cancel_and_foreign_input_never_stop_the_queue() {
    let server = NatsServer::start();
    let bus = bus(&server, "daemon");
    let q = queue(&bus, 30.0);
    let job = q.create(npg(1)).unwrap();

    let c = q.claim(&claim_req("w1")).unwrap().unwrap();
    let released = q.release(job.id, &c.lease).unwrap();
    assert_eq!(released.state, JobState::Queued);
    assert_eq!(q.release(job.id, &c.lease).unwrap_err().status(), 409);
    let again = q.claim(&claim_req("w2")).unwrap().expect("a released job is queued again at once");
    assert_eq!((again.attempt, again.job.lost_leases), (2, 0), "a release is not a lost lease");

    let cancelled = q.cancel(job.id).unwrap();
    assert_eq!(cancelled.state, JobState::Cancelled);
    let err = q.progress(job.id, beat(&again.lease)).unwrap_err();
    assert!(err.to_string().contains("is cancelled"), "{err}");
    let fail = FailRequest { lease: again.lease.clone(), error: "x".into() };
    assert_eq!(q.fail(job.id, &fail).unwrap_err().status(), 409);
    assert_eq!(q.cancel(job.id).unwrap_err().status(), 409);

    // Messages that are not a job's, and an entry that is not a dexrec job.
    bus.block_on(async {
        let js = bus.jetstream();
        for body in ["hello", "{\"id\": 999}", "{\"id\": 1, \"extra\": true}"] {
            js.publish("dexrec.jobs.queue", body.into()).await.unwrap().await.unwrap();
        }
        let kv = js.get_key_value("dexrec_jobs").await.unwrap();
        kv.put("job.50", "not json".into()).await.unwrap();
    });
    let next = q.create(npg(1)).unwrap();
    let c = q.claim(&claim_req("w3")).unwrap().expect("the foreign messages are skipped, not fatal");
    assert_eq!(c.job.id, next.id);
    assert!(q.claim(&claim_req("w3")).unwrap().is_none());
    assert_eq!(messages_left(&bus), 1, "only the claimed job's message is left");
    let ids: Vec<i64> = q.list().unwrap().iter().map(|j| j.id).collect();
    assert_eq!(ids, [next.id, job.id], "the foreign entry is left out of the list");
    let err = q.get(50).unwrap_err();
    assert_eq!(err.status(), 500);
    assert!(err.to_string().contains("job bucket key job.50: not a dexrec job entry"), "{err}");
    q.fail(next.id, &FailRequest { lease: c.lease, error: "  ".into() }).unwrap();
    assert_eq!(q.get(next.id).unwrap().error.as_deref(), Some("the worker reported an error"));
}

#[test]
fn an_unreachable_server_is_a_clear_error() {
    let mut server = NatsServer::start();
    let url = server.url();
    server.kill();
    let err = Bus::connect(NatsOptions::new(url.clone(), "t")).unwrap_err().to_string();
    assert!(err.starts_with(&format!("cannot connect to NATS at {url}")), "{err}");
    assert!(err.contains("nats-server running with JetStream"), "{err}");
}

/// No demo files (NPG jobs list none).
struct NoDemoFiles;

impl jobs::DemoFiles for NoDemoFiles {
    fn demo_file(&self, id: i64) -> Result<Vec<u8>, jobs::JobError> {
        Err(jobs::JobError::NotFound(format!("there is no demo {id}")))
    }
}

/// A small NPG run with a checkpoint every iteration.
fn small_npg(iterations: usize) -> serde_json::Value {
    json!({
        "algorithm": "npg",
        "iterations": iterations,
        "traj_per_iter": 4,
        "horizon": 40,
        "space": "restrictive",
        "eval": {"episodes": 2},
        "value": {"hidden": [16, 16]},
        "checkpoint_every": 1,
    })
}

fn worker(
    q: &Arc<NatsJobs>,
    name: &str,
    dir: &std::path::Path,
    stop: Arc<std::sync::atomic::AtomicBool>,
) -> jobs::Worker {
    let source = jobs::QueueSource::new(q.clone(), Arc::new(NoDemoFiles), "nats-test");
    let config = jobs::WorkerConfig {
        name: name.into(),
        lease_s: 30.0,
        threads: 1,
        poll_s: 0.2,
        once: true,
        work_dir: dir.to_path_buf(),
        nice: None,
        progress_bars: false,
    };
    jobs::Worker::new(config, Arc::new(source), stop, Arc::new(SystemClock))
}

#[test]
fn a_worker_on_the_queue_resumes_a_handed_back_job_from_its_checkpoint_to_the_uninterrupted_result() {
    use std::sync::atomic::{AtomicBool, Ordering};
    let server = NatsServer::start();
    let bus = bus(&server, "daemon");
    let q = Arc::new(queue(&bus, 30.0));
    let iterations = 6;
    let req = JobRequest {
        demos: vec![],
        config: small_npg(iterations),
        name: Some("resumable".into()),
        ..Default::default()
    };
    let job = q.create(req).unwrap();
    let dir = tempfile::tempdir().unwrap();

    // The first worker is stopped once it has checkpointed: it hands the job back.
    let stop = Arc::new(AtomicBool::new(false));
    let first = worker(&q, "first", &dir.path().join("first"), stop.clone());
    let running = std::thread::spawn(move || first.run(|_| {}).unwrap());
    let deadline = Instant::now() + Duration::from_secs(120);
    while q.get(job.id).unwrap().checkpoint_iterations.unwrap_or(0) < 2 {
        assert!(Instant::now() < deadline, "no checkpoint: {:?}", q.get(job.id).unwrap());
        std::thread::sleep(Duration::from_millis(50));
    }
    stop.store(true, Ordering::Relaxed);
    let outcomes = running.join().unwrap();
    assert_eq!(outcomes, [jobs::JobOutcome::Released { job: job.id }]);
    let handed_back = q.get(job.id).unwrap();
    assert_eq!(handed_back.state, JobState::Queued);
    let checkpointed = handed_back.checkpoint_iterations.unwrap();
    assert!(checkpointed < iterations, "stopped mid-run: {checkpointed}");

    let second = worker(&q, "second", &dir.path().join("second"), Arc::new(AtomicBool::new(false)));
    let outcomes = second.run(|_| {}).unwrap();
    assert_eq!(outcomes, [jobs::JobOutcome::Done { job: job.id }]);
    let done = q.get(job.id).unwrap();
    assert_eq!((done.state, done.attempts, done.lost_leases, done.completions), (JobState::Done, 2, 0, 1));
    assert_eq!(done.completed_by.as_deref(), Some("second (attempt 2)"));
    assert!(done.resumed_from.unwrap() >= checkpointed, "{:?} < {checkpointed}", done.resumed_from);
    assert_eq!(done.curve.points.len(), iterations);

    // Resumed exactly: the same policy as one uninterrupted run of the job's config.
    let mut config = done.config.clone();
    config.threads = 1;
    let uninterrupted = train::train(&config, &[], &()).unwrap();
    let stored = q.result_file(job.id, "policy.json").unwrap();
    let policy = sim::GaussianMlpPolicy::from_json(std::str::from_utf8(&stored).unwrap()).unwrap();
    assert_eq!(policy, uninterrupted.checkpoint.policy);
    let log = q.result_file(job.id, "log.jsonl").unwrap();
    assert_eq!(String::from_utf8(log).unwrap().lines().count(), iterations);
    assert_eq!(messages_left(&bus), 0);
}
