//! The on-policy sampler: T trajectories of `horizon` steps with sampled actions, spread over
//! threads with [`sim::rollout::parallel_map`] (one environment per thread).
//!
//! Trajectory t of a run (t counts from the start of training: iteration k's i-th is
//! t = k · T + i, as mjrl's seeds `base_seed + i` continue across iterations) draws from
//! `Rng::substream(seed, t)`: first its initial state from the space, then the action noise. Each
//! reset clears all simulation data, so the batch is identical whatever the thread count.

use sim::rollout::{Trajectory, parallel_map, run_episode};
use sim::{AdroitModel, GaussianMlpPolicy, InitSpace, Rng};

use crate::TrainError;

/// Where a batch's trajectories come from.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SampleSpec {
    /// Initial-state space.
    pub space: InitSpace,
    /// Trajectories.
    pub trajectories: usize,
    /// Steps per trajectory.
    pub horizon: usize,
    /// The run's seed.
    pub seed: u64,
    /// Index of the batch's first trajectory in the run.
    pub first: u64,
}

/// Samples a batch with `policy`'s sampled actions; `on_done` runs after each trajectory (on the
/// worker thread that ran it).
pub fn sample_batch(
    model: &AdroitModel,
    policy: &GaussianMlpPolicy,
    spec: &SampleSpec,
    threads: usize,
    on_done: impl Fn() + Sync,
) -> Result<Vec<Trajectory>, TrainError> {
    parallel_map(
        model,
        spec.trajectories,
        threads,
        |env, i| {
            let mut rng = Rng::substream(spec.seed, spec.first + i as u64);
            let init = spec.space.sample(&mut rng);
            run_episode(env, &init, spec.horizon, |_, obs| policy.sample_action(&obs.0, &mut rng))
        },
        on_done,
    )
    .into_iter()
    .map(|r| r.map_err(TrainError::from))
    .collect()
}
