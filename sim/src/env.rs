//! [`RelocateEnv`]: one instance of the relocate task, stepping exactly as mj_envs relocate-v0.
//!
//! Each environment owns a copy of the model, because a reset writes the ball's `body_pos` and
//! the target's `site_pos` into the model (as mj_envs does); the copy is made once, when the
//! environment is created, so parallel rollouts each hold one `MjModel` + `MjData` pair.

use mujoco_rs::prelude::*;
use retarget::linalg::dist;

use crate::model::{AdroitModel, ModelIds};
use crate::state::{EnvState, InitState};
use crate::{ACT_DIM, FRAME_SKIP, NQ, OBS_DIM, SimError};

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

/// One relocate environment.
#[derive(Debug)]
pub struct RelocateEnv {
    data: MjData<Box<MjModel>>,
    ids: ModelIds,
    act_mid: [f64; ACT_DIM],
    act_rng: [f64; ACT_DIM],
}

impl RelocateEnv {
    /// A new environment with its own copy of the model, at the model's default state.
    pub fn new(model: &AdroitModel) -> Self {
        let own: Box<MjModel> = Box::new((*model.model).clone());
        let mut data = MjData::new(own);
        data.forward();
        RelocateEnv { data, ids: model.ids, act_mid: model.act_mid, act_rng: model.act_rng }
    }

    /// Resets: clears all simulation data (`mj_resetData`), places ball and target, applies the
    /// optional qpos/qvel, runs `mj_forward`, and returns the observation.
    pub fn reset(&mut self, init: &InitState) -> Result<Observation, SimError> {
        init.validate()?;
        self.data.reset();
        self.place(init.obj_pos, init.target_pos);
        if let Some(q) = &init.qpos {
            self.data.qpos_mut().copy_from_slice(q);
        }
        if let Some(v) = &init.qvel {
            self.data.qvel_mut().copy_from_slice(v);
        }
        self.data.forward();
        Ok(self.observation())
    }

    /// Writes the ball's body position and the target's site position into the model.
    fn place(&mut self, obj_pos: [f64; 3], target_pos: [f64; 3]) {
        // SAFETY: only values change; no size, address or count of the model does.
        let model = unsafe { self.data.model_mut() };
        model.body_pos_mut()[self.ids.obj_body] = obj_pos;
        model.site_pos_mut()[self.ids.target_site] = target_pos;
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
        self.set_action(action);
        for _ in 0..FRAME_SKIP {
            self.data.step();
        }
    }

    /// Writes the controls for `action` (clipped, ctrl = mid + a·rng) without stepping.
    pub fn set_action(&mut self, action: &Action) {
        let ctrl = self.data.ctrl_mut();
        for (i, c) in ctrl.iter_mut().enumerate().take(ACT_DIM) {
            let a = action.0[i].clamp(-1.0, 1.0);
            *c = self.act_mid[i] + a * self.act_rng[i];
        }
    }

    /// Observation, reward and goal for the current simulation state.
    pub fn outcome(&self) -> StepOutcome {
        let (obj, palm, target) = self.points();
        let palm_obj = dist(palm, obj);
        let obj_target = dist(obj, target);
        let mut reward = -0.1 * palm_obj;
        if obj[2] > 0.04 {
            reward += 1.0;
            reward -= 0.5 * dist(palm, target);
            reward -= 0.5 * obj_target;
        }
        if obj_target < 0.1 {
            reward += 10.0;
        }
        if obj_target < 0.05 {
            reward += 20.0;
        }
        StepOutcome { obs: self.observation(), reward, goal_achieved: obj_target < 0.1 }
    }

    /// |ball − target| now, m (the quantity `goal_achieved` thresholds at 0.1).
    pub fn obj_target_m(&self) -> f64 {
        let (obj, _, target) = self.points();
        dist(obj, target)
    }

    /// (ball body xpos, palm site xpos, target site xpos).
    fn points(&self) -> ([f64; 3], [f64; 3], [f64; 3]) {
        let obj = self.data.xpos()[self.ids.obj_body];
        let sites = self.data.site_xpos();
        (obj, sites[self.ids.grasp_site], sites[self.ids.target_site])
    }

    /// The current 39-d observation.
    pub fn observation(&self) -> Observation {
        let (obj, palm, target) = self.points();
        let mut o = [0.0; OBS_DIM];
        o[..ACT_DIM].copy_from_slice(&self.data.qpos()[..ACT_DIM]);
        for k in 0..3 {
            o[30 + k] = palm[k] - obj[k];
            o[33 + k] = palm[k] - target[k];
            o[36 + k] = obj[k] - target[k];
        }
        Observation(o)
    }

    /// The full state (DAPG `get_env_state`).
    pub fn env_state(&self) -> EnvState {
        let (obj, palm, target) = self.points();
        let qpos = self.data.qpos().to_vec();
        EnvState {
            hand_qpos: qpos[..ACT_DIM].to_vec(),
            obj_pos: obj,
            target_pos: target,
            palm_pos: palm,
            qpos,
            qvel: self.data.qvel().to_vec(),
        }
    }

    /// Restores a state (DAPG `set_env_state`): writes qpos, qvel, the ball's body_pos and the
    /// target's site_pos, then `mj_forward`. Like mj_envs, it does not clear other data.
    pub fn set_env_state(&mut self, state: &EnvState) -> Result<(), SimError> {
        state.validate()?;
        self.data.qpos_mut().copy_from_slice(&state.qpos);
        self.data.qvel_mut().copy_from_slice(&state.qvel);
        self.place(state.obj_pos, state.target_pos);
        self.data.forward();
        Ok(())
    }

    /// Simulation time in seconds since the last reset.
    pub fn time_s(&self) -> f64 {
        self.data.time()
    }

    /// Joint positions (36).
    pub fn qpos(&self) -> &[f64] {
        self.data.qpos()
    }

    /// Raw `mj_step` with the current controls (for benchmarks measuring env overhead).
    pub fn raw_mj_step(&mut self) {
        self.data.step();
    }

    /// World positions of all bodies (for viewers), in model body order.
    pub fn body_xpos(&self) -> &[[f64; 3]] {
        self.data.xpos()
    }

    /// World orientations (w, x, y, z) of all bodies, in model body order.
    pub fn body_xquat(&self) -> &[[f64; 4]] {
        self.data.xquat()
    }

    /// The MuJoCo data (read-only), for code that needs more than the task view.
    pub fn mj_data(&self) -> &MjData<Box<MjModel>> {
        &self.data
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
        self.place(init_obj_pos, target_pos);
        self.data.qpos_mut().copy_from_slice(qpos);
        self.data.kinematics();
        Ok(())
    }

    /// World pose of every body in model order, `[x, y, z, qw, qx, qy, qz]`, rounded to 1e-5
    /// (10 µm): what the page's 3D view draws.
    pub fn body_poses(&self) -> Vec<[f64; 7]> {
        self.data
            .xpos()
            .iter()
            .zip(self.data.xquat())
            .map(|(x, q)| [x[0], x[1], x[2], q[0], q[1], q[2], q[3]].map(|v| (v * 1e5).round() / 1e5))
            .collect()
    }

    /// The ball body's world position now (`body_xpos` of `Object`), m.
    pub fn obj_pos_m(&self) -> [f64; 3] {
        self.data.xpos()[self.ids.obj_body]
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
        if qpos.len() != NQ {
            return Err(SimError::length("qpos", NQ, qpos.len()));
        }
        SimError::check_finite("qpos", qpos)?;
        self.data.qpos_mut().copy_from_slice(qpos);
        self.data.forward();
        Ok(())
    }
}
