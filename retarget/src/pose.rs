//! The geometric mapping of one tracked hand onto the Adroit's 30 joints ([`joints_from_hand`]).
//! Stateless: filtering and lost-hand handling live in [`crate::Retargeter`].
//!
//! All angles come from bone directions (positions only for the palm's travel and the thumb's
//! opposition), so the size of the hand does not matter. With the palm frame P (z = palm
//! direction, y = −palm normal, x = y × z: toward the thumb for a right hand):
//!
//! - **Index, middle, ring** (closed form): the finger's flexion plane normal n is the direction
//!   of y×d₁ + d₁×d₂ + d₂×d₃ (dᵢ: proximal, intermediate, distal bone directions in P; each term
//!   is a positive multiple of n for the Adroit's kinematics), kept in the palm plane.
//!   J3 (abduction about the palm normal, + toward the thumb) is the angle of n from P's x;
//!   J2 (MCP) is the signed angle in the flexion plane from the abducted palm direction to d₁,
//!   J1 (PIP) from d₁ to d₂, J0 (DIP) from d₂ to d₃. The Adroit's index–ring metacarpals are its
//!   rigid palm, so MCP flexion is measured from the palm, not from the sensor's metacarpal.
//! - **Little finger** (LFJ4 cup, LFJ3..LFJ0) and **thumb** (THJ4..THJ0): a bounded
//!   Levenberg–Marquardt fit of the Adroit chain to the three bone directions
//!   (module `chain`), started from a closed form, with a weak prior on the joint the sensor
//!   sees least:
//!   - *LFJ4 cup model* (the prior's mean): LFJ4 = hi · clamp(0.75·f + 0.25·t, 0, 1), with
//!     f = mean(LFJ2, LFJ1, LFJ0)/(π/2) the little finger's flexion and t = clamp(LFJ3/0.436, 0, 1)
//!     its spread toward the ring finger (a closing, cupping hand);
//!   - *THJ4 opposition model*: THJ4 = hi · clamp(s, 0, 1), with s the fraction of the way the
//!     thumb tip has crossed the palm, along P's −x, from the index knuckle toward the little
//!     finger's knuckle.
//!
//!   In the Adroit THJ4 turns the thumb's CMC about its rest axis: once THJ3 lifts the thumb off
//!   that axis, THJ4 is the azimuth of the thumb metacarpal and the bones fix it; for a thumb
//!   lying on the axis it is a pure roll no sensor sees, and the prior decides. LFJ4 tilts the
//!   little finger's flexion plane, which the bones show when the finger is bent; straight, it
//!   trades off against LFJ2 and the prior decides. Prior weights: [`MappingConfig`].
//! - **Wrist**: the forearm frame F has z along the arm bone (elbow → wrist) and y = z × Pₓ
//!   (the Adroit's wrist, WRJ1 about y then WRJ0 about x, keeps the palm's x normal to the
//!   forearm's y, which fixes the forearm's roll). With z_P in F = (cos b sin a, −sin b,
//!   cos b cos a): WRJ1 = a, WRJ0 = b.
//! - **Arm rotation**: ARRx, ARRy, ARRz are the intrinsic x-y-z angles of Nᵀ·F (N: calibrated
//!   neutral forearm), so the Adroit's forearm is R0·Nᵀ·F in the world. When the wrist hits a
//!   limit, F is turned by the excess so the palm keeps its orientation.
//! - **Arm translation**: ARTx..ARTz place the Adroit's palm centre at
//!   [`SensorMap::palm_to_sim_m`] of the palm position, given the arm rotation and wrist just
//!   found (exact inverse kinematics of the arm's slides).
//!
//! Calibration offsets are subtracted from the hand joints; then every target is clamped to its
//! joint range.

use serde::{Deserialize, Serialize};

use crate::adroit::{AdroitLimits, JOINT_NAMES, N_JOINTS, idx};
use crate::calibration::Calibration;
use crate::chain::{Chain, Prior};
use crate::config::MappingConfig;
use crate::frame::{Bone, Hand, Vec3};
use crate::kinematics::{arm_poses, forearm_rest, lfj4_axis, palm_center, thbase_rest};
use crate::linalg::{
    Mat3, axis_angle, col, cross, dot, euler_xyz, frame_from_zy, from_cols, mul, normalize, quat_to_mat, rot_x, rot_y,
    rot_z, signed_angle, sub, tmul_vec, transpose,
};
use crate::sensor::SensorMap;

