//! The daemon over real HTTP and websockets, as separate processes: control, store, auth,
//! uploads, bad input, crash recovery, many viewers.

mod common;

use std::time::{Duration, Instant};

use common::{Daemon, TOKEN};
use serde_json::{Value, json};
use tungstenite::Message;

fn record_one(d: &Daemon, ws: &mut common::ws::Ws, steps_at_least: u64) -> Value {
    let r = common::ws::cmd(ws, 1, json!({"cmd": "reset", "mode": "restrictive"}));
    assert_eq!(r["ok"], true, "{r}");
    let r = common::ws::cmd(ws, 2, json!({"cmd": "start", "operator": "tester"}));
    assert_eq!(r["ok"], true, "{r}");
    d.wait_status("steps", |s| s["progress"]["steps"].as_u64().unwrap_or(0) >= steps_at_least);
    let r = common::ws::cmd(ws, 3, json!({"cmd": "stop"}));
    assert_eq!(r["ok"], true, "{r}");
    let r = common::ws::cmd(ws, 4, json!({"cmd": "save", "tags": ["e2e"]}));
    assert_eq!(r["ok"], true, "{r}");
    r["result"]["demo"].clone()
}

#[test]
fn record_list_download_upload_delete_over_http_and_websocket() {
    let dir = tempfile::tempdir().unwrap();
    let d = Daemon::start(dir.path(), &[]);

    // Auth: health is open, everything else needs the token.
    assert_eq!(common::status_body(ureq::get(&d.url("/api/health")).call()).0, 200);
    assert_eq!(common::status_body(ureq::get(&d.url("/api/status")).call()).0, 401);
    assert_eq!(common::status_body(ureq::get(&d.url("/api/demos")).set("Authorization", "Bearer nope").call()).0, 401);
    assert_eq!(common::status_body(ureq::get(&d.url("/api/demos?token=nope")).call()).0, 401);
    assert_eq!(common::status_body(ureq::get(&d.url(&format!("/api/demos?token={TOKEN}"))).call()).0, 200);
    assert!(tungstenite::connect(d.ws_url().replace(TOKEN, "nope")).is_err(), "websocket refused without the token");

    let mut ws = common::ws::connect(&d);
    // A malformed message gets an error reply and the session and daemon carry on.
    ws.send(Message::text("{not json")).unwrap();
    let e: Value = loop {
        let m: Value = serde_json::from_str(ws.read().unwrap().to_text().unwrap()).unwrap();
        if m["type"] == "error" {
            break m;
        }
    };
    assert!(e["error"].as_str().unwrap().contains("not valid JSON"), "{e}");
    let r = common::ws::cmd(&mut ws, 9, json!({"cmd": "fly"}));
    assert_eq!(r["type"], "error");
    let r = common::ws::cmd(&mut ws, 10, json!({"cmd": "save"}));
    assert_eq!(r["ok"], false, "saving with nothing recorded is refused: {r}");
    assert_eq!(common::ws::cmd(&mut ws, 11, json!({"cmd": "ping"}))["ok"], true);

    let demo = record_one(&d, &mut ws, 60);
    let id = demo["id"].as_i64().unwrap();
    let steps = demo["steps"].as_i64().unwrap();
    assert!(steps >= 60, "{demo}");
    assert_eq!(demo["operator"], "tester");
    assert!(demo["tags"].as_array().unwrap().contains(&json!("e2e")));

    let list = d.get_json("/api/demos");
    assert_eq!(list.as_array().unwrap().len(), 1);
    assert_eq!(d.get_json(&format!("/api/demos/{id}"))["sha256"], demo["sha256"]);

    // Download both formats and check what they hold.
    let (code, mcap) = d.get(&format!("/api/demos/{id}/file?format=mcap"));
    assert_eq!(code, 200);
    let ep = recordings::EpisodeReader::from_bytes(&mcap, "download", recordings::ReadMode::Strict).unwrap();
    assert_eq!(ep.steps.len() as i64, steps);
    assert!(ep.end.is_some());
    assert!(!ep.frames.is_empty(), "raw frames are stored with the episode");
    let (code, pickle) = d.get(&format!("/api/demos/{id}/file?format=dapg"));
    assert_eq!(code, 200);
    let demos = recordings::read_dapg_pickle(&pickle).unwrap();
    assert_eq!(demos.len(), 1);
    assert_eq!(demos[0].actions.len() as i64, steps);
    assert_eq!(d.get(&format!("/api/demos/{id}/file?format=zip")).0, 400);
    assert_eq!(d.get("/api/demos/999/file").0, 404);

    // Upload: the downloaded episode and pickle are accepted...
    let (code, body) = d.upload(&mcap);
    assert_eq!(code, 201, "{body}");
    let (code, body) = d.upload(&pickle);
    assert_eq!(code, 201, "{body}");
    assert_eq!(d.get_json("/api/demos").as_array().unwrap().len(), 3);
    // ...and bad uploads are refused with nothing stored.
    let truncated = &mcap[..mcap.len() / 2];
    let mut nan_pickle = pickle.clone();
    let at = nan_pickle.len() / 2;
    nan_pickle[at..at + 8].copy_from_slice(&f64::NAN.to_le_bytes());
    let big = vec![0u8; 65 * 1024 * 1024];
    for (what, bytes) in [
        ("truncated mcap", truncated.to_vec()),
        ("garbage", b"hello world, not a demo".to_vec()),
        ("empty", Vec::new()),
        ("nan pickle", nan_pickle),
        ("truncated pickle", pickle[..pickle.len() / 3].to_vec()),
        ("oversized", big),
    ] {
        let r = ureq::post(&d.url("/api/demos")).set("Authorization", &format!("Bearer {TOKEN}")).send_bytes(&bytes);
        let code = match r {
            Ok(resp) => resp.status(),
            Err(ureq::Error::Status(c, _)) => c,
            // The daemon answers 413 as soon as the body passes the limit and closes the
            // connection; a client still sending can see the close (broken pipe) before the answer.
            Err(ureq::Error::Transport(t)) if what == "oversized" && t.kind() == ureq::ErrorKind::Io => 413,
            Err(e) => panic!("{what}: {e}"),
        };
        assert!((400..500).contains(&code), "{what}: got {code}");
    }
    assert_eq!(d.get_json("/api/demos").as_array().unwrap().len(), 3, "nothing stored from bad uploads");

    // Delete.
    assert_eq!(d.delete(&format!("/api/demos/{id}")), 204);
    assert_eq!(d.delete(&format!("/api/demos/{id}")), 404);
    assert_eq!(d.get(&format!("/api/demos/{id}")).0, 404);
    assert_eq!(d.get_json("/api/demos").as_array().unwrap().len(), 2);
    // Still alive after all of it.
    assert_eq!(common::ws::cmd(&mut ws, 12, json!({"cmd": "ping"}))["ok"], true);
}

