//! Episodes and deterministic parallel rollouts, of relocate ([`Trajectory`], [`Evaluator`],
//! relocate's fixed-size types) and of any task ([`TaskTrajectory`], [`TaskEvaluator`]: up to
//! the task's horizon, stopping after a `done` step as mjrl's sampler does).
//!
//! [`parallel_map`] spreads independent work items over threads, each thread holding its own
//! [`RelocateEnv`]; item i's result lands at index i. Because a reset clears all simulation data
//! and any randomness comes from a per-item stream ([`Rng::substream`]), every result is identical
//! whatever the thread count. [`Evaluator`] uses it to roll a policy out on a list of states.

use std::sync::atomic::{AtomicUsize, Ordering};

use serde::Serialize;

use crate::env::{Action, Observation, RelocateEnv, StepOutcome};
use crate::model::AdroitModel;
use crate::policy::GaussianMlpPolicy;
use crate::rng::Rng;
use crate::state::InitState;
use crate::task::{Task, TaskState};
use crate::task_env::TaskEnv;
use crate::task_model::TaskModel;
use crate::{ACT_DIM, HORIZON, OBS_DIM, SUCCESS_MIN_GOAL_STEPS, SimError};

/// A recorded episode: `observations[t]` is what `actions[t]` was chosen from (the first is the
/// reset observation) and `rewards[t]` the reward of that step — DAPG's path layout.
#[derive(Debug, Clone, PartialEq)]
pub struct Trajectory {
    /// Where it started.
    pub init: InitState,
    /// T observations.
    pub observations: Vec<[f64; OBS_DIM]>,
    /// T actions (as given, before clipping).
    pub actions: Vec<[f64; ACT_DIM]>,
    /// T rewards.
    pub rewards: Vec<f64>,
    /// T goal flags.
    pub goal_achieved: Vec<bool>,
}

impl Trajectory {
    /// An empty trajectory from `init` with room for `horizon` steps.
    pub fn new(init: &InitState, horizon: usize) -> Self {
        Trajectory {
            init: init.clone(),
            observations: Vec::with_capacity(horizon),
            actions: Vec::with_capacity(horizon),
            rewards: Vec::with_capacity(horizon),
            goal_achieved: Vec::with_capacity(horizon),
        }
    }

    /// Appends one step: the observation the action was chosen from, the action, and what the
    /// step returned.
    pub fn push(&mut self, obs: &Observation, action: [f64; ACT_DIM], out: &StepOutcome) {
        self.observations.push(obs.0);
        self.actions.push(action);
        self.rewards.push(out.reward);
        self.goal_achieved.push(out.goal_achieved);
    }

    /// Summary of this trajectory.
    pub fn summary(&self, index: usize) -> EpisodeResult {
        let goal_steps = self.goal_achieved.iter().filter(|g| **g).count();
        EpisodeResult {
            index,
            init: self.init.clone(),
            total_return: self.rewards.iter().sum(),
            goal_steps,
            success: goal_steps > SUCCESS_MIN_GOAL_STEPS,
            steps: self.rewards.len(),
        }
    }
}

/// Summary of one episode.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct EpisodeResult {
    /// Position in the list of initial states.
    pub index: usize,
    /// Where it started.
    pub init: InitState,
    /// Sum of rewards.
    #[serde(rename = "return")]
    pub total_return: f64,
    /// Steps with |obj − target| < 0.1.
    pub goal_steps: usize,
    /// goal_steps > 25.
    pub success: bool,
    /// Steps run.
    pub steps: usize,
}

/// Runs one episode of `horizon` steps from `init`, choosing actions with `choose(t, obs)`.
pub fn run_episode(
    env: &mut RelocateEnv,
    init: &InitState,
    horizon: usize,
    mut choose: impl FnMut(usize, &Observation) -> [f64; ACT_DIM],
) -> Result<Trajectory, SimError> {
    let mut obs = env.reset(init)?;
    let mut traj = Trajectory::new(init, horizon);
    for t in 0..horizon {
        let a = choose(t, &obs);
        let out = env.step(&Action(a))?;
        traj.push(&obs, a, &out);
        obs = out.obs;
    }
    Ok(traj)
}

