//! Headless replay of the bundled recording: the whole pipeline (frames → retarget → 100 Hz sim
//! → episode) without server or pacing. Same input, same episode (wall-clock fields aside).

mod common;

use std::process::Command;

use recordings::{EpisodeReader, ReadMode};

fn replay(out: &std::path::Path) -> serde_json::Value {
    let o = Command::new(env!("CARGO_BIN_EXE_dexrec-e2e"))
        .args(["replay", common::fixture().to_str().unwrap(), "--headless", "--json", "--out", out.to_str().unwrap()])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    common::parse_json_strict(&o.stdout).expect("one JSON object, each key once")
}

#[test]
fn headless_replay_relocates_the_ball_and_is_deterministic() {
    let dir = tempfile::tempdir().unwrap();
    let (a, b) = (dir.path().join("a.mcap"), dir.path().join("b.mcap"));
    let sa = replay(&a);
    let sb = replay(&b);
    assert_eq!(sa, sb, "same summary");
    assert_eq!(sa["frames"], 200);
    assert_eq!(sa["steps"], 200);
    assert_eq!(sa["success"], true, "the scripted recording relocates the ball through the retargeter: {sa}");
    assert!(sa["final_obj_target_m"].as_f64().unwrap() < 0.05, "{sa}");

    let ea = EpisodeReader::open_with(&a, ReadMode::Strict).unwrap();
    let eb = EpisodeReader::open_with(&b, ReadMode::Strict).unwrap();
    assert_eq!(ea.frames, eb.frames);
    assert_eq!(ea.steps.len(), eb.steps.len());
    for (x, y) in ea.steps.iter().zip(&eb.steps) {
        let (mut x, mut y) = (x.clone(), y.clone());
        x.wall_time_us = 0;
        y.wall_time_us = 0;
        assert_eq!(x, y, "step {}", x.step);
    }
    let (mut ma, mut mb) = (ea.meta.clone(), eb.meta.clone());
    ma.start_wall_time_us = 0;
    mb.start_wall_time_us = 0;
    assert_eq!(ma, mb);
    // The episode starts at the recording's initial state and is valid DAPG data.
    let fixture = EpisodeReader::open(common::fixture()).unwrap();
    assert_eq!(ea.meta.init_state, fixture.meta.init_state);
    let demos = recordings::demos_from_episodes(&[ea]).unwrap();
    assert_eq!(demos[0].actions.len(), 200);
}
