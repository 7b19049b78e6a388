//! The DAPG authors' door-v0 demos (`fixtures/door-v0_demos.pickle`, hand_dapg 9a1de23, see
//! NOTICE): they read as 25 door demos whose arrays equal what Python + numpy read, they become
//! door episodes whose MCAP round-trips, their replay under MuJoCo 3.17 stays within the
//! figures measured for this project, and a pickle of another task is refused by its key.
//! Also: the relocate fixture written before episodes carried a task still reads as relocate.

mod common;

use common::{python_with_numpy, run_python, sample_episode};
use recordings::{
    DapgOrigin, EpisodeReader, ReadMode, WriterOptions, dapg_pickle_bytes, demos_from_episodes, episode_bytes,
    episode_from_dapg, load_demos, read_dapg_pickle, read_dapg_pickle_as,
};
use sim::{Task, TaskModel};

const DOOR: &[u8] = include_bytes!("../fixtures/door-v0_demos.pickle");
const DOOR_PATH: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/fixtures/door-v0_demos.pickle");
const RELOCATE_MCAP: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/fixtures/scripted-relocate.mcap");

fn origin() -> DapgOrigin {
    DapgOrigin {
        operator: "dapg-authors".into(),
        mode: "imported".into(),
        start_wall_time_us: 0,
        tags: vec![],
        software_version: "test".into(),
    }
}

#[test]
fn the_door_pickle_reads_as_25_door_demos_kept_as_recorded() {
    let demos = read_dapg_pickle(DOOR).unwrap();
    assert_eq!(demos.len(), 25);
    assert!(demos.iter().all(|d| d.task() == Task::Door));
    let lengths: Vec<usize> = demos.iter().map(|d| d.len()).collect();
    assert_eq!((lengths.iter().min(), lengths.iter().max()), (Some(&223), Some(&300)));
    assert_eq!(lengths.iter().sum::<usize>(), 6729, "every step kept, past the 200-step horizon too");
    let values: Vec<f64> = demos.iter().flat_map(|d| d.actions.concat()).collect();
    assert_eq!(values.len(), 6729 * 28);
    let outside = values.iter().filter(|a| a.abs() > 1.0).count() as f64 / values.len() as f64;
    assert!((0.05..0.06).contains(&outside), "{outside}: actions outside [-1, 1] are kept as recorded");
    // Told the task, the same; told another, refused by the key that says door.
    assert_eq!(read_dapg_pickle_as(DOOR, Some(Task::Door)).unwrap(), demos);
    let e = read_dapg_pickle_as(DOOR, Some(Task::Relocate)).unwrap_err().to_string();
    assert!(e.starts_with("demos[0].init_state_dict: has `door_body_pos`, a key of door"), "{e}");
    // Written back, the pickle reads the same.
    assert_eq!(read_dapg_pickle(&dapg_pickle_bytes(&demos).unwrap()).unwrap(), demos);
}

#[test]
fn the_door_arrays_equal_what_numpy_reads() {
    let Some(py) = python_with_numpy() else {
        eprintln!("NOTICE: no Python with numpy here; skipping the Python cross-check");
        return;
    };
    let script = r#"
import json, pickle, sys
demos = pickle.load(open(sys.argv[1], "rb"))
out = []
for d in demos:
    s = d["init_state_dict"]
    out.append({"obs": d["observations"].tolist(), "act": d["actions"].tolist(), "rew": d["rewards"].tolist(),
                "keys": sorted(s.keys()), "qpos": s["qpos"].tolist(), "qvel": s["qvel"].tolist(),
                "door_body_pos": s["door_body_pos"].tolist()})
print(json.dumps(out))
"#;
    let py_demos: serde_json::Value = serde_json::from_str(&run_python(&py, script, &[DOOR_PATH])).unwrap();
    let demos = read_dapg_pickle(DOOR).unwrap();
    let py_demos = py_demos.as_array().unwrap();
    assert_eq!(py_demos.len(), demos.len());
    let rows = |v: &serde_json::Value| -> Vec<Vec<f64>> { serde_json::from_value(v.clone()).unwrap() };
    let vec = |v: &serde_json::Value| -> Vec<f64> { serde_json::from_value(v.clone()).unwrap() };
    for (i, (d, p)) in demos.iter().zip(py_demos).enumerate() {
        assert_eq!(d.observations, rows(&p["obs"]), "demos[{i}].observations");
        assert_eq!(d.actions, rows(&p["act"]), "demos[{i}].actions");
        assert_eq!(d.rewards, vec(&p["rew"]), "demos[{i}].rewards");
        assert_eq!(p["keys"], serde_json::json!(["door_body_pos", "qpos", "qvel"]));
        let sim::TaskEnvState::Door(s) = &d.init_state else { panic!("demos[{i}] is not door") };
        assert_eq!(s.qpos, vec(&p["qpos"]), "demos[{i}].qpos");
        assert_eq!(s.qvel, vec(&p["qvel"]), "demos[{i}].qvel");
        assert_eq!(s.door_body_pos.to_vec(), vec(&p["door_body_pos"]), "demos[{i}].door_body_pos");
    }
}