#[test]
fn a_saved_demo_replays_to_its_recorded_observations() {
    let dir = tempfile::tempdir().unwrap();
    let d = Daemon::start(dir.path(), &[]);
    let mut ws = common::ws::connect(&d);
    let demo = record_one(&d, &mut ws, 80);
    let (_, mcap) = d.get(&format!("/api/demos/{}/file", demo["id"]));
    let ep = recordings::EpisodeReader::from_bytes(&mcap, "demo", recordings::ReadMode::Strict).unwrap();
    let model = sim::AdroitModel::load().unwrap();
    let mut env = sim::RelocateEnv::new(&model);
    let obs0 = env.reset(ep.meta.relocate_init().unwrap()).unwrap();
    assert_eq!(obs0.0.to_vec(), ep.steps[0].obs, "the first observation is the reset observation");
    for (t, s) in ep.steps.iter().enumerate() {
        assert_eq!(env.observation().0.to_vec(), s.obs, "observation {t}");
        let out = env.step(&sim::Action::from_slice(&s.action).unwrap()).unwrap();
        assert_eq!(out.reward, s.reward, "reward {t}");
        assert_eq!(out.goal_achieved, s.goal_achieved);
    }
}

#[test]
fn kill_9_while_recording_keeps_saved_demos_and_recovers_the_interrupted_one() {
    let dir = tempfile::tempdir().unwrap();
    let mut d = Daemon::start(dir.path(), &[]);
    let mut ws = common::ws::connect(&d);
    let saved = record_one(&d, &mut ws, 40);
    assert_eq!(common::ws::cmd(&mut ws, 20, json!({"cmd": "reset", "mode": "full"}))["ok"], true);
    assert_eq!(common::ws::cmd(&mut ws, 21, json!({"cmd": "start"}))["ok"], true);
    // Record past two flush intervals, then kill without warning.
    d.wait_status("recording 250 steps", |s| s["progress"]["steps"].as_u64().unwrap_or(0) >= 250);
    d.kill9();
    drop(ws);

    let d = Daemon::start(dir.path(), &[]);
    let list = d.get_json("/api/demos");
    let list = list.as_array().unwrap();
    assert_eq!(list.len(), 2, "{list:?}");
    let first = list.iter().find(|r| r["id"] == saved["id"]).unwrap();
    assert_eq!(first["sha256"], saved["sha256"]);
    let (code, bytes) = d.get(&format!("/api/demos/{}/file", saved["id"]));
    assert_eq!(code, 200, "checksum verified on download");
    assert_eq!(bytes.len() as i64, saved["bytes"].as_i64().unwrap());
    let recovered = list.iter().find(|r| r["id"] != saved["id"]).unwrap();
    assert_eq!(recovered["complete"], false);
    assert!(recovered["tags"].as_array().unwrap().contains(&json!("incomplete")));
    let steps = recovered["steps"].as_i64().unwrap();
    assert!((100..=400).contains(&steps), "recovered up to the last flush (≥ 1 s of 2.5 s): {steps}");
    let (_, bytes) = d.get(&format!("/api/demos/{}/file", recovered["id"]));
    let ep = recordings::EpisodeReader::from_bytes(&bytes, "recovered", recordings::ReadMode::Recover).unwrap();
    assert_eq!(ep.steps.len() as i64, steps);
}

