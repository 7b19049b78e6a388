//! Every task's environment against mj_envs' v0 code run live on MuJoCo's own Python binding
//! (`reference/tasks_ref.py` under `.deps/py`, mujoco 3.17.0 pinned by `scripts/pyenv.sh`):
//! observations, rewards, goals and done to 1e-6 over expert-driven (mean action) and random
//! episodes (seeded, with values outside [-1, 1] to test the clip) from several v0 reset states,
//! and get/set_env_state.

use std::io::Write;
use std::path::PathBuf;
use std::process::{Command, Stdio};

use serde_json::{Value, json};
use sim::rollout::{ActionMode, run_task_episode};
use sim::task::sample_v0;
use sim::task_env::sample_v0_complete;
use sim::{Rng, Task, TaskEnv, TaskEnvState, TaskEvaluator, TaskModel, TaskState, expert_policy_for};

const TOL: f64 = 1e-6;

fn manifest() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// The project's private Python with the pinned mujoco; a clear failure when it is missing.
fn python() -> PathBuf {
    let py = manifest().join("../.deps/py/bin/python");
    assert!(
        py.exists(),
        "{} is missing: the reference env needs it; run scripts/pyenv.sh (make test does) to install mujoco==3.17.0 there",
        py.display()
    );
    let out = Command::new(&py).args(["-c", "import mujoco; print(mujoco.__version__)"]).output().expect("python runs");
    let version = String::from_utf8_lossy(&out.stdout).trim().to_string();
    assert!(
        out.status.success() && version == "3.17.0",
        "{} has no mujoco 3.17.0 (found `{version}`; {}): run scripts/pyenv.sh, which pins mujoco==3.17.0",
        py.display(),
        String::from_utf8_lossy(&out.stderr).trim()
    );
    py
}

fn adroit_dir() -> PathBuf {
    option_env!("DEXREC_ADROIT_DIR").map(PathBuf::from).unwrap_or_else(|| manifest().join("../.deps/adroit"))
}

fn policy_file(task: Task) -> String {
    manifest().join(format!("policies/dapg-{}-v0-policy.json", task.name())).display().to_string()
}

/// Runs the reference on `episodes`; returns its answers, one per episode.
fn reference(task: Task, episodes: Vec<Value>) -> Vec<Value> {
    let script = manifest().join("tests/reference/tasks_ref.py");
    let req = json!({"model_dir": adroit_dir(), "task": task.name(), "episodes": episodes});
    let mut child = Command::new(python())
        .arg(&script)
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("python starts");
    child.stdin.take().unwrap().write_all(req.to_string().as_bytes()).unwrap();
    let out = child.wait_with_output().unwrap();
    assert!(out.status.success(), "tasks_ref.py failed:\n{}", String::from_utf8_lossy(&out.stderr));
    let v: Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["mujoco"], "3.17.0");
    v["episodes"].as_array().unwrap().clone()
}

fn vec_of(v: &Value) -> Vec<f64> {
    v.as_array().unwrap_or_else(|| panic!("not an array: {v}")).iter().map(|x| x.as_f64().unwrap()).collect()
}

fn assert_close(what: &str, got: &[f64], want: &[f64]) {
    assert_eq!(got.len(), want.len(), "{what}: length");
    for (i, (g, w)) in got.iter().zip(want).enumerate() {
        assert!((g - w).abs() <= TOL, "{what}[{i}]: got {g}, want {w} (|Δ| = {:e})", (g - w).abs());
    }
}

/// Random actions, uniform in [-1.6, 1.6]: about a third lie outside [-1, 1].
fn random_actions(task: Task, n: usize, seed: u64) -> Vec<Vec<f64>> {
    let mut rng = Rng::seed_from(seed);
    (0..n).map(|_| (0..task.spec().act_dim).map(|_| rng.uniform(-1.6, 1.6)).collect()).collect()
}

/// The state as the reference's request carries it (relocate's reset keys; the others'
/// get_env_state keys).
fn state_json(s: &TaskState) -> Value {
    serde_json::to_value(s).unwrap()
}

/// One step as compared: (obs, reward, goal, done, action).
type Step = (Vec<f64>, f64, bool, bool, Vec<f64>);

/// What the Rust env gave for one episode, in the reference's shape.
struct Ours {
    obs0: Vec<f64>,
    restored_obs: Option<Vec<f64>>,
    steps: Vec<Step>,
    final_state: TaskEnvState,
}

