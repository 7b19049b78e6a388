//! The initial-state spaces: DAPG's original one and the paper's restrictive and full ones, plus
//! JSON files of sampled states (the evaluation set is 1000 full-space states).
//!
//! Draw order, per state: ball x, ball y, target x, target y, target z, each `Rng::uniform`.
//! In the full space a rejected (x, y) pair is redrawn as a pair before the next pair is drawn.

use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::error::{InitStatesError, SimError, UnknownSpace};
use crate::rng::Rng;
use crate::state::InitState;

/// Half-side of the paper's restrictive square: 0.25/√3, so the full ring has twice its area.
pub const RESTRICTIVE_HALF_M: f64 = 0.144_337_567_297_406_4;
/// Half-side of the paper's full square.
pub const FULL_HALF_M: f64 = 0.25;
/// Target height range in all spaces.
pub const TARGET_Z_RANGE_M: (f64, f64) = (0.15, 0.35);

/// A distribution of initial states.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum InitSpace {
    /// DAPG's relocate-v0: ball x ~ U(−0.15, 0.15), y ~ U(−0.15, 0.3); target x, y ~ U(−0.2, 0.2).
    Original,
    /// The paper's restrictive space: ball and target x, y ~ U(−R, R), R = 0.25/√3.
    Restrictive,
    /// The paper's full space: x, y ~ U(−0.25, 0.25) outside the restrictive square.
    Full,
}

impl InitSpace {
    /// All spaces, in a stable order.
    pub const ALL: [InitSpace; 3] = [InitSpace::Original, InitSpace::Restrictive, InitSpace::Full];

    /// Lower-case name as used on the command line and in files.
    pub fn name(self) -> &'static str {
        match self {
            InitSpace::Original => "original",
            InitSpace::Restrictive => "restrictive",
            InitSpace::Full => "full",
        }
    }

    /// Draws one initial state.
    pub fn sample(self, rng: &mut Rng) -> InitState {
        let (obj, target_xy) = match self {
            InitSpace::Original => {
                let obj = [rng.uniform(-0.15, 0.15), rng.uniform(-0.15, 0.3)];
                (obj, [rng.uniform(-0.2, 0.2), rng.uniform(-0.2, 0.2)])
            }
            InitSpace::Restrictive => {
                let r = RESTRICTIVE_HALF_M;
                let obj = [rng.uniform(-r, r), rng.uniform(-r, r)];
                (obj, [rng.uniform(-r, r), rng.uniform(-r, r)])
            }
            InitSpace::Full => {
                let obj = ring_point(rng);
                (obj, ring_point(rng))
            }
        };
        let z = rng.uniform(TARGET_Z_RANGE_M.0, TARGET_Z_RANGE_M.1);
        InitState::new(obj, [target_xy[0], target_xy[1], z])
    }

    /// `n` states from seed `seed`.
    pub fn sample_n(self, n: usize, seed: u64) -> Vec<InitState> {
        let mut rng = Rng::seed_from(seed);
        (0..n).map(|_| self.sample(&mut rng)).collect()
    }

    /// Whether an (x, y) point belongs to this space's ball region.
    pub fn contains_obj_xy(self, xy: [f64; 2]) -> bool {
        match self {
            InitSpace::Original => (-0.15..=0.15).contains(&xy[0]) && (-0.15..=0.3).contains(&xy[1]),
            InitSpace::Restrictive => in_square(xy, RESTRICTIVE_HALF_M),
            InitSpace::Full => in_square(xy, FULL_HALF_M) && !in_square(xy, RESTRICTIVE_HALF_M),
        }
    }
}

impl std::str::FromStr for InitSpace {
    type Err = UnknownSpace;
    fn from_str(s: &str) -> Result<Self, UnknownSpace> {
        InitSpace::ALL.into_iter().find(|sp| sp.name() == s).ok_or_else(|| UnknownSpace { name: s.into() })
    }
}

