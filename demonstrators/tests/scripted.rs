//! The scripted demonstrator: the experiments issue's acceptance figure (≥ 90% success on 200
//! full-space states), the other spaces, the expert's failures, determinism, the joint targets it
//! exposes, and the tracker that turns them into actions.

use demonstrators::ScriptedDemonstrator;
use demonstrators::scripted::{GRASP_FINGERS_RAD, Phase, ScriptedResult, evaluate_scripted};
use sim::JointTracker;
use sim::rollout::{ActionMode, parallel_map, run_episode};
use sim::{AdroitModel, Evaluator, GaussianMlpPolicy, InitSpace, InitState, RelocateEnv, Rng};

const THREADS: usize = 2;

fn expert() -> GaussianMlpPolicy {
    sim::expert_policy()
}

fn successes(results: &[ScriptedResult]) -> usize {
    results.iter().filter(|r| r.episode.success).count()
}

fn mean_first_goal_step(results: &[ScriptedResult]) -> f64 {
    let steps: Vec<usize> = results.iter().filter_map(|r| r.first_goal_step).collect();
    steps.iter().sum::<usize>() as f64 / steps.len().max(1) as f64
}

fn distance(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| (x - y).powi(2)).sum::<f64>().sqrt()
}

#[test]
fn succeeds_on_at_least_90_percent_of_200_full_space_states() {
    let model = AdroitModel::load().unwrap();
    let inits = InitSpace::Full.sample_n(200, 1);
    let results = evaluate_scripted(&model, &inits, THREADS, || {}).unwrap();
    let n = successes(&results);
    let failed: Vec<_> = results.iter().filter(|r| !r.episode.success).map(|r| r.episode.index).collect();
    println!("full space, 200 states (seed 1): {n}/200, mean first goal step {:.1}", mean_first_goal_step(&results));
    assert!(n >= 180, "only {n}/200 full-space successes; failed: {failed:?}");
    for r in results.iter().filter(|r| r.episode.success) {
        // A success needs more than 25 goal steps, so the first comes by step 174 at the latest.
        let first = r.first_goal_step.unwrap();
        assert!(first + r.episode.goal_steps <= 200 && first < 175, "{r:?}");
    }
}

#[test]
fn succeeds_in_the_original_and_restrictive_spaces() {
    let model = AdroitModel::load().unwrap();
    for space in [InitSpace::Original, InitSpace::Restrictive] {
        let inits = space.sample_n(16, 2);
        let results = evaluate_scripted(&model, &inits, THREADS, || {}).unwrap();
        let n = successes(&results);
        println!("{space}: {n}/16, mean first goal step {:.1}", mean_first_goal_step(&results));
        assert!(n >= 15, "{space}: only {n}/16");
    }
}

#[test]
fn solves_the_full_space_states_the_expert_fails() {
    let model = AdroitModel::load().unwrap();
    let inits = InitSpace::Full.sample_n(40, 0);
    let expert_results =
        Evaluator::new(model.clone(), THREADS).evaluate(&expert(), &inits, ActionMode::Mean, || {}).unwrap();
    let failures: Vec<InitState> =
        expert_results.iter().filter(|r| !r.success).map(|r| inits[r.index].clone()).collect();
    // The expert succeeds on roughly 60–70% of the full space, so 40 states hold several failures.
    assert!(failures.len() >= 5, "the expert failed only {} of 40 full-space states", failures.len());
    let results = evaluate_scripted(&model, &failures, THREADS, || {}).unwrap();
    let n = successes(&results);
    println!("expert failed {} of 40; the scripted demonstrator solves {n} of them", failures.len());
    assert!(n * 10 >= failures.len() * 9, "scripted solved only {n} of the expert's {} failures", failures.len());
}

