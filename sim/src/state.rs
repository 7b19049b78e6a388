//! Initial states and full environment states, with the bounds that make them meaningful.

use serde::{Deserialize, Serialize};

use crate::{ACT_DIM, NQ, SimError};

/// Where an episode starts: the ball on the table and the target in the air, in metres (world
/// frame). `qpos`/`qvel`, when present, override the rest pose (hand and object joints).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct InitState {
    /// Ball body position (x, y, z); z is 0.035 (resting on the table) for sampled states.
    pub obj_pos: [f64; 3],
    /// Target site position (x, y, z).
    pub target_pos: [f64; 3],
    /// Optional full joint positions (36) to start from instead of the rest pose.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub qpos: Option<Vec<f64>>,
    /// Optional joint velocities (36).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub qvel: Option<Vec<f64>>,
}

/// Half-extent of the table top (the model's `table` box is 0.45 × 0.45).
pub const TABLE_HALF_M: f64 = 0.45;
/// Ball radius.
pub const BALL_RADIUS_M: f64 = 0.035;

impl InitState {
    /// A rest-pose start with the ball at (x, y) on the table and the given target.
    pub fn new(obj_xy_m: [f64; 2], target_pos_m: [f64; 3]) -> Self {
        InitState {
            obj_pos: [obj_xy_m[0], obj_xy_m[1], BALL_RADIUS_M],
            target_pos: target_pos_m,
            qpos: None,
            qvel: None,
        }
    }

    /// Checks finiteness, lengths, and that the ball lies on the table and the target above it.
    pub fn validate(&self) -> Result<(), SimError> {
        SimError::check_finite("obj_pos", &self.obj_pos)?;
        SimError::check_finite("target_pos", &self.target_pos)?;
        let on_table = TABLE_HALF_M - BALL_RADIUS_M;
        // Field names are literals: checking a state allocates nothing (the loop checks one on
        // every reset).
        for (name, &v) in ["obj_pos[0]", "obj_pos[1]"].into_iter().zip(&self.obj_pos[..2]) {
            range(name, v, -on_table, on_table, "the ball must start on the 0.9 m table")?;
        }
        range("obj_pos[2]", self.obj_pos[2], 0.0, 1.0, "the ball must start at or above the table top")?;
        for (name, &v) in ["target_pos[0]", "target_pos[1]"].into_iter().zip(&self.target_pos[..2]) {
            range(name, v, -TABLE_HALF_M, TABLE_HALF_M, "the target must be above the table")?;
        }
        range("target_pos[2]", self.target_pos[2], 0.0, 1.0, "the target must be between the table and 1 m above it")?;
        if let Some(q) = &self.qpos {
            if q.len() != NQ {
                return Err(SimError::length("qpos", NQ, q.len()));
            }
            SimError::check_finite("qpos", q)?;
        }
        if let Some(v) = &self.qvel {
            if v.len() != NQ {
                return Err(SimError::length("qvel", NQ, v.len()));
            }
            SimError::check_finite("qvel", v)?;
        }
        Ok(())
    }
}

/// How far past its range a hand or arm joint of a given `qpos` may stand (m or rad): MuJoCo's
/// joint limits are soft (a contact can push a finger a few mrad past one), so a state read off a
/// running simulation may sit just outside; a joint a range away from its limits is not one the
/// model reaches.
pub const JOINT_RANGE_SLACK: f64 = 0.01;
/// Largest displacement of the ball's slide joints (`qpos[30..33]`, OBJTx/y/z, from `obj_pos`):
/// a ball moved a metre from where it started has left the 0.9 m table.
pub const MAX_OBJ_SLIDE_M: f64 = 1.0;
/// Largest angle of the ball's hinge joints (`qpos[33..36]`, unlimited in the model): a ball
/// rolled 35 m; any real state stays far below, and the angle stays exact in an f64.
pub const MAX_OBJ_ANGLE_RAD: f64 = 1000.0;
/// Largest speed of a slide joint in `qvel` (the arm's ARTx/y/z, the ball's OBJTx/y/z): the
/// arm's servos move it well below 1 m/s and a ball falling 1 m reaches 4.4 m/s.
pub const MAX_SLIDE_SPEED_M_S: f64 = 10.0;
/// Largest speed of a hinge joint in `qvel`: the ball rolling at 4.4 m/s spins at 126 rad/s, the
/// fingers' servos move them at a few rad/s.
pub const MAX_HINGE_SPEED_RAD_S: f64 = 200.0;

