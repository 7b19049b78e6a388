//! Sessions end to end (`docs/protocol.md`, "Sessions"): a whole corrective session over REST and
//! the websocket — originals armed in the seeded restrictive order, π0 trained by itself, the
//! daemon killed and restarted while it trains, the extras armed at π0's ranked failures, the
//! final policy trained, evaluated and checked against `dexrec eval` — a random one, one on a
//! NATS cluster with a `dexrec worker --nats`, a failed π0 shown and retried, and the refusals
//! (422 naming the field, 409 naming the running session, reset and start off the session's
//! state).

mod common;

use std::process::{Child, Command, Stdio};
use std::time::Duration;

use common::Daemon;
use common::nats::NatsCluster;
use common::ws::{Ws, cmd, connect};
use serde_json::{Value, json};
use sim::{InitSpace, InitState};

/// A tiny training for both jobs: BC, 2 DAPG iterations of 4 short trajectories.
fn tiny_train() -> Value {
    common::tiny_config(2)
}

const LIMIT: Duration = Duration::from_secs(240);

fn init_of(v: &Value) -> InitState {
    serde_json::from_value(v.clone()).unwrap()
}

fn session(d: &Daemon, id: i64) -> Value {
    d.get_json(&format!("/api/sessions/{id}"))
}

fn wait_stage(d: &Daemon, id: i64, stage: &str) -> Value {
    d.wait_json(&format!("/api/sessions/{id}"), &format!("stage {stage}"), LIMIT, |s| {
        assert_ne!(s["stage"], "failed", "{s}");
        s["stage"] == stage
    })
}

/// Arms the session's next state over the websocket, records from it and saves; returns the
/// armed state and the demo.
fn record_next(d: &Daemon, ws: &mut Ws, label: &str) -> (InitState, Value) {
    let r = cmd(ws, 1, json!({"cmd": "reset", "mode": "session"}));
    assert_eq!(r["ok"], true, "{r}");
    assert_eq!(r["result"]["mode"], "session", "{r}");
    let armed = init_of(&r["result"]["init"]);
    let r = cmd(ws, 2, json!({"cmd": "start", "operator": "tester"}));
    assert_eq!(r["ok"], true, "start from the session's state ({label}): {r}");
    d.wait_status("steps", |s| s["progress"]["steps"].as_u64().unwrap_or(0) >= 30);
    assert_eq!(cmd(ws, 3, json!({"cmd": "stop"}))["ok"], true);
    let r = cmd(ws, 4, json!({"cmd": "save"}));
    assert_eq!(r["ok"], true, "{r}");
    let demo = r["result"]["demo"].clone();
    assert_eq!(init_of(&demo["init_state"]), armed);
    assert_eq!(demo["mode"], "session");
    (armed, demo)
}

fn tags(demo: &Value) -> Vec<String> {
    demo["tags"].as_array().unwrap().iter().map(|t| t.as_str().unwrap().to_string()).collect()
}

fn post_session(d: &Daemon, body: Value) -> Value {
    let (code, v) = d.post_json("/api/sessions", &body);
    assert_eq!(code, 201, "{v}");
    v
}

/// `dexrec eval` of a policy file on the first `n` full-space states of seed 0.
fn dexrec_eval(policy: &std::path::Path, n: usize) -> f64 {
    let o = Command::new(env!("CARGO_BIN_EXE_dexrec-e2e"))
        .args(["eval", "--policy"])
        .arg(policy)
        .args(["--space", "full", "--episodes", &n.to_string(), "--seed", "0", "--threads", "1", "--json"])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let v: Value = serde_json::from_slice(&o.stdout).unwrap();
    v["success_rate"].as_f64().unwrap()
}

fn job(d: &Daemon, id: &Value) -> Value {
    d.get_json(&format!("/api/jobs/{}", id.as_i64().unwrap()))
}

