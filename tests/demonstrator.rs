//! What the demonstrator does from the page, through the daemon's API: calibrate the hand (kept
//! in the data dir across restarts), review a saved demo step by step, tag and exclude demos,
//! re-record from a demo's initial state, and watch π0's rollout before a corrective demo.

mod common;

use recordings::StepStateExt;
use std::time::Duration;

use common::Daemon;
use common::episodes::held_hand;
use demonstrators::Synthesizer;
use serde_json::{Value, json};
use sim::{AdroitModel, InitSpace, RelocateEnv};

/// The world position of every body in the newest state (`/ws` streams them; the status omits
/// them), averaged over a few states.
fn bodies_now(d: &Daemon) -> Vec<[f64; 3]> {
    let (mut ws, _) = tungstenite::connect(d.ws_url()).expect("websocket connects");
    let mut sum: Vec<[f64; 3]> = Vec::new();
    let mut n = 0.0;
    while n < 10.0 {
        let m: Value = serde_json::from_str(ws.read().unwrap().to_text().unwrap()).unwrap();
        if m["type"] != "state" {
            continue;
        }
        let bodies = m["bodies"].as_array().unwrap();
        sum.resize(bodies.len(), [0.0; 3]);
        for (s, b) in sum.iter_mut().zip(bodies) {
            for k in 0..3 {
                s[k] += b[k].as_f64().unwrap();
            }
        }
        n += 1.0;
    }
    sum.into_iter().map(|s| s.map(|v| v / n)).collect()
}

#[test]
fn calibration_is_measured_from_live_frames_applied_kept_and_refused_while_recording() {
    let dir = tempfile::tempdir().unwrap();
    let held = dir.path().join("held.mcap");
    held_hand(&held, 0.03, 5.0);
    let data = dir.path().join("data");
    let replay = ["--replay", held.to_str().unwrap(), "--loop"];
    let d = Daemon::start(&data, &replay);
    let before = d.get_json("/api/calibration");
    std::thread::sleep(Duration::from_secs(1));
    let off_centre = bodies_now(&d);
    assert_eq!((before["source"].as_str(), before["frames"].as_u64()), (Some("default"), Some(0)), "{before}");

    let (code, measured) = d.post_json("/api/calibration", &json!({"measure": true, "frames": 50}));
    assert_eq!(code, 200, "{measured}");
    assert_eq!((measured["source"].as_str(), measured["frames"].as_u64()), (Some("measured"), Some(50)));
    assert!(measured["taken_wall_us"].as_i64().unwrap() > 1_700_000_000_000_000, "{measured}");
    // The hand was held still: the daemon's average is the calibration of that one hand.
    let expected = {
        let model = AdroitModel::load().unwrap();
        let mut targets = [0.0; 30];
        targets[0] = 0.03;
        let hand = Synthesizer::new(&model).unwrap().hand(&targets).unwrap();
        let mut c = retarget::Calibrator::new(&sim::limits_from_model(&model).unwrap());
        c.push(&hand).unwrap();
        serde_json::to_value(c.finish().unwrap()).unwrap()
    };
    let close = |a: &Value, b: &Value, tol: f64| {
        let (a, b) = (a.as_array().unwrap(), b.as_array().unwrap());
        a.len() == b.len() && a.iter().zip(b).all(|(x, y)| (x.as_f64().unwrap() - y.as_f64().unwrap()).abs() < tol)
    };
    for (field, tol) in [("neutral_palm_mm", 1e-6), ("neutral_forearm", 1e-9), ("hand_offsets_rad", 1e-9)] {
        assert!(close(&measured["calibration"][field], &expected[field], tol), "{field}: {measured} vs {expected}");
    }
    let palm = "neutral_palm_mm";
    assert!(
        !close(&measured["calibration"][palm], &before["calibration"][palm], 1.0),
        "the off-centre hand moved the palm"
    );
    assert_eq!(d.get_json("/api/calibration"), measured);
    // Applied at once: the same hand now drives the arm to its rest pose, 30 mm over.
    std::thread::sleep(Duration::from_secs(1));
    let centred = bodies_now(&d);
    let shift = off_centre.iter().zip(&centred).map(|(a, b)| (a[0] - b[0]).abs()).fold(0.0, f64::max);
    assert!((shift - 0.03).abs() < 0.005, "the hand moved {shift:.4} m when the calibration was applied, not 0.03");
    let stored: Value = serde_json::from_slice(&std::fs::read(data.join("calibration.json")).unwrap()).unwrap();
    assert_eq!(stored, measured, "kept in the data dir");

    // A calibration handed in is checked: a bent joint is named, and nothing changes.
    let mut bent = measured["calibration"].clone();
    bent["hand_offsets_rad"][2] = json!(1.5);
    let (code, e) = d.post_json("/api/calibration", &json!({"calibration": bent}));
    assert_eq!(code, 400, "{e}");
    assert!(e["error"].as_str().unwrap().contains("reads 1.500 rad"), "{e}");
    let (code, e) = d.post_json("/api/calibration", &json!({"measure": true, "calibration": measured["calibration"]}));
    assert_eq!(code, 400, "{e}");
    assert_eq!(d.get_json("/api/calibration"), measured);

    // Not while recording: the mapping would change mid-episode.
    assert_eq!(d.control(json!({"cmd": "reset", "mode": "restrictive"})).0, 200);
    assert_eq!(d.control(json!({"cmd": "start"})).0, 200);
    let (code, e) = d.post_json("/api/calibration", &json!({"measure": true}));
    assert_eq!(code, 409, "{e}");
    assert!(e["error"].as_str().unwrap().contains("while recording"), "{e}");
    assert_eq!(d.control(json!({"cmd": "stop"})).0, 200);
    assert_eq!(d.control(json!({"cmd": "discard"})).0, 200);

    // The page's command does the same; a restart starts from the kept calibration.
    let (code, r) = d.control(json!({"cmd": "calibrate"}));
    assert_eq!(code, 200, "{r}");
    assert_eq!(r["calibration"]["frames"], json!(100));
    drop(d);
    let d = Daemon::start(&data, &replay);
    assert_eq!(d.get_json("/api/calibration"), r["calibration"], "the next start uses the kept calibration");
}