/// Maps `f(state, i)` over `0..n` on up to `threads` threads, where each thread makes its own
/// `state` once with `init` (an environment, scratch buffers, or nothing); results are in item
/// order. Items are claimed one at a time from a shared counter, so which thread runs an item
/// varies — callers make results independent of that (resets, per-item random streams).
/// `on_done` is called after each item (for progress bars).
pub fn map_with<S, T: Send>(
    n: usize,
    threads: usize,
    init: impl Fn() -> S + Sync,
    f: impl Fn(&mut S, usize) -> T + Sync,
    on_done: impl Fn() + Sync,
) -> Vec<T> {
    let threads = threads.clamp(1, n.max(1));
    if threads == 1 {
        let mut state = init();
        return (0..n)
            .map(|i| {
                let r = f(&mut state, i);
                on_done();
                r
            })
            .collect();
    }
    let next = AtomicUsize::new(0);
    let mut slots: Vec<Option<T>> = (0..n).map(|_| None).collect();
    std::thread::scope(|scope| {
        let handles: Vec<_> = (0..threads)
            .map(|_| {
                scope.spawn(|| {
                    let mut state = init();
                    let mut mine = Vec::new();
                    loop {
                        let i = next.fetch_add(1, Ordering::Relaxed);
                        if i >= n {
                            break;
                        }
                        mine.push((i, f(&mut state, i)));
                        on_done();
                    }
                    mine
                })
            })
            .collect();
        for h in handles {
            match h.join() {
                Ok(results) => {
                    for (i, r) in results {
                        slots[i] = Some(r);
                    }
                }
                Err(panic) => std::panic::resume_unwind(panic),
            }
        }
    });
    slots.into_iter().map(|s| s.expect("every index is claimed exactly once")).collect()
}

/// Maps `f(env, i)` over `0..n` on `threads` threads, one environment per thread; results are in
/// item order. `on_done` is called after each item (for progress bars).
pub fn parallel_map<T: Send>(
    model: &AdroitModel,
    n: usize,
    threads: usize,
    f: impl Fn(&mut RelocateEnv, usize) -> T + Sync,
    on_done: impl Fn() + Sync,
) -> Vec<T> {
    map_with(n, threads, || RelocateEnv::new(model), f, on_done)
}

/// Checks every initial state; the error names the first bad one by index.
pub fn validate_inits(inits: &[InitState]) -> Result<(), SimError> {
    for (i, s) in inits.iter().enumerate() {
        s.validate().map_err(|e| SimError::InitState { index: i, source: Box::new(e) })?;
    }
    Ok(())
}

/// How the policy picks actions during evaluation.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ActionMode {
    /// The mean action (DAPG's evaluation).
    Mean,
    /// Sampled actions; episode i uses `Rng::substream(seed, i)`.
    Sampled {
        /// Base seed.
        seed: u64,
    },
}

/// Rolls policies out on lists of initial states in parallel.
#[derive(Debug, Clone)]
pub struct Evaluator {
    model: AdroitModel,
    threads: usize,
    horizon: usize,
}

impl Evaluator {
    /// An evaluator with `threads` worker threads and DAPG's 200-step horizon.
    pub fn new(model: AdroitModel, threads: usize) -> Self {
        Evaluator { model, threads: threads.max(1), horizon: HORIZON }
    }

    /// Changes the episode length.
    pub fn with_horizon(mut self, horizon: usize) -> Self {
        self.horizon = horizon;
        self
    }

    /// One summary per initial state, in order.
    pub fn evaluate(
        &self,
        policy: &GaussianMlpPolicy,
        inits: &[InitState],
        mode: ActionMode,
        on_done: impl Fn() + Sync,
    ) -> Result<Vec<EpisodeResult>, SimError> {
        validate_inits(inits)?;
        parallel_map(
            &self.model,
            inits.len(),
            self.threads,
            |env, i| {
                let mut rng = match mode {
                    ActionMode::Mean => None,
                    ActionMode::Sampled { seed } => Some(Rng::substream(seed, i as u64)),
                };
                run_episode(env, &inits[i], self.horizon, |_, obs| match rng.as_mut() {
                    None => policy.mean_action(&obs.0),
                    Some(r) => policy.sample_action(&obs.0, r),
                })
                .map(|t| t.summary(i))
            },
            on_done,
        )
        .into_iter()
        .collect()
    }
}

