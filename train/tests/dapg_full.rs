//! A short DAPG run in the full space, started from behaviour cloning on 25 expert demonstrations
//! from the original space: deterministic for a seed whatever the thread count, and its mean-action
//! success on a fixed 200-state full-space evaluation set never falls more than 5 points below its
//! BC start.
//!
//! Measured with this configuration (release, seed 7): BC 44%, then 50, 49.5, 50, 47.5% after
//! iterations 1–4. With 60 BC epochs the start is lower (25%, seed 7) and the first iterations dip
//! by up to 4.5 points before recovering.

mod common;

use sim::InitSpace;
use train::{EvalConfig, TrainConfig, TrainOutcome};

const ITERATIONS: usize = 4;

fn config(threads: usize, eval_episodes: usize) -> TrainConfig {
    let mut c = TrainConfig {
        space: InitSpace::Full,
        iterations: ITERATIONS,
        traj_per_iter: 24,
        seed: 7,
        threads,
        checkpoint_every: 0,
        eval: EvalConfig { episodes: eval_episodes, every: 1, space: Some(InitSpace::Full), seed: Some(2024) },
        ..TrainConfig::default()
    };
    c.bc.epochs = 150;
    c
}

fn sampled(o: &TrainOutcome) -> Vec<(f64, f64, f64)> {
    o.checkpoint.state.log.iter().map(|r| (r.sampled_success_rate, r.sampled_mean_return, r.kl)).collect()
}

#[test]
fn short_full_space_dapg_is_deterministic_and_keeps_its_bc_start() {
    let demos = common::expert_demos(25, 0);
    let a = train::train(&config(2, 200), &demos, &()).unwrap();
    let state = &a.checkpoint.state;
    let bc = state.bc.as_ref().unwrap().eval.as_ref().unwrap();
    assert_eq!(bc.episodes, 200);
    let curve: Vec<f64> = state.log.iter().map(|r| r.eval_success_rate.unwrap()).collect();
    println!("full-space mean-action success: BC {:.1}%, then {curve:?}", 100.0 * bc.success_rate);
    assert_eq!(curve.len(), ITERATIONS);
    assert!(bc.success_rate > 0.2, "BC on expert demos already relocates in part of the full space: {bc:?}");
    for (i, s) in curve.iter().enumerate() {
        assert!(
            *s >= bc.success_rate - 0.05,
            "after iteration {}: {:.1}% fell more than 5 points below BC's {:.1}%",
            i + 1,
            100.0 * s,
            100.0 * bc.success_rate
        );
    }
    for r in &state.log {
        assert!(r.kl > 0.0 && r.kl < 0.1, "each step stays inside the trust region: KL {}", r.kl);
    }

    // The same seed on one thread (evaluation off: it does not feed back into training).
    let b = train::train(&config(1, 0), &demos, &()).unwrap();
    assert_eq!(a.checkpoint.policy, b.checkpoint.policy, "same seed, other thread count, same policy");
    assert_eq!(sampled(&a), sampled(&b));
}