#[test]
fn twenty_viewers_at_30_hz_leave_the_loop_on_time() {
    let dir = tempfile::tempdir().unwrap();
    let d = Daemon::start(dir.path(), &[]);
    let before = d.get_json("/api/status");
    let stop = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
    let viewers: Vec<_> = (0..20)
        .map(|_| {
            let mut ws = common::ws::connect(&d);
            let stop = stop.clone();
            std::thread::spawn(move || {
                let mut states = 0u64;
                let mut bodies = 0usize;
                while !stop.load(std::sync::atomic::Ordering::Relaxed) {
                    let m: Value = serde_json::from_str(ws.read().unwrap().to_text().unwrap()).unwrap();
                    if m["type"] == "state" {
                        states += 1;
                        bodies = m["bodies"].as_array().unwrap().len();
                    }
                }
                (states, bodies)
            })
        })
        .collect();
    let t = Instant::now();
    std::thread::sleep(Duration::from_secs(3));
    stop.store(true, std::sync::atomic::Ordering::Relaxed);
    let secs = t.elapsed().as_secs_f64();
    let results: Vec<_> = viewers.into_iter().map(|h| h.join().unwrap()).collect();
    let after = d.get_json("/api/status");
    for (states, bodies) in &results {
        assert!(*states > 0);
        assert_eq!(*bodies, 29, "every body pose is streamed");
    }
    let total: u64 = results.iter().map(|r| r.0).sum();
    let st = &after["stats"];
    // Root may use SCHED_FIFO: the loop must then have it (else it must say it has not).
    let uid = std::process::Command::new("id").arg("-u").output().unwrap();
    let root = String::from_utf8_lossy(&uid.stdout).trim() == "0";
    assert_eq!(st["realtime"], json!(root), "the loop is real-time exactly when the process may be: {st}");
    assert!(st["work_p99_us"].as_f64().unwrap() >= st["work_p50_us"].as_f64().unwrap(), "{st}");
    // Snapshots are built on the viewer thread: a tick in the free phase allocates nothing,
    // however many viewers there are.
    assert_eq!(st["allocating_ticks"], json!(0), "free-phase ticks allocated: {st}");
    // Each state names the hand frame that drove it, which arrived before the tick ran, both
    // on the daemon's clock (µs since it started, so within the test's view of its lifetime).
    let frame_us = after["frame"]["host_time_us"].as_i64().expect("a frame drove the state");
    let state_us = after["state_host_us"].as_i64().unwrap();
    let lifetime_us = i64::try_from(d.started.elapsed().as_micros()).unwrap();
    assert!(
        0 < frame_us && frame_us <= state_us && state_us <= lifetime_us,
        "{after} in a daemon {lifetime_us} µs old"
    );
    eprintln!(
        "20 viewers for {secs:.1} s: {:.1} state msgs/s per viewer; loop period p50 {:.3} ms p99 {:.3} ms max {:.3} ms; \
         overruns {} (before: {}); work p50 {:.0} µs; latency p50 {:.2} ms",
        total as f64 / 20.0 / secs,
        st["period_p50_ms"].as_f64().unwrap(),
        st["period_p99_ms"].as_f64().unwrap(),
        st["period_max_ms"].as_f64().unwrap(),
        st["overruns"],
        before["stats"]["overruns"],
        st["work_p50_us"].as_f64().unwrap(),
        st["latency_p50_ms"].as_f64().unwrap()
    );
}

