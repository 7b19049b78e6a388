//! `dexrec collect` as a user runs it: simulated episodes land in the store like a human's demos
//! (rows, tags, mode, episode files that read back and replay), and bad input is refused clearly.

use recordings::StepStateExt;
use std::path::Path;
use std::process::{Command, Output};

use capture::store::Store;
use demonstrators::{DemoOptions, DemoStats, Demonstrator, HumanModel, LeapNoise};
use recordings::{EpisodeReader, ReadMode};
use sim::{Action, AdroitModel, InitSpace, InitState, RelocateEnv};

fn dexrec(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_dexrec-e2e")).args(args).output().expect("run dexrec")
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// The vendored expert policy file (what `--policy FILE` would name).
fn expert_policy() -> &'static str {
    concat!(env!("CARGO_MANIFEST_DIR"), "/../sim/policies/dapg-relocate-v0-policy.json")
}

/// Replays a stored episode's actions from its initial state: every state and reward must be
/// the recorded one.
fn assert_replays(ep: &recordings::Episode, env: &mut RelocateEnv) {
    env.reset(ep.meta.relocate_init().unwrap()).unwrap();
    for s in &ep.steps {
        assert_eq!(
            Some(&env.env_state()),
            s.state.as_relocate(),
            "step {}: the state the action was applied to",
            s.step
        );
        assert_eq!(env.observation().0.to_vec(), s.obs, "step {}: observation", s.step);
        let out = env.step(&Action::from_slice(&s.action).unwrap()).unwrap();
        assert_eq!(out.reward, s.reward, "step {}: reward", s.step);
        assert_eq!(out.goal_achieved, s.goal_achieved, "step {}: goal flag", s.step);
    }
}