impl std::fmt::Display for InitSpace {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

fn in_square(xy: [f64; 2], half: f64) -> bool {
    xy[0].abs() < half && xy[1].abs() < half
}

fn ring_point(rng: &mut Rng) -> [f64; 2] {
    loop {
        let p = [rng.uniform(-FULL_HALF_M, FULL_HALF_M), rng.uniform(-FULL_HALF_M, FULL_HALF_M)];
        if !in_square(p, RESTRICTIVE_HALF_M) {
            return p;
        }
    }
}

/// Writes states as a JSON array.
pub fn save_init_states(path: &Path, states: &[InitState]) -> Result<(), SimError> {
    let text = serde_json::to_string_pretty(states).map_err(|source| SimError::Format { path: path.into(), source })?;
    std::fs::write(path, text + "\n").map_err(|source| SimError::Io { path: path.into(), source })
}

/// Reads a JSON array of initial states, validating each (the error names the entry).
pub fn load_init_states(path: &Path) -> Result<Vec<InitState>, SimError> {
    let text = std::fs::read_to_string(path).map_err(|source| SimError::Io { path: path.into(), source })?;
    parse_init_states(&text).map_err(|source| SimError::InitStates { path: path.into(), source })
}

/// Parses a JSON array of initial states (or a single state object) and validates each.
pub fn parse_init_states(text: &str) -> Result<Vec<InitState>, InitStatesError> {
    let value: serde_json::Value = serde_json::from_str(text).map_err(InitStatesError::Json)?;
    let items = match value {
        serde_json::Value::Array(items) => items,
        obj @ serde_json::Value::Object(_) => vec![obj],
        _ => return Err(InitStatesError::NotAList),
    };
    items
        .into_iter()
        .enumerate()
        .map(|(index, item)| {
            let state: InitState =
                serde_json::from_value(item).map_err(|source| InitStatesError::Entry { index, source })?;
            state.validate().map_err(|e| InitStatesError::Invalid { index, source: Box::new(e) })?;
            Ok(state)
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn samples_fall_in_their_space() {
        for space in InitSpace::ALL {
            for s in space.sample_n(2000, 11) {
                assert!(space.contains_obj_xy([s.obj_pos[0], s.obj_pos[1]]), "{space}: {s:?}");
                assert_eq!(s.obj_pos[2], 0.035);
                assert!((0.15..0.35).contains(&s.target_pos[2]));
                s.validate().unwrap();
            }
        }
    }

    #[test]
    fn full_space_is_the_ring_with_twice_the_restrictive_area() {
        let r = RESTRICTIVE_HALF_M;
        let square = (2.0 * r).powi(2);
        let ring = 0.5f64.powi(2) - square;
        assert!((ring / square - 2.0).abs() < 1e-12);
        // Targets in the full space avoid the square too.
        for s in InitSpace::Full.sample_n(2000, 5) {
            assert!(!in_square([s.target_pos[0], s.target_pos[1]], r));
        }
    }

    #[test]
    fn restrictive_covers_its_square_evenly() {
        let states = InitSpace::Restrictive.sample_n(20_000, 1);
        let right = states.iter().filter(|s| s.obj_pos[0] > 0.0).count() as f64 / 20_000.0;
        assert!((right - 0.5).abs() < 0.02, "{right}");
        let max = states.iter().map(|s| s.obj_pos[0].abs()).fold(0.0, f64::max);
        assert!(max > 0.99 * RESTRICTIVE_HALF_M && max < RESTRICTIVE_HALF_M);
    }

    #[test]
    fn same_seed_same_states() {
        assert_eq!(InitSpace::Full.sample_n(10, 3), InitSpace::Full.sample_n(10, 3));
        assert_ne!(InitSpace::Full.sample_n(10, 3), InitSpace::Full.sample_n(10, 4));
    }

    #[test]
    fn parse_names_the_bad_entry() {
        let text = r#"[{"obj_pos":[0,0,0.035],"target_pos":[0,0,0.2]},{"obj_pos":[2,0,0.035],"target_pos":[0,0,0.2]}]"#;
        let err = parse_init_states(text).unwrap_err();
        assert!(matches!(err, InitStatesError::Invalid { index: 1, .. }), "{err:?}");
        let err = err.to_string();
        assert!(err.contains("entry 1") && err.contains("obj_pos[0]"), "{err}");
        let err = parse_init_states(r#"[{"obj_pos":[0,0],"target_pos":[0,0,0.2]}]"#).unwrap_err();
        assert!(matches!(err, InitStatesError::Entry { index: 0, .. }), "{err:?}");
        assert!(err.to_string().contains("entry 0"), "{err}");
        assert!(parse_init_states("[1,").unwrap_err().to_string().contains("not valid JSON"));
        let e = "outer".parse::<InitSpace>().unwrap_err();
        assert_eq!(e, UnknownSpace { name: "outer".into() });
        assert_eq!(e.to_string(), "unknown space `outer`: use original, restrictive or full");
    }

    #[test]
    fn save_and_load_round_trip() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("eval.json");
        let states = InitSpace::Full.sample_n(1000, 0);
        save_init_states(&path, &states).unwrap();
        assert_eq!(load_init_states(&path).unwrap(), states);
        let missing = load_init_states(&dir.path().join("nope.json")).unwrap_err().to_string();
        assert!(missing.contains("nope.json"), "{missing}");
    }
}
