//! Forward kinematics of the Adroit from the constants in [`crate::adroit::kin`]: world poses of
//! the bodies a hand tracker would see ([`AdroitPoses`]), computed the way MuJoCo does (each
//! joint turns about its axis in the frame left by the joints before it; the arm's slides act
//! along the forearm's rest axes before its hinges turn it).
//!
//! `demonstrators`' synthesizer computes the same poses with MuJoCo itself; its tests check the two
//! agree.

use crate::adroit::{N_JOINTS, idx, kin};
use crate::frame::Vec3;
use crate::linalg::{Mat3, add, axis_angle, from_euler_xyz, mul, mul_vec, normalize, quat_to_mat, rot_x, rot_y, scale};

/// A body frame in the sim world: position (m) and orientation (columns = body axes).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BodyPose {
    /// Origin, m.
    pub pos_m: Vec3,
    /// Orientation.
    pub rot: Mat3,
}

/// The bodies along one digit.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DigitPoses {
    /// Where the sensor's metacarpal bone starts, with its frame: `lfmetacarpal` for the little
    /// finger, `thbase` for the thumb (whose metacarpal has zero length); `None` for index,
    /// middle and ring, whose metacarpals are part of the rigid palm (see
    /// [`crate::synthetic::hand_from_poses`]).
    pub metacarpal: Option<BodyPose>,
    /// `ffproximal` … / `thproximal`.
    pub proximal: BodyPose,
    /// `ffmiddle` … / `thmiddle`.
    pub middle: BodyPose,
    /// `ffdistal` … / `thdistal`.
    pub distal: BodyPose,
    /// Fingertip site (`S_fftip` … `S_thtip`), m.
    pub tip_m: Vec3,
}

/// World poses of the arm and hand bodies; digits in the sensor's order (thumb, index, middle,
/// ring, little).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AdroitPoses {
    /// `forearm` (after the six arm joints).
    pub forearm: BodyPose,
    /// `wrist` (after WRJ1).
    pub wrist: BodyPose,
    /// `palm` (after WRJ0).
    pub palm: BodyPose,
    /// Thumb, index, middle, ring, little.
    pub digits: [DigitPoses; 5],
}

/// The forearm's rest orientation in the world (from [`kin::FOREARM_EULER`]).
pub fn forearm_rest() -> Mat3 {
    from_euler_xyz(kin::FOREARM_EULER)
}

/// The LFJ4 axis, normalised.
pub fn lfj4_axis() -> Vec3 {
    normalize(kin::LFJ4_AXIS, 0.0).unwrap_or([0.0, 0.0, 1.0])
}

/// `thbase`'s rest orientation in `palm`.
pub fn thbase_rest() -> Mat3 {
    quat_to_mat(kin::THBASE_QUAT)
}

fn child(parent: &BodyPose, offset: Vec3, turn: Mat3) -> BodyPose {
    BodyPose { pos_m: add(parent.pos_m, mul_vec(&parent.rot, offset)), rot: mul(&parent.rot, &turn) }
}

fn tip(body: &BodyPose, len: f64) -> Vec3 {
    add(body.pos_m, scale([body.rot[0][2], body.rot[1][2], body.rot[2][2]], len))
}

/// Forearm, wrist and palm for the arm joints `q[0..6]` and wrist joints `q[6..8]`.
pub fn arm_poses(q: &[f64; N_JOINTS]) -> (BodyPose, BodyPose, BodyPose) {
    let r0 = forearm_rest();
    let forearm = BodyPose {
        pos_m: add(kin::FOREARM_POS, mul_vec(&r0, [q[idx::ARTX], q[idx::ARTY], q[idx::ARTZ]])),
        rot: mul(&r0, &from_euler_xyz([q[idx::ARRX], q[idx::ARRY], q[idx::ARRZ]])),
    };
    let wrist = child(&forearm, kin::WRIST_POS, rot_y(q[idx::WRJ1]));
    let palm = child(&wrist, kin::PALM_POS, rot_x(q[idx::WRJ0]));
    (forearm, wrist, palm)
}