#[test]
fn scripted_episodes_through_the_retargeter_land_in_the_store_like_human_demos() {
    let dir = tempfile::tempdir().unwrap();
    let data = dir.path().join("data");
    let data_s = data.to_str().unwrap();
    let o = dexrec(&[
        "collect",
        "--demonstrator",
        "scripted",
        "--space",
        "full",
        "--n",
        "3",
        "--seed",
        "2",
        "--through-retarget",
        "--data",
        data_s,
        "--threads",
        "2",
        "--json",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let summary: serde_json::Value = serde_json::from_slice(&o.stdout).expect("one JSON object on stdout");
    assert_eq!(summary["n"], 3);
    assert_eq!(summary["mode"], "full");
    let ids: Vec<i64> = summary["ids"].as_array().unwrap().iter().map(|v| v.as_i64().unwrap()).collect();
    assert_eq!(ids, [1, 2, 3]);

    let store = Store::open(&data).unwrap();
    let mut rows = store.list().unwrap();
    rows.reverse();
    assert_eq!(rows.len(), 3);
    let inits = InitSpace::Full.sample_n(3, 2);
    let model = AdroitModel::load().unwrap();
    let mut env = RelocateEnv::new(&model);
    let mut successes = 0;
    for (i, row) in rows.iter().enumerate() {
        assert_eq!(row.id, ids[i]);
        assert_eq!(row.tags, ["simulated", "scripted", "through-retarget"]);
        assert_eq!((row.mode.as_str(), row.operator.as_str()), ("full", "scripted"));
        assert!(row.complete && row.steps == 200, "{row:?}");
        let init: InitState = row.init_state.clone();
        assert_eq!(init, inits[i], "episode {i} starts at full-space state {i} of seed 2");
        assert_eq!(summary["episodes"][i]["success"], row.success);
        successes += usize::from(row.success);

        let bytes = store.read_verified(row).unwrap().expect("the file matches its checksum");
        let ep = EpisodeReader::from_bytes(&bytes, &row.file, ReadMode::Strict).unwrap();
        assert_eq!(ep.meta.mode, "full");
        assert_eq!(ep.meta.task_space, Some(InitSpace::Full));
        assert_eq!(ep.meta.init_state, sim::TaskState::Relocate(init.clone()));
        assert!(ep.meta.hand_source.contains("retarget"), "{}", ep.meta.hand_source);
        let end = ep.end.as_ref().expect("a finished episode");
        assert_eq!((end.steps, end.success), (200, row.success));
        assert_eq!(ep.steps.len(), 200);
        // One synthesized frame per step, and each step names the frame that drove it.
        assert_eq!(ep.frames.len(), 200);
        for s in &ep.steps {
            let id = s.frame_id.expect("a bridged step names its frame");
            let f = ep.frame(id).expect("the step's frame is in the file");
            assert_eq!(s.device_time_us, Some(f.device_time_us));
            assert_eq!(f.hands.len(), 1);
        }
        assert_eq!(ep.steps[0].state, {
            env.reset(&init).unwrap();
            recordings::StepState::Relocate(env.env_state())
        });
        assert_replays(&ep, &mut env);
    }
    // The scripted controller succeeds through the retargeter on nearly every full-space state.
    assert!(successes >= 2, "{successes}/3 successful");
    assert_eq!(summary["successes"], successes);
    assert!(!data.join("recording").read_dir().unwrap().any(|_| true), "no work files left behind");

    // A second run adds rows with new ids; the earlier ones stay.
    let o = dexrec(&["collect", "--demonstrator", "scripted", "--space", "full", "--n", "1", "--data", data_s]);
    assert!(o.status.success(), "{}", stderr(&o));
    let text = String::from_utf8_lossy(&o.stdout);
    assert!(text.contains("demos 4") && text.contains("1/1 successful"), "{text}");
    let rows = store.list().unwrap();
    assert_eq!(rows.len(), 4);
    assert_eq!(rows[0].tags, ["simulated", "scripted"], "a direct episode has no bridge tag");
}

#[test]
fn expert_episodes_from_explicit_states_are_recorded_with_the_policy_actions() {
    let dir = tempfile::tempdir().unwrap();
    let data = dir.path().join("data");
    let states = dir.path().join("states.json");
    let init = InitState::new([0.05, 0.1], [-0.05, 0.05, 0.2]);
    sim::save_init_states(&states, &[init.clone(), InitState::new([0.0, 0.0], [0.1, 0.0, 0.25])]).unwrap();
    let o = dexrec(&[
        "collect",
        "--demonstrator",
        "expert",
        "--init-states",
        states.to_str().unwrap(),
        "--n",
        "1",
        "--data",
        data.to_str().unwrap(),
        "--operator",
        "ana",
        "--json",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let store = Store::open(&data).unwrap();
    let rows = store.list().unwrap();
    assert_eq!(rows.len(), 1, "--n 1 takes the first state only");
    let row = &rows[0];
    assert_eq!((row.mode.as_str(), row.operator.as_str()), ("explicit", "ana"));
    assert_eq!(row.tags, ["simulated", "expert"]);
    let ep = EpisodeReader::open(store.path_of(row)).unwrap();
    assert_eq!(ep.meta.init_state, sim::TaskState::Relocate(init.clone()));
    assert!(ep.frames.is_empty() && ep.steps.iter().all(|s| s.frame_id.is_none()), "direct: no frames");
    // No --policy: the bundled expert, whose mean actions on the recorded observations are the
    // vendored file's.
    let policy = sim::GaussianMlpPolicy::load(Path::new(expert_policy())).unwrap();
    for s in ep.steps.iter().step_by(37) {
        let obs: [f64; 39] = std::array::from_fn(|k| s.obs[k]);
        assert_eq!(s.action, policy.mean_action(&obs).to_vec(), "step {}", s.step);
    }
    let model = AdroitModel::load().unwrap();
    assert_replays(&ep, &mut RelocateEnv::new(&model));
}

#[test]
fn bad_input_is_refused_with_the_reason() {
    let dir = tempfile::tempdir().unwrap();
    let data = dir.path().join("data");
    let data_s = data.to_str().unwrap();
    let write = |name: &str, text: &str| {
        let p = dir.path().join(name);
        std::fs::write(&p, text).unwrap();
        p.to_str().unwrap().to_string()
    };
    let other_format = write("torch.json", r#"{"format": "torch-state-dict", "weights": []}"#);
    let bad_states = write("bad.json", r#"[{"obj_pos": [0.0, 0.0, 0.035], "target_pos": [0.0, 0.2]}]"#);
    let good_states = write("good.json", r#"[{"obj_pos": [0.0, 0.0, 0.035], "target_pos": [0.0, 0.1, 0.2]}]"#);
    let cases: Vec<(Vec<&str>, &[&str])> = vec![
        (
            vec!["--demonstrator", "expert", "--policy", &other_format, "--space", "full", "--n", "2"],
            &["torch.json", "torch-state-dict", "dapg-gaussian-mlp-v1"],
        ),
        (
            vec!["--demonstrator", "scripted", "--policy", expert_policy(), "--space", "full", "--n", "2"],
            &["only read with --demonstrator expert"],
        ),
        (vec!["--demonstrator", "scripted", "--init-states", &bad_states], &["bad.json", "entry 0"]),
        (
            vec!["--demonstrator", "scripted", "--init-states", &good_states, "--n", "2"],
            &["--n 2", "only 1 initial states"],
        ),
        (vec!["--demonstrator", "scripted", "--space", "full", "--n", "0"], &["--n 0"]),
        (
            vec!["--demonstrator", "scripted", "--space", "full", "--init-states", &good_states, "--n", "1"],
            &["cannot be used with"],
        ),
        (vec!["--demonstrator", "scripted", "--n", "1"], &["required", "--space"]),
        (vec!["--demonstrator", "scripted", "--space", "full"], &["--n"]),
        (
            vec!["--demonstrator", "scripted", "--space", "full", "--n", "1", "--noise", "loud"],
            &["unknown noise level", "low, medium or high"],
        ),
        (vec!["--demonstrator", "ghost", "--space", "full", "--n", "1"], &["expert", "scripted", "human"]),
        (vec!["--demonstrator", "scripted", "--space", "full", "--n", "1", "--skill", "0.5"], &["--skill", "human"]),
        (vec!["--demonstrator", "human", "--space", "full", "--n", "1", "--skill", "1.5"], &["--skill", "[0, 1]"]),
    ];
    for (args, needles) in cases {
        let mut all = vec!["collect"];
        all.extend(&args);
        all.extend(["--data", data_s]);
        let o = dexrec(&all);
        let err = stderr(&o);
        assert!(!o.status.success(), "{args:?} should fail");
        for n in needles {
            assert!(err.contains(n), "{args:?}: stderr should mention `{n}`:\n{err}");
        }
    }
    if data.exists() {
        assert!(Store::open(&data).unwrap().list().unwrap().is_empty(), "no demo from bad input");
    }
}

#[test]
fn a_dry_run_of_the_simulated_person_reports_what_the_library_gives_and_stores_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let data = dir.path().join("data");
    let data_s = data.to_str().unwrap();
    let args = ["--demonstrator", "human", "--skill", "0.6", "--space", "full", "--n", "3", "--seed", "4"];
    let mut all = vec!["collect"];
    all.extend(args);
    all.extend(["--noise", "low", "--dry-run", "--json", "--data", data_s]);
    let o = dexrec(&all);
    assert!(o.status.success(), "{}", stderr(&o));
    let s: serde_json::Value = serde_json::from_slice(&o.stdout).expect("one JSON object on stdout");
    assert_eq!(
        (s["demonstrator"].as_str(), s["skill"].as_f64(), s["dry_run"].as_bool()),
        (Some("human"), Some(0.6), Some(true))
    );
    assert_eq!(s["ids"], serde_json::json!([]));
    assert_eq!(s["tags"], serde_json::json!(["simulated", "human", "through-retarget", "noise-low"]));

    // The same people on the same states through the library: the same outcomes and movements.
    let model = AdroitModel::load().unwrap();
    let opts = DemoOptions { noise: Some(LeapNoise::LOW), seed: 4, ..DemoOptions::default() };
    let who = Demonstrator::Human(HumanModel { skill: 0.6 });
    let demos = demonstrators::demonstrate(&model, &who, &InitSpace::Full.sample_n(3, 4), &opts, 1).unwrap();
    let mut path_sum = 0.0;
    for (i, d) in demos.iter().enumerate() {
        let e = &s["episodes"][i];
        let want = DemoStats::of(&d.trajectory);
        assert_eq!(e["success"].as_bool(), Some(d.success()), "episode {i}");
        assert_eq!(e["id"], serde_json::Value::Null, "episode {i} was not stored");
        assert_eq!(e["stats"]["path_length_m"].as_f64(), Some(want.path_length_m), "episode {i}");
        path_sum += want.path_length_m;
    }
    let mean = s["stats"]["mean_path_length_m"].as_f64().unwrap();
    assert!((mean - path_sum / 3.0).abs() < 1e-12 && mean > 0.1, "mean path {mean} m");
    assert!(!data.join("demos").exists(), "a dry run writes no episode");
    if data.exists() {
        assert!(Store::open(&data).unwrap().list().unwrap().is_empty(), "a dry run stores no demo");
    }
}

#[test]
fn the_task_experts_are_collected_as_episodes_of_their_task_from_v0_resets() {
    let dir = tempfile::tempdir().unwrap();
    let data = dir.path().to_str().unwrap();
    for (task, n) in [(sim::Task::Door, 2usize), (sim::Task::Pen, 2)] {
        let o = dexrec(&[
            "collect",
            "--task",
            task.name(),
            "--demonstrator",
            "expert",
            "--n",
            "2",
            "--seed",
            "4",
            "--data",
            data,
            "--json",
        ]);
        assert!(o.status.success(), "{}", stderr(&o));
        let s: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
        assert_eq!((s["task"].as_str(), s["n"].as_u64()), (Some(task.name()), Some(n as u64)), "{s}");
        let spec = task.spec();
        let store = Store::open(dir.path()).unwrap();
        for (k, id) in s["ids"].as_array().unwrap().iter().enumerate() {
            let rec = store.get(id.as_i64().unwrap()).unwrap().unwrap();
            assert_eq!(rec.task, task);
            assert!(rec.tags.contains(&"expert".to_string()) && rec.tags.contains(&"simulated".to_string()), "{rec:?}");
            let ep = EpisodeReader::open(store.path_of(&rec)).unwrap();
            assert_eq!(ep.meta.task, task);
            // The k-th v0 reset draw of the seed, completed by the env's get_env_state.
            let drawn = sim::task::sample_v0_n(task, n, 4).remove(k);
            assert_eq!(ep.steps[0].state.as_init_state(), ep.meta.init_state, "step 0 is the reset state");
            assert_eq!(
                serde_json::to_value(&ep.meta.init_state).unwrap()["qpos"],
                serde_json::to_value(&drawn).unwrap()["qpos"],
                "episode {k} starts at draw {k}"
            );
            assert!(ep.steps.len() <= spec.horizon && !ep.steps.is_empty());
            assert!(ep.steps.iter().all(|st| st.obs.len() == spec.obs_dim && st.action.len() == spec.act_dim));
            // The expert's mean actions: the env replays them to the recorded observations.
            let model = sim::TaskModel::load(task).unwrap();
            let (_, check) = recordings::check_episode_replay(&model, &ep).unwrap();
            assert!(check.reproduced(), "{}", check.describe());
            let expert = sim::expert_policy_for(task);
            assert_eq!(ep.steps[0].action, expert.mean_action_vec(&ep.steps[0].obs), "the mean action");
        }
    }
    // Relocate's demonstrators and options are refused with another task, naming them.
    for (args, needle) in [
        (vec!["--task", "hammer", "--demonstrator", "scripted", "--n", "1"], "--demonstrator scripted"),
        (vec!["--task", "hammer", "--demonstrator", "expert", "--space", "full", "--n", "1"], "--space is relocate's"),
        (vec!["--task", "hammer", "--demonstrator", "expert"], "--n <N>"),
    ] {
        let mut all = vec!["collect"];
        all.extend(&args);
        all.extend(["--data", data]);
        let o = dexrec(&all);
        assert!(!o.status.success() && stderr(&o).contains(needle), "{args:?}: {}", stderr(&o));
    }
}
