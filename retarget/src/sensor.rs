//! Sensor space ↔ sim space: [`SensorMap`], the calibrated map of the hand's palm position and
//! orientation into the Adroit's world (the axes themselves are [`crate::axes`]).
//!
//! [`crate::Calibration`] holds the neutral forearm orientation N (sensor frame, Adroit axes) and
//! the neutral palm position. Orientations map by S = N·R0ᵀ (R0: the forearm's rest orientation),
//! so the neutral forearm is the forearm at rest; with the default calibration S is
//! [`crate::axes::LEAP_TO_SIM`]ᵀ up to the model's 1.57 ≠ π/2. The palm position maps by
//! p_sim = anchor + gain · 0.001 · Sᵀ(p_mm − neutral_mm), the anchor being the Adroit's palm
//! centre with the arm at `neutral_arm_m` (see [`crate::MappingConfig`]).

use crate::adroit::{N_JOINTS, idx};
use crate::axes::MM_PER_M;
use crate::calibration::Calibration;
use crate::config::MappingConfig;
use crate::frame::Vec3;
use crate::kinematics::{arm_poses, forearm_rest, palm_center};
use crate::linalg::{Mat3, add, mul, mul_vec, quat_to_mat, scale, sub, tmul_vec, transpose};

/// The calibrated sensor ↔ sim map.
#[derive(Debug, Clone, PartialEq)]
pub struct SensorMap {
    /// S: sim-world vectors to sensor vectors.
    pub sim_to_sensor: Mat3,
    /// The sensor palm position that maps to the anchor, mm.
    pub neutral_palm_mm: Vec3,
    /// The sim palm centre at the neutral arm pose, m.
    pub anchor_m: Vec3,
    /// Sim m per sensor m of palm travel.
    pub gain: f64,
}

impl SensorMap {
    /// The map for a calibration and mapping settings (a gain that is not a positive number is
    /// taken as 1).
    pub fn new(calib: &Calibration, mapping: &MappingConfig) -> Self {
        let n = quat_to_mat(calib.neutral_forearm);
        let sim_to_sensor = mul(&n, &transpose(&forearm_rest()));
        let mut q = [0.0; N_JOINTS];
        q[idx::ARTX..idx::ARTX + 3].copy_from_slice(&mapping.neutral_arm_m);
        let (_, _, palm) = arm_poses(&q);
        let gain = if mapping.translation_gain.is_finite() && mapping.translation_gain > 0.0 {
            mapping.translation_gain
        } else {
            1.0
        };
        SensorMap { sim_to_sensor, neutral_palm_mm: calib.neutral_palm_mm, anchor_m: palm_center(&palm), gain }
    }

    /// A sensor palm position (mm) as the sim palm-centre target (m).
    pub fn palm_to_sim_m(&self, p_mm: Vec3) -> Vec3 {
        add(self.anchor_m, scale(tmul_vec(&self.sim_to_sensor, sub(p_mm, self.neutral_palm_mm)), self.gain / MM_PER_M))
    }

    /// The inverse of [`palm_to_sim_m`](Self::palm_to_sim_m).
    pub fn palm_to_sensor_mm(&self, p_m: Vec3) -> Vec3 {
        add(self.neutral_palm_mm, scale(mul_vec(&self.sim_to_sensor, sub(p_m, self.anchor_m)), MM_PER_M / self.gain))
    }

    /// A sensor direction in the sim world.
    pub fn dir_to_sim(&self, v: Vec3) -> Vec3 {
        tmul_vec(&self.sim_to_sensor, v)
    }

    /// A sim direction in the sensor frame.
    pub fn dir_to_sensor(&self, v: Vec3) -> Vec3 {
        mul_vec(&self.sim_to_sensor, v)
    }

    /// A sim orientation in the sensor frame.
    pub fn rot_to_sensor(&self, r: &Mat3) -> Mat3 {
        mul(&self.sim_to_sensor, r)
    }
}

impl Default for SensorMap {
    fn default() -> Self {
        SensorMap::new(&Calibration::default(), &MappingConfig::default())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::axes::LEAP_TO_SIM;

    #[test]
    fn the_default_map_is_the_documented_axis_swap() {
        let m = SensorMap::default();
        let s = m.sim_to_sensor;
        // S ≈ LEAP_TO_SIMᵀ (the model writes 1.57 and 3.14, not π/2 and π).
        for i in 0..3 {
            for j in 0..3 {
                assert!((s[i][j] - LEAP_TO_SIM[j][i]).abs() < 2e-3, "S = {s:?}");
            }
        }
        // Up in the sensor is up in the sim; toward the user is backward.
        let up = m.dir_to_sim([0.0, 1.0, 0.0]);
        let toward = m.dir_to_sim([0.0, 0.0, 1.0]);
        assert!(up[2] > 0.999 && toward[1] < -0.999);
    }

    #[test]
    fn palm_positions_round_trip_and_scale_by_the_gain() {
        let m = SensorMap::default();
        assert_eq!(m.palm_to_sim_m(m.neutral_palm_mm), m.anchor_m);
        let p = [30.0, 250.0, -40.0];
        let back = m.palm_to_sensor_mm(m.palm_to_sim_m(p));
        assert!((0..3).all(|k| (back[k] - p[k]).abs() < 1e-9));
        // 100 mm up in the sensor is gain × 0.1 m up in the sim.
        let up = sub(m.palm_to_sim_m(add(m.neutral_palm_mm, [0.0, 100.0, 0.0])), m.anchor_m);
        assert!((up[2] - 0.1 * m.gain).abs() < 1e-3, "{up:?}");
    }
}