/// Aggregate figures over episode summaries.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct EvalSummary {
    /// Episodes run.
    pub episodes: usize,
    /// Episodes with more than 25 goal steps.
    pub successes: usize,
    /// successes / episodes.
    pub success_rate: f64,
    /// Mean of the episode returns.
    pub mean_return: f64,
}

impl EvalSummary {
    /// Aggregates `results`.
    pub fn of(results: &[EpisodeResult]) -> Self {
        let episodes = results.len();
        let successes = results.iter().filter(|r| r.success).count();
        let n = episodes.max(1) as f64;
        EvalSummary {
            episodes,
            successes,
            success_rate: successes as f64 / n,
            mean_return: results.iter().map(|r| r.total_return).sum::<f64>() / n,
        }
    }
}

/// A recorded episode of any task, DAPG's path layout as [`Trajectory`]: `observations[t]` is
/// what `actions[t]` was chosen from; `rewards[t]`, `goal_achieved[t]` and `done[t]` what that
/// step returned. An episode that hits `done` (pen dropped) keeps that step and stops there, as
/// mjrl's `do_rollout` does.
#[derive(Debug, Clone, PartialEq)]
pub struct TaskTrajectory {
    /// Where it started.
    pub init: TaskState,
    /// T observations (`obs_dim` each).
    pub observations: Vec<Vec<f64>>,
    /// T actions (as given, before clipping; `act_dim` each).
    pub actions: Vec<Vec<f64>>,
    /// T rewards.
    pub rewards: Vec<f64>,
    /// T goal flags.
    pub goal_achieved: Vec<bool>,
    /// T done flags (only the last can be true).
    pub done: Vec<bool>,
}

impl TaskTrajectory {
    /// An empty trajectory from `init` with room for `horizon` steps.
    pub fn new(init: &TaskState, horizon: usize) -> Self {
        TaskTrajectory {
            init: init.clone(),
            observations: Vec::with_capacity(horizon),
            actions: Vec::with_capacity(horizon),
            rewards: Vec::with_capacity(horizon),
            goal_achieved: Vec::with_capacity(horizon),
            done: Vec::with_capacity(horizon),
        }
    }

    /// Summary of this trajectory: success is more than the task's
    /// `success_min_goal_steps` goal steps (hand_dapg's `evaluate_success`).
    pub fn summary(&self, index: usize) -> TaskEpisodeResult {
        let goal_steps = self.goal_achieved.iter().filter(|g| **g).count();
        TaskEpisodeResult {
            index,
            init: self.init.clone(),
            total_return: self.rewards.iter().sum(),
            goal_steps,
            success: goal_steps > self.init.task().spec().success_min_goal_steps,
            steps: self.rewards.len(),
            done: self.done.last().copied().unwrap_or(false),
        }
    }
}

/// Summary of one episode of any task.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TaskEpisodeResult {
    /// Position in the list of initial states.
    pub index: usize,
    /// Where it started.
    pub init: TaskState,
    /// Sum of rewards.
    #[serde(rename = "return")]
    pub total_return: f64,
    /// Steps on which the task's goal held.
    pub goal_steps: usize,
    /// goal_steps > the task's `success_min_goal_steps`.
    pub success: bool,
    /// Steps run (the horizon, or fewer when the episode ended at `done`).
    pub steps: usize,
    /// The episode ended early (pen dropped).
    pub done: bool,
}

impl TaskEpisodeResult {
    /// (success, return): what [`EvalSummary::of_tasks`] aggregates.
    fn figures(&self) -> (bool, f64) {
        (self.success, self.total_return)
    }
}

