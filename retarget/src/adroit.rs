//! What retargeting knows about the Adroit hand: joint names and indices, joint limits and
//! actuator ranges of all 30 joints ([`AdroitLimits`]; a task model with fewer arm joints is
//! [`crate::joints::ModelJoints`]), and the kinematic constants of the model ([`kin`]).
//!
//! The crate does not load the model: the caller hands in the limits (`sim` reads them from
//! MuJoCo), and [`AdroitLimits::DEFAULT`] plus [`kin`] are copied from `adroit_model.xml` and
//! `adroit_relocate.xml` (gymnasium-robotics 1.4.2) for tests and pure use; `demonstrators`' tests check
//! both against the compiled model.

use serde::{Deserialize, Serialize};

/// Number of actuated joints (6 arm + 24 hand), in qpos order.
pub const N_JOINTS: usize = 30;

/// The 30 actuated joints in qpos order (= actuator order), as named in the model.
pub const JOINT_NAMES: [&str; N_JOINTS] = [
    "ARTx", "ARTy", "ARTz", "ARRx", "ARRy", "ARRz", "WRJ1", "WRJ0", "FFJ3", "FFJ2", "FFJ1", "FFJ0", "MFJ3", "MFJ2",
    "MFJ1", "MFJ0", "RFJ3", "RFJ2", "RFJ1", "RFJ0", "LFJ4", "LFJ3", "LFJ2", "LFJ1", "LFJ0", "THJ4", "THJ3", "THJ2",
    "THJ1", "THJ0",
];

/// Index of each joint in qpos order.
#[allow(missing_docs)]
pub mod idx {
    pub const ARTX: usize = 0;
    pub const ARTY: usize = 1;
    pub const ARTZ: usize = 2;
    pub const ARRX: usize = 3;
    pub const ARRY: usize = 4;
    pub const ARRZ: usize = 5;
    pub const WRJ1: usize = 6;
    pub const WRJ0: usize = 7;
    /// J3 of index, middle, ring (J2, J1, J0 follow each).
    pub const FFJ3: usize = 8;
    pub const MFJ3: usize = 12;
    pub const RFJ3: usize = 16;
    pub const LFJ4: usize = 20;
    pub const LFJ3: usize = 21;
    pub const THJ4: usize = 25;
    pub const THJ3: usize = 26;
    pub const THJ2: usize = 27;
    pub const THJ1: usize = 28;
    pub const THJ0: usize = 29;
    /// First hand joint (the 24 hand joints are `HAND_START..30`).
    pub const HAND_START: usize = 6;
}

/// The 22 hand joints a hand tracker observes: the 24 hand joints except the two rolls THJ4
/// and LFJ4, which are filled in (see [`crate::pose`]).
pub const OBSERVABLE_HAND_JOINTS: [usize; 22] =
    [6, 7, 8, 9, 10, 11, 12, 13, 14, 15, 16, 17, 18, 19, 21, 22, 23, 24, 26, 27, 28, 29];

/// Joint limits and actuator control ranges of the 30 actuated joints, qpos order, in m (the
/// three slides) or rad.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct AdroitLimits {
    /// `jnt_range` (lo, hi).
    pub joint_range: [[f64; 2]; N_JOINTS],
    /// `actuator_ctrlrange` (lo, hi); ctrl = mid + a·rng with mid = (lo+hi)/2, rng = (hi−lo)/2.
    pub ctrl_range: [[f64; 2]; N_JOINTS],
}

