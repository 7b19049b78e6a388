//! The daemon runs the chosen task: `serve --task door`, `switch_task` over the websocket, the
//! scene and the state follow, resets draw the task's v0 states, relocate's modes are refused
//! for the others, the free- and armed-phase ticks allocate nothing for another task either,
//! takes of door, hammer and pen are recorded and saved as episodes of their task (MCAP, DAPG
//! pickle, headless replay), and the simulated demonstrators are refused with another task.

mod common;

use common::Daemon;
use serde_json::{Value, json};

fn scene_bodies(d: &Daemon) -> (String, usize) {
    let doc = d.get_json("/api/scene");
    (doc["task"].as_str().unwrap_or("").to_string(), doc["bodies"].as_array().map_or(0, Vec::len))
}

#[test]
fn serve_task_door_then_switch_to_hammer_pen_and_back_to_relocate() {
    let dir = tempfile::tempdir().unwrap();
    let d = Daemon::start(dir.path(), &["--task", "door"]);
    let s =
        d.wait_status("door running with a hand", |s| s["task"] == "door" && s["frames"].as_u64().unwrap_or(0) > 50);
    assert!(s["task_init"]["door_body_pos"].is_array(), "{s}");
    let (task, door_bodies) = scene_bodies(&d);
    assert_eq!(task, "door");
    // A free-phase tick of door allocates nothing (snapshots are built on the viewer thread).
    let s = d.wait_status("loop stats for door", |s| s["stats"]["ticks"].as_u64().unwrap_or(0) > 300);
    assert_eq!(s["stats"]["allocating_ticks"], json!(0), "free-phase door ticks allocated: {s}");

    let mut ws = common::ws::connect(&d);
    // Relocate's modes are refused, with the reason; `original` draws door-v0's reset.
    let r = common::ws::cmd(&mut ws, 1, json!({"cmd": "reset", "mode": "restrictive"}));
    assert_eq!(r["ok"], false, "{r}");
    assert!(r["error"].as_str().unwrap().contains("door resets with mode `original`"), "{r}");
    let r = common::ws::cmd(&mut ws, 2, json!({"cmd": "reset", "mode": "original"}));
    assert_eq!(r["ok"], true, "{r}");
    let pos = r["result"]["task_init"]["door_body_pos"].as_array().expect("the armed door state").clone();
    let x = pos[0].as_f64().unwrap();
    assert!((-0.3..-0.2).contains(&x), "door_body_pos x in door-v0's box: {r}");

    let r = common::ws::cmd(&mut ws, 3, json!({"cmd": "switch_task", "task": "hammer"}));
    assert_eq!((r["ok"].clone(), r["result"].clone()), (json!(true), json!({"task": "hammer"})), "{r}");
    let s = d.wait_status("hammer running", |s| s["task"] == "hammer");
    assert_eq!(s["phase"], "free", "a switch leaves the episode free: {s}");
    assert!(s["task_init"]["board_pos"].is_array(), "{s}");
    let (task, hammer_bodies) = scene_bodies(&d);
    assert_eq!(task, "hammer");
    assert_ne!(hammer_bodies, door_bodies, "another model's scene");
    let ws_state = loop {
        let m: Value = serde_json::from_str(ws.read().unwrap().to_text().unwrap()).unwrap();
        if m["type"] == "state" && m["task"] == "hammer" {
            break m;
        }
    };
    assert_eq!(ws_state["bodies"].as_array().unwrap().len(), hammer_bodies, "the state poses every hammer body");

    let r = common::ws::cmd(&mut ws, 4, json!({"cmd": "switch_task", "task": "pen"}));
    assert_eq!(r["ok"], true, "{r}");
    d.wait_status("pen running", |s| s["task"] == "pen" && s["task_init"]["desired_orien"].is_array());
    assert_eq!(scene_bodies(&d).0, "pen");

    let r = common::ws::cmd(&mut ws, 5, json!({"cmd": "switch_task", "task": "relocate"}));
    assert_eq!(r["ok"], true, "{r}");
    d.wait_status("relocate running", |s| s["task"] == "relocate" && s.get("task_init").is_none());
    assert_eq!(scene_bodies(&d), ("relocate".to_string(), 29));
    let r = common::ws::cmd(&mut ws, 6, json!({"cmd": "reset", "mode": "restrictive"}));
    assert_eq!(r["ok"], true, "relocate's modes work again: {r}");
    let r = common::ws::cmd(&mut ws, 7, json!({"cmd": "start"}));
    assert_eq!(r["ok"], true, "{r}");
    d.wait_status("recording", |s| s["phase"] == "recording");
    let r = common::ws::cmd(&mut ws, 8, json!({"cmd": "switch_task", "task": "door"}));
    assert_eq!(r["ok"], false, "{r}");
    assert!(r["error"].as_str().unwrap().contains("cannot switch the task while recording"), "{r}");
    assert_eq!(d.status_now()["task"], "relocate");
}

