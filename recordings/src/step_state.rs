//! [`StepState`]: the environment state an episode step stores, whichever task it is —
//! `sim::TaskEnvState`, the keys of that task's mj_envs `get_env_state` (relocate: `EnvState`,
//! with `hand_qpos`, `obj_pos`, `target_pos`, `palm_pos`, `qpos`, `qvel`; door, hammer and
//! pen: their `TaskState` keys). Serialised untagged; the key sets differ, so a step's JSON
//! says which task it is, and [`crate::episode::Episode::from_records`] checks it against the
//! meta's task. [`StepStateExt`] adds what readers of episodes ask of it.

use sim::{EnvState, InitState, TaskEnvState, TaskState};

/// One step's simulator state (see the module docs).
pub type StepState = TaskEnvState;

/// What episode readers ask of a [`StepState`].
pub trait StepStateExt {
    /// All joint positions.
    fn qpos(&self) -> &[f64];
    /// All joint velocities.
    fn qvel(&self) -> &[f64];
    /// The relocate state inside, if this is one.
    fn as_relocate(&self) -> Option<&EnvState>;
    /// The relocate initial state this restores, if it is relocate's.
    fn relocate_init(&self) -> Option<InitState> {
        self.as_relocate().map(EnvState::as_init_state)
    }
}

impl StepStateExt for TaskEnvState {
    fn qpos(&self) -> &[f64] {
        match self {
            TaskEnvState::Relocate(s) => &s.qpos,
            TaskEnvState::Door(s) => &s.qpos,
            TaskEnvState::Hammer(s) => &s.qpos,
            TaskEnvState::Pen(s) => &s.qpos,
        }
    }

    fn qvel(&self) -> &[f64] {
        match self {
            TaskEnvState::Relocate(s) => &s.qvel,
            TaskEnvState::Door(s) => &s.qvel,
            TaskEnvState::Hammer(s) => &s.qvel,
            TaskEnvState::Pen(s) => &s.qvel,
        }
    }

    fn as_relocate(&self) -> Option<&EnvState> {
        match self {
            TaskEnvState::Relocate(s) => Some(s),
            _ => None,
        }
    }
}

/// The step state of a door, hammer or pen initial state (they hold the same keys); `None`
/// for relocate, whose step state (palm, hand_qpos) only a simulation gives.
pub fn step_state_of(s: &TaskState) -> Option<StepState> {
    match s {
        TaskState::Relocate(_) => None,
        TaskState::Door(d) => Some(TaskEnvState::Door(d.clone())),
        TaskState::Hammer(h) => Some(TaskEnvState::Hammer(h.clone())),
        TaskState::Pen(p) => Some(TaskEnvState::Pen(p.clone())),
    }
}