/// Checks a done session's jobs (each done once, under its session's name) and its final
/// success against `dexrec eval` of the downloaded final policy.
fn check_done(d: &Daemon, s: &Value, dir: &std::path::Path) {
    let id = s["id"].as_i64().unwrap();
    for slot in ["pi0", "ranking", "final", "final_eval"] {
        let j = job(d, &s["jobs"][slot]);
        assert_eq!((j["state"].as_str(), j["completions"].as_u64()), (Some("done"), Some(1)), "{slot}: {j}");
        assert_eq!(j["name"], format!("session {id} {slot}"));
    }
    let jobs = d.get_json("/api/jobs");
    assert_eq!(jobs.as_array().unwrap().len(), 4, "each job was submitted once: {jobs}");
    let policy = d.download(&format!("/api/jobs/{}/files/policy.json", s["jobs"]["final"]));
    assert_eq!(policy.status, 200);
    let path = dir.join(format!("final-{id}.json"));
    std::fs::write(&path, &policy.bytes).unwrap();
    let eval_states = s["request"]["eval_states"].as_u64().unwrap() as usize;
    assert_eq!(s["final_success"].as_f64().unwrap(), dexrec_eval(&path, eval_states), "{s}");
    assert!(s["pi0_success"].as_f64().is_some(), "{s}");
    assert!(s["next"].is_null(), "{s}");
}

#[test]
fn bad_requests_are_refused_naming_the_field_and_the_session_guards_the_station() {
    let dir = tempfile::tempdir().unwrap();
    let d = Daemon::start(dir.path(), &["--workers", "0"]);
    let refused = |body: Value, field: &str| {
        let (code, v) = d.post_json("/api/sessions", &body);
        assert_eq!(code, 422, "{body}: {v}");
        let e = v["error"].as_str().unwrap();
        assert!(e.starts_with(&format!("{field}: ")), "{body}: {e}");
        e.to_string()
    };
    assert_eq!(
        refused(json!({"protocol": "corrective", "originals": 0}), "originals"),
        "originals: 0 is outside 1..=1000 (π0 trains on at least one demo)"
    );
    let e = refused(json!({"protocol": "corrective", "extras": 21, "eval_states": 20}), "extras");
    assert!(e.contains("more than eval_states (20)"), "{e}");
    assert!(refused(json!({"protocol": "sideways"}), "protocol").contains("unknown variant `sideways`"));
    refused(json!({"protocol": "random", "eval_states": 10_001}), "eval_states");
    refused(json!({"protocol": "random", "train": {"bc": {"epoch": 2}}}), "train.bc.epoch");
    refused(json!({"protocol": "random", "train": {"iterations": 100_000}}), "train.iterations = 100000");
    assert_eq!(d.post_text("/api/sessions", "{").0, 400);

    let mut ws = connect(&d);
    let r = cmd(&mut ws, 1, json!({"cmd": "reset", "mode": "session"}));
    assert_eq!(r["ok"], false);
    assert!(r["error"].as_str().unwrap().starts_with("no session is running"), "{r}");

    let s =
        post_session(&d, json!({"protocol": "corrective", "originals": 2, "extras": 2, "eval_states": 20, "seed": 7}));
    let id = s["id"].as_i64().unwrap();
    assert_eq!(
        (s["stage"].as_str(), s["originals"].clone()),
        (Some("originals"), json!({"done": 0, "of": 2, "demos": []}))
    );
    assert_eq!(s["next"]["label"], "original 1 of 2");
    assert_eq!(s["jobs"], json!({"pi0": null, "ranking": null, "final": null, "final_eval": null}));
    assert_eq!(s["request"]["train"]["bc"]["epochs"], 5, "hand_dapg's BC: {s}");
    assert_eq!(s["request"]["train"]["traj_per_iter"], 200, "hand_dapg's trajectories: {s}");
    let (code, v) = d.post_json("/api/sessions", &json!({"protocol": "random"}));
    assert_eq!(code, 409, "{v}");
    assert!(v["error"].as_str().unwrap().starts_with(&format!("session {id} is running (stage originals)")), "{v}");
    assert_eq!(d.get_json("/api/sessions").as_array().unwrap().len(), 1);
    assert_eq!(d.get("/api/sessions/99").0, 404);

    // Recording off the session's state is refused with what it expects.
    assert_eq!(cmd(&mut ws, 2, json!({"cmd": "reset", "mode": "full"}))["ok"], true);
    let r = cmd(&mut ws, 3, json!({"cmd": "start"}));
    assert_eq!(r["ok"], false, "{r}");
    let e = r["error"].as_str().unwrap();
    assert!(e.starts_with(&format!("session {id} expects original 1 of 2")), "{e}");
    let r = cmd(&mut ws, 4, json!({"cmd": "reset", "mode": "session"}));
    assert_eq!(init_of(&r["result"]["init"]), InitSpace::Restrictive.sample_n(2, 7)[0]);
    assert_eq!(d.post_json(&format!("/api/sessions/{id}/retry"), &json!({})).0, 409, "not failed");

    // Cancelled: the station is free again.
    let (code, v) = d.post_json(&format!("/api/sessions/{id}/cancel"), &json!({}));
    assert_eq!((code, v["stage"].as_str()), (200, Some("cancelled")), "{v}");
    assert_eq!(d.post_json(&format!("/api/sessions/{id}/cancel"), &json!({})).0, 409);
    assert_eq!(cmd(&mut ws, 5, json!({"cmd": "reset", "mode": "full"}))["ok"], true);
    assert_eq!(cmd(&mut ws, 6, json!({"cmd": "start"}))["ok"], true);
}

