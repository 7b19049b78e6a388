//! `manifest.json`: everything a study used and found ([`Manifest`], its fields in the file's
//! order), begun once the estimate is measured and written, whole, when the tables are.

use std::collections::BTreeMap;
use std::path::Path;

use serde::Serialize;
use sim::InitState;

use crate::choices::CHOICES;
use crate::compare::Comparison;
use crate::demo_sets::DemoSets;
use crate::demos::DemoSetSummary;
use crate::error::{Result, StudyError};
use crate::estimate::Estimate;
use crate::failures::FailureSearch;
use crate::plan::{EVAL_SET_SEED, EVAL_SET_SIZE, Plan};
use crate::run::RunRecord;
use crate::table::Cell;

/// The format tag of `manifest.json`.
pub const MANIFEST_FORMAT: &str = "dexrec-experiment-paper-v1";

/// Everything `manifest.json` records.
#[derive(Debug, Clone, Serialize)]
pub struct Manifest {
    /// [`MANIFEST_FORMAT`].
    pub format: &'static str,
    /// `dexrec` version.
    pub version: &'static str,
    /// The command line.
    pub command: Vec<String>,
    /// Where runs were trained.
    pub executor: String,
    /// Every number used.
    pub plan: Plan,
    /// The evaluation set.
    pub eval_set: serde_json::Value,
    /// How the study's choices fill the paper's gaps.
    pub choices: Vec<&'static str>,
    /// The measured estimate.
    pub estimate: Estimate,
    /// Every demonstration set.
    pub demo_sets: Vec<DemoSetSummary>,
    /// Where each policy's demos came from (set name → count).
    pub policy_demos: BTreeMap<String, Vec<(String, usize)>>,
    /// The initial states of O and R (C's are in `failures`).
    pub states: BTreeMap<String, Vec<InitState>>,
    /// π0's failure searches.
    pub failures: Vec<FailureSearch>,
    /// The π0 runs.
    pub pi0_runs: Vec<RunRecord>,
    /// The Table I / H1 runs.
    pub runs: Vec<RunRecord>,
    /// Mean ± std per policy and evaluated iteration.
    pub results: Vec<Cell>,
    /// The paper's pairwise comparisons (differences, intervals, tests, verdicts).
    pub comparisons: Vec<Comparison>,
    /// Wall-clock seconds by phase.
    pub timings: BTreeMap<String, f64>,
}

impl Manifest {
    /// What is known before any run trains: the command, the executor, the plan, the evaluation
    /// set, the choices, the estimate, and the sets recorded so far (O, R, LeapMotion-like O).
    pub fn begin(plan: &Plan, command: &[String], executor: String, estimate: Estimate, sets: &DemoSets) -> Manifest {
        let mut states = BTreeMap::new();
        states.insert("originals".to_string(), sets.originals.states.clone());
        states.insert("random".to_string(), sets.random.states.clone());
        Manifest {
            format: MANIFEST_FORMAT,
            version: env!("CARGO_PKG_VERSION"),
            command: command.to_vec(),
            executor,
            plan: plan.clone(),
            eval_set: serde_json::json!({
                "space": "full", "seed": EVAL_SET_SEED, "size": EVAL_SET_SIZE, "used": plan.eval_states,
                "file": "states/eval.json",
            }),
            choices: CHOICES.to_vec(),
            estimate,
            demo_sets: sets.summaries(),
            policy_demos: BTreeMap::new(),
            states,
            failures: Vec::new(),
            pi0_runs: Vec::new(),
            runs: Vec::new(),
            results: Vec::new(),
            comparisons: Vec::new(),
            timings: BTreeMap::new(),
        }
    }

    /// Writes `out/manifest.json` (pretty-printed, with a final newline).
    pub fn write(&self, out: &Path) -> Result<()> {
        let text = serde_json::to_string_pretty(self)
            .map_err(|source| StudyError::Json { what: "manifest.json".into(), source })?;
        let path = out.join("manifest.json");
        std::fs::write(&path, text + "\n").map_err(StudyError::io(&path))
    }
}
