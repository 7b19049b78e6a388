//! [`ModelJoints`]: the actuated joints of the task model the hand drives, mapped by name onto
//! the 30 joints the mapping computes ([`JOINT_NAMES`]), and [`ModelValues`], a per-frame vector
//! in the model's order without allocating.
//!
//! The mapping ([`crate::pose`]) always computes all 30 joints (6 arm + 24 hand) from a hand; a
//! task's model has all 24 hand joints and only some of the arm (hand_dapg: relocate all six,
//! door ARTz ARRx ARRy ARRz, hammer ARRx ARRy, pen none). [`ModelJoints`] takes the model's
//! actuated joints by name, in its qpos (= actuator) order, with their ranges, and picks exactly
//! those joints out of each frame's 30. Arm joints the model lacks keep [`AdroitLimits::DEFAULT`]'s
//! ranges inside the mapping (their values are computed and dropped). A name that is not an
//! Adroit joint, a name given twice, or a hand joint missing is refused with the names.

use std::ops::Deref;

use serde::{Serialize, Serializer};

use crate::adroit::{AdroitLimits, JOINT_NAMES, LimitsError, N_JOINTS, idx};

/// The 24 hand joints, which every Adroit task model actuates.
pub const HAND_JOINT_NAMES: [&str; N_JOINTS - idx::HAND_START] = {
    let mut names = [""; N_JOINTS - idx::HAND_START];
    let mut i = 0;
    while i < names.len() {
        names[i] = JOINT_NAMES[idx::HAND_START + i];
        i += 1;
    }
    names
};

/// The actuated joints of one task model, by name, mapped onto [`JOINT_NAMES`].
#[derive(Debug, Clone, PartialEq)]
pub struct ModelJoints {
    /// Index in [`JOINT_NAMES`] of each model joint, in the model's order.
    index: Vec<usize>,
    /// The 30-joint table the mapping runs on: the model's ranges for its joints,
    /// [`AdroitLimits::DEFAULT`]'s for the arm joints it lacks.
    limits: AdroitLimits,
}

impl ModelJoints {
    /// The model's actuated joints: `names` in qpos (= actuator) order, each with its
    /// `jnt_range` and `actuator_ctrlrange`. Every one of the 24 hand joints must be there; of
    /// the arm, any. Every range finite with lo < hi.
    pub fn new<S: AsRef<str>>(
        names: &[S],
        joint_range: &[(f64, f64)],
        ctrl_range: &[(f64, f64)],
    ) -> Result<Self, LimitsError> {
        for (what, got) in [("joint_range", joint_range.len()), ("ctrl_range", ctrl_range.len())] {
            if got != names.len() {
                return Err(LimitsError::Count { what, expected: names.len(), got });
            }
        }
        let mut index = Vec::with_capacity(names.len());
        for (i, n) in names.iter().enumerate() {
            let name = n.as_ref();
            let Some(j) = JOINT_NAMES.iter().position(|k| *k == name) else {
                return Err(LimitsError::UnknownJoint { index: i, name: name.to_string() });
            };
            if index.contains(&j) {
                return Err(LimitsError::DuplicateJoint { name: JOINT_NAMES[j] });
            }
            index.push(j);
        }
        let missing: Vec<&'static str> =
            (idx::HAND_START..N_JOINTS).filter(|j| !index.contains(j)).map(|j| JOINT_NAMES[j]).collect();
        if !missing.is_empty() {
            return Err(LimitsError::MissingHandJoints { names: missing });
        }
        let mut limits = AdroitLimits::DEFAULT;
        for (k, &j) in index.iter().enumerate() {
            limits.joint_range[j] = [joint_range[k].0, joint_range[k].1];
            limits.ctrl_range[j] = [ctrl_range[k].0, ctrl_range[k].1];
        }
        limits.validate()?;
        Ok(ModelJoints { index, limits })
    }

    /// All 30 joints in [`JOINT_NAMES`] order with `limits` (relocate's model).
    pub fn all(limits: AdroitLimits) -> Self {
        ModelJoints { index: (0..N_JOINTS).collect(), limits }
    }

    /// How many joints the model actuates (its action dimension).
    pub fn len(&self) -> usize {
        self.index.len()
    }

    /// Never true (every model has the 24 hand joints); for clippy's `len` rule.
    pub fn is_empty(&self) -> bool {
        self.index.is_empty()
    }

    /// Whether these are all 30 joints in [`JOINT_NAMES`] order (relocate's model).
    pub fn is_all(&self) -> bool {
        self.index.len() == N_JOINTS && self.index.iter().enumerate().all(|(k, &j)| k == j)
    }

    /// The model's joint names, in its order.
    pub fn names(&self) -> impl ExactSizeIterator<Item = &'static str> + '_ {
        self.index.iter().map(|&j| JOINT_NAMES[j])
    }

    /// Index in [`JOINT_NAMES`] of each model joint, in the model's order.
    pub fn indices(&self) -> &[usize] {
        &self.index
    }

