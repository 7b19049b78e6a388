//! The on-policy sampler: T trajectories of `horizon` steps with sampled actions, spread over
//! threads with [`sim::rollout::parallel_map`] (one environment per thread).
//!
//! Trajectory t of a run (t counts from the start of training: iteration k's i-th is
//! t = k · T + i, as mjrl's seeds `base_seed + i` continue across iterations) draws from
//! `Rng::substream(seed, t)`: first its initial state from the space, then the action noise. Each
//! reset clears all simulation data, so the batch is identical whatever the thread count.
//!
//! [`sample_batch`] is relocate's (its [`InitSpace`]s, [`Trajectory`]); [`sample_task_batch`]
//! samples any task through [`sim::TaskEnv`]: relocate's initial states from the space as before,
//! door's, hammer's and pen's from their v0 reset draws ([`sim::task::sample_v0`]); a path that
//! ends at `done` (pen dropped) stops there, as mjrl's sampler does.

use sim::rollout::{TaskTrajectory, Trajectory, parallel_map, run_episode, run_task_episode, task_parallel_map};
use sim::{AdroitModel, GaussianMlpPolicy, InitSpace, Rng, Task, TaskModel, TaskState};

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

/// Trajectory `i`'s initial state of `task` from its random stream: relocate's from `space`, the
/// others' from their v0 reset draws.
pub fn initial_state(task: Task, space: InitSpace, rng: &mut Rng) -> TaskState {
    match task {
        Task::Relocate => TaskState::Relocate(space.sample(rng)),
        other => sim::task::sample_v0(other, rng),
    }
}

/// Samples a batch of `model`'s task with `policy`'s sampled actions (up to `spec.horizon` steps,
/// fewer when a step is `done`); `on_done` runs after each trajectory (on the worker thread that
/// ran it).
pub fn sample_task_batch(
    model: &TaskModel,
    policy: &GaussianMlpPolicy,
    spec: &SampleSpec,
    threads: usize,
    on_done: impl Fn() + Sync,
) -> Result<Vec<TaskTrajectory>, TrainError> {
    policy.check_task(model.task())?;
    task_parallel_map(
        model,
        spec.trajectories,
        threads,
        |env, i| {
            let mut rng = Rng::substream(spec.seed, spec.first + i as u64);
            let init = initial_state(model.task(), spec.space, &mut rng);
            run_task_episode(env, &init, spec.horizon, |_, obs, a| policy.sample_action_into(obs, &mut rng, a))
        },
        on_done,
    )
    .into_iter()
    .map(|r| r.map_err(TrainError::from))
    .collect()
}

/// Samples a relocate batch with `policy`'s sampled actions; `on_done` runs after each trajectory
/// (on the worker thread that ran it).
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
