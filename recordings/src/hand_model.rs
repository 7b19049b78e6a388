//! Hand geometry for turning Leap v2 (WebSocket protocol 6) hands into the LeapC model, and the
//! documented approximations for what protocol 6 does not carry.
//!
//! Conventions (LeapC): the palm basis is {x = normal × direction, y = −normal, z = −direction};
//! a bone basis has −z along the bone toward the tip and y dorsal. Quaternions are (w, x, y, z)
//! of the right-handed basis for both hands (Leap's left-handed left-hand bases have x negated).
//!
//! What protocol 6 lacks and how it is filled in:
//! - **Metacarpals** when `carpPosition` is absent (formats 0.1 and 1): each finger's
//!   metacarpal is the reference vector [`REFERENCE_METACARPALS_MM`] (mcp − carp, measured in the
//!   palm frame on `pinch-57fps`, where Leap reports them; they are rigid there, sd 0.0 mm)
//!   scaled by the hand size ratio and ending at the recorded `mcpPosition`. Left hands mirror x
//!   (the recorded mcp offsets of left and right hands mirror exactly in `confidence2`).
//!   The thumb metacarpal has zero length at the thumb's `mcpPosition` (LeapC convention).
//! - **Hand size ratio**: |mcp(index) − mcp(pinky)| / [`REFERENCE_MCP_SPAN_MM`], clamped to
//!   [`HAND_SCALE_RANGE`].
//! - **Wrist and arm**: the wrist is [`WRIST_BEHIND_PALM_MM`] (× size ratio) behind the palm
//!   centre along −direction (the carpometacarpal joints of `pinch-57fps` lie 41.5–45.3 mm
//!   behind it); the forearm is [`FOREARM_LENGTH_MM`] long (× size ratio), [`ARM_WIDTH_MM`] wide,
//!   and continues the palm direction with the palm's orientation. Protocol 6 has no wrist
//!   angle, so imported frames carry zero wrist flexion and deviation.
//! - **Bone rotations** (absent unless `bases` is given, as in format 2): −z along the bone; x
//!   is the palm's x axis (the flexion axis of the fingers) made orthogonal to the bone, falling
//!   back to y = −normal when the bone lies along the palm's x axis. A zero-length bone takes the
//!   rotation of the next bone.
//! - **Palm orientation** from normal and direction (basis above). **Palm width** =
//!   |mcp(index) − mcp(pinky)| + (index width + pinky width) / 2.
//! - **Digit widths** when absent (format 2): [`DEFAULT_DIGIT_WIDTHS_MM`], the means over the
//!   22 format-0.1/1 recordings. **Extended** when absent: bend between the proximal and distal
//!   bones under [`EXTENDED_MAX_BEND_DEG`] (agrees with Leap's own flag on 93% of the digits of
//!   those recordings).

use retarget::linalg::{add, cross, dot, normalize, scale, sub};
use retarget::{Quat, Vec3};

/// Forearm length (elbow to wrist) given to imported hands, mm, before size scaling.
pub const FOREARM_LENGTH_MM: f64 = 250.0;
/// Forearm width given to imported hands, mm, before size scaling.
pub const ARM_WIDTH_MM: f64 = 60.0;
/// Distance from the palm centre back to the wrist along −direction, mm, before size scaling.
pub const WRIST_BEHIND_PALM_MM: f64 = 45.0;
/// |mcp(index) − mcp(pinky)| of the reference hand (`pinch-57fps`), mm.
pub const REFERENCE_MCP_SPAN_MM: f64 = 62.85;
/// Metacarpal vectors mcp − carp of the reference right hand in its palm frame, mm; index,
/// middle, ring, pinky.
pub const REFERENCE_METACARPALS_MM: [Vec3; 4] =
    [[-11.83, -10.57, -69.49], [-2.0, -10.03, -66.82], [7.36, -9.0, -59.56], [14.57, -5.95, -53.93]];
/// Digit widths used when a recording has none (thumb..pinky), mm.
pub const DEFAULT_DIGIT_WIDTHS_MM: [f64; 5] = [19.43, 18.56, 18.23, 17.35, 15.41];
/// Largest proximal-to-distal bend of a digit counted as extended, degrees.
pub const EXTENDED_MAX_BEND_DEG: f64 = 45.0;
/// Clamp of the hand size ratio.
pub const HAND_SCALE_RANGE: (f64, f64) = (0.6, 1.6);

/// Vectors no longer than this (mm, or for unit vectors, dimensionless) have no direction.
pub(crate) const MIN_NORM: f64 = 1e-9;

/// `a` made orthogonal to the unit vector `u`, normalised.
fn orthogonal_to(a: Vec3, u: Vec3) -> Option<Vec3> {
    normalize(sub(a, scale(u, dot(a, u))), MIN_NORM)
}

/// A right-handed orthonormal basis (the columns of a rotation matrix).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Basis {
    /// x axis.
    pub x: Vec3,
    /// y axis.
    pub y: Vec3,
    /// z axis.
    pub z: Vec3,
}

impl Basis {
    /// The LeapC palm basis {normal × direction, −normal, −direction}; the normal is made
    /// orthogonal to the direction. `None` if they are zero or parallel.
    pub fn palm(normal: Vec3, direction: Vec3) -> Option<Basis> {
        let d = normalize(direction, MIN_NORM)?;
        let n = orthogonal_to(normal, d)?;
        Some(Basis { x: cross(n, d), y: scale(n, -1.0), z: scale(d, -1.0) })
    }

    /// Unit palm normal (−y).
    pub fn normal(&self) -> Vec3 {
        scale(self.y, -1.0)
    }

