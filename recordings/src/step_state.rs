//! [`StepState`]: the environment state an episode step stores, whichever task it is — the
//! keys of that task's mj_envs `get_env_state` (relocate: [`EnvState`], with `hand_qpos`,
//! `obj_pos`, `target_pos`, `palm_pos`, `qpos`, `qvel`; door, hammer and pen: their
//! [`TaskState`] keys). Serialised untagged; the key sets differ, so a step's JSON says which
//! task it is, and [`crate::episode::Episode::from_records`] checks it against the meta's task.

use serde::{Deserialize, Serialize};
use sim::{DoorState, EnvState, HammerState, InitState, PenState, SimError, Task, TaskState};

/// One step's simulator state (see the module docs).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum StepState {
    /// relocate-v0 (`init_state_dict` of hand_dapg's relocate demos).
    Relocate(EnvState),
    /// door-v0: `qpos`, `qvel`, `door_body_pos`.
    Door(DoorState),
    /// hammer-v0: `qpos`, `qvel`, `board_pos`, `target_pos`.
    Hammer(HammerState),
    /// pen-v0: `qpos`, `qvel`, `desired_orien`.
    Pen(PenState),
}

impl From<EnvState> for StepState {
    fn from(s: EnvState) -> Self {
        StepState::Relocate(s)
    }
}

impl StepState {
    /// The task this state belongs to.
    pub fn task(&self) -> Task {
        match self {
            StepState::Relocate(_) => Task::Relocate,
            StepState::Door(_) => Task::Door,
            StepState::Hammer(_) => Task::Hammer,
            StepState::Pen(_) => Task::Pen,
        }
    }

    /// Lengths (the task's nq / nv) and finiteness.
    pub fn validate(&self) -> Result<(), SimError> {
        match self {
            StepState::Relocate(s) => s.validate(),
            other => other.as_task_state().validate(),
        }
    }

    /// All joint positions.
    pub fn qpos(&self) -> &[f64] {
        match self {
            StepState::Relocate(s) => &s.qpos,
            StepState::Door(s) => &s.qpos,
            StepState::Hammer(s) => &s.qpos,
            StepState::Pen(s) => &s.qpos,
        }
    }

    /// All joint velocities.
    pub fn qvel(&self) -> &[f64] {
        match self {
            StepState::Relocate(s) => &s.qvel,
            StepState::Door(s) => &s.qvel,
            StepState::Hammer(s) => &s.qvel,
            StepState::Pen(s) => &s.qvel,
        }
    }

    /// The relocate state inside, if this is one.
    pub fn as_relocate(&self) -> Option<&EnvState> {
        match self {
            StepState::Relocate(s) => Some(s),
            _ => None,
        }
    }

    /// The reset that restores this state (mj_envs' reset + `set_env_state`): relocate's
    /// [`EnvState::as_init_state`], the others' state as it is.
    pub fn as_task_state(&self) -> TaskState {
        match self {
            StepState::Relocate(s) => TaskState::Relocate(s.as_init_state()),
            StepState::Door(s) => TaskState::Door(s.clone()),
            StepState::Hammer(s) => TaskState::Hammer(s.clone()),
            StepState::Pen(s) => TaskState::Pen(s.clone()),
        }
    }

    /// The step state of a door, hammer or pen initial state (they hold the same keys); `None`
    /// for relocate, whose step state (palm, hand_qpos) only a simulation gives.
    pub fn from_task_state(s: &TaskState) -> Option<StepState> {
        match s {
            TaskState::Relocate(_) => None,
            TaskState::Door(d) => Some(StepState::Door(d.clone())),
            TaskState::Hammer(h) => Some(StepState::Hammer(h.clone())),
            TaskState::Pen(p) => Some(StepState::Pen(p.clone())),
        }
    }

    /// The relocate initial state this restores, if it is relocate's.
    pub fn relocate_init(&self) -> Option<InitState> {
        self.as_relocate().map(EnvState::as_init_state)
    }
}