fn run_ours(
    env: &mut TaskEnv,
    init: &TaskState,
    actions: Option<&[Vec<f64>]>,
    steps: usize,
    restore: Option<(&TaskEnvState, usize)>,
) -> Ours {
    let task = env.task();
    let policy = expert_policy_for(task);
    let obs0 = env.reset(init).unwrap();
    let mut obs = obs0.clone();
    let mut out = Ours { obs0, restored_obs: None, steps: Vec::new(), final_state: env.env_state() };
    for t in 0..steps {
        if let Some((state, after)) = restore
            && t == after
        {
            env.set_env_state(state).unwrap();
            obs = env.observation();
            out.restored_obs = Some(obs.clone());
        }
        let a = match actions {
            Some(list) => list[t].clone(),
            None => policy.mean_action_vec(&obs),
        };
        let s = env.step(&a).unwrap();
        obs = s.obs.clone();
        out.steps.push((s.obs, s.reward, s.goal_achieved, s.done, a));
        if actions.is_none() && s.done {
            break;
        }
    }
    out.final_state = env.env_state();
    out
}

fn compare(task: Task, label: &str, ours: &Ours, theirs: &Value) {
    let what = |s: &str| format!("{task} {label}: {s}");
    assert_close(&what("obs0"), &ours.obs0, &vec_of(&theirs["obs0"]));
    let steps = theirs["steps"].as_array().unwrap();
    assert_eq!(ours.steps.len(), steps.len(), "{}", what("steps run"));
    for (t, ((obs, reward, goal, done, action), s)) in ours.steps.iter().zip(steps).enumerate() {
        assert_close(&what(&format!("action {t}")), action, &vec_of(&s["action"]));
        assert_close(&what(&format!("obs {t}")), obs, &vec_of(&s["obs"]));
        let r = s["reward"].as_f64().unwrap();
        assert!((reward - r).abs() <= TOL, "{}: got {reward}, want {r}", what(&format!("reward {t}")));
        assert_eq!(*goal, s["goal"].as_bool().unwrap(), "{}", what(&format!("goal {t}")));
        assert_eq!(*done, s["done"].as_bool().unwrap(), "{}", what(&format!("done {t}")));
    }
    if let Some(r) = &ours.restored_obs {
        assert_close(&what("obs after set_env_state"), r, &vec_of(&theirs["restored_obs"]));
    }
    let ours_state = serde_json::to_value(&ours.final_state).unwrap();
    let their_state = theirs["final_state"].as_object().unwrap();
    assert_eq!(ours_state.as_object().unwrap().len(), their_state.len(), "{}", what("get_env_state keys"));
    for (k, v) in their_state {
        assert_close(&what(&format!("final get_env_state {k}")), &vec_of(&ours_state[k]), &vec_of(v));
    }
}

