//! The multi-machine path end to end, as real processes: a 3-node NATS JetStream cluster
//! (replicas 3), two capture daemons (stations `a` and `b`) and two `dexrec worker`s on it.
//! Both stations record; both list every demo and hear of the other's live. A job is queued;
//! mid-training its worker is SIGKILLed and so is one NATS node; the job still finishes exactly
//! once (attempt 2, resumed from its checkpoint) with a `policy.json` byte-equal to an
//! uninterrupted run's, and no demo is lost or duplicated. A job queued the moment its queue
//! stream's leader dies is queued, once.

mod common;

use std::collections::BTreeSet;
use std::process::{Child, Command, Stdio};
use std::sync::Arc;
use std::time::{Duration, Instant};

use common::nats::NatsCluster;
use common::{Daemon, NoDemos, tiny_config};
use serde_json::{Value, json};

/// `dexrec serve` as station `name` on the cluster.
fn station(dir: &std::path::Path, name: &str, nats: &str) -> Daemon {
    Daemon::start(
        &dir.join(name),
        &["--station", name, "--nats", nats, "--nats-replicas", "3", "--nats-lease-s", "4", "--workers", "0"],
    )
}

/// A worker process, SIGKILLed when dropped (a failing test leaves none behind).
struct WorkerProc(Child);

impl Drop for WorkerProc {
    fn drop(&mut self) {
        kill9(&mut self.0);
    }
}

fn start_worker(name: &str, nats: &str, work: &std::path::Path) -> WorkerProc {
    let child = Command::new(env!("CARGO_BIN_EXE_dexrec-e2e"))
        .args(["worker", "--nats", nats, "--nats-replicas", "3", "--name", name, "--lease-s", "4"])
        .args(["--poll-s", "0.2", "--threads", "1", "--work-dir"])
        .arg(work)
        .stdout(Stdio::null())
        .stderr(Stdio::inherit())
        .spawn()
        .expect("start dexrec worker");
    WorkerProc(child)
}

fn kill9(child: &mut Child) {
    let _ = Command::new("kill").args(["-9", &child.id().to_string()]).status();
    let _ = child.wait();
}

/// Records and saves one episode through the REST control route; the stored record.
fn record(d: &Daemon, steps: u64) -> Value {
    let ok = |(code, r): (u16, Value)| {
        assert_eq!(code, 200, "{r}");
        r
    };
    ok(d.control(json!({"cmd": "reset", "mode": "restrictive"})));
    ok(d.control(json!({"cmd": "start", "operator": "tester"})));
    d.wait_status("steps", |s| s["progress"]["steps"].as_u64().unwrap_or(0) >= steps);
    ok(d.control(json!({"cmd": "stop"})));
    let saved = ok(d.control(json!({"cmd": "save", "tags": ["cluster"]})));
    let demo = saved["demo"].clone();
    assert!(demo["id"].is_i64(), "{saved}");
    demo
}

fn demo_ids(d: &Daemon) -> Vec<i64> {
    d.get_json("/api/demos").as_array().unwrap().iter().map(|r| r["id"].as_i64().unwrap()).collect()
}

/// Waits for a `demos_changed` message on a station's websocket.
fn wait_demos_changed(ws: &mut tungstenite::WebSocket<tungstenite::stream::MaybeTlsStream<std::net::TcpStream>>) {
    let t = Instant::now();
    loop {
        assert!(t.elapsed() < Duration::from_secs(20), "no demos_changed message");
        let m: Value = serde_json::from_str(ws.read().unwrap().to_text().unwrap()).unwrap();
        if m["type"] == "demos_changed" {
            return;
        }
    }
}