/// 30 joint targets in qpos order: m for ARTx..ARTz, rad for the rest.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(transparent)]
pub struct JointTargets(pub [f64; N_JOINTS]);

impl JointTargets {
    /// The target of the joint named `name` (as in [`JOINT_NAMES`]).
    pub fn get(&self, name: &str) -> Option<f64> {
        JOINT_NAMES.iter().position(|n| *n == name).map(|i| self.0[i])
    }

    /// (name, value) pairs in qpos order.
    pub fn named(&self) -> impl Iterator<Item = (&'static str, f64)> + '_ {
        JOINT_NAMES.iter().copied().zip(self.0.iter().copied())
    }
}

/// Largest iteration count of the chain fits (they converge in a handful on clean data).
const FIT_ITERATIONS: usize = 30;

/// A thumb metacarpal lifted less than this off the thumb's rest axis gives no azimuth for the
/// closed-form start (sin THJ3).
const THUMB_AZIMUTH_MIN_SIN: f64 = 0.1;

/// The solver: a calibration and mapping settings, with everything derived from them cached.
#[derive(Debug, Clone)]
pub(crate) struct Solver {
    pub map: SensorMap,
    pub mapping: MappingConfig,
    pub limits: AdroitLimits,
    pub calib: Calibration,
    neutral_forearm: Mat3,
    thumb: Chain<5>,
    little: Chain<5>,
}

impl Solver {
    pub fn new(calib: &Calibration, mapping: &MappingConfig, limits: &AdroitLimits) -> Self {
        let off = |j: usize| calib.offset_rad(j);
        let bounds = |first: usize| -> [[f64; 2]; 5] {
            std::array::from_fn(|k| {
                let [lo, hi] = limits.joint_range[first + k];
                [lo + off(first + k), hi + off(first + k)]
            })
        };
        let x = [1.0, 0.0, 0.0];
        let y = [0.0, 1.0, 0.0];
        let thumb = Chain {
            base: thbase_rest(),
            axes: [crate::adroit::kin::THJ4_AXIS, x, x, y, y],
            bone_after: [1, 3, 4],
            bounds: bounds(idx::THJ4),
        };
        let little = Chain {
            base: crate::linalg::IDENTITY,
            axes: [lfj4_axis(), y, x, x, x],
            bone_after: [2, 3, 4],
            bounds: bounds(idx::LFJ4),
        };
        Solver {
            map: SensorMap::new(calib, mapping),
            mapping: mapping.clone(),
            limits: limits.clone(),
            calib: calib.clone(),
            neutral_forearm: quat_to_mat(calib.neutral_forearm),
            thumb,
            little,
        }
    }

    /// The joints before calibration offsets and clamping (what a neutral hand reads during
    /// calibration); the arm part is computed as usual.
    pub fn raw(&self, hand: &Hand) -> [f64; N_JOINTS] {
        let mut q = [0.0; N_JOINTS];
        let pf = palm_frame(hand);
        let dirs = |digit: usize| bone_dirs(&pf, &hand.digits[digit].bones);

        for (digit, first) in [(1, idx::FFJ3), (2, idx::MFJ3), (3, idx::RFJ3)] {
            q[first..first + 4].copy_from_slice(&finger_closed_form(&dirs(digit)));
        }
        let lf = self.little_finger(&dirs(4));
        q[idx::LFJ4..idx::LFJ4 + 5].copy_from_slice(&lf);
        let th = self.thumb(hand, &pf, &dirs(0));
        q[idx::THJ4..idx::THJ4 + 5].copy_from_slice(&th);

        let forearm = forearm_frame(hand, &pf);
        let rel = mul(&transpose(&forearm), &pf);
        let z = col(&rel, 2);
        q[idx::WRJ1] = z[0].atan2(z[2]);
        q[idx::WRJ0] = (-z[1]).atan2(z[0].hypot(z[2]));
        self.arm(hand, &pf, &mut q);
        q
    }