    /// Unit palm direction (−z).
    pub fn direction(&self) -> Vec3 {
        scale(self.z, -1.0)
    }

    /// A bone basis: −z along `bone_dir` (unit), x from the palm's x axis (see module docs).
    pub fn bone(bone_dir: Vec3, palm: &Basis) -> Basis {
        let z = scale(bone_dir, -1.0);
        if let Some(x) = orthogonal_to(palm.x, z) {
            return Basis { x, y: cross(z, x), z };
        }
        // The bone lies along the palm's x axis: take the dorsal direction instead.
        match orthogonal_to(palm.y, z) {
            Some(y) => Basis { x: cross(y, z), y, z },
            None => *palm,
        }
    }

    /// From Leap's `[xBasis, yBasis, zBasis]` rows (left hands have x flipped, a left-handed
    /// basis): keeps z and y, rebuilds x = y × z so the result is a rotation for both hands.
    pub fn from_leap_rows(rows: [Vec3; 3]) -> Option<Basis> {
        let z = normalize(rows[2], MIN_NORM)?;
        let y = orthogonal_to(rows[1], z)?;
        Some(Basis { x: cross(y, z), y, z })
    }

    /// Expresses palm-frame coordinates `v` in the sensor frame.
    pub fn apply(&self, v: Vec3) -> Vec3 {
        add(add(scale(self.x, v[0]), scale(self.y, v[1])), scale(self.z, v[2]))
    }

    /// The unit quaternion (w, x, y, z) of this basis, with w ≥ 0.
    pub fn quaternion(&self) -> Quat {
        let (m00, m01, m02) = (self.x[0], self.y[0], self.z[0]);
        let (m10, m11, m12) = (self.x[1], self.y[1], self.z[1]);
        let (m20, m21, m22) = (self.x[2], self.y[2], self.z[2]);
        let trace = m00 + m11 + m22;
        let q = if trace > 0.0 {
            let s = (trace + 1.0).sqrt() * 2.0;
            [s / 4.0, (m21 - m12) / s, (m02 - m20) / s, (m10 - m01) / s]
        } else if m00 > m11 && m00 > m22 {
            let s = (1.0 + m00 - m11 - m22).sqrt() * 2.0;
            [(m21 - m12) / s, s / 4.0, (m01 + m10) / s, (m02 + m20) / s]
        } else if m11 > m22 {
            let s = (1.0 + m11 - m00 - m22).sqrt() * 2.0;
            [(m02 - m20) / s, (m01 + m10) / s, s / 4.0, (m12 + m21) / s]
        } else {
            let s = (1.0 + m22 - m00 - m11).sqrt() * 2.0;
            [(m10 - m01) / s, (m02 + m20) / s, (m12 + m21) / s, s / 4.0]
        };
        let n = q.iter().map(|v| v * v).sum::<f64>().sqrt();
        let sign = if q[0] < 0.0 { -1.0 } else { 1.0 };
        [sign * q[0] / n, sign * q[1] / n, sign * q[2] / n, sign * q[3] / n]
    }
}

/// Rotates `v` by the unit quaternion `q` (w, x, y, z).
pub fn rotate(q: Quat, v: Vec3) -> Vec3 {
    let u = [q[1], q[2], q[3]];
    let t = scale(cross(u, v), 2.0);
    add(add(v, scale(t, q[0])), cross(u, t))
}

/// Angle between two unit vectors, degrees.
pub(crate) fn angle_deg(a: Vec3, b: Vec3) -> f64 {
    dot(a, b).clamp(-1.0, 1.0).acos().to_degrees()
}

#[cfg(test)]
mod tests {
    use retarget::linalg::norm;

    use super::*;

    fn close(a: Vec3, b: Vec3) -> bool {
        norm(sub(a, b)) < 1e-9
    }

    #[test]
    fn quaternion_reproduces_the_basis() {
        let palm = Basis::palm([0.3, -0.9, 0.1], [0.1, 0.2, -0.97]).unwrap();
        for b in [
            palm,
            Basis::bone(normalize([0.5, -0.5, -0.7], MIN_NORM).unwrap(), &palm),
            Basis::bone(palm.x, &palm),
            Basis { x: [-1.0, 0.0, 0.0], y: [0.0, -1.0, 0.0], z: [0.0, 0.0, 1.0] },
        ] {
            assert!((dot(cross(b.x, b.y), b.z) - 1.0).abs() < 1e-9, "right-handed");
            let q = b.quaternion();
            assert!(close(rotate(q, [1.0, 0.0, 0.0]), b.x));
            assert!(close(rotate(q, [0.0, 1.0, 0.0]), b.y));
            assert!(close(rotate(q, [0.0, 0.0, 1.0]), b.z));
        }
        // Palm facing down, fingers forward (−z): the identity.
        let q = Basis::palm([0.0, -1.0, 0.0], [0.0, 0.0, -1.0]).unwrap().quaternion();
        assert!((q[0] - 1.0).abs() < 1e-12);
    }

    #[test]
    fn straight_bone_is_dorsal_up() {
        let palm = Basis::palm([0.0, -1.0, 0.0], [0.0, 0.0, -1.0]).unwrap();
        let b = Basis::bone([0.0, 0.0, -1.0], &palm);
        assert!(close(b.y, [0.0, 1.0, 0.0]) && close(b.x, [1.0, 0.0, 0.0]));
        // A left-handed Leap basis becomes the rotation with x flipped.
        let l = Basis::from_leap_rows([[-1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]).unwrap();
        assert!(close(l.x, [1.0, 0.0, 0.0]));
    }
}