/// Records one episode through the REST mirror of the page's buttons: reset (`reset`), start,
/// at least `steps` steps, stop, save with `tags`; returns the stored demo record.
fn record(d: &Daemon, reset: Value, steps: u64, tags: &[&str]) -> Value {
    let (code, r) = d.control(reset);
    assert_eq!(code, 200, "{r}");
    assert_eq!(d.control(json!({"cmd": "start"})).0, 200);
    d.wait_status("recorded steps", |s| s["progress"]["steps"].as_u64().unwrap_or(0) >= steps);
    assert_eq!(d.control(json!({"cmd": "stop"})).0, 200);
    let (code, saved) = d.control(json!({"cmd": "save", "tags": tags}));
    assert_eq!(code, 200, "{saved}");
    saved["demo"].clone()
}

fn floats(v: &Value) -> Vec<f64> {
    v.as_array().unwrap().iter().map(|x| x.as_f64().unwrap()).collect()
}

#[test]
fn a_saved_demo_plays_back_as_recorded_and_records_again_from_its_initial_state() {
    let dir = tempfile::tempdir().unwrap();
    let d = Daemon::start(dir.path(), &[]);
    let demo = record(&d, json!({"cmd": "reset", "mode": "restrictive"}), 60, &[]);
    let id = demo["id"].as_i64().unwrap();

    // The playback is the episode file's steps, posed by kinematics of their joints.
    let play = d.get_json(&format!("/api/demos/{id}/playback"));
    let (_, bytes) = d.get(&format!("/api/demos/{id}/file"));
    let ep = recordings::EpisodeReader::from_bytes(&bytes, "demo", recordings::ReadMode::Strict).unwrap();
    let steps = play["steps"].as_array().unwrap();
    assert_eq!(steps.len(), ep.steps.len());
    assert_eq!(play["kind"], "demo");
    let mut goal = 0;
    for (p, s) in steps.iter().zip(&ep.steps) {
        goal += u64::from(s.goal_achieved);
        assert_eq!((p["step"].as_u64(), p["goal_steps"].as_u64()), (Some(u64::from(s.step)), Some(goal)));
        let t = (s.host_time_us - ep.steps[0].host_time_us) as f64 / 1e6;
        assert!((p["t_s"].as_f64().unwrap() - t).abs() < 1e-9);
        assert_eq!(
            floats(&p["obj_pos"]),
            s.state.as_relocate().unwrap().obj_pos,
            "step {}: the ball where the episode says",
            s.step
        );
        assert_eq!(p["bodies"].as_array().unwrap().len(), 29);
    }
    assert_eq!(play["init"], serde_json::to_value(&ep.meta.init_state).unwrap());
    assert_eq!(d.get("/api/demos/999/playback").0, 404);

    // Re-record: the same initial state, armed again; the new demo says which one it redoes.
    let again = record(&d, json!({"cmd": "reset", "mode": "explicit", "demo": id}), 10, &["second try"]);
    assert_eq!(again["init_state"], demo["init_state"]);
    assert_eq!(again["mode"], "explicit");
    let tags: Vec<&str> = again["tags"].as_array().unwrap().iter().map(|t| t.as_str().unwrap()).collect();
    assert_eq!(tags, ["second try", &format!("rerecord:{id}")]);
    let (code, e) = d.control(json!({"cmd": "reset", "mode": "explicit", "demo": 999}));
    assert_eq!(code, 409, "{e}");
    assert!(e["error"].as_str().unwrap().contains("no demo 999"), "{e}");
    let (code, e) = d.control(json!({"cmd": "reset", "mode": "full", "demo": id}));
    assert_eq!(code, 409, "{e}");
}

