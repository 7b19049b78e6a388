//! Shared helpers for the `train` integration tests.
#![allow(dead_code)]

use sim::rollout::Trajectory;
use sim::{AdroitModel, GaussianMlpPolicy, InitSpace};

/// The DAPG expert policy bundled with `sim`.
pub fn expert() -> GaussianMlpPolicy {
    sim::expert_policy()
}

/// `n` expert demonstrations (mean actions, 200 steps) from original-space states of `seed`.
pub fn expert_demos(n: usize, seed: u64) -> Vec<Trajectory> {
    let model = AdroitModel::load().unwrap();
    train::demos::collect_mean_action_demos(&model, &expert(), &InitSpace::Original.sample_n(n, seed), 200, 2).unwrap()
}
