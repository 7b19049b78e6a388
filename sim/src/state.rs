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