#[test]
fn two_stations_and_two_workers_on_a_three_node_cluster_survive_a_killed_worker_and_node() {
    let mut cluster = NatsCluster::start();
    let nats = cluster.urls().join(",");
    let dir = tempfile::tempdir().unwrap();
    let a = station(dir.path(), "a", &nats);
    let b = station(dir.path(), "b", &nats);

    // Both stations record; b's page hears of a's demo as it is saved (no polling).
    let (mut ws_b, _) = tungstenite::connect(b.ws_url()).expect("b's websocket connects");
    let mut saved = vec![record(&a, 60)];
    wait_demos_changed(&mut ws_b);
    saved.push(record(&b, 80));
    saved.push(record(&a, 100));
    for (d, st) in [(&a, "a"), (&b, "b")] {
        let listed = d.get_json("/api/demos");
        let stations: Vec<&str> = listed.as_array().unwrap().iter().map(|r| r["station"].as_str().unwrap()).collect();
        assert_eq!(stations, ["a", "b", "a"], "station {st} lists every station's demos, newest first: {listed}");
    }
    let ids: Vec<i64> = saved.iter().map(|r| r["id"].as_i64().unwrap()).collect();
    assert_eq!(demo_ids(&a), ids.iter().rev().copied().collect::<Vec<_>>());
    // A demo of station a downloads from station b, byte for byte what a serves.
    let from_a = a.get(&format!("/api/demos/{}/file", ids[0]));
    let from_b = b.get(&format!("/api/demos/{}/file", ids[0]));
    assert_eq!((from_a.0, from_b.0), (200, 200));
    assert_eq!(from_a.1, from_b.1);

    // A job on every station's demos, queued on b; two workers on the cluster.
    let iterations = 16;
    let (code, job) =
        b.post_json("/api/jobs", &json!({"demos": ids, "config": tiny_config(iterations), "name": "chaos"}));
    assert_eq!(code, 201, "{job}");
    let id = job["id"].as_i64().unwrap();
    let mut w1 = start_worker("w1", &nats, &dir.path().join("w1"));
    let mut w2 = start_worker("w2", &nats, &dir.path().join("w2"));
    let limit = Duration::from_secs(180);
    let path = format!("/api/jobs/{id}");
    let before = a.wait_json(&path, "a checkpoint", limit, |j| j["checkpoint_iterations"].as_u64().unwrap_or(0) >= 2);
    assert_eq!(before["state"], "running", "{before}");
    assert!(before["progress"]["iteration"].as_u64().unwrap() < iterations as u64, "mid-training: {before}");
    let holder = before["worker"].as_str().unwrap().to_string();
    let (victim, survivor) = if holder == "w1" { (&mut w1, "w2") } else { (&mut w2, "w1") };
    kill9(&mut victim.0);
    // One node of three goes too: replicas 3 keep every stream and bucket.
    let node = cluster.meta_leader().unwrap_or(0);
    cluster.kill(node);

    // Stations keep recording and listing with a node down.
    saved.push(record(&b, 60));
    let done = a.wait_json(&path, "the job done", Duration::from_secs(300), |j| {
        j["state"] != "queued" && j["state"] != "running"
    });
    assert_eq!(done["state"], "done", "{done}");
    assert_eq!(done["attempts"], 2, "redelivered once after the killed worker's lease: {done}");
    assert_eq!(done["completions"], 1, "{done}");
    assert_eq!(done["completed_by"], format!("{survivor} (attempt 2)"), "{done}");
    assert!(done["resumed_from"].as_u64().unwrap() >= 2, "resumed from the checkpoint: {done}");
    let (code, policy) = b.get(&format!("/api/jobs/{id}/files/policy.json"));
    assert_eq!(code, 200);

    // The same job, uninterrupted, writes the same policy.json, byte for byte.
    let (code, again) = a.post_json("/api/jobs", &json!({"demos": ids, "config": tiny_config(iterations)}));
    assert_eq!(code, 201, "{again}");
    let again = again["id"].as_i64().unwrap();
    let clean = b.wait_json(&format!("/api/jobs/{again}"), "the rerun done", limit, |j| j["state"] == "done");
    assert_eq!((clean["attempts"].as_u64(), clean["completions"].as_u64()), (Some(1), Some(1)), "{clean}");
    let (_, reference) = a.get(&format!("/api/jobs/{again}/files/policy.json"));
    assert!(policy == reference, "the killed-and-resumed job's policy.json differs from an uninterrupted run's");

    // No demo lost or duplicated, on either station.
    let all: Vec<i64> = saved.iter().map(|r| r["id"].as_i64().unwrap()).rev().collect();
    for d in [&a, &b] {
        let listed = demo_ids(d);
        assert_eq!(listed, all, "every saved demo once");
        assert_eq!(listed.iter().collect::<BTreeSet<_>>().len(), listed.len());
    }
    let shas: BTreeSet<String> =
        b.get_json("/api/demos").as_array().unwrap().iter().map(|r| r["sha256"].as_str().unwrap().into()).collect();
    assert_eq!(shas.len(), saved.len());
}

/// `f` until it gives `Some`, for up to 30 s while the cluster recovers.
fn eventually<T>(what: &str, mut f: impl FnMut() -> Option<T>) -> T {
    let t = Instant::now();
    loop {
        if let Some(v) = f() {
            return v;
        }
        assert!(t.elapsed() < Duration::from_secs(30), "{what}: nothing after 30 s");
        std::thread::sleep(Duration::from_millis(200));
    }
}

#[test]
fn a_job_queued_as_its_queue_streams_leader_dies_is_queued_once() {
    use jobs::JobQueue;
    let mut cluster = NatsCluster::start();
    let options = natsbus::NatsOptions { replicas: 3, ..natsbus::NatsOptions::new(cluster.urls().join(","), "queue") };
    let bus = Arc::new(natsbus::Bus::connect(options).expect("connect to the cluster"));
    let q = jobs::NatsJobs::open(bus.clone(), 30.0, Arc::new(NoDemos), Arc::new(clock::SystemClock))
        .expect("open the job queue");
    let npg = || jobs::JobRequest {
        demos: vec![],
        config: json!({"algorithm": "npg", "iterations": 2}),
        name: None,
        ..Default::default()
    };
    let first = q.create(npg()).expect("job 1 queues on a whole cluster");
    let stream_info = || {
        bus.block_on(async {
            let mut stream = bus.jetstream().get_stream("dexrec_jobs").await.ok()?;
            stream.info().await.ok().map(|i| (i.state.messages, i.cluster.as_ref().and_then(|c| c.leader.clone())))
        })
    };
    let leader = eventually("the queue stream's leader", || stream_info().and_then(|(_, l)| l));
    let node = (0..NatsCluster::SIZE).find(|&i| cluster.name(i) == leader).expect("the leader is a node");
    cluster.kill(node);

    // Queued at once, while the stream's other two replicas elect a leader.
    let t = Instant::now();
    let second = q.create(npg()).expect("a job queues while the queue stream elects a new leader");
    eprintln!("job 2 queued {:.2} s after its queue stream's leader {leader} was killed", t.elapsed().as_secs_f64());
    assert_eq!((first.id, second.id), (1, 2));
    assert_eq!(q.get(2).unwrap().state, jobs::JobState::Queued);
    let (messages, new_leader) = eventually("the queue stream's state", || {
        stream_info().and_then(|(m, l)| Some((m, l?))).filter(|(_, l)| *l != leader)
    });
    assert_eq!(messages, 2, "one queue message per job: a retried publish is not stored twice");
    assert_ne!(new_leader, leader);
}