/// Records a take of the task running (reset `original`, start, `steps_at_least` steps or the
/// env's end, stop, save); returns the saved demo's record.
fn record_take(d: &Daemon, ws: &mut common::ws::Ws, id: u64, steps_at_least: u64) -> Value {
    let r = common::ws::cmd(ws, id, json!({"cmd": "reset", "mode": "original"}));
    assert_eq!(r["ok"], true, "{r}");
    let r = common::ws::cmd(ws, id + 1, json!({"cmd": "start", "operator": "tester"}));
    assert_eq!(r["ok"], true, "{r}");
    let s = d.wait_status("steps", |s| {
        s["progress"]["steps"].as_u64().unwrap_or(0) >= steps_at_least || s["phase"] == "stopped"
    });
    if s["phase"] == "recording" {
        let r = common::ws::cmd(ws, id + 2, json!({"cmd": "stop"}));
        // The env may have ended it meanwhile (pen dropped): then it is stopped already.
        assert!(r["ok"] == true || d.status_now()["phase"] == "stopped", "{r}");
    }
    let r = common::ws::cmd(ws, id + 3, json!({"cmd": "save", "tags": ["e2e"]}));
    assert_eq!(r["ok"], true, "{r}");
    r["result"]["demo"].clone()
}

#[test]
fn door_hammer_and_pen_takes_are_saved_as_episodes_of_their_task() {
    let dir = tempfile::tempdir().unwrap();
    let files = tempfile::tempdir().unwrap();
    let d = Daemon::start(dir.path(), &["--task", "door"]);
    let mut ws = common::ws::connect(&d);
    let r = common::ws::cmd(&mut ws, 1, json!({"cmd": "reset", "mode": "original"}));
    assert_eq!(r["ok"], true, "{r}");
    // Free then armed door ticks, nothing recorded yet: the whole window allocated nothing.
    let s =
        d.wait_status("armed door ticks", |s| s["phase"] == "armed" && s["stats"]["ticks"].as_u64().unwrap_or(0) > 300);
    assert_eq!(s["stats"]["allocating_ticks"], json!(0), "free and armed door ticks allocated: {s}");

    let mut saved = Vec::new();
    for (k, task) in [sim::Task::Door, sim::Task::Hammer, sim::Task::Pen].into_iter().enumerate() {
        let base = 10 * (k as u64 + 1);
        if task != sim::Task::Door {
            let r = common::ws::cmd(&mut ws, base, json!({"cmd": "switch_task", "task": task.name()}));
            assert_eq!(r["ok"], true, "{r}");
            d.wait_status("the task running", |s| s["task"] == task.name());
        }
        let demo = record_take(&d, &mut ws, base + 1, 40);
        assert!(demo["steps"].as_i64().unwrap() > 0, "{demo}");
        let (_, _, replay) = common::task_demos::check_task_demo(&d, &demo, task, files.path());
        saved.push((task, demo["id"].clone(), replay));
    }
    // The list holds all three, each with its task.
    let list = d.get_json("/api/demos");
    let tasks: Vec<&str> = list.as_array().unwrap().iter().map(|r| r["task"].as_str().unwrap()).collect();
    assert_eq!(tasks.len(), 3, "{list}");
    for (task, id, _) in &saved {
        assert!(list.as_array().unwrap().iter().any(|r| r["id"] == *id && r["task"] == task.name()), "{list}");
    }
}

#[test]
fn the_simulated_demonstrators_are_refused_with_another_task() {
    let dir = tempfile::tempdir().unwrap();
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_dexrec-e2e"))
        .args(["serve", "--task", "pen", "--demonstrator", "scripted", "--listen", "127.0.0.1:0", "--data"])
        .arg(dir.path())
        .output()
        .unwrap();
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("relocate only") && err.contains("--task pen"), "{err}");
}
