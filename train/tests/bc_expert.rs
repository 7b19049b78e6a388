//! Behaviour cloning alone (`iterations = 0`) on 25 expert demonstrations from the original space
//! reaches ≥ 80% success over 100 original-space episodes (mean action).
//!
//! hand_dapg's default of 5 BC epochs is a warm start for RL, not enough for BC alone: measured
//! with this crate (100 evaluation episodes, 6 initialisation seeds), 5 epochs give 5–6%, 50 epochs
//! 75–90%, 100 epochs 80–96%, 150 epochs 86–98%. The test uses 150.

mod common;

use sim::InitSpace;
use train::{EvalConfig, TrainConfig};

const BC_EPOCHS: usize = 150;

#[test]
fn bc_from_25_expert_demos_succeeds_on_80_percent() {
    let demos = common::expert_demos(25, 0);
    assert_eq!(demos.len(), 25);
    let mut config = TrainConfig {
        iterations: 0,
        threads: 2,
        space: InitSpace::Original,
        eval: EvalConfig { episodes: 100, every: 1, space: Some(InitSpace::Original), seed: Some(1000) },
        ..TrainConfig::default()
    };
    config.bc.epochs = BC_EPOCHS;
    let outcome = train::train(&config, &demos, &()).unwrap();
    assert!(outcome.finished);
    let state = &outcome.checkpoint.state;
    assert_eq!(state.completed_iterations, 0);
    assert!(state.log.is_empty(), "iterations = 0 is BC only");
    let bc = state.bc.as_ref().unwrap();
    assert_eq!(bc.report.steps, BC_EPOCHS * (25 * 200 / 32));
    assert!(bc.report.loss_after < 0.01 * bc.report.loss_before, "{:?}", bc.report);
    let eval = bc.eval.as_ref().unwrap();
    println!(
        "BC {BC_EPOCHS} epochs: {}/{} successes, mean return {:.1}",
        eval.successes, eval.episodes, eval.mean_return
    );
    assert_eq!(eval.episodes, 100);
    assert!(eval.success_rate >= 0.8, "BC success {}/{}", eval.successes, eval.episodes);
    // log_std comes from the demo actions' spread, and normalisation from the demo statistics.
    let batch = train::demos::to_batch(&demos);
    let t = train::policy_net::Transformations::from_data(&batch.obs, &batch.act);
    let p = &outcome.checkpoint.policy;
    assert_eq!(p.in_shift.to_vec(), t.in_shift);
    for j in 0..30 {
        assert!((p.log_std[j] - (t.out_scale[j] + 1e-12).ln().max(-3.0)).abs() < 1e-12);
    }
}