#[test]
fn a_corrective_session_runs_to_the_final_policy_through_a_daemon_restart() {
    let dir = tempfile::tempdir().unwrap();
    let data = dir.path().join("data");
    // No worker at first: π0 waits in the queue, so the daemon is killed at a known point, with
    // π0 queued for training; the daemon comes back with a worker that trains it.
    let mut d = Daemon::start(&data, &["--workers", "0"]);
    let seed = 11;
    let s = post_session(
        &d,
        json!({"protocol": "corrective", "originals": 2, "extras": 2, "eval_states": 20, "seed": seed, "train": tiny_train()}),
    );
    let id = s["id"].as_i64().unwrap();
    let mut ws = connect(&d);
    let originals = InitSpace::Restrictive.sample_n(2, seed);
    let (first, demo) = record_next(&d, &mut ws, "original 1");
    assert_eq!(first, originals[0]);
    assert_eq!(tags(&demo), [format!("session:{id}"), "original".into()]);
    assert_eq!(session(&d, id)["next"]["label"], "original 2 of 2");
    // A deleted original is asked for again, and a page hears of it as it happens.
    let mut viewer = connect(&d);
    assert_eq!(d.delete(&format!("/api/demos/{}", demo["id"])), 204);
    let live = loop {
        let m: Value = serde_json::from_str(viewer.read().unwrap().to_text().unwrap()).unwrap();
        if m["type"] == "session" {
            break m["session"].clone();
        }
    };
    assert_eq!(
        (live["originals"]["done"].as_u64(), live["next"]["label"].as_str()),
        (Some(0), Some("original 1 of 2"))
    );
    drop(viewer);
    let (again, _) = record_next(&d, &mut ws, "original 1 again");
    assert_eq!(again, originals[0]);
    let (second, _) = record_next(&d, &mut ws, "original 2");
    assert_eq!(second, originals[1]);

    // π0 is queued by itself; the daemon dies while it trains and comes back.
    let s = wait_stage(&d, id, "training_pi0");
    let pi0 = s["jobs"]["pi0"].clone();
    assert_eq!(job(&d, &pi0)["demos"], json!(s["originals"]["demos"]));
    let r = cmd(&mut ws, 5, json!({"cmd": "reset", "mode": "session"}));
    assert!(r["error"].as_str().unwrap().contains("π0 is training"), "{r}");
    drop(ws);
    assert_eq!(job(&d, &pi0)["state"], "queued");
    d.kill9();
    let d = Daemon::start(&data, &["--workers", "1", "--worker-threads", "1"]);
    let s = session(&d, id);
    assert!(["training_pi0", "ranking", "extras"].contains(&s["stage"].as_str().unwrap()), "resumed: {s}");
    assert_eq!(s["jobs"]["pi0"], pi0);

    // The queue is π0's ranked failures; the extras are armed at them in rank order.
    let s = wait_stage(&d, id, "extras");
    let ranking = job(&d, &s["jobs"]["ranking"]);
    assert_eq!(ranking["kind"], "rank");
    assert_eq!(
        ranking["rank"],
        json!({"policy_job": pi0, "eval": {"space": "full", "count": 20, "seed": 0}, "worst": 2})
    );
    let file: Value =
        serde_json::from_slice(&d.download(&format!("/api/jobs/{}/files/ranking.json", ranking["id"])).bytes).unwrap();
    let ranked: Vec<InitState> = file["entries"].as_array().unwrap().iter().map(|e| init_of(&e["init"])).collect();
    let queue: Vec<InitState> = s["queue"].as_array().unwrap().iter().map(|e| init_of(&e["init"])).collect();
    assert_eq!(queue, ranked);
    assert_eq!(queue.len(), 2);
    assert_eq!(s["pi0_success"], file["success_rate"]);
    assert_eq!(s["queue"][0]["rank"], 1);
    assert_eq!(s["next"]["label"], "extra 1 of 2");
    // "Watch π0 here": π0's rollout from the first entry, its return the ranking's.
    let watch = d.get_json(&format!("/api/sessions/{id}/queue/1/rollout?summary=true"));
    let (watched, ranked) = (watch["total_return"].as_f64().unwrap(), s["queue"][0]["pi0_return"].as_f64().unwrap());
    assert!((watched - ranked).abs() < 1e-6, "π0's rollout returned {watched}, the ranking says {ranked}");
    assert_eq!(d.get(&format!("/api/sessions/{id}/queue/3/rollout")).0, 404);
    let mut ws = connect(&d);
    for (i, want) in queue.iter().enumerate() {
        let (armed, demo) = record_next(&d, &mut ws, "extra");
        assert_eq!(armed, *want, "extra {i}");
        assert_eq!(tags(&demo), [format!("session:{id}"), "extra".into()]);
        assert_eq!(session(&d, id)["queue"][i]["answered_by"], demo["id"]);
    }
    let s = wait_stage(&d, id, "done");
    let fin = job(&d, &s["jobs"]["final"]);
    let trained: Vec<i64> = fin["demos"].as_array().unwrap().iter().map(|v| v.as_i64().unwrap()).collect();
    let mut want: Vec<i64> = s["originals"]["demos"].as_array().unwrap().iter().map(|v| v.as_i64().unwrap()).collect();
    want.extend(s["extras"]["demos"].as_array().unwrap().iter().map(|v| v.as_i64().unwrap()));
    assert_eq!(trained, want, "the final job trains on originals + extras");
    check_done(&d, &s, dir.path());
}

