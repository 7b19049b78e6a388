//! Failure ranking of the expert policy on full-space states (where it fails about 40% of the
//! time, DESIGN.md): the failed episodes, lowest return first.

mod common;

use sim::rollout::{ActionMode, EvalSummary};
use sim::{AdroitModel, Evaluator, InitSpace};

#[test]
fn expert_failures_in_the_full_space_are_ranked_by_return() {
    let evaluator = Evaluator::new(AdroitModel::load().unwrap(), 2);
    let inits = InitSpace::Full.sample_n(40, 0);
    let expert = common::expert();
    let report = train::rank_failures(&evaluator, &expert, &inits, None, || {}).unwrap();
    assert_eq!(report.episodes, 40);
    assert!((0.15..=0.7).contains(&report.failure_rate), "expert full-space failure rate {}", report.failure_rate);
    assert_eq!(report.ranked.len(), report.failures);
    assert!(report.ranked.iter().all(|e| !e.success && e.goal_steps <= 25));
    assert!(report.ranked.windows(2).all(|w| w[0].total_return <= w[1].total_return));
    // The same episodes, evaluated directly, and the successes are exactly the others.
    let all = evaluator.evaluate(&expert, &inits, ActionMode::Mean, || {}).unwrap();
    assert_eq!(EvalSummary::of(&all).successes, 40 - report.failures);
    for e in &report.ranked {
        assert_eq!(e, &all[e.index]);
        assert_eq!(e.init, inits[e.index]);
    }
    println!("expert full-space failures: {}/40", report.failures);
    let worst3 = train::failures::rank(&all, Some(3));
    assert_eq!(worst3.ranked, report.ranked[..3].to_vec());
    assert_eq!(worst3.failures, report.failures);
}
