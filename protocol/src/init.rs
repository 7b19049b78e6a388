//! [`GivenInit`]: an initial state a client hands in (`reset explicit`'s `init`, each state of
//! `POST /api/queue`), checked as it is parsed: `sim::InitState`'s fields and no others, every
//! number finite and physical ([`sim::InitState::check_physical`]: the ball on the table, the
//! target above it, each joint in its range, speeds bounded).
//!
//! `sim::InitState` itself stays lenient about extra fields, so files other tools write (mj_envs'
//! `get_env_state` dicts carry `hand_qpos` and `palm_pos` too) still load where files are read
//! (`serve --queue FILE`, evaluation sets); only the protocol refuses them.

use serde::{Deserialize, Serialize};
use sim::InitState;

/// `sim::InitState`'s fields, refusing others.
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct Strict {
    obj_pos: [f64; 3],
    target_pos: [f64; 3],
    #[serde(default)]
    qpos: Option<Vec<f64>>,
    #[serde(default)]
    qvel: Option<Vec<f64>>,
}

/// An initial state from a client that passed every check.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(try_from = "Strict", into = "InitState")]
pub struct GivenInit(InitState);

impl GivenInit {
    /// Checks a state ([`sim::InitState::check_physical`]).
    pub fn new(state: InitState) -> Result<GivenInit, sim::SimError> {
        state.check_physical()?;
        Ok(GivenInit(state))
    }

    /// The state.
    pub fn state(&self) -> &InitState {
        &self.0
    }

    /// The state.
    pub fn into_state(self) -> InitState {
        self.0
    }
}

impl TryFrom<Strict> for GivenInit {
    type Error = sim::SimError;

    fn try_from(s: Strict) -> Result<GivenInit, sim::SimError> {
        GivenInit::new(InitState { obj_pos: s.obj_pos, target_pos: s.target_pos, qpos: s.qpos, qvel: s.qvel })
    }
}

impl From<GivenInit> for InitState {
    fn from(g: GivenInit) -> InitState {
        g.0
    }
}

#[cfg(test)]
mod tests {
    use serde_json::json;

    use super::*;

    #[test]
    fn a_given_state_has_only_init_state_fields_and_physical_values() {
        let ok = json!({"obj_pos": [0.05, -0.02, 0.035], "target_pos": [0.1, 0.1, 0.2]});
        let g: GivenInit = serde_json::from_value(ok.clone()).unwrap();
        assert_eq!(serde_json::to_value(&g).unwrap(), ok);
        let e = |v: serde_json::Value| serde_json::from_value::<GivenInit>(v).unwrap_err().to_string();
        let typo = e(json!({"obj_pos": [0.0, 0.0, 0.035], "target_pos": [0.0, 0.0, 0.2], "qpso": [0.0]}));
        assert!(typo.contains("unknown field `qpso`"), "{typo}");
        let huge = e(json!({"obj_pos": [0.0, 0.0, 0.035], "target_pos": [0.0, 0.0, 0.2], "qpos": vec![1e308; 36]}));
        assert!(huge.starts_with("qpos[0] = 1e308 is outside [-0.26, 0.26]"), "{huge}");
        let fast = e(json!({"obj_pos": [0.0, 0.0, 0.035], "target_pos": [0.0, 0.0, 0.2], "qvel": vec![1e308; 36]}));
        assert!(fast.starts_with("qvel[0]"), "{fast}");
        let off = e(json!({"obj_pos": [2.0, 0.0, 0.035], "target_pos": [0.0, 0.0, 0.2]}));
        assert!(off.starts_with("obj_pos[0] = 2"), "{off}");
        let short = e(json!({"obj_pos": [0.0, 0.0, 0.035], "target_pos": [0.0, 0.0, 0.2], "qpos": [0.0]}));
        assert!(short.contains("qpos"), "{short}");
    }
}
