//! The page runs door, hammer and pen: on a phone (390×844 at DPR 3), the task chooser
//! (`select-task`) switches the daemon's env and the 3D view's scene to each task in turn; a take
//! is recorded with the replayed hand (the bundled recording, looping) by the page's own Start,
//! Stop and Save; the saved demo's record, episode MCAP, DAPG pickle (read with the private
//! Python's `pickle` and numpy, as hand_dapg would) and `dexrec replay --headless` of it carry
//! the task and its dims. One screenshot of the 3D view per task goes to `task-<task>.png`
//! (`docs/img/` with `DEXREC_SCREENSHOTS=docs/img`).

mod common;

use common::webdriver::{Driver, Phone, downscale_png, save_doc_png};
use common::{Daemon, TOKEN};
use serde_json::{Value, json};
use sim::Task;

/// Reads a DAPG pickle the way hand_dapg does (`pickle.load`) and prints its one demo's
/// `init_state_dict` keys and array shapes as JSON.
const READ_PICKLE: &str = r#"
import json, pickle, sys
import numpy as np
demos = pickle.load(open(sys.argv[1], "rb"))
d = demos[0]
print(json.dumps({
    "demos": len(demos),
    "init_keys": sorted(d["init_state_dict"].keys()),
    "observations": list(np.asarray(d["observations"]).shape),
    "actions": list(np.asarray(d["actions"]).shape),
    "rewards": list(np.asarray(d["rewards"]).shape),
    "qpos": list(np.asarray(d["init_state_dict"]["qpos"]).shape),
}))
"#;

fn phase_is(what: &str) -> String {
    format!("return document.querySelector('[data-testid=\"status-phase\"]').textContent.includes('{what}')")
}

fn wait_enabled(drv: &Driver, testid: &str) {
    drv.wait_for(
        &format!("{testid} enabled"),
        &format!("return !document.querySelector('[data-testid=\"{testid}\"]').disabled"),
    );
}

/// Chooses `task` in the page's task chooser as a person would (the select's value, then its
/// `change`), and waits until the daemon runs it and the view has drawn its scene.
fn choose_task(drv: &Driver, d: &Daemon, task: Task) {
    wait_enabled(drv, "select-task");
    drv.script(&format!(
        "const s = document.querySelector('[data-testid=\"select-task\"]'); s.value = '{}'; \
         s.dispatchEvent(new Event('change', {{ bubbles: true }})); return true;",
        task.name()
    ));
    d.wait_status("the daemon runs the task", |s| s["task"] == task.name());
    // The view draws only while on screen: bring it back from the buttons below.
    drv.script("document.querySelector('[data-testid=\"view\"]').scrollIntoView(); return true;");
    let drawn = drv.wait_for(
        "the task's scene drawn",
        &format!(
            "const s = window.dexrecStats; return s.scene_task === '{}' && window.dexrecReady === true \
             ? s.frames_rendered : null;",
            task.name()
        ),
    );
    // The overlay names the task instead of relocate's ball–target distance.
    let overlay = if task == Task::Relocate { "ball–target".to_string() } else { format!("task {}", task.name()) };
    drv.wait_for(
        "the overlay of the task",
        &format!(
            "return document.querySelector('[data-testid=\"overlay-distance\"]').textContent.startsWith('{overlay}');"
        ),
    );
    // A few more frames of the new scene with the hand in it before the screenshot.
    let after = drawn.as_u64().unwrap() + 10;
    drv.wait_for("frames of the new scene", &format!("return window.dexrecStats.frames_rendered > {after};"));
}

/// Start, `steps` steps (or the env's end: pen dropped), Stop if still recording, Save — by
/// tapping the page's buttons; returns the saved demo's record once the store lists `count`.
fn record_take(drv: &Driver, d: &Daemon, steps: u64, count: usize) -> Value {
    wait_enabled(drv, "btn-start");
    drv.tap("btn-start");
    drv.wait_for("recording", &phase_is("recording"));
    let s = d.wait_status("recorded steps", |s| {
        s["progress"]["steps"].as_u64().unwrap_or(0) >= steps || s["phase"] == "stopped"
    });
    if s["phase"] == "recording" {
        wait_enabled(drv, "btn-stop");
        drv.tap("btn-stop");
    }
    drv.wait_for("stopped", &phase_is("stopped"));
    wait_enabled(drv, "btn-save");
    drv.tap("btn-save");
    drv.wait_for(
        "the saved demo in the list",
        &format!(
            "return document.querySelectorAll('[data-testid=\"demo-list\"] [data-testid^=\"demo-item\"]').length >= {count};"
        ),
    );
    let list = d.get_json("/api/demos");
    let demos = list.as_array().unwrap();
    assert_eq!(demos.len(), count, "each Save stores one demo: {list}");
    demos.iter().max_by_key(|r| r["id"].as_i64()).unwrap().clone()
}

#[test]
fn on_a_phone_the_page_switches_to_door_hammer_and_pen_and_records_each() {
    let dir = tempfile::tempdir().unwrap();
    let fixture = common::fixture();
    let d = Daemon::start(&dir.path().join("data"), &["--replay", fixture.to_str().unwrap(), "--loop"]);
    let drv = Driver::start_phone(&dir.path().join("profile"), &Phone::UPRIGHT);
    drv.cmd("/url", json!({"url": format!("{}/?token={TOKEN}", d.base)}));
    drv.wait_for("the scene and a first state", "return window.dexrecReady === true");

    for (k, task) in [Task::Door, Task::Hammer, Task::Pen].into_iter().enumerate() {
        let spec = task.spec();
        choose_task(&drv, &d, task);
        let view = drv.element_screenshot("view");
        save_doc_png(&format!("task-{}.png", task.name()), &downscale_png(&view, 3));

        let demo = record_take(&drv, &d, 40, k + 1);
        let (_, pickle, replay) = common::task_demos::check_task_demo(&d, &demo, task, dir.path());
        eprintln!("{task}: demo {} of {} steps; headless replay {replay}", demo["id"], demo["steps"]);

        let file = dir.path().join(format!("{}.pickle", task.name()));
        std::fs::write(&file, &pickle).unwrap();
        let read: Value = serde_json::from_str(&common::run_python(READ_PICKLE, &[file.to_str().unwrap()])).unwrap();
        let steps = demo["steps"].as_u64().unwrap();
        let mut keys: Vec<&str> = common::task_demos::state_keys(task).to_vec();
        keys.sort_unstable();
        assert_eq!(read["demos"], 1, "{read}");
        assert_eq!(read["init_keys"], json!(keys), "init_state_dict has {task}'s keys: {read}");
        assert_eq!(read["observations"], json!([steps, spec.obs_dim]), "{read}");
        assert_eq!(read["actions"], json!([steps, spec.act_dim]), "{read}");
        assert_eq!(read["rewards"], json!([steps]), "{read}");
        assert_eq!(read["qpos"], json!([spec.nq]), "{read}");
    }
    // Back to relocate: the chooser follows, and relocate's modes work again.
    choose_task(&drv, &d, Task::Relocate);
    assert_eq!(d.status_now()["task"], "relocate");
}