/// A limits table that does not describe the Adroit's 30 joints.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum LimitsError {
    /// Wrong number of entries.
    #[error("{what}: expected {expected} entries, got {got}")]
    Count {
        /// Which list.
        what: &'static str,
        /// 30 (or the model's joint count, for its range lists).
        expected: usize,
        /// What was given.
        got: usize,
    },
    /// A name out of qpos order.
    #[error("joint {index}: expected {expected}, got {got:?}")]
    Name {
        /// Position in the list.
        index: usize,
        /// The name expected there.
        expected: &'static str,
        /// The name given.
        got: String,
    },
    /// A joint name that is not one of the Adroit's 30 ([`JOINT_NAMES`]).
    #[error("joint {index}: `{name}` is not an Adroit joint (the Adroit's are {JOINT_NAMES:?})")]
    UnknownJoint {
        /// Position in the model's list.
        index: usize,
        /// The name given.
        name: String,
    },
    /// A joint named twice.
    #[error("joint {name} is named twice in the model's joint list")]
    DuplicateJoint {
        /// The name.
        name: &'static str,
    },
    /// Hand joints the model lacks (every Adroit task model actuates all 24).
    #[error("the model lacks the hand joints {names:?}: every Adroit task model actuates all 24")]
    MissingHandJoints {
        /// The missing names, in [`JOINT_NAMES`] order.
        names: Vec<&'static str>,
    },
    /// A range that is not finite or not increasing.
    #[error("{what} of {joint}: [{lo}, {hi}] {reason}")]
    Range {
        /// `joint_range` or `ctrl_range`.
        what: &'static str,
        /// Joint name.
        joint: &'static str,
        /// Low end.
        lo: f64,
        /// High end.
        hi: f64,
        /// What is wrong.
        reason: &'static str,
    },
}

impl AdroitLimits {
    /// The model's values (adroit_model.xml joint ranges, adroit_assets.xml / adroit_relocate.xml
    /// actuator ctrlranges; THJ4 has no ctrlrange and takes the class default [-1, 1]).
    pub const DEFAULT: AdroitLimits = AdroitLimits {
        joint_range: [
            [-0.25, 0.25],
            [0.0, 0.2],
            [-0.3, 0.5],
            [-0.75, 0.75],
            [-0.75, 0.75],
            [-0.75, 0.75],
            [-0.524, 0.175],
            [-0.785, 0.611],
            [-0.436, 0.436],
            [0.0, 1.571],
            [0.0, 1.571],
            [0.0, 1.571],
            [-0.436, 0.436],
            [0.0, 1.571],
            [0.0, 1.571],
            [0.0, 1.571],
            [-0.436, 0.436],
            [0.0, 1.571],
            [0.0, 1.571],
            [0.0, 1.571],
            [0.0, 0.698],
            [-0.436, 0.436],
            [0.0, 1.571],
            [0.0, 1.571],
            [0.0, 1.571],
            [-1.047, 1.047],
            [0.0, 1.309],
            [-0.262, 0.262],
            [-0.524, 0.524],
            [-1.571, 0.0],
        ],
        ctrl_range: [
            [-0.25, 0.25],
            [0.0, 0.2],
            [-0.3, 0.5],
            [-0.75, 0.75],
            [-0.75, 0.75],
            [-0.75, 0.75],
            [-0.524, 0.175],
            [-0.79, 0.61],
            [-0.44, 0.44],
            [0.0, 1.6],
            [0.0, 1.6],
            [0.0, 1.6],
            [-0.44, 0.44],
            [0.0, 1.6],
            [0.0, 1.6],
            [0.0, 1.6],
            [-0.44, 0.44],
            [0.0, 1.6],
            [0.0, 1.6],
            [0.0, 1.6],
            [0.0, 0.7],
            [-0.44, 0.44],
            [0.0, 1.6],
            [0.0, 1.6],
            [0.0, 1.6],
            [-1.0, 1.0],
            [0.0, 1.3],
            [-0.26, 0.26],
            [-0.52, 0.52],
            [-1.571, 0.0],
        ],
    };

    /// A table from the caller's data: `names` must be [`JOINT_NAMES`] in order (an Adroit model
    /// lists them so), both range lists 30 long, every range finite with lo < hi.
    pub fn new<S: AsRef<str>>(
        names: &[S],
        joint_range: &[(f64, f64)],
        ctrl_range: &[(f64, f64)],
    ) -> Result<Self, LimitsError> {
        let count = |what, got| {
            if got == N_JOINTS { Ok(()) } else { Err(LimitsError::Count { what, expected: N_JOINTS, got }) }
        };
        count("names", names.len())?;
        count("joint_range", joint_range.len())?;
        count("ctrl_range", ctrl_range.len())?;
        for (i, n) in names.iter().enumerate() {
            if n.as_ref() != JOINT_NAMES[i] {
                return Err(LimitsError::Name { index: i, expected: JOINT_NAMES[i], got: n.as_ref().to_string() });
            }
        }
        let table = AdroitLimits {
            joint_range: std::array::from_fn(|i| [joint_range[i].0, joint_range[i].1]),
            ctrl_range: std::array::from_fn(|i| [ctrl_range[i].0, ctrl_range[i].1]),
        };
        table.validate()?;
        Ok(table)
    }

