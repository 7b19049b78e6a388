//! [`RelocateEnv`]: the relocate task's typed façade over [`TaskEnv`] — fixed-size
//! [`Action`] / [`Observation`] arrays, no allocation per step or reset — for the code written
//! against relocate alone (the capture loop, the demonstrators, training).
//!
//! Stepping, observation and reward are [`TaskEnv`]'s (exactly mj_envs relocate-v0); each
//! environment owns a copy of the model, because a reset writes the ball's `body_pos` and the
//! target's `site_pos` into it (as mj_envs does).

use mujoco_rs::prelude::*;
use retarget::linalg::dist;

use crate::model::{AdroitModel, ModelIds};
use crate::state::{EnvState, InitState};
use crate::task_env::TaskEnv;
use crate::{ACT_DIM, NQ, OBS_DIM, SimError};

/// A 30-d action, normalised: each entry is clipped to [-1, 1] and mapped onto its actuator's
/// control range.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Action(pub [f64; ACT_DIM]);

impl Action {
    /// All zeros: every actuator at the middle of its range.
    pub fn zeros() -> Self {
        Action([0.0; ACT_DIM])
    }

    /// From a slice, checking its length and that every value is finite.
    pub fn from_slice(values: &[f64]) -> Result<Self, SimError> {
        let arr: [f64; ACT_DIM] = values.try_into().map_err(|_| SimError::length("action", ACT_DIM, values.len()))?;
        SimError::check_finite("action", &arr)?;
        Ok(Action(arr))
    }
}

/// The 39-d observation: qpos[:30], palm−obj, palm−target, obj−target.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Observation(pub [f64; OBS_DIM]);

/// What one environment step returns.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StepOutcome {
    /// Observation after the step.
    pub obs: Observation,
    /// Reward of the step.
    pub reward: f64,
    /// |obj − target| < 0.1 after the step.
    pub goal_achieved: bool,
}

/// One relocate environment: a [`TaskEnv`] of relocate with relocate's types.
#[derive(Debug)]
pub struct RelocateEnv {
    env: TaskEnv,
    ids: ModelIds,
}

impl RelocateEnv {
    /// A new environment with its own copy of the model, at the model's default state.
    pub fn new(model: &AdroitModel) -> Self {
        RelocateEnv { env: TaskEnv::new(&model.inner), ids: model.ids }
    }

    /// The task environment inside (for code generic over tasks).
    pub fn task_env(&self) -> &TaskEnv {
        &self.env
    }

    /// The task environment inside, mutable.
    pub fn task_env_mut(&mut self) -> &mut TaskEnv {
        &mut self.env
    }

    /// Resets: clears all simulation data (`mj_resetData`), places ball and target, applies the
    /// optional qpos/qvel, runs `mj_forward`, and returns the observation.
    pub fn reset(&mut self, init: &InitState) -> Result<Observation, SimError> {
        self.env.reset_relocate(init)?;
        Ok(self.observation())
    }

    /// One environment step: clip the action, ctrl = mid + a·rng, five `mj_step`s, then
    /// observation, reward and goal.
    pub fn step(&mut self, action: &Action) -> Result<StepOutcome, SimError> {
        SimError::check_finite("action", &action.0)?;
        self.step_unchecked(action);
        Ok(self.outcome())
    }

    /// [`step`](Self::step) for an action already known to be finite (hot loops).
    pub fn step_unchecked(&mut self, action: &Action) {
        self.env.step_unchecked(&action.0);
    }

    /// Writes the controls for `action` (clipped, ctrl = mid + a·rng) without stepping.
    pub fn set_action(&mut self, action: &Action) {
        self.env.set_action(&action.0);
    }

    /// Observation, reward and goal for the current simulation state.
    pub fn outcome(&self) -> StepOutcome {
        let (reward, goal_achieved, _) = self.env.reward_goal_done();
        StepOutcome { obs: self.observation(), reward, goal_achieved }
    }

    /// |ball − target| now, m (the quantity `goal_achieved` thresholds at 0.1).
    pub fn obj_target_m(&self) -> f64 {
        let (obj, _, target) = self.points();
        dist(obj, target)
    }

    /// (ball body xpos, palm site xpos, target site xpos).
    fn points(&self) -> ([f64; 3], [f64; 3], [f64; 3]) {
        let data = self.env.mj_data();
        let obj = data.xpos()[self.ids.obj_body];
        let sites = data.site_xpos();
        (obj, sites[self.ids.grasp_site], sites[self.ids.target_site])
    }

