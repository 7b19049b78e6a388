//! Whole scripted episodes: [`ScriptedDemonstrator::run_episode`] (one episode with what the script
//! commanded at each step, [`ScriptedEpisode`]), [`run_scripted_episode`], and
//! [`evaluate_scripted`] (every state of a list in parallel, the same results for any thread
//! count).

use serde::Serialize;
use sim::rollout::{EpisodeResult, Trajectory, parallel_map, validate_inits};
use sim::{ACT_DIM, AdroitModel, HORIZON, InitState, RelocateEnv, SimError};

use super::ScriptedDemonstrator;
use super::plan::Phase;

impl ScriptedDemonstrator {
    /// Runs one episode of `horizon` steps from `init` and returns it with the joint targets of
    /// every step.
    pub fn run_episode(
        &mut self,
        env: &mut RelocateEnv,
        init: &InitState,
        horizon: usize,
    ) -> Result<ScriptedEpisode, SimError> {
        let mut obs = env.reset(init)?;
        self.reset(env);
        let mut traj = Trajectory::new(init, horizon);
        let mut joint_targets = Vec::with_capacity(horizon);
        let mut palm_refs_m = Vec::with_capacity(horizon);
        let mut phases = Vec::with_capacity(horizon);
        for _ in 0..horizon {
            let a = self.act(env);
            let out = env.step(&a)?;
            traj.push(&obs, a.0, &out);
            joint_targets.push(self.joint_targets());
            palm_refs_m.push(self.palm_reference_m());
            phases.push(self.phase());
            obs = out.obs;
        }
        Ok(ScriptedEpisode { trajectory: traj, joint_targets, palm_refs_m, phases, regrasps: self.regrasps() })
    }
}

/// One scripted episode: the DAPG-layout trajectory plus what the script commanded.
#[derive(Debug, Clone, PartialEq)]
pub struct ScriptedEpisode {
    /// Observations, actions, rewards and goal flags, as [`sim::rollout::run_episode`] records.
    pub trajectory: Trajectory,
    /// The joint targets of each step (`joint_targets[t]` is what `actions[t]` drives toward).
    pub joint_targets: Vec<[f64; ACT_DIM]>,
    /// The palm-site reference of each step (world, m); the arm part of `joint_targets[t]` is
    /// the IK solution for it.
    pub palm_refs_m: Vec<[f64; 3]>,
    /// The phase of each step.
    pub phases: Vec<Phase>,
    /// Drops followed by a new grasp.
    pub regrasps: usize,
}

impl ScriptedEpisode {
    /// The first step whose goal flag is set (|ball − target| < 0.1 m), if any.
    pub fn first_goal_step(&self) -> Option<usize> {
        self.trajectory.goal_achieved.iter().position(|g| *g)
    }
}

/// Runs one default scripted episode of the task's horizon from `init`.
pub fn run_scripted_episode(
    model: &AdroitModel,
    env: &mut RelocateEnv,
    init: &InitState,
) -> Result<Trajectory, SimError> {
    Ok(ScriptedDemonstrator::new(model).run_episode(env, init, HORIZON)?.trajectory)
}

/// What [`evaluate_scripted`] keeps of each episode.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ScriptedResult {
    /// Return, goal steps and success, as for a policy.
    pub episode: EpisodeResult,
    /// First step with |ball − target| < 0.1 m.
    pub first_goal_step: Option<usize>,
    /// Drops followed by a new grasp.
    pub regrasps: usize,
}

/// Runs the default scripted demonstrator on every state in `inits` on `threads` threads; item i
/// of the result belongs to `inits[i]`. Same states, same results, whatever the thread count.
pub fn evaluate_scripted(
    model: &AdroitModel,
    inits: &[InitState],
    threads: usize,
    on_done: impl Fn() + Sync,
) -> Result<Vec<ScriptedResult>, SimError> {
    validate_inits(inits)?;
    parallel_map(
        model,
        inits.len(),
        threads,
        |env, i| {
            let ep = ScriptedDemonstrator::new(model).run_episode(env, &inits[i], HORIZON)?;
            Ok(ScriptedResult {
                episode: ep.trajectory.summary(i),
                first_goal_step: ep.first_goal_step(),
                regrasps: ep.regrasps,
            })
        },
        on_done,
    )
    .into_iter()
    .collect()
}