/// The four-joint fingers (J3 about y, then J2, J1, J0 about x) from their knuckle frame.
fn finger(knuckle: &BodyPose, j: &[f64]) -> DigitPoses {
    let proximal = BodyPose { pos_m: knuckle.pos_m, rot: mul(&mul(&knuckle.rot, &rot_y(j[0])), &rot_x(j[1])) };
    let middle = child(&proximal, [0.0, 0.0, kin::PROXIMAL_LEN], rot_x(j[2]));
    let distal = child(&middle, [0.0, 0.0, kin::MIDDLE_LEN], rot_x(j[3]));
    DigitPoses { metacarpal: None, proximal, middle, distal, tip_m: tip(&distal, kin::DISTAL_TIP_LEN) }
}

/// World poses of every tracked body for the 30 joints (qpos order).
pub fn poses_from_joints(q: &[f64; N_JOINTS]) -> AdroitPoses {
    let (forearm, wrist, palm) = arm_poses(q);
    let knuckle =
        |k: usize| BodyPose { pos_m: add(palm.pos_m, mul_vec(&palm.rot, kin::KNUCKLE_POS[k])), rot: palm.rot };
    let ff = finger(&knuckle(0), &q[idx::FFJ3..idx::FFJ3 + 4]);
    let mf = finger(&knuckle(1), &q[idx::MFJ3..idx::MFJ3 + 4]);
    let rf = finger(&knuckle(2), &q[idx::RFJ3..idx::RFJ3 + 4]);
    let lf_meta = child(&palm, kin::LF_METACARPAL_POS, axis_angle(lfj4_axis(), q[idx::LFJ4]));
    let lf_knuckle = child(&lf_meta, kin::LF_KNUCKLE_POS, crate::linalg::IDENTITY);
    let lf = DigitPoses { metacarpal: Some(lf_meta), ..finger(&lf_knuckle, &q[idx::LFJ3..idx::LFJ3 + 4]) };

    let base = child(&palm, kin::THBASE_POS, mul(&thbase_rest(), &axis_angle(kin::THJ4_AXIS, q[idx::THJ4])));
    let proximal = child(&base, [0.0; 3], rot_x(q[idx::THJ3]));
    let middle = child(&proximal, [0.0, 0.0, kin::TH_PROXIMAL_LEN], mul(&rot_x(q[idx::THJ2]), &rot_y(q[idx::THJ1])));
    let distal = child(&middle, [0.0, 0.0, kin::TH_MIDDLE_LEN], rot_y(q[idx::THJ0]));
    let th =
        DigitPoses { metacarpal: Some(base), proximal, middle, distal, tip_m: tip(&distal, kin::TH_DISTAL_TIP_LEN) };
    AdroitPoses { forearm, wrist, palm, digits: [th, ff, mf, rf, lf] }
}

/// The palm point the sensor's palm position stands for ([`kin::PALM_CENTER`]), in the world.
pub fn palm_center(palm: &BodyPose) -> Vec3 {
    add(palm.pos_m, mul_vec(&palm.rot, kin::PALM_CENTER))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_rest_pose_points_the_hand_forward_palm_down() {
        let p = poses_from_joints(&[0.0; N_JOINTS]);
        // Fingers along world +y, palm facing −z (down), thumb toward world −x.
        let z = [p.palm.rot[0][2], p.palm.rot[1][2], p.palm.rot[2][2]];
        let y = [p.palm.rot[0][1], p.palm.rot[1][1], p.palm.rot[2][1]];
        assert!(z[1] > 0.999 && y[2] > 0.999, "z {z:?} y {y:?}");
        assert!(p.digits[0].tip_m[0] < p.digits[4].tip_m[0], "thumb left of the little finger");
        // Palm body origin: forearm at y = −0.7 plus 0.396 + 0.034 forward, at z = 0.2.
        assert!((p.palm.pos_m[1] - (-0.7 + 0.43)).abs() < 1e-3 && (p.palm.pos_m[2] - 0.2).abs() < 1e-3);
    }

    #[test]
    fn flexion_bends_a_finger_toward_the_palm() {
        let mut q = [0.0; N_JOINTS];
        let straight = poses_from_joints(&q).digits[1].tip_m;
        q[idx::FFJ3 + 1] = 1.0;
        let bent = poses_from_joints(&q).digits[1].tip_m;
        assert!(bent[2] < straight[2] - 0.03, "the tip goes down (the palm faces down)");
    }
}
