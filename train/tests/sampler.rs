//! The on-policy sampler gives the same batch whatever the thread count, and each trajectory's
//! stream is its own: a batch's tail equals a batch started later in the run.

mod common;

use std::sync::atomic::{AtomicUsize, Ordering};

use sim::{AdroitModel, InitSpace};
use train::sampler::{SampleSpec, sample_batch};

#[test]
fn batches_are_identical_for_any_thread_count() {
    let model = AdroitModel::load().unwrap();
    let policy = common::expert();
    let spec = SampleSpec { space: InitSpace::Full, trajectories: 5, horizon: 60, seed: 9, first: 10 };
    let done = AtomicUsize::new(0);
    let one = sample_batch(&model, &policy, &spec, 1, || {
        done.fetch_add(1, Ordering::Relaxed);
    })
    .unwrap();
    assert_eq!(done.load(Ordering::Relaxed), 5);
    let three = sample_batch(&model, &policy, &spec, 3, || {}).unwrap();
    assert_eq!(one, three);
    assert!(one.iter().all(|t| t.actions.len() == 60 && t.rewards.len() == 60));
    // Actions are sampled, not the mean: they differ from the mean action of their observation.
    let mean = policy.mean_action(&one[0].observations[5]);
    assert!(one[0].actions[5].iter().zip(&mean).any(|(a, m)| (a - m).abs() > 1e-3));
    // Trajectory t of the run depends on t only: starting two later reproduces the tail.
    let later = sample_batch(&model, &policy, &SampleSpec { first: 12, trajectories: 3, ..spec }, 2, || {}).unwrap();
    assert_eq!(&one[2..], &later[..]);
    // Another seed gives other initial states.
    let other = sample_batch(&model, &policy, &SampleSpec { seed: 10, ..spec }, 2, || {}).unwrap();
    assert_ne!(one[0].init, other[0].init);
}
