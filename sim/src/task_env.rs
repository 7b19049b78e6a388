//! [`TaskEnv`]: one instance of any of the four tasks, stepping exactly as its mj_envs v0 env,
//! and [`TaskEnvState`], the full state its `get_env_state` returns.
//!
//! Each environment owns a copy of the model, because a reset writes into it (relocate: the
//! ball's `body_pos` and the target's `site_pos`; door: the frame's `body_pos`; hammer: the nail
//! board's `body_pos`; pen: the target's `body_quat`), as mj_envs does. A step clips the action
//! to [-1, 1], sets ctrl = mid + a·rng and runs five `mj_step`s (frame skip 5, 0.01 s).
//!
//! A reset to a [`TaskState`] is mj_envs' `reset` (`mj_resetData`) followed by its
//! `set_env_state` (qpos, qvel, the task's model parameter, `mj_forward`): for a state drawn by
//! [`crate::task::sample_v0`] that is exactly the v0 `reset_model`.

use mujoco_rs::prelude::*;
use serde::{Deserialize, Serialize};

use crate::model::ModelIds;
use crate::rng::Rng;
use crate::state::{EnvState, InitState};
use crate::task::{DoorState, HammerState, PenState, Task, TaskSpec, TaskState, TaskStateError};
use crate::task_model::{TaskIds, TaskModel};
use crate::task_reward::{observe, reward_goal_done};
use crate::{FRAME_SKIP, SimError};

/// What one step returns.
#[derive(Debug, Clone, PartialEq)]
pub struct TaskStep {
    /// Observation after the step (`obs_dim` long).
    pub obs: Vec<f64>,
    /// Reward of the step, with the v0 bonuses.
    pub reward: f64,
    /// The task's goal holds after the step.
    pub goal_achieved: bool,
    /// The episode ends here: pen dropped (z < 0.075); always false for the other tasks.
    pub done: bool,
}

/// The full state of an environment of some task, with the keys of its mj_envs
/// `get_env_state`. Serialised untagged; read it for a task with [`TaskEnvState::from_json`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum TaskEnvState {
    /// relocate-v0: [`EnvState`] (JSON as before).
    Relocate(EnvState),
    /// door-v0: `qpos, qvel, door_body_pos`.
    Door(DoorState),
    /// hammer-v0: `qpos, qvel, board_pos, target_pos` (target_pos always present).
    Hammer(HammerState),
    /// pen-v0: `qpos, qvel, desired_orien`.
    Pen(PenState),
}

impl TaskEnvState {
    /// The task this state belongs to.
    pub fn task(&self) -> Task {
        match self {
            TaskEnvState::Relocate(_) => Task::Relocate,
            TaskEnvState::Door(_) => Task::Door,
            TaskEnvState::Hammer(_) => Task::Hammer,
            TaskEnvState::Pen(_) => Task::Pen,
        }
    }

    /// The reset that puts an environment back in this state.
    pub fn as_init_state(&self) -> TaskState {
        match self {
            TaskEnvState::Relocate(s) => TaskState::Relocate(s.as_init_state()),
            TaskEnvState::Door(s) => TaskState::Door(s.clone()),
            TaskEnvState::Hammer(s) => TaskState::Hammer(s.clone()),
            TaskEnvState::Pen(s) => TaskState::Pen(s.clone()),
        }
    }

    /// Reads a state of `task` from JSON (its `get_env_state` keys) and validates it.
    pub fn from_json(task: Task, value: serde_json::Value) -> Result<Self, TaskStateError> {
        let state = match task {
            Task::Relocate => TaskEnvState::Relocate(serde_json::from_value(value)?),
            Task::Door => TaskEnvState::Door(serde_json::from_value(value)?),
            Task::Hammer => TaskEnvState::Hammer(serde_json::from_value(value)?),
            Task::Pen => TaskEnvState::Pen(serde_json::from_value(value)?),
        };
        state.validate().map_err(|e| TaskStateError::Invalid(Box::new(e)))?;
        Ok(state)
    }

    /// Lengths and finiteness (relocate: [`EnvState::validate`]; the others as their
    /// [`TaskState`]).
    pub fn validate(&self) -> Result<(), SimError> {
        match self {
            TaskEnvState::Relocate(s) => s.validate(),
            other => other.as_init_state().validate(),
        }
    }
}