/// Whether qpos/qvel index `j` is a slide joint (metres): the arm's ARTx/y/z and the ball's
/// OBJTx/y/z; every other joint of the model is a hinge.
fn is_slide(j: usize) -> bool {
    matches!(j, 0..=2 | 30..=32)
}

impl InitState {
    /// [`validate`](Self::validate), then the physical ranges of a state a client hands in: each
    /// of `qpos`'s 30 hand and arm joints within its range in the model
    /// (`retarget::AdroitLimits::DEFAULT`, checked against the compiled model) give or take
    /// [`JOINT_RANGE_SLACK`], the ball's joints within [`MAX_OBJ_SLIDE_M`] and
    /// [`MAX_OBJ_ANGLE_RAD`], every `qvel` within [`MAX_SLIDE_SPEED_M_S`] or
    /// [`MAX_HINGE_SPEED_RAD_S`]. The error names the entry, e.g. `qpos[9]`.
    pub fn check_physical(&self) -> Result<(), SimError> {
        self.validate()?;
        if let Some(q) = &self.qpos {
            let limits = retarget::AdroitLimits::DEFAULT.joint_range;
            for (j, &v) in q.iter().enumerate() {
                let (lo, hi, reason) = match limits.get(j) {
                    Some([lo, hi]) => (
                        lo - JOINT_RANGE_SLACK,
                        hi + JOINT_RANGE_SLACK,
                        "a hand or arm joint must lie within its range in the model",
                    ),
                    None if is_slide(j) => {
                        (-MAX_OBJ_SLIDE_M, MAX_OBJ_SLIDE_M, "the ball must stay within a metre of obj_pos")
                    }
                    None => (-MAX_OBJ_ANGLE_RAD, MAX_OBJ_ANGLE_RAD, "a ball joint angle must be a real one"),
                };
                range(&format!("qpos[{j}]"), v, lo, hi, reason)?;
            }
        }
        if let Some(v) = &self.qvel {
            for (j, &x) in v.iter().enumerate() {
                let (max, reason) = if is_slide(j) {
                    (MAX_SLIDE_SPEED_M_S, "a slide joint's speed in m/s")
                } else {
                    (MAX_HINGE_SPEED_RAD_S, "a hinge joint's speed in rad/s")
                };
                range(&format!("qvel[{j}]"), x, -max, max, reason)?;
            }
        }
        Ok(())
    }
}

fn range(field: &str, value: f64, lo: f64, hi: f64, reason: &'static str) -> Result<(), SimError> {
    if (lo..=hi).contains(&value) {
        Ok(())
    } else {
        Err(SimError::OutOfRange { field: field.to_string(), value, lo, hi, reason })
    }
}

/// The full environment state, with the keys of DAPG's `init_state_dict`
/// (`get_env_state` / `set_env_state` of mj_envs relocate-v0).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EnvState {
    /// qpos[:30].
    pub hand_qpos: Vec<f64>,
    /// Ball body world position (`body_xpos`).
    pub obj_pos: [f64; 3],
    /// Target site world position.
    pub target_pos: [f64; 3],
    /// Palm site `S_grasp` world position.
    pub palm_pos: [f64; 3],
    /// All 36 joint positions.
    pub qpos: Vec<f64>,
    /// All 36 joint velocities.
    pub qvel: Vec<f64>,
}

