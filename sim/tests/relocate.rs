//! The environment against values computed by MuJoCo's own Python binding (3.17.0) with a
//! line-by-line reimplementation of mj_envs relocate-v0 (`reference/relocate_ref.py`).

use serde_json::Value;
use sim::rollout::{ActionMode, parallel_map, run_episode};
use sim::{Action, AdroitModel, Evaluator, GaussianMlpPolicy, InitSpace, InitState, RelocateEnv};

fn reference() -> Value {
    let text = include_str!("reference/relocate-ref.json");
    serde_json::from_str(text).unwrap()
}

fn vec_of(v: &Value) -> Vec<f64> {
    v.as_array().unwrap().iter().map(|x| x.as_f64().unwrap()).collect()
}

fn assert_close(what: &str, got: &[f64], want: &[f64], tol: f64) {
    assert_eq!(got.len(), want.len(), "{what}: length");
    for (i, (g, w)) in got.iter().zip(want).enumerate() {
        assert!((g - w).abs() <= tol, "{what}[{i}]: got {g}, want {w}");
    }
}

fn expert() -> GaussianMlpPolicy {
    sim::expert_policy()
}

#[test]
fn model_has_the_relocate_dimensions() {
    let r = reference();
    let model = AdroitModel::load().unwrap();
    let m = model.mj_model().ffi();
    let d = &r["dims"];
    assert_eq!(m.nq as u64, d["nq"].as_u64().unwrap());
    assert_eq!(m.nv as u64, d["nv"].as_u64().unwrap());
    assert_eq!(m.nu as u64, d["nu"].as_u64().unwrap());
    assert_eq!(m.nbody, 29);
    assert_eq!(m.ngeom, 53);
    assert!((m.opt.timestep - 0.002).abs() < 1e-15);
    // ctrl mapping: the middle of ARTy's range [0, 0.2] is 0.1.
    let ctrl = model.action_to_ctrl(&[0.0; 30]);
    assert!((ctrl[1] - 0.1).abs() < 1e-15);
    let back = model.ctrl_to_action(&model.action_to_ctrl(&[0.3; 30]));
    assert_close("ctrl round trip", &back, &[0.3; 30], 1e-12);
}

#[test]
fn reset_and_zero_action_steps_match_the_reference() {
    let r = &reference()["A"];
    let model = AdroitModel::load().unwrap();
    let mut env = RelocateEnv::new(&model);
    let obs0 = env.reset(&InitState::new([0.1, -0.05], [-0.1, 0.12, 0.25])).unwrap();
    assert_close("obs0", &obs0.0, &vec_of(&r["obs0"]), 1e-12);
    // obj − target at reset is exact arithmetic.
    assert_close("obj-target", &obs0.0[36..], &[0.2, -0.17, 0.035 - 0.25], 1e-12);
    for k in 0..3 {
        let out = env.step(&Action::zeros()).unwrap();
        assert_close(&format!("obs step {k}"), &out.obs.0, &vec_of(&r["obs"][k]), 1e-9);
        assert!((out.reward - r["rew"][k].as_f64().unwrap()).abs() < 1e-9, "reward step {k}: {}", out.reward);
        assert!(!out.goal_achieved);
    }
    assert!((env.time_s() - 0.03).abs() < 1e-12);
}

#[test]
fn lifted_ball_near_target_gets_the_lift_and_goal_terms() {
    let r = &reference()["B"];
    let model = AdroitModel::load().unwrap();
    let mut env = RelocateEnv::new(&model);
    let mut qpos = vec![0.0; 36];
    qpos[32] = 0.1; // OBJTz: the ball starts 10 cm up
    let init = InitState { qpos: Some(qpos), ..InitState::new([0.0, 0.0], [0.02, 0.03, 0.16]) };
    let obs0 = env.reset(&init).unwrap();
    assert_close("obs0", &obs0.0, &vec_of(&r["obs0"]), 1e-12);
    for k in 0..2 {
        let out = env.step(&Action::zeros()).unwrap();
        assert_close(&format!("obs step {k}"), &out.obs.0, &vec_of(&r["obs"][k]), 1e-9);
        let want = r["rew"][k].as_f64().unwrap();
        assert!((out.reward - want).abs() < 1e-9, "reward {} vs {want}", out.reward);
        assert!(out.reward > 30.0, "lift bonus (+1) and both goal bonuses (+30) apply");
        assert!(out.goal_achieved);
    }
}

#[test]
fn clipped_actions_over_forty_steps_match_the_reference() {
    let r = &reference()["C"];
    let model = AdroitModel::load().unwrap();
    let mut env = RelocateEnv::new(&model);
    env.reset(&InitState::new([-0.05, 0.1], [0.1, 0.0, 0.2])).unwrap();
    let mut total = 0.0;
    let mut last = None;
    for t in 0..40 {
        // 1.5·sin: a third of each period lies outside [-1, 1] and must be clipped.
        let a: [f64; 30] = std::array::from_fn(|i| 1.5 * (0.1 * t as f64 + i as f64).sin());
        let out = env.step(&Action(a)).unwrap();
        total += out.reward;
        last = Some(out);
    }
    assert!((total - r["rew"][0].as_f64().unwrap()).abs() < 1e-7, "return {total}");
    assert_close("final obs", &last.unwrap().obs.0, &vec_of(&r["obs"][0]), 1e-7);
    let st = env.env_state();
    assert_close("qpos", &st.qpos, &vec_of(&r["qpos"]), 1e-7);
    assert_close("qvel", &st.qvel, &vec_of(&r["qvel"]), 1e-5);
}

