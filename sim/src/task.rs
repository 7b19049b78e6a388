//! [`Task`]: the four Adroit tasks of hand_dapg (mj_envs v0) as data — which model file, the
//! dimensions, the horizon, the success rule and which arm joints the model has — and
//! [`TaskState`], one task's initial state with the keys of its mj_envs `get_env_state`.
//!
//! | task | model | nq | act | obs | horizon | goal steps for success | arm joints |
//! |---|---|---|---|---|---|---|---|
//! | relocate | `adroit_relocate.xml` | 36 | 30 | 39 | 200 | > 25 | ARTx ARTy ARTz ARRx ARRy ARRz |
//! | door | `adroit_door.xml` | 30 | 28 | 39 | 200 | > 25 | ARTz ARRx ARRy ARRz |
//! | hammer | `adroit_hammer.xml` | 33 | 26 | 46 | 200 | > 25 | ARRx ARRy |
//! | pen | `adroit_pen.xml` | 30 | 24 | 45 | 100 | > 20 | none (the wrist is fixed) |
//!
//! In every model the actuated joints come first in qpos, arm then the 24 hand joints, in
//! actuator order; the task's object joints follow.

use serde::{Deserialize, Serialize};

use crate::SimError;
use crate::rng::Rng;
use crate::state::InitState;

/// One of hand_dapg's four Adroit tasks.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum Task {
    /// Pick the ball up and carry it to the target (`relocate-v0`).
    #[default]
    Relocate,
    /// Undo the latch and swing the door open (`door-v0`).
    Door,
    /// Pick the hammer up and drive the nail into the board (`hammer-v0`).
    Hammer,
    /// Turn the pen in the hand to the target's orientation (`pen-v0`).
    Pen,
}

/// What a [`Task`] is, as numbers and names.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct TaskSpec {
    /// The task.
    pub task: Task,
    /// Its lower-case name (`door`), as on the command line and in files.
    pub name: &'static str,
    /// mj_envs' gym id (`door-v0`).
    pub env_id: &'static str,
    /// The Gymnasium-Robotics / Minari env id of the same task (`AdroitHandDoor-v1`).
    pub v1_env_id: &'static str,
    /// The model file, relative to the Adroit model root.
    pub model_file: &'static str,
    /// Generalised coordinates (qpos length).
    pub nq: usize,
    /// Degrees of freedom (qvel length).
    pub nv: usize,
    /// Actuators = action dimension (arm + 24 hand).
    pub act_dim: usize,
    /// Observation dimension.
    pub obs_dim: usize,
    /// Environment steps per episode (mj_envs' `max_episode_steps`).
    pub horizon: usize,
    /// An episode succeeds when the goal holds on more than this many of its steps
    /// (hand_dapg's `evaluate_success`).
    pub success_min_goal_steps: usize,
    /// The arm joints this model has, in qpos (and actuator) order; the 24 hand joints follow.
    pub arm_joints: &'static [&'static str],
    /// How the bundled DAPG expert is named in logs and JSON.
    pub expert_label: &'static str,
}

impl TaskSpec {
    /// Hand and arm joints driven by actuators: `arm_joints.len() + 24` (= `act_dim`).
    pub fn actuated_joints(&self) -> usize {
        self.act_dim
    }
}

const SPECS: [TaskSpec; 4] = [
    TaskSpec {
        task: Task::Relocate,
        name: "relocate",
        env_id: "relocate-v0",
        v1_env_id: "AdroitHandRelocate-v1",
        model_file: "adroit_relocate.xml",
        nq: 36,
        nv: 36,
        act_dim: 30,
        obs_dim: 39,
        horizon: 200,
        success_min_goal_steps: 25,
        arm_joints: &["ARTx", "ARTy", "ARTz", "ARRx", "ARRy", "ARRz"],
        expert_label: "bundled:dapg-relocate-v0",
    },
    TaskSpec {
        task: Task::Door,
        name: "door",
        env_id: "door-v0",
        v1_env_id: "AdroitHandDoor-v1",
        model_file: "adroit_door.xml",
        nq: 30,
        nv: 30,
        act_dim: 28,
        obs_dim: 39,
        horizon: 200,
        success_min_goal_steps: 25,
        arm_joints: &["ARTz", "ARRx", "ARRy", "ARRz"],
        expert_label: "bundled:dapg-door-v0",
    },
    TaskSpec {
        task: Task::Hammer,
        name: "hammer",
        env_id: "hammer-v0",
        v1_env_id: "AdroitHandHammer-v1",
        model_file: "adroit_hammer.xml",
        nq: 33,
        nv: 33,
        act_dim: 26,
        obs_dim: 46,
        horizon: 200,
        success_min_goal_steps: 25,
        arm_joints: &["ARRx", "ARRy"],
        expert_label: "bundled:dapg-hammer-v0",
    },
    TaskSpec {
        task: Task::Pen,
        name: "pen",
        env_id: "pen-v0",
        v1_env_id: "AdroitHandPen-v1",
        model_file: "adroit_pen.xml",
        nq: 30,
        nv: 30,
        act_dim: 24,
        obs_dim: 45,
        horizon: 100,
        success_min_goal_steps: 20,
        arm_joints: &[],
        expert_label: "bundled:dapg-pen-v0",
    },
];