/// Per task: two expert episodes over the full horizon, one random episode, and one random
/// episode through a set_env_state (to a state another episode reached) in its middle.
fn matches_the_reference(task: Task) {
    let model = TaskModel::load(task).unwrap();
    let mut env = TaskEnv::new(&model);
    let seed = 35 + task as u64;
    let states = sample_v0_complete(&model, 3, seed).unwrap();
    let horizon = task.spec().horizon;
    let random = random_actions(task, 60, seed);
    let restore_actions = random_actions(task, 40, seed + 100);
    // The state to restore: where random actions took the env from states[1] after 12 steps.
    env.reset(&states[1]).unwrap();
    for a in &random[..12] {
        env.step(a).unwrap();
    }
    let saved = env.env_state();
    let saved_json = serde_json::to_value(&saved).unwrap();
    assert_eq!(TaskEnvState::from_json(task, saved_json.clone()).unwrap(), saved);

    let episodes = vec![
        json!({"init": state_json(&states[0]), "expert": policy_file(task), "steps": horizon}),
        json!({"init": state_json(&states[1]), "expert": policy_file(task), "steps": horizon}),
        json!({"init": state_json(&states[2]), "actions": random}),
        json!({"init": state_json(&states[0]), "actions": restore_actions, "restore": {"state": saved_json, "after": 20}}),
    ];
    let theirs = reference(task, episodes);
    // The expert episodes are replayed with the reference's actions: MuJoCo is the same library
    // on both sides, so the physics agrees bit for bit given the same inputs, while a closed
    // loop would amplify the policies' last-bit differences (numpy's matrix products sum in
    // another order) through the contacts: measured 1.8e-6 at step 89 of a door episode. The
    // policy itself is checked on the reference's observations.
    let policy = expert_policy_for(task);
    let expert_actions = |ep: &Value| -> Vec<Vec<f64>> {
        let steps = ep["steps"].as_array().unwrap();
        let mut obs = vec_of(&ep["obs0"]);
        let mut out = Vec::new();
        for (t, s) in steps.iter().enumerate() {
            let a = vec_of(&s["action"]);
            let mine = policy.mean_action_vec(&obs);
            for (i, (x, y)) in mine.iter().zip(&a).enumerate() {
                assert!((x - y).abs() < 1e-9, "{task} expert action {t}[{i}]: ours {x}, numpy {y}");
            }
            out.push(a);
            obs = vec_of(&s["obs"]);
        }
        // An expert episode stops after the step with done (mjrl's do_rollout), else runs the
        // horizon.
        let done = steps.last().is_some_and(|s| s["done"].as_bool().unwrap());
        assert!(steps.len() == horizon || done, "{task}: {} steps without done", steps.len());
        out
    };
    let (expert0, expert1) = (expert_actions(&theirs[0]), expert_actions(&theirs[1]));
    let ours = [
        run_ours(&mut env, &states[0], Some(&expert0), expert0.len(), None),
        run_ours(&mut env, &states[1], Some(&expert1), expert1.len(), None),
        run_ours(&mut env, &states[2], Some(&random), random.len(), None),
        run_ours(&mut env, &states[0], Some(&restore_actions), restore_actions.len(), Some((&saved, 20))),
    ];
    for (i, (o, t)) in ours.iter().zip(&theirs).enumerate() {
        compare(task, &format!("episode {i}"), o, t);
    }
    // Driven by the expert itself, our own episode agrees with the reference for its first
    // steps and reaches the same outcome.
    let closed = run_ours(&mut env, &states[0], None, horizon, None);
    for (t, (c, o)) in closed.steps.iter().zip(&ours[0].steps).take(20).enumerate() {
        assert_close(&format!("{task} closed-loop obs {t}"), &c.0, &o.0);
    }
    // The expert does its task from the v0 states here (pen's may drop the pen: it stops then).
    let goal_steps = closed.steps.iter().filter(|s| s.2).count();
    if task != Task::Pen {
        assert!(
            goal_steps > task.spec().success_min_goal_steps,
            "{task}: expert reached the goal on {goal_steps} steps"
        );
    }
}

#[test]
fn door_matches_mj_envs_door_v0() {
    matches_the_reference(Task::Door);
}

#[test]
fn hammer_matches_mj_envs_hammer_v0() {
    matches_the_reference(Task::Hammer);
}

#[test]
fn pen_matches_mj_envs_pen_v0() {
    matches_the_reference(Task::Pen);
}

#[test]
fn relocate_through_task_env_matches_mj_envs_relocate_v0() {
    matches_the_reference(Task::Relocate);
}

#[test]
fn env_state_round_trips_through_json_and_set_env_state() {
    for task in Task::ALL {
        let model = TaskModel::load(task).unwrap();
        let mut env = TaskEnv::new(&model);
        let states = sample_v0_complete(&model, 2, 9).unwrap();
        env.reset(&states[0]).unwrap();
        for a in random_actions(task, 15, 4) {
            env.step(&a).unwrap();
        }
        let state = env.env_state();
        assert_eq!(state.task(), task);
        let obs = env.observation();
        let json = serde_json::to_value(&state).unwrap();
        let back = TaskEnvState::from_json(task, json.clone()).unwrap();
        assert_eq!(back, state, "{task}");
        // Untagged: the keys alone say which task a state is.
        assert_eq!(serde_json::from_value::<TaskEnvState>(json).unwrap().task(), task);
        let mut other = TaskEnv::new(&model);
        other.reset(&states[1]).unwrap();
        other.set_env_state(&back).unwrap();
        match (other.env_state(), &state) {
            // mj_envs' relocate writes the ball's world position (obj_pos) into its body_pos while
            // its slide joints keep their offsets, so a round trip moves the ball by qpos[30..33]
            // (v0's behaviour, which the reference test checks): joints come back exactly.
            (TaskEnvState::Relocate(now), TaskEnvState::Relocate(was)) => {
                assert_eq!((&now.qpos, &now.qvel, now.target_pos), (&was.qpos, &was.qvel, was.target_pos));
                for k in 0..3 {
                    assert!((now.obj_pos[k] - (was.obj_pos[k] + was.qpos[30 + k])).abs() < 1e-12, "{now:?}");
                }
            }
            (now, _) => assert_eq!(now, state, "{task}"),
        }
        // After a step the sites are where the last substep's kinematics put them (as in v0);
        // after set_env_state's mj_forward, where the joints are now: the same on both envs.
        env.set_env_state(&state).unwrap();
        if task != Task::Relocate {
            assert_eq!(other.observation(), env.observation(), "{task}");
        }
        assert_ne!(obs, env.observation(), "{task}: the stepped observation lags one substep");
        // As a reset: the same positions (a reset clears what set_env_state keeps).
        let mut third = TaskEnv::new(&model);
        third.reset(&state.as_init_state()).unwrap();
        assert_eq!(third.qpos(), env.qpos(), "{task}");
        // A state of another task is refused by name.
        let wrong = Task::ALL[(task as usize + 1) % 4];
        let e = TaskEnv::new(&TaskModel::load(wrong).unwrap()).set_env_state(&state).unwrap_err().to_string();
        assert!(e.contains(task.name()) && e.contains(wrong.name()), "{e}");
    }
}

