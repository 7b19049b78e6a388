//! The DAPG authors' experts of the four tasks, built into the crate, and [`PolicySource`]:
//! where a command's policy comes from (the task's expert unless a file is named).
//!
//! The policies are hand_dapg's `dapg/policies/{relocate,door,hammer,pen}-v0.pickle`
//! (Apache-2.0, Aravind Rajeswaran and Vikash Kumar), converted to the `dapg-gaussian-mlp-v1`
//! JSON format; the files are vendored at `sim/policies/dapg-<task>-v0-policy.json` (see the
//! repository's `NOTICE`; pen's has 64×64 hidden layers and the identity normalisation). The
//! relocate expert succeeds on every original- and restrictive-space state of a 50-state draw
//! but on only about two thirds of the paper's full space, which is what makes it a useful π0
//! for corrective demonstrations.

use std::path::PathBuf;

use crate::task::Task;
use crate::{GaussianMlpPolicy, SimError};

/// The vendored relocate expert's JSON document.
pub const EXPERT_POLICY_JSON: &str = include_str!("../policies/dapg-relocate-v0-policy.json");
/// The vendored door expert's JSON document.
pub const DOOR_EXPERT_POLICY_JSON: &str = include_str!("../policies/dapg-door-v0-policy.json");
/// The vendored hammer expert's JSON document.
pub const HAMMER_EXPERT_POLICY_JSON: &str = include_str!("../policies/dapg-hammer-v0-policy.json");
/// The vendored pen expert's JSON document.
pub const PEN_EXPERT_POLICY_JSON: &str = include_str!("../policies/dapg-pen-v0-policy.json");

/// How the bundled relocate expert is named in logs, JSON output and plans (the other tasks':
/// [`crate::TaskSpec::expert_label`]).
pub const EXPERT_LABEL: &str = "bundled:dapg-relocate-v0";

/// The vendored JSON document of `task`'s expert.
pub fn expert_policy_json(task: Task) -> &'static str {
    match task {
        Task::Relocate => EXPERT_POLICY_JSON,
        Task::Door => DOOR_EXPERT_POLICY_JSON,
        Task::Hammer => HAMMER_EXPERT_POLICY_JSON,
        Task::Pen => PEN_EXPERT_POLICY_JSON,
    }
}

/// The bundled DAPG relocate expert.
pub fn expert_policy() -> GaussianMlpPolicy {
    expert_policy_for(Task::Relocate)
}

/// The bundled DAPG expert of `task`.
pub fn expert_policy_for(task: Task) -> GaussianMlpPolicy {
    // The documents are compiled in and checked by this module's test: they cannot fail at run
    // time.
    GaussianMlpPolicy::from_json(expert_policy_json(task))
        .expect("the bundled expert policies parse with their task's sizes (tested in sim::expert)")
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

    /// Loads the policy for relocate ([`load_for`](Self::load_for) with [`Task::Relocate`]).
    pub fn load(&self) -> Result<GaussianMlpPolicy, SimError> {
        self.load_for(Task::Relocate)
    }

    /// Loads the policy for `task`: its bundled expert, or the file, refused unless its sizes
    /// are the task's ([`GaussianMlpPolicy::check_task`]); a file's errors name the file and
    /// the field.
    pub fn load_for(&self, task: Task) -> Result<GaussianMlpPolicy, SimError> {
        match self {
            PolicySource::BundledExpert => Ok(expert_policy_for(task)),
            PolicySource::File(path) => {
                let p = GaussianMlpPolicy::load(path)?;
                p.check_task(task).map_err(|e| SimError::Policy {
                    path: path.clone(),
                    source: Box::new(crate::PolicyError::Task(Box::new(e))),
                })?;
                Ok(p)
            }
        }
    }

    /// The relocate label ([`label_for`](Self::label_for) with [`Task::Relocate`]).
    pub fn label(&self) -> String {
        self.label_for(Task::Relocate)
    }

    /// `task`'s [`crate::TaskSpec::expert_label`] or the file's path, for logs and JSON.
    pub fn label_for(&self, task: Task) -> String {
        match self {
            PolicySource::BundledExpert => task.spec().expert_label.to_string(),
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
    fn every_tasks_expert_loads_with_the_tasks_sizes() {
        let hidden = [(Task::Relocate, 32), (Task::Door, 32), (Task::Hammer, 32), (Task::Pen, 64)];
        for (task, h) in hidden {
            let p = expert_policy_for(task);
            let spec = task.spec();
            let shape: Vec<(usize, usize)> = p.layers.iter().map(|l| (l.n_in, l.n_out)).collect();
            assert_eq!(shape, vec![(spec.obs_dim, h), (h, h), (h, spec.act_dim)], "{task}");
            p.check_task(task).unwrap();
            assert!(p.source.contains(&format!("{}.pickle", spec.env_id)), "{task}: {}", p.source);
            assert_eq!(PolicySource::BundledExpert.load_for(task).unwrap(), p);
            assert_eq!(PolicySource::BundledExpert.label_for(task), spec.expert_label);
            let obs: Vec<f64> = (0..spec.obs_dim).map(|i| (i as f64 * 0.37).sin()).collect();
            let a = p.mean_action_vec(&obs);
            assert_eq!(a.len(), spec.act_dim);
            assert!(a.iter().all(|v| v.is_finite()));
        }
        // pen's pickle stores no normalisation: the file has the identity.
        let pen = expert_policy_for(Task::Pen);
        assert!(pen.in_shift.iter().all(|v| *v == 0.0) && pen.in_scale.iter().all(|v| *v == 1.0));
        assert!(pen.out_shift.iter().all(|v| *v == 0.0) && pen.out_scale.iter().all(|v| *v == 1.0));
        assert_eq!(EXPERT_LABEL, Task::Relocate.spec().expert_label);
    }

    #[test]
    fn a_policy_of_another_task_is_refused_naming_both_sizes_and_the_task() {
        let e = expert_policy_for(Task::Door).check_task(Task::Hammer).unwrap_err().to_string();
        assert!(e.contains("39") && e.contains("28") && e.contains("46") && e.contains("26"), "{e}");
        assert!(e.contains("hammer"), "{e}");
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("pen.json");
        std::fs::write(&path, PEN_EXPERT_POLICY_JSON).unwrap();
        let e = PolicySource::File(path).load_for(Task::Relocate).unwrap_err().to_string();
        assert!(e.contains("pen.json") && e.contains("45") && e.contains("24") && e.contains("relocate"), "{e}");
        let e = PolicySource::BundledExpert.load().unwrap().check_task(Task::Pen).unwrap_err().to_string();
        assert!(e.contains("pen"), "{e}");
    }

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