/// The largest action dimension of any task (relocate's).
pub const MAX_ACT_DIM: usize = 30;
/// The largest observation dimension of any task (hammer's).
pub const MAX_OBS_DIM: usize = 46;
/// The largest qpos length of any task (relocate's).
pub const MAX_NQ: usize = 36;

impl Task {
    /// All four, in a stable order (relocate first).
    pub const ALL: [Task; 4] = [Task::Relocate, Task::Door, Task::Hammer, Task::Pen];

    /// The task's numbers and names.
    pub fn spec(self) -> &'static TaskSpec {
        &SPECS[self as usize]
    }

    /// Lower-case name (`door`).
    pub fn name(self) -> &'static str {
        self.spec().name
    }
}

impl std::fmt::Display for Task {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// A task name that is not one of the four.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("unknown task `{name}`: use relocate, door, hammer or pen")]
pub struct UnknownTask {
    /// The name given.
    pub name: String,
}

impl std::str::FromStr for Task {
    type Err = UnknownTask;
    fn from_str(s: &str) -> Result<Self, UnknownTask> {
        Task::ALL.into_iter().find(|t| t.name() == s).ok_or_else(|| UnknownTask { name: s.into() })
    }
}

/// door-v0's reset box for the door frame's `body_pos`: x, y, z ranges, m (`reset_model`).
pub const DOOR_BODY_POS_RANGE_M: [(f64, f64); 3] = [(-0.3, -0.2), (0.25, 0.35), (0.252, 0.35)];
/// hammer-v0's reset range for the nail board's `body_pos` z, m (x and y stay the model's).
pub const HAMMER_BOARD_Z_RANGE_M: (f64, f64) = (0.1, 0.25);
/// pen-v0's reset range for the target's euler x and y, rad (z is 0).
pub const PEN_TARGET_EULER_RANGE_RAD: (f64, f64) = (-1.0, 1.0);

/// A door-v0 state (`get_env_state`): every joint, and where the door frame stands.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DoorState {
    /// All 30 joint positions (4 arm, 24 hand, door hinge, latch).
    pub qpos: Vec<f64>,
    /// All 30 joint velocities.
    pub qvel: Vec<f64>,
    /// The door frame body's `body_pos` (model), m.
    pub door_body_pos: [f64; 3],
}

/// A hammer-v0 state (`get_env_state`): every joint, the nail board's place, and the nail's
/// target site (an output: `set_env_state` ignores it, as mj_envs does).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct HammerState {
    /// All 33 joint positions (2 arm, 24 hand, nail, the hammer's 6).
    pub qpos: Vec<f64>,
    /// All 33 joint velocities.
    pub qvel: Vec<f64>,
    /// The nail board body's `body_pos` (model), m.
    pub board_pos: [f64; 3],
    /// Site `S_target` (the nail head) in world coordinates, m, when read from a simulation.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub target_pos: Option<[f64; 3]>,
}

/// A pen-v0 state (`get_env_state`): every joint and the target's orientation.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PenState {
    /// All 30 joint positions (24 hand, the pen's 6).
    pub qpos: Vec<f64>,
    /// All 30 joint velocities.
    pub qvel: Vec<f64>,
    /// The target body's `body_quat` (w, x, y, z).
    pub desired_orien: [f64; 4],
}

