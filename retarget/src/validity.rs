//! An allocation-free fast path for [`Hand::validate`], for the per-frame hot loop.
//!
//! [`Hand::validate`] names the failing field, building the field paths as it goes (about a
//! hundred small strings per hand). [`Hand::check`] tests the same conditions without
//! allocating and calls `validate` only when one fails, so valid hands cost no allocation and
//! invalid ones get exactly `validate`'s error.

use crate::frame::{Bone, FrameError, Hand, MAX_BONE_MM, MAX_RANGE_MM};
use crate::linalg::{Quat, Vec3, norm};

fn finite3(v: &Vec3) -> bool {
    v.iter().all(|x| x.is_finite())
}

fn unit3(v: &Vec3) -> bool {
    finite3(v) && (norm(*v) - 1.0).abs() <= 0.05
}

fn unit_quat(q: &Quat) -> bool {
    q.iter().all(|x| x.is_finite()) && ((q.iter().map(|x| x * x).sum::<f64>()).sqrt() - 1.0).abs() <= 0.05
}

fn bone_ok(b: &Bone) -> bool {
    finite3(&b.prev_joint_mm)
        && finite3(&b.next_joint_mm)
        && unit_quat(&b.rotation)
        && b.width_mm.is_finite()
        && b.width_mm >= 0.0
        && b.length_mm() <= MAX_BONE_MM
}

impl Hand {
    /// Exactly [`Hand::validate`]'s verdict, without allocating when the hand is valid.
    pub fn check(&self) -> Result<(), FrameError> {
        let unit = |v: f64| (0.0..=1.0).contains(&v);
        let p = &self.palm;
        let ok = unit(self.confidence)
            && unit(self.grab_strength)
            && unit(self.pinch_strength)
            && finite3(&p.position_mm)
            && finite3(&p.stabilized_position_mm)
            && finite3(&p.velocity_mm_s)
            && unit3(&p.normal)
            && unit3(&p.direction)
            && unit_quat(&p.orientation)
            && p.width_mm.is_finite()
            && p.width_mm > 0.0
            && norm(p.position_mm) <= MAX_RANGE_MM
            && bone_ok(&self.arm)
            && self.digits.iter().all(|d| d.bones.iter().all(bone_ok));
        if ok { Ok(()) } else { self.validate() }
    }
}

#[cfg(test)]
mod tests {
    use crate::frame::Hand;
    use crate::sensor::SensorMap;
    use crate::synthetic::{SynthOptions, hand_from_joints};

    #[test]
    fn check_agrees_with_validate() {
        let good = hand_from_joints(&[0.0; 30], &SensorMap::default(), &SynthOptions::default());
        assert_eq!(good.check(), Ok(()));
        let spoil: [fn(&mut Hand); 12] = [
            |h| h.confidence = 1.5,
            |h| h.grab_strength = f64::NAN,
            |h| h.pinch_strength = -0.1,
            |h| h.palm.position_mm = [0.0, 3000.0, 0.0],
            |h| h.palm.velocity_mm_s[2] = f64::INFINITY,
            |h| h.palm.normal = [0.0, 0.5, 0.0],
            |h| h.palm.direction[0] = f64::NAN,
            |h| h.palm.orientation = [0.0; 4],
            |h| h.palm.width_mm = 0.0,
            |h| h.arm.next_joint_mm = [0.0, 0.0, 1000.0],
            |h| h.digits[3].bones[2].width_mm = -1.0,
            |h| h.digits[4].bones[1].rotation[2] = f64::NAN,
        ];
        for (k, s) in spoil.iter().enumerate() {
            let mut h = good.clone();
            s(&mut h);
            let v = h.validate();
            assert!(v.is_err(), "case {k} should be invalid");
            assert_eq!(h.check(), v, "case {k}");
        }
    }
}
