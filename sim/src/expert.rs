//! The DAPG authors' relocate expert, built into the crate, and [`PolicySource`]: where a
//! command's policy comes from (that expert unless a file is named).
//!
//! The policy is hand_dapg's `dapg/policies/relocate-v0.pickle` (Apache-2.0, Aravind Rajeswaran
//! and Vikash Kumar), converted to the `dapg-gaussian-mlp-v1` JSON format; the file is vendored
//! at `sim/policies/dapg-relocate-v0-policy.json` (see the repository's `NOTICE`). It succeeds on
//! every original- and restrictive-space state of a 50-state draw but on only about two thirds
//! of the paper's full space, which is what makes it a useful π0 for corrective demonstrations.

use std::path::PathBuf;

use crate::{GaussianMlpPolicy, SimError};

/// The vendored expert's JSON document.
pub const EXPERT_POLICY_JSON: &str = include_str!("../policies/dapg-relocate-v0-policy.json");

/// How the bundled expert is named in logs, JSON output and plans.
pub const EXPERT_LABEL: &str = "bundled:dapg-relocate-v0";

/// The bundled DAPG relocate expert.
pub fn expert_policy() -> GaussianMlpPolicy {
    // The document is compiled in and checked by this module's test: it cannot fail at run time.
    GaussianMlpPolicy::from_json(EXPERT_POLICY_JSON).expect("the bundled expert policy parses (tested in sim::expert)")
}

/// Where a policy comes from: the bundled expert, or a `dapg-gaussian-mlp-v1` file.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum PolicySource {
    /// [`expert_policy`].
    BundledExpert,
    /// A policy file (`--policy FILE`).
    File(PathBuf),
}

impl PolicySource {
    /// `--policy FILE` when given, the bundled expert otherwise.
    pub fn file_or_expert(file: Option<PathBuf>) -> Self {
        file.map_or(PolicySource::BundledExpert, PolicySource::File)
    }

    /// Loads the policy; a file's errors name the file and the field.
    pub fn load(&self) -> Result<GaussianMlpPolicy, SimError> {
        match self {
            PolicySource::BundledExpert => Ok(expert_policy()),
            PolicySource::File(path) => GaussianMlpPolicy::load(path),
        }
    }

    /// [`EXPERT_LABEL`] or the file's path, for logs and JSON.
    pub fn label(&self) -> String {
        match self {
            PolicySource::BundledExpert => EXPERT_LABEL.to_string(),
            PolicySource::File(path) => path.display().to_string(),
        }
    }
}

impl std::fmt::Display for PolicySource {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            PolicySource::BundledExpert => f.write_str("the bundled DAPG expert (hand_dapg relocate-v0)"),
            PolicySource::File(path) => write!(f, "{}", path.display()),
        }
    }
}

impl serde::Serialize for PolicySource {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_str(&self.label())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_bundled_expert_is_hand_dapgs_relocate_policy() {
        let p = expert_policy();
        // DAPG's architecture: 39 → 32 → 32 → 30.
        let shape: Vec<(usize, usize)> = p.layers.iter().map(|l| (l.n_in, l.n_out)).collect();
        assert_eq!(shape, vec![(39, 32), (32, 32), (32, 30)]);
        assert!(p.source.contains("hand_dapg"), "{}", p.source);
        assert_eq!(PolicySource::BundledExpert.load().unwrap(), p);
        assert_eq!(PolicySource::file_or_expert(None), PolicySource::BundledExpert);
    }

    #[test]
    fn a_named_file_overrides_the_expert_and_its_errors_name_it() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("mine.json");
        let mut doc: serde_json::Value = serde_json::from_str(EXPERT_POLICY_JSON).unwrap();
        doc["log_std"][0] = serde_json::json!(-2.5);
        std::fs::write(&path, doc.to_string()).unwrap();
        let src = PolicySource::file_or_expert(Some(path.clone()));
        let p = src.load().unwrap();
        assert_eq!(p.log_std[0], -2.5);
        assert_ne!(p, expert_policy());
        assert_eq!(src.label(), path.display().to_string());
        std::fs::write(&path, "{}").unwrap();
        let e = src.load().unwrap_err().to_string();
        assert!(e.contains("mine.json") && e.contains("format"), "{e}");
    }
}