/// Where an episode of some task starts, with its mj_envs `get_env_state` keys; relocate's is
/// [`InitState`] (ball and target, optional qpos/qvel) as before. Serialised untagged: a file
/// of states is read for a task ([`TaskState::from_json`]), so the keys never have to say which.
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(untagged)]
pub enum TaskState {
    /// relocate-v0.
    Relocate(InitState),
    /// door-v0.
    Door(DoorState),
    /// hammer-v0.
    Hammer(HammerState),
    /// pen-v0.
    Pen(PenState),
}

impl TaskState {
    /// The task this state belongs to.
    pub fn task(&self) -> Task {
        match self {
            TaskState::Relocate(_) => Task::Relocate,
            TaskState::Door(_) => Task::Door,
            TaskState::Hammer(_) => Task::Hammer,
            TaskState::Pen(_) => Task::Pen,
        }
    }

    /// Reads one state of `task` from JSON (its `get_env_state` keys; unknown keys refused) and
    /// validates it.
    pub fn from_json(task: Task, value: serde_json::Value) -> Result<Self, TaskStateError> {
        let state = match task {
            Task::Relocate => TaskState::Relocate(serde_json::from_value(value)?),
            Task::Door => TaskState::Door(serde_json::from_value(value)?),
            Task::Hammer => TaskState::Hammer(serde_json::from_value(value)?),
            Task::Pen => TaskState::Pen(serde_json::from_value(value)?),
        };
        state.validate().map_err(|e| TaskStateError::Invalid(Box::new(e)))?;
        Ok(state)
    }

    /// Lengths (the task's nq / nv) and finiteness; relocate's [`InitState::validate`].
    pub fn validate(&self) -> Result<(), SimError> {
        let spec = self.task().spec();
        let check = |name: &str, v: &[f64], n: usize| -> Result<(), SimError> {
            if v.len() != n {
                return Err(SimError::length(name, n, v.len()));
            }
            SimError::check_finite(name, v)
        };
        match self {
            TaskState::Relocate(s) => s.validate(),
            TaskState::Door(s) => {
                check("qpos", &s.qpos, spec.nq)?;
                check("qvel", &s.qvel, spec.nv)?;
                SimError::check_finite("door_body_pos", &s.door_body_pos)
            }
            TaskState::Hammer(s) => {
                check("qpos", &s.qpos, spec.nq)?;
                check("qvel", &s.qvel, spec.nv)?;
                SimError::check_finite("board_pos", &s.board_pos)?;
                if let Some(t) = &s.target_pos {
                    SimError::check_finite("target_pos", t)?;
                }
                Ok(())
            }
            TaskState::Pen(s) => {
                check("qpos", &s.qpos, spec.nq)?;
                check("qvel", &s.qvel, spec.nv)?;
                SimError::check_finite("desired_orien", &s.desired_orien)?;
                let norm = s.desired_orien.iter().map(|v| v * v).sum::<f64>().sqrt();
                if (norm - 1.0).abs() > 1e-6 {
                    return Err(SimError::OutOfRange {
                        field: "desired_orien".into(),
                        value: norm,
                        lo: 1.0 - 1e-6,
                        hi: 1.0 + 1e-6,
                        reason: "the target orientation is a unit quaternion (w, x, y, z)",
                    });
                }
                Ok(())
            }
        }
    }

    /// The relocate state inside, if this is one.
    pub fn as_relocate(&self) -> Option<&InitState> {
        match self {
            TaskState::Relocate(s) => Some(s),
            _ => None,
        }
    }
}