    /// The current 39-d observation.
    pub fn observation(&self) -> Observation {
        let mut o = [0.0; OBS_DIM];
        self.env.observe_into(&mut o);
        Observation(o)
    }

    /// The full state (DAPG `get_env_state`).
    pub fn env_state(&self) -> EnvState {
        self.env.relocate_env_state()
    }

    /// Restores a state (DAPG `set_env_state`): writes qpos, qvel, the ball's body_pos and the
    /// target's site_pos, then `mj_forward`. Like mj_envs, it does not clear other data.
    pub fn set_env_state(&mut self, state: &EnvState) -> Result<(), SimError> {
        state.validate()?;
        let data = &mut self.env.data;
        data.qpos_mut().copy_from_slice(&state.qpos);
        data.qvel_mut().copy_from_slice(&state.qvel);
        self.env.place_relocate(state.obj_pos, state.target_pos);
        self.env.data.forward();
        Ok(())
    }

    /// Simulation time in seconds since the last reset.
    pub fn time_s(&self) -> f64 {
        self.env.time_s()
    }

    /// Joint positions (36).
    pub fn qpos(&self) -> &[f64] {
        self.env.qpos()
    }

    /// Raw `mj_step` with the current controls (for benchmarks measuring env overhead).
    pub fn raw_mj_step(&mut self) {
        self.env.raw_mj_step();
    }

    /// World positions of all bodies (for viewers), in model body order.
    pub fn body_xpos(&self) -> &[[f64; 3]] {
        self.env.body_xpos()
    }

    /// World orientations (w, x, y, z) of all bodies, in model body order.
    pub fn body_xquat(&self) -> &[[f64; 4]] {
        self.env.body_xquat()
    }

    /// The MuJoCo data (read-only), for code that needs more than the task view.
    pub fn mj_data(&self) -> &MjData<Box<MjModel>> {
        self.env.mj_data()
    }

    /// Puts the env in a pose for viewing, with no dynamics: the ball's body and the target site
    /// placed where a reset to `init_obj_pos` / `target_pos` puts them, `qpos` written, then
    /// forward kinematics (`mj_kinematics`). [`body_poses`](Self::body_poses) then gives what a
    /// viewer draws. Used off the real-time loop (the daemon's viewer thread, reviews of saved
    /// episodes), never between steps of an episode.
    pub fn show_pose(&mut self, init_obj_pos: [f64; 3], target_pos: [f64; 3], qpos: &[f64]) -> Result<(), SimError> {
        if qpos.len() != NQ {
            return Err(SimError::length("qpos", NQ, qpos.len()));
        }
        SimError::check_finite("qpos", qpos)?;
        SimError::check_finite("obj_pos", &init_obj_pos)?;
        SimError::check_finite("target_pos", &target_pos)?;
        self.env.place_relocate(init_obj_pos, target_pos);
        self.env.data.qpos_mut().copy_from_slice(qpos);
        self.env.data.kinematics();
        Ok(())
    }

    /// World pose of every body in model order, `[x, y, z, qw, qx, qy, qz]`, rounded to 1e-5
    /// (10 µm): what the page's 3D view draws.
    pub fn body_poses(&self) -> Vec<[f64; 7]> {
        self.env.body_poses()
    }

    /// The ball body's world position now (`body_xpos` of `Object`), m.
    pub fn obj_pos_m(&self) -> [f64; 3] {
        self.env.body_xpos()[self.ids.obj_body]
    }

    /// The ball body's index in model body order (in [`body_poses`](Self::body_poses)).
    pub fn obj_body_index(&self) -> usize {
        self.ids.obj_body
    }

    /// [`body_poses`](Self::body_poses) with the ball at `obj_pos` (rounded alike): a viewer
    /// draws the hand from the kinematics of its joints and the ball where the simulation (or a
    /// recording) reports it, the position the observation holds. MuJoCo computes that `xpos`
    /// at the start of a step's last 2 ms substep, so the joints' kinematics can put a fast ball
    /// a millimetre or two away.
    pub fn body_poses_with_ball(&self, obj_pos: [f64; 3]) -> Vec<[f64; 7]> {
        let mut bodies = self.body_poses();
        if let Some(b) = bodies.get_mut(self.ids.obj_body) {
            b[..3].copy_from_slice(&obj_pos.map(|v| (v * 1e5).round() / 1e5));
        }
        bodies
    }

    /// Sets joint positions and runs forward kinematics only (no dynamics): for synthesizing
    /// sensor frames from a joint configuration.
    pub fn set_qpos_kinematic(&mut self, qpos: &[f64]) -> Result<(), SimError> {
        self.env.set_qpos_kinematic(qpos)
    }
}