    /// The 30 clamped joint targets.
    pub fn solve(&self, hand: &Hand) -> [f64; N_JOINTS] {
        let mut q = self.raw(hand);
        for (j, v) in q.iter_mut().enumerate().skip(idx::HAND_START) {
            *v -= self.calib.offset_rad(j);
        }
        self.limits.clamp_targets(&mut q);
        q
    }

    /// Arm rotation and translation, given the raw wrist angles in `q`; writes q[0..6] and
    /// leaves the wrist raw.
    fn arm(&self, hand: &Hand, pf: &Mat3, q: &mut [f64; N_JOINTS]) {
        // The wrist the Adroit will take (calibrated, clamped), and the forearm that keeps the
        // palm's orientation with it.
        let clamp = |j: usize, v: f64| {
            let [lo, hi] = self.limits.joint_range[j];
            (v - self.calib.offset_rad(j)).clamp(lo, hi)
        };
        let (a, b) = (clamp(idx::WRJ1, q[idx::WRJ1]), clamp(idx::WRJ0, q[idx::WRJ0]));
        let (a_raw, b_raw) = (a + self.calib.offset_rad(idx::WRJ1), b + self.calib.offset_rad(idx::WRJ0));
        let forearm = mul(pf, &transpose(&mul(&rot_y(a_raw), &rot_x(b_raw))));
        let arr = euler_xyz(&mul(&transpose(&self.neutral_forearm), &forearm));
        let mut cmd = [0.0; N_JOINTS];
        for k in 0..3 {
            let [lo, hi] = self.limits.joint_range[idx::ARRX + k];
            cmd[idx::ARRX + k] = arr[k].clamp(lo, hi);
            q[idx::ARRX + k] = arr[k];
        }
        cmd[idx::WRJ1] = a;
        cmd[idx::WRJ0] = b;
        let (_, _, palm) = arm_poses(&cmd);
        let target = self.map.palm_to_sim_m(hand.palm.position_mm);
        let art = tmul_vec(&forearm_rest(), sub(target, palm_center(&palm)));
        q[idx::ARTX..idx::ARTX + 3].copy_from_slice(&art);
    }

    fn little_finger(&self, d: &[Vec3; 3]) -> [f64; 5] {
        let off = |k: usize| self.calib.offset_rad(idx::LFJ4 + k);
        let first = finger_closed_form(d);
        let hi = self.limits.joint_range[idx::LFJ4][1];
        let model =
            little_cup_model_rad([first[0] - off(1), first[1] - off(2), first[2] - off(3), first[3] - off(4)], hi)
                + off(0);
        // Start: the cup model, the other joints in the frame it implies.
        let r = axis_angle(lfj4_axis(), model);
        let local = d.map(|v| tmul_vec(&r, v));
        let j = finger_closed_form(&local);
        let init = [model, j[0], j[1], j[2], j[3]];
        let prior =
            Prior { weight: [self.mapping.little_cup_prior, 0.0, 0.0, 0.0, 0.0], mean: [model, 0.0, 0.0, 0.0, 0.0] };
        self.little.fit(init, d, &prior, FIT_ITERATIONS)
    }

    fn thumb(&self, hand: &Hand, pf: &Mat3, d: &[Vec3; 3]) -> [f64; 5] {
        let off = |k: usize| self.calib.offset_rad(idx::THJ4 + k);
        let s = opposition_in_frame(hand, pf);
        let model = self.limits.joint_range[idx::THJ4][1] * s.clamp(0.0, 1.0) + off(0);

        // Closed-form start in the thumb base frame: THJ3 is the metacarpal's angle off the base
        // axis, THJ4 its azimuth (d₁ = (−sin θ4 sin θ3, −cos θ4 sin θ3, cos θ3)).
        let b = self.thumb.bounds;
        let base = thbase_rest();
        let local = d.map(|v| tmul_vec(&base, v));
        let th3 = local[0][2].clamp(-1.0, 1.0).acos().clamp(b[1][0], b[1][1]);
        let th4 = if th3.sin() > THUMB_AZIMUTH_MIN_SIN { (-local[0][0]).atan2(-local[0][1]) } else { model };
        let th4 = th4.clamp(b[0][0], b[0][1]);
        let f1 = mul(&rot_z(-th4), &rot_x(th3));
        let d2 = tmul_vec(&f1, local[1]);
        let th1 = d2[0].clamp(-1.0, 1.0).asin().clamp(b[3][0], b[3][1]);
        let th2 = (-d2[1]).atan2(d2[2]).clamp(b[2][0], b[2][1]);
        let f2 = mul(&mul(&f1, &rot_x(th2)), &rot_y(th1));
        let d3 = tmul_vec(&f2, local[2]);
        let th0 = d3[0].atan2(d3[2]).clamp(b[4][0], b[4][1]);
        let prior =
            Prior { weight: [self.mapping.thumb_roll_prior, 0.0, 0.0, 0.0, 0.0], mean: [model, 0.0, 0.0, 0.0, 0.0] };
        self.thumb.fit([th4, th3, th2, th1, th0], d, &prior, FIT_ITERATIONS)
    }

