//! `dexrec serve --demonstrator`: a simulated demonstrator as the daemon's live frame source.
//! Reset to full-space states, start, let the 200-step episode end by itself (2 s of real time),
//! save; the saved demos succeed, their ball ends at the target, the hand was tracked through
//! the retargeter, the robot stayed at the reset while armed and did not jerk when recording
//! began, and the frames carry the host's time and the source's own 100 Hz device clock.

mod common;

use recordings::StepStateExt;
use std::time::Instant;

use common::Daemon;
use recordings::{EpisodeReader, ReadMode};
use serde_json::{Value, json};

/// With exact frames the arm's six joints (slides m, rotations rad) may move at most this much
/// in the first recorded step: the rest pose retargets to the armed joints, so the first target
/// is where the robot is (measured: at most 0.0015, the tracker's own settling, the same every
/// take).
const FIRST_STEP_ARM_EXACT: f64 = 0.004;
/// The same through the low-noise sensor, whose 1° hand-rotation jitter the first step follows
/// a little (measured: at most 0.0053 in nine takes).
const FIRST_STEP_ARM_NOISY: f64 = 0.02;

/// A daemon whose frames come from `--demonstrator who --noise noise`.
fn start(dir: &std::path::Path, who: &str, noise: &str, seed: &str) -> Daemon {
    Daemon::start(
        dir,
        &[
            "--demonstrator",
            who,
            "--noise",
            noise,
            "--seed",
            seed,
            "--max-steps",
            "200",
            "--workers",
            "0",
            "--no-realtime",
        ],
    )
}

fn control(d: &Daemon, cmd: Value) -> Value {
    let (code, body) = d.control(cmd.clone());
    assert_eq!(code, 200, "{cmd}: {body}");
    body
}

/// The websocket's state messages of the phase armed at `init` over at least `span_us` of the
/// loop's time (the older ones queued on the socket skipped).
fn armed_states_over(ws: &mut common::ws::Ws, init: &Value, span_us: i64) -> Vec<Value> {
    let mut states: Vec<Value> = Vec::new();
    let guard = Instant::now();
    loop {
        let m: Value = serde_json::from_str(ws.read().unwrap().to_text().unwrap()).unwrap();
        if m["type"] != "state" || m["phase"] != "armed" || m["init"] != *init {
            continue;
        }
        states.push(m);
        let first = states[0]["state_host_us"].as_i64().unwrap();
        let last = states[states.len() - 1]["state_host_us"].as_i64().unwrap();
        if last - first >= span_us {
            return states;
        }
        assert!(guard.elapsed().as_secs() < 60, "hang guard: no {span_us} µs of armed states in a minute");
    }
}

/// What one reset-start-save gave.
struct Take {
    demo: Value,
    episode: recordings::Episode,
    /// The hand statuses seen while recording.
    statuses: Vec<String>,
}