    /// The 30-joint table the mapping runs on (the model's ranges where it has the joint).
    pub fn limits(&self) -> &AdroitLimits {
        &self.limits
    }

    /// The model's joints' values out of a 30-joint vector, in the model's order.
    pub fn select(&self, all: &[f64; N_JOINTS]) -> ModelValues {
        let mut v = ModelValues { len: self.index.len(), values: [0.0; N_JOINTS] };
        for (k, &j) in self.index.iter().enumerate() {
            v.values[k] = all[j];
        }
        v
    }
}

/// Values of a model's joints in its order (at most 30), held inline so that producing one per
/// frame allocates nothing. Reads as a slice; serialises as a JSON array.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ModelValues {
    len: usize,
    values: [f64; N_JOINTS],
}

impl ModelValues {
    /// `len` zeros (at most 30).
    pub fn zeros(len: usize) -> Self {
        ModelValues { len: len.min(N_JOINTS), values: [0.0; N_JOINTS] }
    }

    /// The values as a slice.
    pub fn as_slice(&self) -> &[f64] {
        &self.values[..self.len]
    }
}

impl Deref for ModelValues {
    type Target = [f64];
    fn deref(&self) -> &[f64] {
        self.as_slice()
    }
}

impl Serialize for ModelValues {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        self.as_slice().serialize(s)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    type Ranges = Vec<(f64, f64)>;

    fn ranges(names: &[&str]) -> (Ranges, Ranges) {
        let d = AdroitLimits::DEFAULT;
        let at = |n: &str| JOINT_NAMES.iter().position(|k| *k == n).unwrap();
        let jr = names.iter().map(|n| (d.joint_range[at(n)][0], d.joint_range[at(n)][1])).collect();
        let cr = names.iter().map(|n| (d.ctrl_range[at(n)][0], d.ctrl_range[at(n)][1])).collect();
        (jr, cr)
    }

    #[test]
    fn relocate_is_all_thirty_in_order() {
        let (jr, cr) = ranges(&JOINT_NAMES);
        let j = ModelJoints::new(&JOINT_NAMES, &jr, &cr).unwrap();
        assert!(j.is_all());
        assert_eq!(j, ModelJoints::all(AdroitLimits::DEFAULT));
        assert_eq!(j.names().collect::<Vec<_>>(), JOINT_NAMES);
        assert_eq!(HAND_JOINT_NAMES[0], "WRJ1");
        assert_eq!(HAND_JOINT_NAMES[23], "THJ0");
    }

    #[test]
    fn unknown_duplicate_and_missing_names_are_refused_by_name() {
        let mut names: Vec<&str> = vec!["ARRx", "ARRy"];
        names.extend(HAND_JOINT_NAMES);
        let (jr, cr) = ranges(&names);
        let j = ModelJoints::new(&names, &jr, &cr).unwrap();
        assert_eq!((j.len(), j.is_all()), (26, false));
        assert_eq!(j.indices()[..3], [idx::ARRX, idx::ARRY, idx::WRJ1]);

        let mut bad = names.clone();
        bad[1] = "ARRq";
        let e = ModelJoints::new(&bad, &jr, &cr).unwrap_err().to_string();
        assert!(e.contains("ARRq") && e.contains("joint 1"), "{e}");

        bad[1] = "ARRx";
        let e = ModelJoints::new(&bad, &jr, &cr).unwrap_err().to_string();
        assert!(e.contains("ARRx") && e.contains("twice"), "{e}");

        let short: Vec<&str> = names.iter().copied().filter(|n| !["FFJ0", "THJ4"].contains(n)).collect();
        let (jr2, cr2) = ranges(&short);
        let e = ModelJoints::new(&short, &jr2, &cr2).unwrap_err().to_string();
        assert!(e.contains("FFJ0") && e.contains("THJ4"), "{e}");

        let e = ModelJoints::new(&names, &jr[..25], &cr).unwrap_err();
        assert!(matches!(e, LimitsError::Count { what: "joint_range", expected: 26, got: 25 }), "{e}");
        let mut empty = jr.clone();
        empty[0] = (0.5, 0.5);
        let e = ModelJoints::new(&names, &empty, &cr).unwrap_err().to_string();
        assert!(e.contains("ARRx") && e.contains("empty"), "{e}");
    }

    #[test]
    fn select_picks_the_named_joints_in_the_model_order() {
        let names = ["ARRz", "ARTz"].into_iter().chain(HAND_JOINT_NAMES).collect::<Vec<_>>();
        let (jr, cr) = ranges(&names);
        let j = ModelJoints::new(&names, &jr, &cr).unwrap();
        let all: [f64; N_JOINTS] = std::array::from_fn(|i| i as f64);
        let v = j.select(&all);
        assert_eq!(v.len(), 26);
        assert_eq!(v[..3], [idx::ARRZ as f64, idx::ARTZ as f64, idx::WRJ1 as f64]);
        assert_eq!(v[25], 29.0);
        assert_eq!(serde_json::to_value(v).unwrap().as_array().unwrap().len(), 26);
    }
}