#[test]
fn reset_clears_everything_from_the_previous_episode() {
    let model = AdroitModel::load().unwrap();
    let init = InitState::new([0.05, 0.05], [0.0, 0.1, 0.3]);
    let fresh = {
        let mut env = RelocateEnv::new(&model);
        env.reset(&init).unwrap();
        (0..10).map(|_| env.step(&Action([0.4; 30])).unwrap()).collect::<Vec<_>>()
    };
    let mut env = RelocateEnv::new(&model);
    env.reset(&InitState::new([-0.1, 0.2], [0.1, -0.1, 0.2])).unwrap();
    for _ in 0..50 {
        env.step(&Action([-0.7; 30])).unwrap();
    }
    env.reset(&init).unwrap();
    let again: Vec<_> = (0..10).map(|_| env.step(&Action([0.4; 30])).unwrap()).collect();
    assert_eq!(fresh, again, "bit-identical after a reset, whatever ran before");
}

#[test]
fn env_state_round_trips_like_set_env_state() {
    let model = AdroitModel::load().unwrap();
    let mut env = RelocateEnv::new(&model);
    let init = InitState::new([0.12, -0.03], [-0.05, 0.05, 0.22]);
    env.reset(&init).unwrap();
    let st = env.env_state();
    assert_eq!(st.obj_pos, [0.12, -0.03, 0.035]);
    assert_eq!(st.target_pos, [-0.05, 0.05, 0.22]);
    assert_eq!(st.hand_qpos.len(), 30);
    let json = serde_json::to_value(&st).unwrap();
    for key in ["hand_qpos", "obj_pos", "target_pos", "palm_pos", "qpos", "qvel"] {
        assert!(json.get(key).is_some(), "DAPG init_state_dict key {key}");
    }
    let steps: Vec<_> = (0..5).map(|_| env.step(&Action([0.2; 30])).unwrap()).collect();
    let mut other = RelocateEnv::new(&model);
    other.reset(&InitState::new([0.0, 0.0], [0.0, 0.0, 0.2])).unwrap();
    other.set_env_state(&st).unwrap();
    let replayed: Vec<_> = (0..5).map(|_| other.step(&Action([0.2; 30])).unwrap()).collect();
    for (a, b) in steps.iter().zip(&replayed) {
        assert_close("obs after set_env_state", &a.obs.0, &b.obs.0, 1e-9);
    }
}

#[test]
fn bad_actions_and_states_are_refused_with_the_reason() {
    let model = AdroitModel::load().unwrap();
    let mut env = RelocateEnv::new(&model);
    env.reset(&InitState::new([0.0, 0.0], [0.0, 0.0, 0.2])).unwrap();
    let e = Action::from_slice(&[0.0; 29]).unwrap_err().to_string();
    assert!(e.contains("expected 30") && e.contains("got 29"), "{e}");
    let mut a = [0.0; 30];
    a[7] = f64::NAN;
    let e = env.step(&Action(a)).unwrap_err().to_string();
    assert!(e.contains("action[7]") && e.contains("NaN"), "{e}");
    let e = env.reset(&InitState::new([0.6, 0.0], [0.0, 0.0, 0.2])).unwrap_err().to_string();
    assert!(e.contains("obj_pos[0]") && e.contains("table"), "{e}");
    let e = env.reset(&InitState::new([0.0, 0.0], [0.0, 0.0, f64::INFINITY])).unwrap_err().to_string();
    assert!(e.contains("target_pos[2]"), "{e}");
    let bad = InitState { qpos: Some(vec![0.0; 30]), ..InitState::new([0.0, 0.0], [0.0, 0.0, 0.2]) };
    assert!(env.reset(&bad).unwrap_err().to_string().contains("qpos"));
}

#[test]
fn expert_policy_matches_the_reference_returns() {
    let r = reference();
    let model = AdroitModel::load().unwrap();
    let policy = expert();
    let mut env = RelocateEnv::new(&model);
    for case in r["expert"].as_array().unwrap() {
        let o = vec_of(&case["obj_pos"]);
        let t = vec_of(&case["target_pos"]);
        let init = InitState::new([o[0], o[1]], [t[0], t[1], t[2]]);
        let traj = run_episode(&mut env, &init, 200, |_, obs| policy.mean_action(&obs.0)).unwrap();
        let s = traj.summary(0);
        let want = case["ret"].as_f64().unwrap();
        assert!((s.total_return - want).abs() < 1e-6 * want.abs().max(1.0), "return {} vs {want}", s.total_return);
        assert_eq!(s.goal_steps as u64, case["goal_steps"].as_u64().unwrap());
    }
}

#[test]
fn parallel_results_do_not_depend_on_the_thread_count() {
    let model = AdroitModel::load().unwrap();
    let policy = expert();
    let inits = InitSpace::Full.sample_n(12, 42);
    let run = |threads| {
        Evaluator::new(model.clone(), threads)
            .with_horizon(60)
            .evaluate(&policy, &inits, ActionMode::Sampled { seed: 9 }, || {})
            .unwrap()
    };
    let one = run(1);
    assert_eq!(one, run(2));
    assert_eq!(one, run(3));
    // Sampled episodes really differ from the mean-action ones.
    let mean =
        Evaluator::new(model.clone(), 2).with_horizon(60).evaluate(&policy, &inits, ActionMode::Mean, || {}).unwrap();
    assert_ne!(one, mean);
    // parallel_map keeps item order.
    let idx = parallel_map(&model, 9, 3, |_, i| i * i, || {});
    assert_eq!(idx, (0..9).map(|i| i * i).collect::<Vec<_>>());
}
