//! Episodes and deterministic parallel rollouts.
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