impl EnvState {
    /// The reset that puts an environment back in this state (DAPG's reset + `set_env_state`):
    /// ball body and target site placed, then all of qpos and qvel written.
    pub fn as_init_state(&self) -> InitState {
        InitState {
            obj_pos: self.obj_pos,
            target_pos: self.target_pos,
            qpos: Some(self.qpos.clone()),
            qvel: Some(self.qvel.clone()),
        }
    }

    /// Checks lengths and finiteness.
    pub fn validate(&self) -> Result<(), SimError> {
        for (name, v, n) in
            [("hand_qpos", &self.hand_qpos, ACT_DIM), ("qpos", &self.qpos, NQ), ("qvel", &self.qvel, NQ)]
        {
            if v.len() != n {
                return Err(SimError::length(name, n, v.len()));
            }
            SimError::check_finite(name, v)?;
        }
        SimError::check_finite("obj_pos", &self.obj_pos)?;
        SimError::check_finite("target_pos", &self.target_pos)?;
        SimError::check_finite("palm_pos", &self.palm_pos)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::AdroitModel;

    #[test]
    fn the_joint_table_checked_against_is_the_models_and_its_object_joints_are_unlimited() {
        let model = AdroitModel::load().unwrap();
        let table = retarget::AdroitLimits::DEFAULT.joint_range;
        for (j, (lo, hi)) in model.joint_range().into_iter().enumerate() {
            assert!((lo - table[j][0]).abs() < 1e-9 && (hi - table[j][1]).abs() < 1e-9, "joint {j}");
        }
        let limited = model.mj_model().jnt_limited();
        assert!(limited[..ACT_DIM].iter().all(|l| *l) && !limited[ACT_DIM..].iter().any(|l| *l));
        for j in 0..NQ {
            let name = model.mj_model().id_to_name(mujoco_rs::prelude::MjtObjBase::mjOBJ_JOINT, j).unwrap_or("");
            assert_eq!(is_slide(j), name.starts_with("ART") || name.starts_with("OBJT"), "{name}");
        }
    }

    #[test]
    fn a_physical_state_keeps_each_joint_in_its_range_and_speeds_bounded() {
        let rest = InitState {
            qpos: Some(vec![0.0; NQ]),
            qvel: Some(vec![0.0; NQ]),
            ..InitState::new([0.0, 0.0], [0.1, 0.1, 0.2])
        };
        rest.check_physical().unwrap();
        let with = |qpos: Option<Vec<f64>>, qvel: Option<Vec<f64>>| InitState { qpos, qvel, ..rest.clone() };
        let field = |s: InitState| match s.check_physical() {
            Err(SimError::OutOfRange { field, .. }) => field,
            other => panic!("{other:?}"),
        };
        let mut q = vec![0.0; NQ];
        q[9] = 1.571 + 2.0 * JOINT_RANGE_SLACK;
        assert_eq!(field(with(Some(q.clone()), None)), "qpos[9]");
        q[9] = 1.571 + 0.5 * JOINT_RANGE_SLACK;
        with(Some(q.clone()), None).check_physical().unwrap();
        q[1] = 1e308;
        assert_eq!(field(with(Some(q), None)), "qpos[1]");
        let mut q = vec![0.0; NQ];
        q[31] = 1.5;
        assert_eq!(field(with(Some(q.clone()), None)), "qpos[31]");
        q[31] = 0.0;
        q[35] = 50.0;
        with(Some(q), None).check_physical().unwrap();
        let mut v = vec![0.0; NQ];
        v[0] = 11.0;
        assert_eq!(field(with(None, Some(v.clone()))), "qvel[0]");
        v[0] = 0.0;
        v[8] = 150.0;
        with(None, Some(v.clone())).check_physical().unwrap();
        v[8] = -1e308;
        assert_eq!(field(with(None, Some(v))), "qvel[8]");
        let e = with(None, Some(vec![f64::INFINITY; NQ])).check_physical().unwrap_err().to_string();
        assert!(e.contains("qvel[0]"), "{e}");
    }
}