/// One environment of one task.
#[derive(Debug)]
pub struct TaskEnv {
    task: Task,
    pub(crate) data: MjData<Box<MjModel>>,
    ids: TaskIds,
    act_mid: Vec<f64>,
    act_rng: Vec<f64>,
}

impl TaskEnv {
    /// A new environment with its own copy of the model, at the model's default state.
    pub fn new(model: &TaskModel) -> Self {
        let own: Box<MjModel> = Box::new((*model.model).clone());
        let mut data = MjData::new(own);
        data.forward();
        TaskEnv {
            task: model.task,
            data,
            ids: model.ids,
            act_mid: model.act_mid.clone(),
            act_rng: model.act_rng.clone(),
        }
    }

    /// The task.
    pub fn task(&self) -> Task {
        self.task
    }

    /// The task's numbers and names.
    pub fn spec(&self) -> &'static TaskSpec {
        self.task.spec()
    }

    /// The ids the task's observation and reward read.
    pub fn ids(&self) -> TaskIds {
        self.ids
    }

    fn check_task(&self, got: Task) -> Result<(), SimError> {
        if got == self.task { Ok(()) } else { Err(SimError::WrongTask { env: self.task.name(), state: got.name() }) }
    }

    /// Resets to `init` (`mj_resetData`, the state written, `mj_forward`) and returns the
    /// observation.
    pub fn reset(&mut self, init: &TaskState) -> Result<Vec<f64>, SimError> {
        let mut obs = vec![0.0; self.spec().obs_dim];
        self.reset_into(init, &mut obs)?;
        Ok(obs)
    }

    /// [`reset`](Self::reset) writing the observation into `obs` (`obs_dim` long).
    pub fn reset_into(&mut self, init: &TaskState, obs: &mut [f64]) -> Result<(), SimError> {
        self.check_task(init.task())?;
        self.check_obs_len(obs)?;
        match init {
            TaskState::Relocate(s) => self.reset_relocate(s)?,
            other => {
                other.validate()?;
                self.data.reset();
                self.write_state(other);
                self.data.forward();
            }
        }
        self.observe_into(obs);
        Ok(())
    }

    fn check_obs_len(&self, obs: &[f64]) -> Result<(), SimError> {
        let n = self.spec().obs_dim;
        if obs.len() == n { Ok(()) } else { Err(SimError::length("observation buffer", n, obs.len())) }
    }

    /// Writes qpos, qvel and the task's model parameter of a non-relocate state (no forward).
    fn write_state(&mut self, state: &TaskState) {
        let (qpos, qvel) = match state {
            TaskState::Relocate(_) => return,
            TaskState::Door(s) => (&s.qpos, &s.qvel),
            TaskState::Hammer(s) => (&s.qpos, &s.qvel),
            TaskState::Pen(s) => (&s.qpos, &s.qvel),
        };
        self.data.qpos_mut().copy_from_slice(qpos);
        self.data.qvel_mut().copy_from_slice(qvel);
        let ids = self.ids;
        // SAFETY: only values change; no size, address or count of the model does.
        let model = unsafe { self.data.model_mut() };
        match (state, ids) {
            (TaskState::Door(s), TaskIds::Door { frame_body, .. }) => {
                model.body_pos_mut()[frame_body] = s.door_body_pos
            }
            (TaskState::Hammer(s), TaskIds::Hammer { board_body, .. }) => {
                model.body_pos_mut()[board_body] = s.board_pos
            }
            (TaskState::Pen(s), TaskIds::Pen { target_body, .. }) => {
                model.body_quat_mut()[target_body] = s.desired_orien
            }
            _ => {}
        }
    }

    /// relocate's reset (allocation-free: the capture loop resets in its tick).
    pub(crate) fn reset_relocate(&mut self, init: &InitState) -> Result<(), SimError> {
        self.check_task(Task::Relocate)?;
        init.validate()?;
        self.data.reset();
        self.place_relocate(init.obj_pos, init.target_pos);
        if let Some(q) = &init.qpos {
            self.data.qpos_mut().copy_from_slice(q);
        }
        if let Some(v) = &init.qvel {
            self.data.qvel_mut().copy_from_slice(v);
        }
        self.data.forward();
        Ok(())
    }

    /// Writes the ball's body position and the target's site position into the model.
    pub(crate) fn place_relocate(&mut self, obj_pos: [f64; 3], target_pos: [f64; 3]) {
        if let TaskIds::Relocate { obj_body, target_site, .. } = self.ids {
            // SAFETY: only values change; no size, address or count of the model does.
            let model = unsafe { self.data.model_mut() };
            model.body_pos_mut()[obj_body] = obj_pos;
            model.site_pos_mut()[target_site] = target_pos;
        }
    }

    /// One step: checks the action (length `act_dim`, finite), steps, and returns observation,
    /// reward, goal and done.
    pub fn step(&mut self, action: &[f64]) -> Result<TaskStep, SimError> {
        let n = self.spec().act_dim;
        if action.len() != n {
            return Err(SimError::length("action", n, action.len()));
        }
        SimError::check_finite("action", action)?;
        self.step_unchecked(action);
        let mut obs = vec![0.0; self.spec().obs_dim];
        self.observe_into(&mut obs);
        let (reward, goal_achieved, done) = self.reward_goal_done();
        Ok(TaskStep { obs, reward, goal_achieved, done })
    }

    /// [`step`](Self::step) for an action already known to be `act_dim` finite values (hot
    /// loops; allocates nothing): clip, ctrl = mid + a·rng, five `mj_step`s. Read the outcome
    /// with [`observe_into`](Self::observe_into) and [`reward_goal_done`](Self::reward_goal_done).
    pub fn step_unchecked(&mut self, action: &[f64]) {
        self.set_action(action);
        for _ in 0..FRAME_SKIP {
            self.data.step();
        }
    }

    /// Writes the controls for `action` (clipped to [-1, 1], ctrl = mid + a·rng) without
    /// stepping.
    pub fn set_action(&mut self, action: &[f64]) {
        let ctrl = self.data.ctrl_mut();
        for (i, (c, a)) in ctrl.iter_mut().zip(action).enumerate() {
            *c = self.act_mid[i] + a.clamp(-1.0, 1.0) * self.act_rng[i];
        }
    }

    /// The current observation into `obs` (`obs_dim` long; allocates nothing).
    ///
    /// # Panics
    /// If `obs` is shorter than the task's `obs_dim`.
    pub fn observe_into(&self, obs: &mut [f64]) {
        observe(&self.ids, &self.data, obs);
    }

    /// The current observation.
    pub fn observation(&self) -> Vec<f64> {
        let mut obs = vec![0.0; self.spec().obs_dim];
        self.observe_into(&mut obs);
        obs
    }

    /// (reward, goal_achieved, done) of the step that led to the current state.
    pub fn reward_goal_done(&self) -> (f64, bool, bool) {
        reward_goal_done(&self.ids, &self.data)
    }

    /// The full state (mj_envs `get_env_state`).
    pub fn env_state(&self) -> TaskEnvState {
        let qpos = self.data.qpos().to_vec();
        let qvel = self.data.qvel().to_vec();
        let model = self.data.model();
        match self.ids {
            TaskIds::Relocate { .. } => TaskEnvState::Relocate(self.relocate_env_state()),
            TaskIds::Door { frame_body, .. } => {
                TaskEnvState::Door(DoorState { qpos, qvel, door_body_pos: model.body_pos()[frame_body] })
            }
            TaskIds::Hammer { board_body, target_site, .. } => TaskEnvState::Hammer(HammerState {
                qpos,
                qvel,
                board_pos: model.body_pos()[board_body],
                target_pos: Some(self.data.site_xpos()[target_site]),
            }),
            TaskIds::Pen { target_body, .. } => {
                TaskEnvState::Pen(PenState { qpos, qvel, desired_orien: model.body_quat()[target_body] })
            }
        }
    }

    /// relocate's [`EnvState`] (meaningless for another task: the façade calls it).
    pub(crate) fn relocate_env_state(&self) -> EnvState {
        let ids = self.relocate_ids();
        let sites = self.data.site_xpos();
        let qpos = self.data.qpos().to_vec();
        EnvState {
            hand_qpos: qpos[..30.min(qpos.len())].to_vec(),
            obj_pos: self.data.xpos()[ids.obj_body],
            target_pos: sites[ids.target_site],
            palm_pos: sites[ids.grasp_site],
            qpos,
            qvel: self.data.qvel().to_vec(),
        }
    }

    /// relocate's ids (zeros for another task).
    pub(crate) fn relocate_ids(&self) -> ModelIds {
        match self.ids {
            TaskIds::Relocate { obj_body, grasp_site, target_site } => ModelIds { obj_body, grasp_site, target_site },
            _ => ModelIds { obj_body: 0, grasp_site: 0, target_site: 0 },
        }
    }

    /// Restores a state (mj_envs `set_env_state`): writes qpos, qvel and the task's model
    /// parameter (relocate: the ball's body_pos and the target's site_pos; hammer's
    /// `target_pos` is an output and ignored), then `mj_forward`. Like mj_envs, it clears no
    /// other data.
    pub fn set_env_state(&mut self, state: &TaskEnvState) -> Result<(), SimError> {
        self.check_task(state.task())?;
        state.validate()?;
        match state {
            TaskEnvState::Relocate(s) => {
                self.data.qpos_mut().copy_from_slice(&s.qpos);
                self.data.qvel_mut().copy_from_slice(&s.qvel);
                self.place_relocate(s.obj_pos, s.target_pos);
            }
            other => self.write_state(&other.as_init_state()),
        }
        self.data.forward();
        Ok(())
    }

    /// Resets to `state` and returns it completed from the simulation: a hammer state gets
    /// its `target_pos` (the nail head's site, as `get_env_state` reports it); the others come
    /// back unchanged.
    pub fn complete_state(&mut self, state: &TaskState) -> Result<TaskState, SimError> {
        self.reset(state)?;
        Ok(match (state, self.env_state()) {
            (TaskState::Hammer(h), TaskEnvState::Hammer(now)) => {
                TaskState::Hammer(HammerState { target_pos: now.target_pos, ..h.clone() })
            }
            _ => state.clone(),
        })
    }

    /// Simulation time in seconds since the last reset.
    pub fn time_s(&self) -> f64 {
        self.data.time()
    }

    /// Joint positions (nq).
    pub fn qpos(&self) -> &[f64] {
        self.data.qpos()
    }

    /// Joint velocities (nv).
    pub fn qvel(&self) -> &[f64] {
        self.data.qvel()
    }

    /// Raw `mj_step` with the current controls (for benchmarks measuring env overhead).
    pub fn raw_mj_step(&mut self) {
        self.data.step();
    }

    /// The MuJoCo data (read-only), for code that needs more than the task view.
    pub fn mj_data(&self) -> &MjData<Box<MjModel>> {
        &self.data
    }

    /// World positions of all bodies, in model body order.
    pub fn body_xpos(&self) -> &[[f64; 3]] {
        self.data.xpos()
    }

    /// World orientations (w, x, y, z) of all bodies, in model body order.
    pub fn body_xquat(&self) -> &[[f64; 4]] {
        self.data.xquat()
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

    /// Sets joint positions and runs `mj_forward` (no time step): for synthesizing sensor frames
    /// from a joint configuration.
    pub fn set_qpos_kinematic(&mut self, qpos: &[f64]) -> Result<(), SimError> {
        self.check_qpos(qpos)?;
        self.data.qpos_mut().copy_from_slice(qpos);
        self.data.forward();
        Ok(())
    }

    /// Puts the env in a pose for viewing, with no dynamics: the task's model parameter placed
    /// as a reset to `state` places it (ball and target, door frame, nail board, pen target),
    /// `qpos` written, then forward kinematics (`mj_kinematics`); [`body_poses`](Self::body_poses)
    /// then gives what a viewer draws. Off the real-time loop only, never between steps.
    pub fn show_pose(&mut self, state: &TaskState, qpos: &[f64]) -> Result<(), SimError> {
        self.check_task(state.task())?;
        self.check_qpos(qpos)?;
        state.validate()?;
        match state {
            TaskState::Relocate(s) => self.place_relocate(s.obj_pos, s.target_pos),
            other => self.write_state(other),
        }
        self.data.qpos_mut().copy_from_slice(qpos);
        self.data.kinematics();
        Ok(())
    }

    fn check_qpos(&self, qpos: &[f64]) -> Result<(), SimError> {
        let nq = self.spec().nq;
        if qpos.len() != nq {
            return Err(SimError::length("qpos", nq, qpos.len()));
        }
        SimError::check_finite("qpos", qpos)
    }
}

/// `n` v0 reset states of `task` from seed `seed` ([`crate::task::sample_v0_n`]), each completed
/// by an environment ([`TaskEnv::complete_state`]: hammer's `target_pos` filled).
pub fn sample_v0_complete(model: &TaskModel, n: usize, seed: u64) -> Result<Vec<TaskState>, SimError> {
    let mut env = TaskEnv::new(model);
    let mut rng = Rng::seed_from(seed);
    (0..n).map(|_| env.complete_state(&crate::task::sample_v0(model.task, &mut rng))).collect()
}
