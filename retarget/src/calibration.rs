//! [`Calibration`]: the demonstrator's neutral hand, and [`Calibrator`], which measures it.
//!
//! Hold the right hand still in the neutral pose — forearm pointing away from you over the
//! sensor, palm down, fingers straight and together, thumb relaxed alongside — and feed a
//! second or so of frames to a [`Calibrator`]. It averages:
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

use crate::adroit::{AdroitLimits, JOINT_NAMES, N_JOINTS, idx};
use crate::config::MappingConfig;
use crate::frame::{FrameError, Hand, Quat, Vec3};
use crate::kinematics::forearm_rest;
use crate::linalg::{add, col, frame_from_zy, mat_to_quat, mul, scale, transpose};
use crate::pose::{Solver, palm_frame};
use crate::sensor::LEAP_TO_SIM;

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

    /// Checks that every value is finite and the orientation is a unit quaternion.
    pub fn validate(&self) -> Result<(), CalibrationError> {
        let q = self.neutral_forearm;
        let n = q.iter().map(|v| v * v).sum::<f64>().sqrt();
        if self.neutral_palm_mm.iter().any(|v| !v.is_finite()) {
            return Err(CalibrationError::Invalid { field: "neutral_palm_mm", reason: "not finite".into() });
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
    /// `finish` before any frame.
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

/// Least confidence a calibration frame needs.
pub const MIN_CALIBRATION_CONFIDENCE: f64 = 0.5;

/// Averages neutral-hand frames into a [`Calibration`].
#[derive(Debug, Clone)]
pub struct Calibrator {
    solver: Solver,
    frames: usize,
    palm_mm: Vec3,
    forearm_y: Vec3,
    forearm_z: Vec3,
    raw: [f64; N_JOINTS],
}

impl Default for Calibrator {
    fn default() -> Self {
        Calibrator::new(&AdroitLimits::DEFAULT)
    }
}

impl Calibrator {
    /// A calibrator for the given joint limits.
    pub fn new(limits: &AdroitLimits) -> Self {
        Calibrator {
            solver: Solver::new(&Calibration::default(), &MappingConfig::default(), limits),
            frames: 0,
            palm_mm: [0.0; 3],
            forearm_y: [0.0; 3],
            forearm_z: [0.0; 3],
            raw: [0.0; N_JOINTS],
        }
    }

    /// Adds one neutral-hand observation (a right hand, or a left one already mirrored).
    pub fn push(&mut self, hand: &Hand) -> Result<(), CalibrationError> {
        hand.validate()?;
        if hand.confidence < MIN_CALIBRATION_CONFIDENCE {
            return Err(CalibrationError::LowConfidence {
                confidence: hand.confidence,
                min: MIN_CALIBRATION_CONFIDENCE,
            });
        }
        let pf = palm_frame(hand);
        let forearm = crate::pose::forearm_frame(hand, &pf);
        let raw = self.solver.raw(hand);
        self.frames += 1;
        self.palm_mm = add(self.palm_mm, hand.palm.position_mm);
        self.forearm_y = add(self.forearm_y, col(&forearm, 1));
        self.forearm_z = add(self.forearm_z, col(&forearm, 2));
        for (s, r) in self.raw.iter_mut().zip(raw) {
            *s += r;
        }
        Ok(())
    }

    /// Frames added so far.
    pub fn frames(&self) -> usize {
        self.frames
    }

    /// The calibration of the frames added.
    pub fn finish(&self) -> Result<Calibration, CalibrationError> {
        if self.frames == 0 {
            return Err(CalibrationError::NoFrames);
        }
        let inv = 1.0 / self.frames as f64;
        let forearm = frame_from_zy(self.forearm_z, self.forearm_y).ok_or(CalibrationError::Orientation)?;
        let mut offsets = [0.0; N_HAND_JOINTS];
        for (k, o) in offsets.iter_mut().enumerate() {
            let j = idx::HAND_START + k;
            if j != idx::THJ4 && j != idx::LFJ4 {
                *o = self.raw[j] * inv;
            }
        }
        let cal = Calibration {
            neutral_palm_mm: scale(self.palm_mm, inv),
            neutral_forearm: mat_to_quat(&forearm),
            hand_offsets_rad: offsets,
        };
        cal.validate()?;
        Ok(cal)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::pose::{joints_from_hand, joints_from_hand_with};
    use crate::sensor::SensorMap;
    use crate::synthetic::{SynthOptions, hand_from_joints};

    fn rest_hand() -> Hand {
        let mut q = [0.0; N_JOINTS];
        q[0..3].copy_from_slice(&MappingConfig::default().neutral_arm_m);
        hand_from_joints(&q, &SensorMap::default(), &SynthOptions::default())
    }

    #[test]
    fn calibrating_on_a_bent_neutral_hand_makes_it_read_open() {
        // A "neutral" hand with slightly bent fingers, a turned wrist, held elsewhere.
        let mut q = [0.0; N_JOINTS];
        q[0..3].copy_from_slice(&[0.05, 0.12, 0.0]);
        q[idx::ARRZ] = 0.2;
        q[idx::WRJ0] = 0.15;
        q[idx::FFJ3 + 1] = 0.2;
        q[idx::MFJ3 + 2] = 0.3;
        q[idx::THJ3] = 0.25;
        let bent = hand_from_joints(&q, &SensorMap::default(), &SynthOptions::default());
        let mut c = Calibrator::default();
        for _ in 0..3 {
            c.push(&bent).unwrap();
        }
        let cal = c.finish().unwrap();
        assert!((cal.offset_rad(idx::FFJ3 + 1) - 0.2).abs() < 1e-6);
        assert!((cal.offset_rad(idx::WRJ0) - 0.15).abs() < 1e-6);
        assert_eq!(cal.offset_rad(idx::THJ4), 0.0);
        // The same hand now reads as the neutral targets.
        let got = joints_from_hand(&bent, &cal);
        let want = crate::pose::neutral_targets(&MappingConfig::default(), &AdroitLimits::DEFAULT);
        for i in 0..N_JOINTS {
            if i != idx::THJ4 && i != idx::LFJ4 {
                assert!((got.0[i] - want.0[i]).abs() < 1e-6, "{}: {} vs {}", JOINT_NAMES[i], got.0[i], want.0[i]);
            }
        }
        // And it survives JSON.
        let back: Calibration = serde_json::from_str(&serde_json::to_string(&cal).unwrap()).unwrap();
        assert_eq!(back, cal);
    }

    #[test]
    fn the_default_calibration_is_the_rest_pose() {
        let rest = rest_hand();
        let mut c = Calibrator::default();
        c.push(&rest).unwrap();
        let cal = c.finish().unwrap();
        let d = Calibration::default();
        for k in 0..4 {
            assert!((cal.neutral_forearm[k] - d.neutral_forearm[k]).abs() < 1e-9);
        }
        assert!(cal.hand_offsets_rad.iter().all(|o| o.abs() < 1e-6), "{:?}", cal.hand_offsets_rad);
        let t = joints_from_hand_with(&rest, &cal, &MappingConfig::default(), &AdroitLimits::DEFAULT);
        assert!((t.0[idx::ARTY] - 0.1).abs() < 1e-9);
    }

    #[test]
    fn a_fist_or_nothing_is_refused() {
        assert_eq!(Calibrator::default().finish().unwrap_err(), CalibrationError::NoFrames);
        let mut q = [0.0; N_JOINTS];
        q[idx::FFJ3 + 1] = 1.4;
        let fist = hand_from_joints(&q, &SensorMap::default(), &SynthOptions::default());
        let mut c = Calibrator::default();
        c.push(&fist).unwrap();
        let e = c.finish().unwrap_err();
        assert!(e.to_string().contains("FFJ2"), "{e}");
        let mut faint = rest_hand();
        faint.confidence = 0.2;
        assert!(matches!(c.push(&faint), Err(CalibrationError::LowConfidence { .. })));
    }
}
