//! Mirroring a left hand into a right one, so the right-handed Adroit can follow either.
//!
//! The mirror is the sensor's y-z plane (x ↦ −x): positions, velocities and directions flip
//! their x; a rotation R becomes S·R·S with S = diag(−1, 1, 1), which for a quaternion
//! (w, x, y, z) is (w, x, −y, −z). A LeapC basis (normal × direction, −normal, −direction)
//! stays such a basis under it.

use crate::frame::{Bone, Hand, HandKind, Quat, Vec3};

fn flip(v: Vec3) -> Vec3 {
    [-v[0], v[1], v[2]]
}

fn flip_rot(q: Quat) -> Quat {
    [q[0], q[1], -q[2], -q[3]]
}

fn flip_bone(b: &Bone) -> Bone {
    Bone {
        prev_joint_mm: flip(b.prev_joint_mm),
        next_joint_mm: flip(b.next_joint_mm),
        width_mm: b.width_mm,
        rotation: flip_rot(b.rotation),
    }
}

impl Hand {
    /// This hand reflected through the sensor's y-z plane: a left hand becomes the right hand
    /// that mirrors it, and vice versa.
    pub fn mirrored(&self) -> Hand {
        let mut h = self.clone();
        h.kind = match self.kind {
            HandKind::Left => HandKind::Right,
            HandKind::Right => HandKind::Left,
        };
        let p = &mut h.palm;
        p.position_mm = flip(p.position_mm);
        p.stabilized_position_mm = flip(p.stabilized_position_mm);
        p.velocity_mm_s = flip(p.velocity_mm_s);
        p.normal = flip(p.normal);
        p.direction = flip(p.direction);
        p.orientation = flip_rot(p.orientation);
        for d in h.digits.iter_mut() {
            for b in d.bones.iter_mut() {
                *b = flip_bone(b);
            }
        }
        h.arm = flip_bone(&self.arm);
        h
    }
}

#[cfg(test)]
mod tests {
    use crate::linalg::{col, quat_to_mat};
    use crate::sensor::SensorMap;
    use crate::synthetic::{SynthOptions, hand_from_joints};

    #[test]
    fn mirroring_twice_is_the_identity_and_once_swaps_sides() {
        let mut q = [0.0; 30];
        q[9] = 0.7;
        q[26] = 0.5;
        let right = hand_from_joints(&q, &SensorMap::default(), &SynthOptions::default());
        let left = right.mirrored();
        assert_eq!(left.kind, crate::HandKind::Left);
        assert_eq!(left.mirrored(), right);
        // The mirrored orientation is still the basis of the mirrored normal and direction.
        let r = quat_to_mat(left.palm.orientation);
        let y = col(&r, 1);
        assert!((0..3).all(|k| (y[k] + left.palm.normal[k]).abs() < 1e-9), "y = −normal");
        assert_eq!(left.digits[0].bones[3].next_joint_mm[0], -right.digits[0].bones[3].next_joint_mm[0]);
    }
}
