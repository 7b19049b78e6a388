//! [`Calibration`]: the demonstrator's neutral hand, as data (the [`crate::calibrator`] measures
//! it), and [`CalibrationError`].
//!
//! A calibration is made by holding the right hand still in the neutral pose — forearm pointing
//! away from you over the sensor, palm down, fingers straight and together, thumb relaxed
//! alongside — while a [`crate::Calibrator`] averages a second or so of frames:
//!
//! - the palm position: it maps to the Adroit palm at `neutral_arm_m` ([`crate::sensor`]);
//! - the forearm orientation (arm bone + palm, see [`crate::pose`]): it maps to the Adroit's
//!   forearm at rest, so arm rotations are measured from it;
//! - the raw reading of each hand joint: subtracted from later readings, so the neutral hand
//!   reads as the Adroit's open hand (0). THJ4 and LFJ4 are filled in by models and get no
//!   offset.
//!
//! Without calibration ([`Calibration::default`]) the neutral palm is 200 mm above the sensor,
//! the neutral forearm points along the sensor's −z with the palm down, and offsets are zero.

use serde::{Deserialize, Serialize};

use crate::adroit::{JOINT_NAMES, N_JOINTS, idx};
use crate::axes::LEAP_TO_SIM;
use crate::frame::{FrameError, Quat, Vec3};
use crate::kinematics::forearm_rest;
use crate::linalg::{mat_to_quat, mul, transpose};

/// Hand joints (WRJ1..THJ0, qpos 6..30).
pub const N_HAND_JOINTS: usize = N_JOINTS - idx::HAND_START;

/// Largest offset a neutral hand may read on a joint; more means the hand was not neutral.
pub const MAX_OFFSET_RAD: f64 = 0.8;

/// The default neutral palm position: 200 mm above the sensor.
pub const DEFAULT_NEUTRAL_PALM_MM: Vec3 = [0.0, 200.0, 0.0];

/// A demonstrator's neutral hand, stored as JSON (serde) between sessions.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Calibration {
    /// Neutral palm position in the sensor frame, mm.
    pub neutral_palm_mm: Vec3,
    /// Neutral forearm orientation in the sensor frame (w, x, y, z), as the frame with x to the
    /// thumb side, y the back of the hand, z from elbow to wrist.
    pub neutral_forearm: Quat,
    /// Subtracted from the raw readings of WRJ1..THJ0 (entry k is joint 6 + k), rad.
    pub hand_offsets_rad: [f64; N_HAND_JOINTS],
}

impl Default for Calibration {
    fn default() -> Self {
        Calibration {
            neutral_palm_mm: DEFAULT_NEUTRAL_PALM_MM,
            neutral_forearm: mat_to_quat(&mul(&transpose(&LEAP_TO_SIM), &forearm_rest())),
            hand_offsets_rad: [0.0; N_HAND_JOINTS],
        }
    }
}

impl Calibration {
    /// The offset of joint `joint` (qpos index); 0 for the arm joints.
    pub fn offset_rad(&self, joint: usize) -> f64 {
        joint.checked_sub(idx::HAND_START).and_then(|k| self.hand_offsets_rad.get(k)).copied().unwrap_or(0.0)
    }

    /// Checks that every value is finite, the neutral palm within the sensor's range (where a
    /// frame's palm may be: [`crate::frame::MAX_RANGE_MM`] of it), the orientation a unit
    /// quaternion and each offset at most [`MAX_OFFSET_RAD`].
    pub fn validate(&self) -> Result<(), CalibrationError> {
        let q = self.neutral_forearm;
        let n = q.iter().map(|v| v * v).sum::<f64>().sqrt();
        if self.neutral_palm_mm.iter().any(|v| !v.is_finite()) {
            return Err(CalibrationError::Invalid { field: "neutral_palm_mm", reason: "not finite".into() });
        }
        let from_sensor_mm = crate::linalg::norm(self.neutral_palm_mm);
        if from_sensor_mm > crate::frame::MAX_RANGE_MM {
            return Err(CalibrationError::Invalid {
                field: "neutral_palm_mm",
                reason: format!(
                    "{:?} is {from_sensor_mm:.0} mm from the sensor, beyond the {} mm a tracked palm can be",
                    self.neutral_palm_mm,
                    crate::frame::MAX_RANGE_MM
                ),
            });
        }
        if !(n.is_finite() && (n - 1.0).abs() < 0.05) {
            return Err(CalibrationError::Invalid {
                field: "neutral_forearm",
                reason: format!("norm {n}, not a unit quaternion"),
            });
        }
        for (k, v) in self.hand_offsets_rad.iter().enumerate() {
            if !(v.is_finite() && v.abs() <= MAX_OFFSET_RAD) {
                return Err(CalibrationError::Offset { joint: JOINT_NAMES[idx::HAND_START + k], value_rad: *v });
            }
        }
        Ok(())
    }
}

/// Why a calibration could not be made or used.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum CalibrationError {
    /// [`crate::Calibrator::finish`] before any frame.
    #[error("no neutral-hand frames were given")]
    NoFrames,
    /// A frame's hand failed validation.
    #[error("neutral hand rejected: {0}")]
    Hand(#[from] FrameError),
    /// The hand was tracked too poorly to calibrate on.
    #[error("neutral hand tracked with confidence {confidence}, below {min}")]
    LowConfidence {
        /// The hand's confidence.
        confidence: f64,
        /// The least accepted.
        min: f64,
    },
    /// A joint read too far from the open hand.
    #[error(
        "{joint} reads {value_rad:.3} rad in the neutral pose (more than {MAX_OFFSET_RAD} from the open hand): hold the hand flat and still"
    )]
    Offset {
        /// Joint name.
        joint: &'static str,
        /// Its mean reading.
        value_rad: f64,
    },
    /// A stored calibration with a bad field.
    #[error("calibration field {field}: {reason}")]
    Invalid {
        /// Field name.
        field: &'static str,
        /// What is wrong.
        reason: String,
    },
    /// The averaged orientation is degenerate (the forearm frames cancelled out).
    #[error("the neutral forearm orientations do not agree")]
    Orientation,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_neutral_palm_must_be_where_a_sensor_can_see_one() {
        Calibration::default().validate().unwrap();
        let at = |p: Vec3| Calibration { neutral_palm_mm: p, ..Calibration::default() }.validate();
        at([0.0, 1999.0, 0.0]).unwrap();
        for far in [[0.0, 1e308, 0.0], [1500.0, 1500.0, 0.0], [0.0, -2001.0, 0.0]] {
            let e = at(far).unwrap_err();
            assert!(matches!(e, CalibrationError::Invalid { field: "neutral_palm_mm", .. }), "{e}");
            assert!(e.to_string().contains("beyond the 2000 mm"), "{e}");
        }
    }
}