#[test]
fn tags_are_set_from_the_page_and_an_excluded_demo_is_kept_out_of_training() {
    let dir = tempfile::tempdir().unwrap();
    let d = Daemon::start(dir.path(), &[]);
    let demo = record(&d, json!({"cmd": "reset", "mode": "restrictive"}), 20, &["practice"]);
    let id = demo["id"].as_i64().unwrap();
    let patch = |body: Value| {
        let r = ureq::request("PATCH", &d.url(&format!("/api/demos/{id}")))
            .set("Authorization", &format!("Bearer {}", common::TOKEN))
            .send_string(&body.to_string());
        let (code, body) = common::status_body(r);
        (code, serde_json::from_slice::<Value>(&body).unwrap_or(Value::Null))
    };
    let (code, rec) = patch(json!({"tags": [" wobbly ", protocol::SystemTag::Excluded.to_string()]}));
    assert_eq!(code, 200, "{rec}");
    assert_eq!(rec["tags"], json!(["wobbly", "excluded"]), "trimmed, in order");
    assert_eq!(d.get_json(&format!("/api/demos/{id}"))["tags"], rec["tags"]);
    assert_eq!(d.get_json("/api/demos")[0]["tags"], rec["tags"]);
    // The file keeps the tags it was saved with; the index holds the current ones.
    let (_, bytes) = d.get(&format!("/api/demos/{id}/file"));
    let ep = recordings::EpisodeReader::from_bytes(&bytes, "demo", recordings::ReadMode::Strict).unwrap();
    assert!(!protocol::SystemTag::Excluded.is_in(&ep.meta.tags), "{:?}", ep.meta.tags);

    let (code, job) = d.post_json("/api/jobs", &json!({"demos": [id], "config": common::tiny_config(0)}));
    assert_eq!(code, 422, "{job}");
    assert!(job["error"].as_str().unwrap().contains(&format!("demo {id} is excluded from training")), "{job}");

    for (bad, why) in
        [(json!({"tags": [""]}), "tags[0]"), (json!({"tags": ["a", "a"]}), "twice"), (json!({"tag": []}), "tags")]
    {
        let (code, e) = patch(bad);
        assert_eq!(code, 400, "{e}");
        assert!(e["error"].as_str().unwrap().contains(why), "{e}");
    }
    assert_eq!(d.get_json(&format!("/api/demos/{id}"))["tags"], rec["tags"], "a refused change changes nothing");
    // Back in: the job is accepted.
    assert_eq!(patch(json!({"tags": ["wobbly"]})).0, 200);
    let (code, job) = d.post_json("/api/jobs", &json!({"demos": [id], "config": common::tiny_config(0)}));
    assert_eq!(code, 201, "{job}");
}

