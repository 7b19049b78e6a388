//! [`Calibrator`]: averages neutral-hand frames into a [`Calibration`] (see
//! [`crate::calibration`] for the pose to hold and what is averaged). It reads each frame with the
//! same solver the retargeter uses (`pose::Solver`), so a calibrated neutral hand reads as the open hand.

use crate::adroit::{AdroitLimits, N_JOINTS, idx};
use crate::calibration::{Calibration, CalibrationError, N_HAND_JOINTS};
use crate::config::MappingConfig;
use crate::frame::{Hand, Vec3};
use crate::linalg::{add, col, frame_from_zy, mat_to_quat, scale};
use crate::pose::{Solver, forearm_frame, palm_frame};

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

    /// A calibrator for a task model's joints (its ranges; the arm joints it lacks keep the
    /// default ones): the calibration it measures is of the hand, the same for every task.
    pub fn for_model(joints: &crate::joints::ModelJoints) -> Self {
        Self::new(joints.limits())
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
        let forearm = forearm_frame(hand, &pf);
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
    use crate::adroit::JOINT_NAMES;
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