    /// Where the Adroit goes when nothing tracks: arm at the neutral translation, the rest 0.
    pub fn neutral(&self) -> [f64; N_JOINTS] {
        neutral_targets(&self.mapping, &self.limits).0
    }
}

/// The thumb's opposition, the quantity the THJ4 prior follows: how far the thumb tip has
/// crossed the palm from the index knuckle (0) toward the little finger's knuckle (1), along the
/// palm's −x (unclamped; 0 for a degenerate hand). The prior's THJ4 is `hi · clamp(s, 0, 1)`
/// plus the calibration offset, `hi` being THJ4's upper limit.
pub fn thumb_opposition(hand: &Hand) -> f64 {
    opposition_in_frame(hand, &palm_frame(hand))
}

fn opposition_in_frame(hand: &Hand, pf: &Mat3) -> f64 {
    let x = col(pf, 0);
    let k_index = hand.digits[1].bones[1].prev_joint_mm;
    let k_little = hand.digits[4].bones[1].prev_joint_mm;
    let tip = hand.digits[0].bones[3].next_joint_mm;
    let width = dot(sub(k_index, k_little), x);
    if width.abs() > 1e-6 { -dot(sub(tip, k_index), x) / width } else { 0.0 }
}

/// The LFJ4 cup model, the value the LFJ4 prior pulls toward: `hi · clamp(0.75·f + 0.25·t, 0, 1)`
/// with f = mean(LFJ2, LFJ1, LFJ0)/(π/2) and t = clamp(LFJ3/0.436, 0, 1), from the little
/// finger's other joints `[LFJ3, LFJ2, LFJ1, LFJ0]` (rad, calibration offsets removed); `hi` is
/// LFJ4's upper limit.
pub fn little_cup_model_rad(little: [f64; 4], hi: f64) -> f64 {
    let flex = (little[1] + little[2] + little[3]) / 3.0 / std::f64::consts::FRAC_PI_2;
    let spread = (little[0] / 0.436).clamp(0.0, 1.0);
    hi * (0.75 * flex + 0.25 * spread).clamp(0.0, 1.0)
}

/// The palm frame P in sensor coordinates (columns: thumb side, back of the hand, fingers).
/// From the palm's direction and normal; if those are parallel, from its orientation quaternion.
pub(crate) fn palm_frame(hand: &Hand) -> Mat3 {
    let back = [-hand.palm.normal[0], -hand.palm.normal[1], -hand.palm.normal[2]];
    frame_from_zy(hand.palm.direction, back).unwrap_or_else(|| {
        // LeapC's basis is the Adroit frame turned half a turn about y.
        let r = quat_to_mat(hand.palm.orientation);
        from_cols(col(&r, 0).map(|v| -v), col(&r, 1), col(&r, 2).map(|v| -v))
    })
}

/// Proximal, intermediate, distal directions in the palm frame; a zero-length bone takes the
/// direction before it (the palm's for the proximal).
fn bone_dirs(pf: &Mat3, bones: &[Bone; 4]) -> [Vec3; 3] {
    let mut prev = [0.0, 0.0, 1.0];
    std::array::from_fn(|k| {
        if let Some(d) = bones[k + 1].direction() {
            prev = tmul_vec(pf, d);
        }
        prev
    })
}

/// The forearm frame F (sensor coordinates): z along the arm, y = z × palm x. Falls back to the
/// palm frame (a straight wrist) when the arm bone has no length or lies along the palm's x.
pub(crate) fn forearm_frame(hand: &Hand, pf: &Mat3) -> Mat3 {
    let x_p = col(pf, 0);
    hand.arm
        .direction()
        .and_then(|z| normalize(cross(z, x_p), 1e-6).map(|y| from_cols(cross(y, z), y, z)))
        .unwrap_or(*pf)
}

/// J3, J2, J1, J0 of a four-joint finger from its bone directions in the knuckle frame.
pub(crate) fn finger_closed_form(d: &[Vec3; 3]) -> [f64; 4] {
    let y = [0.0, 1.0, 0.0];
    let sum = |a: Vec3, b: Vec3, c: Vec3| [a[0] + b[0] + c[0], a[1] + b[1] + c[1], a[2] + b[2] + c[2]];
    let v = sum(cross(y, d[0]), cross(d[0], d[1]), cross(d[1], d[2]));
    let n = normalize([v[0], 0.0, v[2]], 1e-9)
        .or_else(|| normalize([d[0][2], 0.0, -d[0][0]], 1e-9))
        .unwrap_or([1.0, 0.0, 0.0]);
    let j3 = (-n[2]).atan2(n[0]);
    let rest = [j3.sin(), 0.0, j3.cos()];
    [j3, signed_angle(rest, d[0], n), signed_angle(d[0], d[1], n), signed_angle(d[1], d[2], n)]
}

/// Targets with the arm at `neutral_arm_m` and every other joint at 0 (wrist straight, fingers
/// and thumb open), clamped to the limits.
pub fn neutral_targets(mapping: &MappingConfig, limits: &AdroitLimits) -> JointTargets {
    let mut q = [0.0; N_JOINTS];
    q[idx::ARTX..idx::ARTX + 3].copy_from_slice(&mapping.neutral_arm_m);
    limits.clamp_targets(&mut q);
    JointTargets(q)
}

/// The 30 joint targets for one hand, with the default mapping and the model's limits.
pub fn joints_from_hand(hand: &Hand, calib: &Calibration) -> JointTargets {
    joints_from_hand_with(hand, calib, &MappingConfig::default(), &AdroitLimits::DEFAULT)
}

/// [`joints_from_hand`] with explicit settings. Every target is finite and inside its joint
/// range; a hand with non-finite values (which [`Hand::validate`] refuses) yields the neutral
/// pose in the joints it spoils.
pub fn joints_from_hand_with(
    hand: &Hand,
    calib: &Calibration,
    mapping: &MappingConfig,
    limits: &AdroitLimits,
) -> JointTargets {
    let solver = Solver::new(calib, mapping, limits);
    let mut q = solver.solve(hand);
    let neutral = solver.neutral();
    for (v, n) in q.iter_mut().zip(neutral) {
        if !v.is_finite() {
            *v = n;
        }
    }
    JointTargets(q)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::adroit::OBSERVABLE_HAND_JOINTS;
    use crate::synthetic::{SynthOptions, hand_from_joints};

    /// A small deterministic generator for tests (xorshift).
    pub(crate) struct TestRng(pub u64);
    impl TestRng {
        pub fn uniform(&mut self, lo: f64, hi: f64) -> f64 {
            self.0 ^= self.0 << 13;
            self.0 ^= self.0 >> 7;
            self.0 ^= self.0 << 17;
            lo + (hi - lo) * ((self.0 >> 11) as f64 / (1u64 << 53) as f64)
        }
    }

    fn random_pose(rng: &mut TestRng) -> [f64; N_JOINTS] {
        std::array::from_fn(|i| {
            let [lo, hi] = AdroitLimits::DEFAULT.joint_range[i];
            // Keep off the very edges, where clamping would hide errors.
            let m = 0.02 * (hi - lo);
            rng.uniform(lo + m, hi - m)
        })
    }

    #[test]
    fn the_rest_hand_gives_the_neutral_targets() {
        let cal = Calibration::default();
        let neutral = neutral_targets(&MappingConfig::default(), &AdroitLimits::DEFAULT);
        let hand = hand_from_joints(&neutral.0, &SensorMap::default(), &SynthOptions::default());
        let got = joints_from_hand(&hand, &cal);
        for (i, (g, w)) in got.0.iter().zip(neutral.0).enumerate() {
            assert!((g - w).abs() < 1e-6, "{}: got {g}, want {w}", JOINT_NAMES[i]);
        }
    }

    #[test]
    fn random_poses_round_trip_through_the_pure_kinematics() {
        let cal = Calibration::default();
        let map = SensorMap::default();
        let mut rng = TestRng(0x9E37_79B9_7F4A_7C15);
        let mut worst = [0.0f64; N_JOINTS];
        for _ in 0..300 {
            let q = random_pose(&mut rng);
            let hand = hand_from_joints(&q, &map, &SynthOptions::default());
            let got = joints_from_hand(&hand, &cal);
            for i in 0..N_JOINTS {
                worst[i] = worst[i].max((got.0[i] - q[i]).abs());
            }
        }
        for (i, w) in worst.iter().enumerate() {
            eprintln!("{:5} max |error| {w:.2e}", JOINT_NAMES[i]);
        }
        // Closed-form joints are exact; the chain fits carry the weak priors' bias.
        for &i in OBSERVABLE_HAND_JOINTS.iter().chain(&[0, 1, 2, 3, 4, 5]) {
            let tol = if i >= idx::LFJ4 { 0.01 } else { 1e-9 };
            assert!(worst[i] < tol, "{}: max error {}", JOINT_NAMES[i], worst[i]);
        }
        assert!(worst[idx::THJ4] < 0.05 && worst[idx::LFJ4] < 0.05);
    }

    #[test]
    fn finger_flexion_and_abduction_read_back_in_closed_form() {
        let c = Chain::<4> {
            base: crate::linalg::IDENTITY,
            axes: [[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [1.0, 0.0, 0.0], [1.0, 0.0, 0.0]],
            bone_after: [1, 2, 3],
            bounds: [[-1.0, 1.0]; 4],
        };
        for truth in [[0.3, 0.2, 0.9, 0.4], [-0.4, 1.5, 0.0, 0.0], [0.0, 0.0, 0.0, 0.0], [0.2, -0.3, 0.5, 1.2]] {
            let got = finger_closed_form(&c.directions(&truth));
            for k in 0..4 {
                assert!((got[k] - truth[k]).abs() < 1e-12, "{truth:?} -> {got:?}");
            }
        }
    }

    #[test]
    fn garbage_but_finite_hands_stay_inside_the_limits() {
        let mut rng = TestRng(12345);
        let cal = Calibration::default();
        let map = SensorMap::default();
        let base = hand_from_joints(&[0.0; N_JOINTS], &map, &SynthOptions::default());
        let mut v = |s: f64| [rng.uniform(-s, s), rng.uniform(-s, s), rng.uniform(-s, s)];
        for k in 0..2000 {
            let mut h = base.clone();
            for d in h.digits.iter_mut() {
                for b in d.bones.iter_mut() {
                    b.prev_joint_mm = v(300.0);
                    // Some bones collapse to zero length.
                    b.next_joint_mm = if k % 7 == 0 { b.prev_joint_mm } else { v(300.0) };
                }
            }
            h.arm.prev_joint_mm = v(500.0);
            h.arm.next_joint_mm = if k % 5 == 0 { h.arm.prev_joint_mm } else { v(500.0) };
            h.palm.position_mm = v(1000.0);
            let n = normalize(v(1.0), 1e-9).unwrap_or([0.0, 1.0, 0.0]);
            h.palm.normal = n;
            h.palm.direction = if k % 3 == 0 { n } else { normalize(v(1.0), 1e-9).unwrap_or([1.0, 0.0, 0.0]) };
            let t = joints_from_hand(&h, &cal);
            for (i, x) in t.0.iter().enumerate() {
                let [lo, hi] = AdroitLimits::DEFAULT.joint_range[i];
                assert!(x.is_finite() && *x >= lo && *x <= hi, "{} = {x}", JOINT_NAMES[i]);
            }
        }
    }
}