#[test]
fn a_random_session_asks_for_seeded_full_space_extras() {
    let dir = tempfile::tempdir().unwrap();
    let d = Daemon::start(dir.path(), &["--workers", "1", "--worker-threads", "1"]);
    let s = post_session(
        &d,
        json!({"protocol": "random", "originals": 1, "extras": 2, "eval_states": 5, "seed": 3, "train": tiny_train()}),
    );
    let id = s["id"].as_i64().unwrap();
    let mut ws = connect(&d);
    assert_eq!(record_next(&d, &mut ws, "original").0, InitSpace::Restrictive.sample_n(1, 3)[0]);
    let s = wait_stage(&d, id, "extras");
    assert!(s["queue"].as_array().unwrap().is_empty(), "{s}");
    let extras = InitSpace::Full.sample_n(2, 4);
    for want in &extras {
        assert_eq!(record_next(&d, &mut ws, "extra").0, *want);
    }
    let s = wait_stage(&d, id, "done");
    assert_eq!(job(&d, &s["jobs"]["ranking"])["rank"]["worst"], 0, "random: π0 is only evaluated");
    check_done(&d, &s, dir.path());
}

/// A worker process, SIGKILLed when dropped.
struct WorkerProc(Child);

impl Drop for WorkerProc {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

#[test]
fn a_corrective_session_on_a_nats_cluster_with_one_worker() {
    let cluster = NatsCluster::start();
    let nats = cluster.urls().join(",");
    let dir = tempfile::tempdir().unwrap();
    let d = Daemon::start(
        &dir.path().join("station"),
        &["--station", "a", "--nats", &nats, "--nats-replicas", "3", "--nats-lease-s", "4", "--workers", "0"],
    );
    let _worker = WorkerProc(
        Command::new(env!("CARGO_BIN_EXE_dexrec-e2e"))
            .args(["worker", "--nats", &nats, "--nats-replicas", "3", "--name", "w", "--lease-s", "4"])
            .args(["--poll-s", "0.2", "--threads", "1", "--work-dir"])
            .arg(dir.path().join("work"))
            .stdout(Stdio::null())
            .stderr(Stdio::inherit())
            .spawn()
            .expect("start dexrec worker"),
    );
    let s = post_session(
        &d,
        json!({"protocol": "corrective", "originals": 1, "extras": 1, "eval_states": 5, "seed": 2, "train": tiny_train()}),
    );
    let id = s["id"].as_i64().unwrap();
    let mut ws = connect(&d);
    assert_eq!(record_next(&d, &mut ws, "original").0, InitSpace::Restrictive.sample_n(1, 2)[0]);
    let s = wait_stage(&d, id, "extras");
    assert_eq!(s["next"]["init"], s["queue"][0]["init"]);
    record_next(&d, &mut ws, "extra");
    let s = wait_stage(&d, id, "done");
    check_done(&d, &s, dir.path());
}

#[test]
fn a_failed_job_shows_its_error_and_retry_queues_it_again() {
    let dir = tempfile::tempdir().unwrap();
    let data = dir.path().join("data");
    let d = Daemon::start(&data, &["--workers", "0"]);
    let s = post_session(
        &d,
        json!({"protocol": "corrective", "originals": 1, "extras": 1, "eval_states": 5, "seed": 5, "train": tiny_train()}),
    );
    let id = s["id"].as_i64().unwrap();
    let mut ws = connect(&d);
    let (_, demo) = record_next(&d, &mut ws, "original");
    let s = wait_stage(&d, id, "training_pi0");
    let first = s["jobs"]["pi0"].as_i64().expect("π0 queued");
    // π0 cannot train: its only demo's file is damaged on disk before a worker asks for it.
    let file = data.join("demos").join(demo["file"].as_str().unwrap());
    let good = std::fs::read(&file).unwrap();
    std::fs::write(&file, b"not an episode any more").unwrap();
    let _worker = WorkerProc(
        Command::new(env!("CARGO_BIN_EXE_dexrec-e2e"))
            .args(["worker", "--server", &d.base, "--token", common::TOKEN, "--name", "w", "--threads", "1"])
            .args(["--poll-s", "0.2", "--work-dir"])
            .arg(dir.path().join("work"))
            .stdout(Stdio::null())
            .stderr(Stdio::inherit())
            .spawn()
            .expect("start dexrec worker"),
    );
    let s = d.wait_json(&format!("/api/sessions/{id}"), "stage failed", LIMIT, |s| s["stage"] == "failed");
    let error = s["error"].as_str().unwrap();
    assert!(error.starts_with(&format!("π0's training (job {first}) failed: ")), "{s}");
    assert!(error.contains(&format!("demo {}", demo["id"])), "the error names the demo: {error}");
    assert_eq!(job(&d, &s["jobs"]["pi0"])["state"], "failed", "{s}");
    // A failed session still holds the station; reset in mode session says why.
    let r = cmd(&mut ws, 5, json!({"cmd": "reset", "mode": "session"}));
    assert!(r["error"].as_str().unwrap().contains("it failed"), "{r}");

    // Repaired and retried: π0 is queued again under a new name and the session moves on.
    std::fs::write(&file, &good).unwrap();
    let (code, s) = d.post_json(&format!("/api/sessions/{id}/retry"), &json!({}));
    assert_eq!((code, s["stage"].as_str()), (200, Some("training_pi0")), "{s}");
    assert!(s["error"].is_null(), "{s}");
    let second = s["jobs"]["pi0"].as_i64().expect("π0 queued again");
    assert_ne!(second, first);
    assert_eq!(job(&d, &s["jobs"]["pi0"])["name"], format!("session {id} pi0 (attempt 2)"));
    let s = wait_stage(&d, id, "extras");
    assert_eq!(job(&d, &json!(second))["state"], "done");
    assert_eq!(job(&d, &json!(first))["state"], "failed", "the failed attempt stays as it was");
    assert_eq!(s["queue"].as_array().unwrap().len(), 1, "{s}");
}