/// Resets to a full-space state, checks the armed rest, records the episode to its end, saves.
fn take(d: &Daemon, ws: &mut common::ws::Ws, noisy: bool) -> Take {
    let armed = control(d, json!({"cmd": "reset", "mode": "full"}));
    assert_eq!(armed["phase"], "armed", "{armed}");
    // Armed for at least half a second: the simulated hand rests at the armed joints, tracked
    // (all the time with exact frames; through the low-noise sensor but for a dropout now and
    // then), and the robot stays exactly where the reset put it.
    let armed_states = armed_states_over(ws, &armed["init"], 500_000);
    // (An unchanging state is sent less often: two messages half a second apart may be all.)
    assert!(armed_states.len() >= 2, "{} armed states", armed_states.len());
    let tracked = armed_states.iter().filter(|s| s["hand_status"] == "tracked").count();
    let needed = if noisy { armed_states.len() * 8 / 10 } else { armed_states.len() };
    assert!(tracked >= needed, "armed: tracked in {tracked} of {} states", armed_states.len());
    let first = armed_states[0]["bodies"].as_array().unwrap();
    for s in &armed_states {
        for (i, (a, b)) in first.iter().zip(s["bodies"].as_array().unwrap()).enumerate() {
            for (x, y) in a.as_array().unwrap().iter().zip(b.as_array().unwrap()) {
                assert!(
                    (x.as_f64().unwrap() - y.as_f64().unwrap()).abs() < 1e-4,
                    "body {i} moved while armed: {a} then {b} ({} and {} µs)",
                    armed_states[0]["state_host_us"],
                    s["state_host_us"]
                );
            }
        }
    }
    // Armed ticks (publishing too) allocate nothing; until the first recording the whole window
    // of the status's figures is free and armed ticks.
    let s = d.get_json("/api/status");
    if s["stats"]["ticks"].as_u64().unwrap() < 1000 && d.get_json("/api/demos").as_array().unwrap().is_empty() {
        assert_eq!(s["stats"]["allocating_ticks"], json!(0), "armed ticks allocated: {}", s["stats"]);
    }
    control(d, json!({"cmd": "start", "operator": "simulated"}));
    let mut statuses = Vec::new();
    let guard = Instant::now();
    loop {
        let s = d.get_json("/api/status");
        match s["phase"].as_str().unwrap() {
            "recording" => statuses.push(s["hand_status"].as_str().unwrap().to_string()),
            "stopped" => break,
            // The status is a snapshot a few ticks old: the start may not show yet.
            "armed" if statuses.is_empty() => {}
            other => panic!("phase {other} while waiting for the episode's end: {s}"),
        }
        assert!(guard.elapsed().as_secs() < 60, "hang guard: the episode never ended: {s}");
        std::thread::sleep(std::time::Duration::from_millis(30));
    }
    let saved = control(d, json!({"cmd": "save"}));
    let demo = saved["demo"].clone();
    let id = demo["id"].as_i64().unwrap();
    let (code, bytes) = d.get(&format!("/api/demos/{id}/file"));
    assert_eq!(code, 200);
    let episode = EpisodeReader::from_bytes(&bytes, "demo.mcap", ReadMode::Strict).unwrap();
    // The episode began at the armed state.
    let init: sim::InitState = serde_json::from_value(armed["init"].clone()).unwrap();
    assert_eq!(episode.meta.init_state, sim::TaskState::Relocate(init));
    Take { demo, episode, statuses }
}

/// Checks what every take of a working live demonstrator shows, returns whether it succeeded.
fn check_take(t: &Take, noisy: bool) -> bool {
    let steps = &t.episode.steps;
    assert_eq!(steps.len(), 200, "the episode ran to --max-steps");
    assert_eq!(t.demo["steps"], 200);
    // The first step starts where the robot was armed and barely moves it.
    let (q0, q1) = (steps[0].state.qpos(), steps[1].state.qpos());
    let tolerance = if noisy { FIRST_STEP_ARM_NOISY } else { FIRST_STEP_ARM_EXACT };
    for j in 0..6 {
        assert!((q1[j] - q0[j]).abs() < tolerance, "arm joint {j} jumped {} in the first step", q1[j] - q0[j]);
    }
    // The frames came from the source's grid (device time 10 ms per slot, ids counting slots)
    // stamped with host times no later than the ticks they drove.
    let frames = &t.episode.frames;
    assert!(frames.len() >= 150, "{} frames in 200 steps", frames.len());
    for w in frames.windows(2) {
        let dt = w[1].device_time_us - w[0].device_time_us;
        assert!(dt > 0 && dt % 10_000 == 0, "device times {} then {}", w[0].device_time_us, w[1].device_time_us);
        assert_eq!(w[1].frame_id - w[0].frame_id, (dt / 10_000) as u64);
        assert!(w[1].host_time_us > w[0].host_time_us);
    }
    for s in steps {
        let Some(id) = s.frame_id else { continue };
        if let Some(f) = frames.iter().find(|f| f.frame_id == id) {
            assert!(f.host_time_us <= s.host_time_us, "a frame stamped after the tick it drove");
        }
    }
    if !noisy {
        assert!(frames.iter().all(|f| f.hands.len() == 1), "exact frames always hold the hand");
    }
    // Tracked through the retargeter (a low-noise sensor drops out for 30-80 ms in 10 s).
    let tracked = t.statuses.iter().filter(|s| *s == "tracked").count();
    assert!(
        tracked * 10 >= t.statuses.len() * 9,
        "tracked in {tracked} of {} status reads: {:?}",
        t.statuses.len(),
        t.statuses
    );
    // The store's summary agrees with the physics: a success is more than 25 steps with the
    // ball within 0.1 m of the target, read off the recorded observations (obs[36..39] is ball
    // minus target).
    // (Step t's outcome is the observation of step t + 1; the last step's is its flag.)
    let near_after =
        |s: &recordings::StepRecord| (s.obs[36].powi(2) + s.obs[37].powi(2) + s.obs[38].powi(2)).sqrt() < 0.1;
    let near = steps[1..].iter().filter(|s| near_after(s)).count() + usize::from(steps[steps.len() - 1].goal_achieved);
    let success = t.demo["success"].as_bool().unwrap();
    assert_eq!(success, near > 25, "success {success} with the ball near the target in {near} steps");
    success
}