#[test]
fn episodes_are_deterministic_and_independent_of_threads() {
    let model = AdroitModel::load().unwrap();
    let init = InitSpace::Full.sample_n(3, 9).remove(2);
    let run = || {
        let mut env = RelocateEnv::new(&model);
        ScriptedDemonstrator::new(&model).run_episode(&mut env, &init, 120).unwrap()
    };
    let (a, b) = (run(), run());
    assert_eq!(a, b);
    // A demonstrator reused for a second episode behaves as a fresh one.
    let mut env = RelocateEnv::new(&model);
    let mut demo = ScriptedDemonstrator::new(&model);
    let other = InitSpace::Original.sample_n(1, 4).remove(0);
    demo.run_episode(&mut env, &other, 80).unwrap();
    assert_eq!(demo.run_episode(&mut env, &init, 120).unwrap(), a);

    let inits = InitSpace::Restrictive.sample_n(4, 5);
    let one = evaluate_scripted(&model, &inits, 1, || {}).unwrap();
    let two = evaluate_scripted(&model, &inits, 2, || {}).unwrap();
    assert_eq!(one, two);
    assert!(one.iter().enumerate().all(|(i, r)| r.episode.index == i));
}

#[test]
fn joint_targets_are_in_range_and_put_the_palm_on_its_reference() {
    let model = AdroitModel::load().unwrap();
    let mut env = RelocateEnv::new(&model);
    let init = InitState::new([0.2, -0.18], [-0.2, 0.2, 0.3]);
    let ep = ScriptedDemonstrator::new(&model).run_episode(&mut env, &init, 200).unwrap();
    let s = ep.trajectory.summary(0);
    assert!(s.success, "{s:?}");
    assert_eq!(ep.regrasps, 0);

    // The phases run in order, each at least once.
    let mut order = vec![ep.phases[0]];
    for p in &ep.phases {
        if order.last() != Some(p) {
            order.push(*p);
        }
    }
    use Phase::*;
    assert_eq!(order, vec![Reach, Descend, Close, Lift, Carry, Hold]);

    let joints = model.joint_range();
    let ctrl = model.ctrl_range();
    let mut scratch = RelocateEnv::new(&model);
    scratch.reset(&init).unwrap();
    for (t, q) in ep.joint_targets.iter().enumerate() {
        for j in 0..30 {
            let (lo, hi) = if j < 8 { joints[j] } else { ctrl[j] };
            assert!(
                (lo - 1e-9..=hi + 1e-9).contains(&q[j]),
                "step {t}: joint {j} target {} outside [{lo}, {hi}]",
                q[j]
            );
        }
        // Forward kinematics of the target configuration puts the palm site on the reference.
        let mut qpos = vec![0.0; 36];
        qpos[..30].copy_from_slice(q);
        scratch.set_qpos_kinematic(&qpos).unwrap();
        let palm = scratch.env_state().palm_pos;
        assert!(distance(&palm, &ep.palm_refs_m[t]) < 2e-3, "step {t}: IK palm {palm:?} vs {:?}", ep.palm_refs_m[t]);
    }
    // Holding: the fingers command the power grasp and the ball sits on the target.
    let last = ep.joint_targets[199];
    assert_eq!(&last[8..], &GRASP_FINGERS_RAD[..]);
    let obs = ep.trajectory.observations[199];
    let ball_target = (obs[36].powi(2) + obs[37].powi(2) + obs[38].powi(2)).sqrt();
    assert!(ball_target < 0.05, "ball {ball_target} m from the target at the end");
}