/// Runs one episode of up to `horizon` steps from `init`, choosing actions with
/// `choose(t, obs, action)` (write the action into `action`); stops after a step with `done`.
pub fn run_task_episode(
    env: &mut TaskEnv,
    init: &TaskState,
    horizon: usize,
    mut choose: impl FnMut(usize, &[f64], &mut [f64]),
) -> Result<TaskTrajectory, SimError> {
    let spec = env.spec();
    let mut obs = env.reset(init)?;
    let mut traj = TaskTrajectory::new(init, horizon);
    let mut action = vec![0.0; spec.act_dim];
    for t in 0..horizon {
        choose(t, &obs, &mut action);
        let out = env.step(&action)?;
        traj.observations.push(std::mem::replace(&mut obs, out.obs));
        traj.actions.push(action.clone());
        traj.rewards.push(out.reward);
        traj.goal_achieved.push(out.goal_achieved);
        traj.done.push(out.done);
        if out.done {
            break;
        }
    }
    Ok(traj)
}

/// [`parallel_map`] over environments of any task.
pub fn task_parallel_map<T: Send>(
    model: &TaskModel,
    n: usize,
    threads: usize,
    f: impl Fn(&mut TaskEnv, usize) -> T + Sync,
    on_done: impl Fn() + Sync,
) -> Vec<T> {
    map_with(n, threads, || TaskEnv::new(model), f, on_done)
}

/// Checks every initial state is a valid state of `task`; the error names the first bad one by
/// index.
pub fn validate_task_inits(task: Task, inits: &[TaskState]) -> Result<(), SimError> {
    for (i, s) in inits.iter().enumerate() {
        let check = if s.task() != task {
            Err(SimError::WrongTask { env: task.name(), state: s.task().name() })
        } else {
            s.validate()
        };
        check.map_err(|e| SimError::InitState { index: i, source: Box::new(e) })?;
    }
    Ok(())
}

/// Rolls policies out on lists of initial states of one task in parallel; results do not
/// depend on the thread count.
#[derive(Debug, Clone)]
pub struct TaskEvaluator {
    model: TaskModel,
    threads: usize,
    horizon: usize,
}

impl TaskEvaluator {
    /// An evaluator with `threads` worker threads and the task's horizon.
    pub fn new(model: TaskModel, threads: usize) -> Self {
        let horizon = model.spec().horizon;
        TaskEvaluator { model, threads: threads.max(1), horizon }
    }

    /// Changes the episode length.
    pub fn with_horizon(mut self, horizon: usize) -> Self {
        self.horizon = horizon;
        self
    }

    /// The task.
    pub fn task(&self) -> Task {
        self.model.task()
    }

    /// One summary per initial state, in order. The policy must have the task's sizes.
    pub fn evaluate(
        &self,
        policy: &GaussianMlpPolicy,
        inits: &[TaskState],
        mode: ActionMode,
        on_done: impl Fn() + Sync,
    ) -> Result<Vec<TaskEpisodeResult>, SimError> {
        policy.check_task(self.task())?;
        validate_task_inits(self.task(), inits)?;
        task_parallel_map(
            &self.model,
            inits.len(),
            self.threads,
            |env, i| {
                let mut rng = match mode {
                    ActionMode::Mean => None,
                    ActionMode::Sampled { seed } => Some(Rng::substream(seed, i as u64)),
                };
                run_task_episode(env, &inits[i], self.horizon, |_, obs, a| match rng.as_mut() {
                    None => policy.mean_action_into(obs, a),
                    Some(r) => policy.sample_action_into(obs, r, a),
                })
                .map(|t| t.summary(i))
            },
            on_done,
        )
        .into_iter()
        .collect()
    }
}

impl EvalSummary {
    /// Aggregates episode summaries of any task.
    pub fn of_tasks(results: &[TaskEpisodeResult]) -> Self {
        let episodes = results.len();
        let figures: Vec<(bool, f64)> = results.iter().map(TaskEpisodeResult::figures).collect();
        let successes = figures.iter().filter(|(s, _)| *s).count();
        let n = episodes.max(1) as f64;
        EvalSummary {
            episodes,
            successes,
            success_rate: successes as f64 / n,
            mean_return: figures.iter().map(|(_, r)| r).sum::<f64>() / n,
        }
    }
}