#[test]
fn hammer_states_get_the_nail_heads_place_and_obs_sizes_are_the_tasks() {
    let model = TaskModel::load(Task::Hammer).unwrap();
    let states = sample_v0_complete(&model, 3, 1).unwrap();
    let mut env = TaskEnv::new(&model);
    for s in &states {
        let TaskState::Hammer(h) = s else { panic!("{s:?}") };
        let target = h.target_pos.expect("filled");
        // The nail sits on the board: its head moves with the board's z.
        let obs = env.reset(s).unwrap();
        assert_eq!(&obs[42..45], &target[..]);
        assert!((target[2] - h.board_pos[2]).abs() < 0.1, "{target:?} vs {:?}", h.board_pos);
    }
    for task in Task::ALL {
        let model = TaskModel::load(task).unwrap();
        let mut env = TaskEnv::new(&model);
        let obs = env.reset(&sample_v0(task, &mut Rng::seed_from(3))).unwrap();
        assert_eq!(obs.len(), task.spec().obs_dim);
        let e = env.step(&[0.0; 3]).unwrap_err().to_string();
        assert!(e.contains(&task.spec().act_dim.to_string()), "{e}");
    }
}

#[test]
fn a_pen_episode_stops_at_the_step_the_pen_drops_and_keeps_it() {
    let model = TaskModel::load(Task::Pen).unwrap();
    let mut env = TaskEnv::new(&model);
    let init = sample_v0(Task::Pen, &mut Rng::seed_from(5));
    // The hand open (every finger at its low end) with the wrist turned (WRJ1 low, WRJ0 high)
    // lets the pen fall (at step 70 in the reference).
    let open = |_: usize, _: &[f64], a: &mut [f64]| {
        a.fill(-1.0);
        a[1] = 1.0;
    };
    let traj = run_task_episode(&mut env, &init, 100, open).unwrap();
    let n = traj.rewards.len();
    assert!(n < 100, "the pen did not drop in 100 steps");
    assert_eq!(traj.done.iter().filter(|d| **d).count(), 1);
    assert!(traj.done[n - 1]);
    assert_eq!(traj.observations.len(), n);
    // The dropping step carries the −5.
    let summary = traj.summary(0);
    assert!(summary.done && summary.steps == n && !summary.success);
    // Door never ends early.
    let door = TaskModel::load(Task::Door).unwrap();
    let mut env = TaskEnv::new(&door);
    let init = sample_v0(Task::Door, &mut Rng::seed_from(5));
    let traj = run_task_episode(&mut env, &init, 200, |_, _, a| a.fill(-1.0)).unwrap();
    assert_eq!(traj.rewards.len(), 200);
    assert!(traj.done.iter().all(|d| !d));
}

#[test]
fn task_evaluation_does_not_depend_on_the_thread_count() {
    let model = TaskModel::load(Task::Pen).unwrap();
    let inits: Vec<TaskState> = sim::task::sample_v0_n(Task::Pen, 6, 21);
    let policy = expert_policy_for(Task::Pen);
    let run = |threads: usize, mode: ActionMode| {
        TaskEvaluator::new(model.clone(), threads).evaluate(&policy, &inits, mode, || {}).unwrap()
    };
    for mode in [ActionMode::Mean, ActionMode::Sampled { seed: 3 }] {
        let one = run(1, mode);
        let three = run(3, mode);
        assert_eq!(one, three);
        assert_eq!(one.len(), 6);
        assert!(one.iter().enumerate().all(|(i, r)| r.index == i && r.init == inits[i]));
    }
    // A policy of another task is refused naming both sizes and the task.
    let e = TaskEvaluator::new(model, 1)
        .evaluate(&expert_policy_for(Task::Door), &inits, ActionMode::Mean, || {})
        .unwrap_err()
        .to_string();
    assert!(e.contains("39") && e.contains("45") && e.contains("pen"), "{e}");
}