/// Why a JSON state of a task could not be used.
#[derive(Debug, thiserror::Error)]
pub enum TaskStateError {
    /// Not the task's keys or shapes (serde's message names the key).
    #[error("{0}")]
    Json(#[from] serde_json::Error),
    /// The keys are right, a value is not.
    #[error("{0}")]
    Invalid(Box<SimError>),
}

/// mj_envs' `euler2quat` (utils/quatmath.py): (w, x, y, z) of the rotation with euler angles
/// `(x, y, z)` in its convention.
pub fn euler2quat(euler: [f64; 3]) -> [f64; 4] {
    let (ai, aj, ak) = (euler[2] / 2.0, -euler[1] / 2.0, euler[0] / 2.0);
    let (si, sj, sk) = (ai.sin(), aj.sin(), ak.sin());
    let (ci, cj, ck) = (ai.cos(), aj.cos(), ak.cos());
    let (cc, cs) = (ci * ck, ci * sk);
    let (sc, ss) = (si * ck, si * sk);
    [cj * cc + sj * ss, cj * cs - sj * sc, -(cj * ss + sj * cc), cj * sc - sj * cs]
}

/// mj_envs' `quat2euler` (utils/quatmath.py: `mat2euler(quat2mat(q))`): euler angles of the
/// rotation `(w, x, y, z)` in the convention of [`euler2quat`]; hammer-v0's observation holds the
/// hammer's.
pub fn quat2euler(quat: [f64; 4]) -> [f64; 3] {
    let [w, x, y, z] = quat;
    let nq = w * w + x * x + y * y + z * z;
    let m = if nq > f64::EPSILON {
        let s = 2.0 / nq;
        let (xs, ys, zs) = (x * s, y * s, z * s);
        let (wx, wy, wz) = (w * xs, w * ys, w * zs);
        let (xx, xy, xz) = (x * xs, x * ys, x * zs);
        let (yy, yz, zz) = (y * ys, y * zs, z * zs);
        [[1.0 - (yy + zz), xy - wz, xz + wy], [xy + wz, 1.0 - (xx + zz), yz - wx], [xz - wy, yz + wx, 1.0 - (xx + yy)]]
    } else {
        [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]
    };
    let cy = (m[2][2] * m[2][2] + m[1][2] * m[1][2]).sqrt();
    if cy > 4.0 * f64::EPSILON {
        [-(m[1][2].atan2(m[2][2])), -((-m[0][2]).atan2(cy)), -(m[0][1].atan2(m[0][0]))]
    } else {
        [0.0, -((-m[0][2]).atan2(cy)), -((-m[1][0]).atan2(m[1][1]))]
    }
}

/// The v0 reset distribution of door, hammer or pen, drawn with [`Rng::uniform`] in mj_envs'
/// order (door: x, y, z; hammer: z; pen: euler x, y). Joints start at zero (the models' qpos0),
/// velocities at zero; a hammer state's `target_pos` is left for the env to fill. Relocate's
/// spaces are [`crate::InitSpace`]; for relocate this draws from `InitSpace::Original`.
pub fn sample_v0(task: Task, rng: &mut Rng) -> TaskState {
    let spec = task.spec();
    let zeros = |n: usize| vec![0.0; n];
    match task {
        Task::Relocate => TaskState::Relocate(crate::InitSpace::Original.sample(rng)),
        Task::Door => {
            let [x, y, z] = DOOR_BODY_POS_RANGE_M.map(|(lo, hi)| rng.uniform(lo, hi));
            TaskState::Door(DoorState { qpos: zeros(spec.nq), qvel: zeros(spec.nv), door_body_pos: [x, y, z] })
        }
        Task::Hammer => {
            let z = rng.uniform(HAMMER_BOARD_Z_RANGE_M.0, HAMMER_BOARD_Z_RANGE_M.1);
            TaskState::Hammer(HammerState {
                qpos: zeros(spec.nq),
                qvel: zeros(spec.nv),
                board_pos: [HAMMER_BOARD_XY_M[0], HAMMER_BOARD_XY_M[1], z],
                target_pos: None,
            })
        }
        Task::Pen => {
            let (lo, hi) = PEN_TARGET_EULER_RANGE_RAD;
            let ex = rng.uniform(lo, hi);
            let ey = rng.uniform(lo, hi);
            TaskState::Pen(PenState {
                qpos: zeros(spec.nq),
                qvel: zeros(spec.nv),
                desired_orien: euler2quat([ex, ey, 0.0]),
            })
        }
    }
}

/// The nail board's `body_pos` x and y in `adroit_hammer.xml` (a reset changes only z).
pub const HAMMER_BOARD_XY_M: [f64; 2] = [0.05, 0.0];

/// `n` states of [`sample_v0`] from seed `seed`, drawn one after another from one generator as
/// [`crate::InitSpace::sample_n`] does (so a prefix of a longer draw is the shorter draw).
pub fn sample_v0_n(task: Task, n: usize, seed: u64) -> Vec<TaskState> {
    let mut rng = Rng::seed_from(seed);
    (0..n).map(|_| sample_v0(task, &mut rng)).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_round_trip_and_unknown_ones_say_what_to_use() {
        for t in Task::ALL {
            assert_eq!(t.name().parse::<Task>().unwrap(), t);
            assert_eq!(t.spec().task, t);
            assert_eq!(t.spec().act_dim, t.spec().arm_joints.len() + 24);
            assert_eq!(serde_json::to_string(&t).unwrap(), format!("\"{}\"", t.name()));
        }
        assert_eq!(
            "drawer".parse::<Task>().unwrap_err().to_string(),
            "unknown task `drawer`: use relocate, door, hammer or pen"
        );
        assert_eq!(Task::default(), Task::Relocate);
    }

    #[test]
    fn euler2quat_matches_mj_envs_on_known_values() {
        // numpy: euler2quat([0.3, -0.7, 0.0]) with mj_envs.utils.quatmath.
        let q = euler2quat([0.3, -0.7, 0.0]);
        let norm: f64 = q.iter().map(|v| v * v).sum();
        assert!((norm - 1.0).abs() < 1e-12);
        assert_eq!(euler2quat([0.0; 3]), [1.0, 0.0, 0.0, 0.0]);
        // A rotation about x alone: (cos(a/2), sin(a/2), 0, 0).
        let q = euler2quat([0.4, 0.0, 0.0]);
        assert!((q[0] - 0.2f64.cos()).abs() < 1e-15 && (q[1] - 0.2f64.sin()).abs() < 1e-15, "{q:?}");
        assert!(q[2].abs() < 1e-15 && q[3].abs() < 1e-15);
    }

    #[test]
    fn quat2euler_inverts_euler2quat_away_from_the_singularity() {
        for e in [[0.3, -0.7, 0.0], [-1.0, 0.9, 0.4], [0.0, 0.0, 2.5], [0.2, 0.1, -3.0]] {
            let back = quat2euler(euler2quat(e));
            for k in 0..3 {
                assert!((back[k] - e[k]).abs() < 1e-12, "{e:?} -> {back:?}");
            }
        }
        assert_eq!(quat2euler([0.0; 4]), [0.0; 3]);
    }

    #[test]
    fn v0_samples_lie_in_their_boxes_and_parse_back() {
        for task in [Task::Door, Task::Hammer, Task::Pen] {
            let states = sample_v0_n(task, 200, 7);
            assert_eq!(states, sample_v0_n(task, 200, 7));
            assert_eq!(&sample_v0_n(task, 20, 7)[..], &states[..20]);
            for s in &states {
                s.validate().unwrap();
                assert_eq!(s.task(), task);
                let back = TaskState::from_json(task, serde_json::to_value(s).unwrap()).unwrap();
                assert_eq!(&back, s);
                match s {
                    TaskState::Door(d) => {
                        for (k, (lo, hi)) in DOOR_BODY_POS_RANGE_M.iter().enumerate() {
                            assert!((*lo..*hi).contains(&d.door_body_pos[k]));
                        }
                    }
                    TaskState::Hammer(h) => assert!((0.1..0.25).contains(&h.board_pos[2])),
                    TaskState::Pen(p) => assert!(p.desired_orien[3].abs() < 0.5),
                    TaskState::Relocate(_) => unreachable!(),
                }
            }
        }
    }

    #[test]
    fn a_state_of_another_task_or_with_wrong_lengths_is_refused_by_key() {
        let door =
            serde_json::json!({"qpos": vec![0.0; 30], "qvel": vec![0.0; 30], "door_body_pos": [-0.25, 0.3, 0.3]});
        TaskState::from_json(Task::Door, door.clone()).unwrap();
        let e = TaskState::from_json(Task::Pen, door).unwrap_err().to_string();
        assert!(e.contains("door_body_pos"), "{e}");
        let short =
            serde_json::json!({"qpos": vec![0.0; 29], "qvel": vec![0.0; 30], "door_body_pos": [-0.25, 0.3, 0.3]});
        let e = TaskState::from_json(Task::Door, short).unwrap_err().to_string();
        assert!(e.contains("qpos") && e.contains("30") && e.contains("29"), "{e}");
        let pen =
            serde_json::json!({"qpos": vec![0.0; 30], "qvel": vec![0.0; 30], "desired_orien": [2.0, 0.0, 0.0, 0.0]});
        let e = TaskState::from_json(Task::Pen, pen).unwrap_err().to_string();
        assert!(e.contains("desired_orien") && e.contains("unit quaternion"), "{e}");
    }
}