    /// Checks that every range is finite and increasing (for tables read with serde).
    pub fn validate(&self) -> Result<(), LimitsError> {
        for (what, ranges) in [("joint_range", &self.joint_range), ("ctrl_range", &self.ctrl_range)] {
            for (i, [lo, hi]) in ranges.iter().enumerate() {
                let reason = if !(lo.is_finite() && hi.is_finite()) {
                    "is not finite"
                } else if lo >= hi {
                    "is empty"
                } else {
                    continue;
                };
                return Err(LimitsError::Range { what, joint: JOINT_NAMES[i], lo: *lo, hi: *hi, reason });
            }
        }
        Ok(())
    }

    /// Clamps each target into its joint range (a NaN becomes the range's middle).
    pub fn clamp_targets(&self, targets: &mut [f64; N_JOINTS]) {
        for (t, [lo, hi]) in targets.iter_mut().zip(&self.joint_range) {
            *t = if t.is_nan() { 0.5 * (lo + hi) } else { t.clamp(*lo, *hi) };
        }
    }

    /// The normalised action a = (target − mid)/rng, clipped to [-1, 1].
    pub fn action_from_targets(&self, targets: &[f64; N_JOINTS]) -> [f64; N_JOINTS] {
        std::array::from_fn(|i| {
            let [lo, hi] = self.ctrl_range[i];
            let a = (targets[i] - 0.5 * (lo + hi)) / (0.5 * (hi - lo));
            if a.is_nan() { 0.0 } else { a.clamp(-1.0, 1.0) }
        })
    }

    /// ctrl = mid + a·rng (no clipping).
    pub fn targets_from_action(&self, action: &[f64; N_JOINTS]) -> [f64; N_JOINTS] {
        std::array::from_fn(|i| {
            let [lo, hi] = self.ctrl_range[i];
            0.5 * (lo + hi) + action[i] * 0.5 * (hi - lo)
        })
    }
}

impl Default for AdroitLimits {
    fn default() -> Self {
        AdroitLimits::DEFAULT
    }
}