/// Replay figures of the 25 demos from their `init_state_dict` under MuJoCo 3.17, measured by
/// this test (`cargo test -p recordings --test door_demos -- --nocapture` prints them); the
/// bounds sit just outside the measured values (see the report of issue 35 and the README
/// table of `data/demos`).
#[test]
fn door_demos_become_door_episodes_and_their_replay_is_within_the_measured_gap() {
    let model = TaskModel::load(Task::Door).unwrap();
    let demos = read_dapg_pickle(DOOR).unwrap();
    let mut at = [Vec::new(), Vec::new(), Vec::new()];
    let mut max_over_demo = Vec::new();
    let (mut rec_success, mut rep_success, mut rec_success_200, mut max_goal_gap) = (0, 0, 0, 0usize);
    for (i, d) in demos.iter().enumerate() {
        let name = format!("demos[{i}]");
        let (ep, check) = episode_from_dapg(&model, d, &origin(), &name).unwrap();
        assert_eq!(ep.meta.task, Task::Door);
        assert_eq!(ep.steps.len(), d.len());
        assert!(!check.reproduced(), "{name}: recorded on MuJoCo 1.50, it cannot reproduce exactly");
        for (k, e) in check.obs_error_at.iter().enumerate() {
            at[k].push(e.unwrap());
        }
        max_over_demo.push(check.max_obs_error);
        let recorded = check.goal_steps_recorded.unwrap();
        assert_eq!(recorded, ep.goal_steps(), "{name}: the episode's goal flags are the recorded ones");
        rec_success += usize::from(recorded > 25);
        rep_success += usize::from(check.goal_steps_replayed > 25);
        let goal_200 = d.observations[1..].iter().take(200).filter(|o| o[28] >= 1.35).count();
        rec_success_200 += usize::from(goal_200 > 25);
        max_goal_gap = max_goal_gap.max(recorded.abs_diff(check.goal_steps_replayed));
        println!("{name}: {}", check.describe());
        if i == 3 {
            // A door episode's MCAP round-trips.
            let bytes = episode_bytes(&ep, &WriterOptions::default()).unwrap();
            let back = EpisodeReader::from_bytes(&bytes, "door.mcap", ReadMode::Strict).unwrap();
            assert_eq!(back, ep);
            assert_eq!(recordings::DapgDemo::from_episode(&back).unwrap(), *d, "the pickle's arrays, verbatim");
        }
    }
    let median = |v: &mut Vec<f64>| {
        v.sort_by(f64::total_cmp);
        v[v.len() / 2]
    };
    let [k1, k10, k50] = at.each_mut().map(|v| (median(v), v[0], v[v.len() - 1]));
    let full = (median(&mut max_over_demo), max_over_demo[max_over_demo.len() - 1]);
    println!("|Δobs| median (min–max): k=1 {k1:?}, k=10 {k10:?}, k=50 {k50:?}; max over demo {full:?}");
    println!("success: recorded {rec_success}/25 ({rec_success_200} within 200 steps), replayed {rep_success}/25");
    println!("largest |goal steps recorded − replayed| {max_goal_gap}");
    assert_eq!((rec_success, rec_success_200, rep_success), (6, 2, 6));
    assert!(max_goal_gap <= 3, "{max_goal_gap}");
    assert!((0.2..0.45).contains(&k1.0) && k1.2 < 0.6, "k=1 {k1:?}");
    assert!((0.05..0.2).contains(&k10.0) && k10.2 < 0.3, "k=10 {k10:?}");
    assert!(k50.0 < 0.05 && k50.2 < 0.2, "k=50 {k50:?}");
    assert!(full.0 < 0.5 && full.1 < 2.0, "max over demo {full:?}");
}

#[test]
fn a_pickle_of_another_task_is_refused_by_its_key_and_directories_of_two_tasks_too() {
    let relocate = dapg_pickle_bytes(&demos_from_episodes(&[sample_episode(5)]).unwrap()).unwrap();
    let e = read_dapg_pickle_as(&relocate, Some(Task::Door)).unwrap_err().to_string();
    assert!(e.starts_with("demos[0].init_state_dict: has `hand_qpos`, a key of relocate"), "{e}");
    assert!(e.contains("expected qpos, qvel, door_body_pos"), "{e}");

    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("a-door.pickle"), DOOR).unwrap();
    let loaded = load_demos(&[dir.path().to_path_buf()]).unwrap();
    assert_eq!((loaded.task, loaded.demos.len()), (Task::Door, 25));
    let e = loaded.relocate_trajectories().unwrap_err().to_string();
    assert!(e.contains("a door demonstration"), "{e}");
    std::fs::write(dir.path().join("b-relocate.pickle"), &relocate).unwrap();
    let e = load_demos(&[dir.path().to_path_buf()]).unwrap_err().to_string();
    assert!(e.contains("b-relocate.pickle: relocate demonstrations") && e.contains("a-door.pickle holds door"), "{e}");
}

#[test]
fn an_episode_file_from_before_the_task_field_reads_as_relocate() {
    let ep = EpisodeReader::open(RELOCATE_MCAP).unwrap();
    assert_eq!((ep.meta.format_version, ep.meta.task), (1, Task::Relocate));
    assert!(ep.meta.relocate_init().is_ok());
    assert!(ep.steps.iter().all(|s| s.task() == Task::Relocate && s.obs.len() == 39 && s.action.len() == 30));
    let loaded = load_demos(&[RELOCATE_MCAP.into()]).unwrap();
    assert_eq!((loaded.task, loaded.relocate_trajectories().unwrap().len()), (Task::Relocate, 1));
}