#[test]
fn tracker_holds_a_joint_target_that_the_raw_servo_misses() {
    let model = AdroitModel::load().unwrap();
    let tracker = JointTracker::new(&model);
    let mut target = [0.0; 30];
    target[..8].copy_from_slice(&[0.1, 0.12, 0.2, 0.2, -0.1, 0.05, 0.07, -0.03]);
    let init = InitState::new([0.2, 0.2], [0.0, 0.0, 0.2]);

    let mut env = RelocateEnv::new(&model);
    env.reset(&init).unwrap();
    for _ in 0..150 {
        let a = tracker.action(&env, &target, &[0.0; 30]);
        env.step(&a).unwrap();
    }
    for (j, (q, want)) in env.qpos().iter().zip(&target).take(6).enumerate() {
        assert!((q - want).abs() < 5e-3, "joint {j}: {q} vs target {want}");
    }

    // Setting the controls to the target itself leaves the arm far off: force = 500·ctrl − 200·q
    // settles near 2.5 × the target, and the vertical slide sags under the arm's weight.
    env.reset(&init).unwrap();
    let naive = sim::Action(model.ctrl_to_action(&target));
    for _ in 0..150 {
        env.step(&naive).unwrap();
    }
    assert!((env.qpos()[2] - target[2]).abs() > 0.1, "ARTz {}", env.qpos()[2]);
}

#[test]
fn action_noise_is_seeded_and_the_grasp_survives_mild_noise() {
    let model = AdroitModel::load().unwrap();
    let mut env = RelocateEnv::new(&model);
    let init = InitSpace::Full.sample_n(1, 3).remove(0);
    let noisy = |seed| {
        let mut env = RelocateEnv::new(&model);
        let mut d = ScriptedDemonstrator::new(&model).with_action_noise(0.05, Rng::substream(seed, 0));
        d.run_episode(&mut env, &init, 200).unwrap().trajectory
    };
    let clean = ScriptedDemonstrator::new(&model).run_episode(&mut env, &init, 200).unwrap().trajectory;
    let (a, b, c) = (noisy(1), noisy(1), noisy(2));
    assert_eq!(a, b);
    assert_ne!(a.actions, c.actions);
    assert_ne!(a.actions, clean.actions);
    assert!(clean.summary(0).success && a.summary(0).success && c.summary(0).success);
}

/// The figures in the helper's report: `cargo test -p demonstrators --test scripted -- --ignored --nocapture`
/// (about 3 minutes on two cores in debug).
#[test]
#[ignore]
fn report_figures() {
    let model = AdroitModel::load().unwrap();
    for space in [InitSpace::Original, InitSpace::Restrictive] {
        let results = evaluate_scripted(&model, &space.sample_n(100, 0), THREADS, || {}).unwrap();
        println!(
            "{space} (100, seed 0): {}/100, mean first goal step {:.1}",
            successes(&results),
            mean_first_goal_step(&results)
        );
    }
    let inits = InitSpace::Full.sample_n(1000, 0);
    let results = evaluate_scripted(&model, &inits, THREADS, || {}).unwrap();
    let policy = expert();
    // (success, first goal step) of the expert's mean-action episodes.
    let expert_results = parallel_map(
        &model,
        inits.len(),
        THREADS,
        |env, i| {
            let t = run_episode(env, &inits[i], 200, |_, o| policy.mean_action(&o.0)).unwrap();
            (t.summary(i).success, t.goal_achieved.iter().position(|g| *g))
        },
        || {},
    );
    let expert_failures: Vec<usize> = (0..1000).filter(|&i| !expert_results[i].0).collect();
    let solved = expert_failures.iter().filter(|&&i| results[i].episode.success).count();
    println!(
        "full (1000, seed 0): scripted {}/1000, mean first goal step {:.1}, episodes with a regrasp {}; \
         expert {}/1000; the scripted demonstrator solves {solved} of the expert's {} failures",
        successes(&results),
        mean_first_goal_step(&results),
        results.iter().filter(|r| r.regrasps > 0).count(),
        1000 - expert_failures.len(),
        expert_failures.len()
    );
    let both: Vec<usize> = (0..1000).filter(|&i| expert_results[i].0).collect();
    let mean = |v: Vec<usize>| v.iter().sum::<usize>() as f64 / v.len().max(1) as f64;
    println!(
        "on the expert's {} successes, mean first goal step: expert {:.1}, scripted {:.1}",
        both.len(),
        mean(both.iter().filter_map(|&i| expert_results[i].1).collect()),
        mean(both.iter().filter_map(|&i| results[i].first_goal_step).collect())
    );
}