/// Kinematic constants of the model (m, rad, unit axes; positions in the parent body's frame).
///
/// Frames of the hand bodies: z runs along the hand toward the fingertips, y is dorsal (the
/// palm faces −y), x points to the thumb side. Finger flexion joints turn about +x (flexion
/// takes z toward −y); knuckle abduction J3 turns about +y (positive toward the thumb).
pub mod kin {
    /// `forearm` body position in the world (adroit_relocate.xml).
    pub const FOREARM_POS: [f64; 3] = [0.0, -0.7, 0.2];
    /// `forearm` body orientation, MuJoCo `euler` (intrinsic x-y-z): the forearm's z points to
    /// world +y (away from the demonstrator), its y to world +z (up), its x to world −x.
    #[allow(clippy::approx_constant)] // the model writes 3.14, not π
    pub const FOREARM_EULER: [f64; 3] = [-1.57, 0.0, 3.14];
    /// `wrist` body in `forearm` (joint WRJ1 about y).
    pub const WRIST_POS: [f64; 3] = [0.0, 0.0, 0.396];
    /// `palm` body in `wrist` (joint WRJ0 about x).
    pub const PALM_POS: [f64; 3] = [0.0, 0.0, 0.034];
    /// Knuckle bodies of index, middle, ring in `palm` (J3 about y, then J2 about x).
    pub const KNUCKLE_POS: [[f64; 3]; 3] = [[0.033, 0.0, 0.095], [0.011, 0.0, 0.099], [-0.011, 0.0, 0.095]];
    /// `lfmetacarpal` in `palm` (joint LFJ4).
    pub const LF_METACARPAL_POS: [f64; 3] = [-0.017, 0.0, 0.044];
    /// LFJ4 axis in `lfmetacarpal` (as written; MuJoCo normalises it).
    pub const LFJ4_AXIS: [f64; 3] = [0.570977, 0.0, 0.820966];
    /// `lfknuckle` in `lfmetacarpal`.
    pub const LF_KNUCKLE_POS: [f64; 3] = [-0.017, 0.0, 0.044];
    /// Proximal → middle body offset (z) of every finger.
    pub const PROXIMAL_LEN: f64 = 0.045;
    /// Middle → distal body offset (z).
    pub const MIDDLE_LEN: f64 = 0.025;
    /// Distal body → fingertip site (`S_fftip` …) offset (z).
    pub const DISTAL_TIP_LEN: f64 = 0.026;
    /// `thbase` in `palm`.
    pub const THBASE_POS: [f64; 3] = [0.034, -0.009, 0.029];
    /// `thbase` orientation in `palm` (w, x, y, z): 45° about y.
    pub const THBASE_QUAT: [f64; 4] = [0.923956, 0.0, 0.382499, 0.0];
    /// THJ4 axis in `thbase`.
    pub const THJ4_AXIS: [f64; 3] = [0.0, 0.0, -1.0];
    /// `thproximal` → `thhub` (z); THJ3 about x at thbase, THJ2 about x and THJ1 about y at thhub.
    pub const TH_PROXIMAL_LEN: f64 = 0.038;
    /// `thmiddle` → `thdistal` (z); THJ0 about y.
    pub const TH_MIDDLE_LEN: f64 = 0.032;
    /// `thdistal` → `S_thtip` (z).
    pub const TH_DISTAL_TIP_LEN: f64 = 0.0275;
    /// The point of the palm the sensor's palm position stands for, in `palm` (a convention of
    /// this crate: under the middle finger, halfway from the palm body origin to the knuckles).
    pub const PALM_CENTER: [f64; 3] = [0.011, 0.0, 0.05];
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_default_table_is_valid_and_maps_mid_to_zero() {
        let l = AdroitLimits::DEFAULT;
        l.validate().unwrap();
        let names: Vec<&str> = JOINT_NAMES.to_vec();
        let jr: Vec<(f64, f64)> = l.joint_range.iter().map(|r| (r[0], r[1])).collect();
        let cr: Vec<(f64, f64)> = l.ctrl_range.iter().map(|r| (r[0], r[1])).collect();
        assert_eq!(AdroitLimits::new(&names, &jr, &cr).unwrap(), l);
        let mid = l.targets_from_action(&[0.0; N_JOINTS]);
        assert!((mid[1] - 0.1).abs() < 1e-15 && (mid[9] - 0.8).abs() < 1e-15);
        let a = l.action_from_targets(&l.targets_from_action(&[0.4; N_JOINTS]));
        assert!(a.iter().all(|x| (x - 0.4).abs() < 1e-12));
    }

    #[test]
    fn bad_tables_are_refused_with_the_joint_named() {
        let l = AdroitLimits::DEFAULT;
        let jr: Vec<(f64, f64)> = l.joint_range.iter().map(|r| (r[0], r[1])).collect();
        let mut names: Vec<&str> = JOINT_NAMES.to_vec();
        names.swap(0, 1);
        let e = AdroitLimits::new(&names, &jr, &jr).unwrap_err();
        assert!(e.to_string().contains("expected ARTx"), "{e}");
        let e = AdroitLimits::new(&JOINT_NAMES[..29], &jr, &jr).unwrap_err();
        assert!(matches!(e, LimitsError::Count { what: "names", got: 29, .. }));
        let mut bad = jr.clone();
        bad[9] = (1.0, 0.0);
        let e = AdroitLimits::new(&JOINT_NAMES, &bad, &jr).unwrap_err();
        assert!(e.to_string().contains("FFJ2") && e.to_string().contains("empty"), "{e}");
    }

    #[test]
    fn clamping_and_actions_stay_in_range() {
        let l = AdroitLimits::DEFAULT;
        let mut t = [f64::NAN; N_JOINTS];
        t[0] = 10.0;
        t[1] = -10.0;
        l.clamp_targets(&mut t);
        assert_eq!(t[0], 0.25);
        assert_eq!(t[1], 0.0);
        assert!((t[2] - 0.1).abs() < 1e-15, "NaN → middle of the range");
        // THJ4's joint range exceeds its ctrlrange: the action still clips to 1.
        let mut t = [0.0; N_JOINTS];
        t[idx::THJ4] = 1.047;
        assert_eq!(l.action_from_targets(&t)[idx::THJ4], 1.0);
    }
}