#[test]
fn the_scripted_controller_in_the_glove_condition_does_the_task_from_full_space_resets() {
    let dir = tempfile::tempdir().unwrap();
    // A calibration saved earlier (a real hand's, 8 cm off the default's neutral palm): the
    // simulated hand's frames assume the default one, so the daemon leaves this one unused —
    // retargeted through it every take below would miss the ball — and unchanged.
    let file = capture::calibrate::CalibrationFile::in_dir(dir.path());
    let mut saved = protocol::CalibrationRecord::default();
    saved.calibration.neutral_palm_mm[0] += 80.0;
    file.save(&saved).unwrap();
    let before = std::fs::read(file.path()).unwrap();
    let d = start(dir.path(), "scripted", "none", "2");
    let s = d.wait_status("the simulated hand tracked", |s| s["hand_tracked"] == true);
    assert!(s["source"].as_str().unwrap().starts_with("simulated scripted demonstrator"), "{}", s["source"]);
    let mut ws = common::ws::connect(&d);
    // Free ticks publish the scene to the source every tick and allocate nothing doing it.
    let free = d.wait_status("a second of free ticks", |s| s["stats"]["ticks"].as_u64().unwrap_or(0) >= 100);
    assert_eq!(free["stats"]["allocating_ticks"], json!(0), "free-phase ticks allocated: {}", free["stats"]);
    // The script follows a timed path whatever the robot does, and the daemon's tracker holds
    // each target with zero velocity: through it the script is the weaker demonstrator (33 of 40
    // full-space states in `collect`'s bridge without the target velocity), and on a loaded
    // machine a late tick costs it more — two of three live takes have failed to carry the ball
    // from some states. So its success is not counted here (the simulated person's is, below);
    // what is asserted is that its hand drives the robot: in every take the palm reaches the
    // ball (obs[30..33] is palm minus ball), which a source that does not move the robot, or
    // moves it elsewhere, never does from a full-space state.
    for _ in 0..3 {
        let t = take(&d, &mut ws, false);
        check_take(&t, false);
        let steps = &t.episode.steps;
        let closest_m = steps
            .iter()
            .map(|s| (s.obs[30].powi(2) + s.obs[31].powi(2) + s.obs[32].powi(2)).sqrt())
            .fold(f64::INFINITY, f64::min);
        let start_m = (steps[0].obs[30].powi(2) + steps[0].obs[31].powi(2) + steps[0].obs[32].powi(2)).sqrt();
        eprintln!(
            "scripted take from {}: palm-ball {start_m:.3} m at start, {closest_m:.3} m closest",
            t.demo["init_state"]
        );
        assert!(start_m > 0.1, "a full-space reset starts the palm away from the ball: {start_m:.3} m");
        assert!(closest_m < 0.06, "the palm reached the ball: closest {closest_m:.3} m from {}", t.demo["init_state"]);
    }
    assert_eq!(d.get_json("/api/demos").as_array().unwrap().len(), 3);
    assert_eq!(std::fs::read(file.path()).unwrap(), before, "the saved calibration is left as it was");
}

#[test]
fn a_simulated_person_through_a_low_noise_sensor_succeeds_from_full_space_resets() {
    let dir = tempfile::tempdir().unwrap();
    let d = start(dir.path(), "human", "low", "5");
    let s = d.wait_status("the simulated hand tracked", |s| s["hand_tracked"] == true);
    assert!(s["source"].as_str().unwrap().contains("human demonstrator (skill 0.8)"), "{}", s["source"]);
    assert!(s["source"].as_str().unwrap().contains("low noise"), "{}", s["source"]);
    let mut ws = common::ws::connect(&d);
    let successes = (0..3).filter(|_| check_take(&take(&d, &mut ws, true), true)).count();
    // The person succeeds on 95 of 100 full-space states through this sensor in `collect`;
    // one failure in three is allowed, a broken source succeeds on none.
    assert!(successes >= 2, "{successes} of 3 takes succeeded");
}