#[test]
fn corrective_resets_walk_the_queue_and_saving_marks_entries_done() {
    let dir = tempfile::tempdir().unwrap();
    let d = Daemon::start(dir.path(), &[]);
    let mut ws = common::ws::connect(&d);
    let r = common::ws::cmd(&mut ws, 1, json!({"cmd": "reset", "mode": "corrective"}));
    assert_eq!(r["ok"], false, "empty queue: {r}");
    let a = json!({"obj_pos": [0.2, -0.2, 0.035], "target_pos": [-0.2, 0.2, 0.3]});
    let b = json!({"obj_pos": [-0.21, 0.18, 0.035], "target_pos": [0.2, -0.15, 0.2]});
    let resp = ureq::post(&d.url("/api/queue"))
        .set("Authorization", &format!("Bearer {TOKEN}"))
        .send_string(&json!([a, b]).to_string())
        .unwrap();
    assert_eq!(resp.status(), 200);
    let bad = ureq::post(&d.url("/api/queue"))
        .set("Authorization", &format!("Bearer {TOKEN}"))
        .send_string("[{\"obj_pos\": [9, 0, 0.035], \"target_pos\": [0, 0, 0.2]}]");
    assert!(matches!(bad, Err(ureq::Error::Status(400, _))), "an off-table state is refused");

    let r = common::ws::cmd(&mut ws, 2, json!({"cmd": "reset", "mode": "corrective"}));
    assert_eq!(r["ok"], true, "{r}");
    assert_eq!(r["result"]["init"], a);
    assert_eq!(common::ws::cmd(&mut ws, 3, json!({"cmd": "start"}))["ok"], true);
    d.wait_status("steps", |s| s["progress"]["steps"].as_u64().unwrap_or(0) >= 20);
    assert_eq!(common::ws::cmd(&mut ws, 4, json!({"cmd": "stop"}))["ok"], true);
    let saved = common::ws::cmd(&mut ws, 5, json!({"cmd": "save"}));
    assert_eq!(saved["ok"], true, "{saved}");
    let demo = &saved["result"]["demo"];
    assert_eq!(demo["mode"], "corrective");
    assert_eq!(demo["init_state"], a);
    let queue = d.get_json("/api/queue");
    assert_eq!(queue[0]["done_demo"], demo["id"]);
    assert_eq!(queue[1]["done_demo"], Value::Null);
    let r = common::ws::cmd(&mut ws, 6, json!({"cmd": "reset", "mode": "corrective"}));
    assert_eq!(r["result"]["init"], b, "the next reset takes the next entry");
}