#[test]
fn the_queue_shows_each_failure_with_the_policys_rollout_there() {
    let dir = tempfile::tempdir().unwrap();
    let data = dir.path().join("data");
    let states = InitSpace::Full.sample_n(3, 11);
    let queue_file = dir.path().join("queue.json");
    std::fs::write(&queue_file, serde_json::to_string(&states).unwrap()).unwrap();
    let policy_file = dir.path().join("pi0.json");
    sim::expert_policy().save(&policy_file).unwrap();
    let args = ["--queue", queue_file.to_str().unwrap(), "--queue-policy", policy_file.to_str().unwrap()];
    let d = Daemon::start(&data, &args);

    let queue = d.get_json("/api/queue");
    let ranks: Vec<(u64, u64)> =
        queue.as_array().unwrap().iter().map(|e| (e["rank"].as_u64().unwrap(), e["of"].as_u64().unwrap())).collect();
    assert_eq!(ranks, [(1, 3), (2, 3), (3, 3)]);
    assert_eq!(d.get_json("/api/queue/policy")["loaded"], json!(true));

    // π0's rollout at entry 2 is the rollout evaluation runs there.
    let entry = queue[1]["id"].as_i64().unwrap();
    let summary = d.get_json(&format!("/api/queue/{entry}/rollout?summary=true"));
    let model = AdroitModel::load().unwrap();
    let mut env = RelocateEnv::new(&model);
    let expert = sim::expert_policy();
    let traj = sim::rollout::run_episode(&mut env, &states[1], sim::HORIZON, |_, o| expert.mean_action(&o.0)).unwrap();
    let expected = traj.summary(0);
    assert!((summary["total_return"].as_f64().unwrap() - expected.total_return).abs() < 1e-9, "{summary}");
    assert_eq!(summary["success"], json!(expected.success));
    assert_eq!(summary["steps"], json!([]));
    let full = d.get_json(&format!("/api/queue/{entry}/rollout"));
    assert_eq!((full["kind"].as_str(), full["steps"].as_array().unwrap().len()), (Some("policy"), sim::HORIZON));
    assert_eq!(full["init"], serde_json::to_value(&states[1]).unwrap());
    assert_eq!(d.get("/api/queue/999/rollout").0, 404);

    // Then the demonstrator records from that same state (the queue's first pending entry).
    let demo = record(&d, json!({"cmd": "reset", "mode": "corrective"}), 10, &[]);
    assert_eq!(demo["init_state"], serde_json::to_value(&states[0]).unwrap());

    // π0 is kept in the data dir; a daemon that never had one says how to give it.
    drop(d);
    let d = Daemon::start(&data, &[]);
    assert_eq!(d.get_json("/api/queue/policy")["loaded"], json!(true));
    let other = Daemon::start(&dir.path().join("other"), &[]);
    let (code, body) = other.post_json("/api/queue", &json!({"states": [states[0]], "extra": 1}));
    assert_eq!(code, 400, "{body:?}");
    assert_eq!(other.post_json("/api/queue", &json!({"states": [states[0]]})).0, 200);
    let first = other.get_json("/api/queue")[0]["id"].as_i64().unwrap();
    let (code, body) = other.get(&format!("/api/queue/{first}/rollout"));
    assert_eq!(code, 409);
    assert!(String::from_utf8_lossy(&body).contains("--queue-policy"));
    let (code, body) = other.post_json("/api/queue", &json!({"states": [states[0]], "policy": {"format": "nope"}}));
    assert_eq!(code, 400, "{body}");
    assert_eq!(other.get_json("/api/queue/policy")["loaded"], json!(false), "a bad policy changes nothing");
}
