//! What a study directory already holds: where each of the plan's runs lives ([`planned_runs`]),
//! how far its checkpoints got, and the work a `--resume` still has to do ([`Remaining`]), which
//! the estimate prices and the progress bar counts.

use std::path::{Path, PathBuf};

use serde::Serialize;
use train::RunDir;

use crate::error::{Result, StudyError};
use crate::plan::Plan;

/// One training run of a plan, as the study stores it.
#[derive(Debug, Clone, PartialEq)]
pub struct PlannedRun {
    /// Its run directory.
    pub dir: PathBuf,
    /// The RL iterations the plan trains it to.
    pub iterations: usize,
    /// A π0 (its failure search is re-run on every resume).
    pub pi0: bool,
}

/// A π0's run directory.
pub fn pi0_dir(out: &Path, name: &str) -> PathBuf {
    out.join("runs").join(name)
}

/// A Table I (or H1) policy's run directory for one seed.
pub fn run_dir(out: &Path, name: &str, seed: u64) -> PathBuf {
    out.join("runs").join(name).join(format!("seed-{seed}"))
}

/// Every run of `plan` in `out`: the π0s, then each policy for each seed.
pub fn planned_runs(plan: &Plan, out: &Path) -> Vec<PlannedRun> {
    let pi0 =
        plan.pi0.iter().map(|p| PlannedRun { dir: pi0_dir(out, &p.name), iterations: plan.pi0_iterations, pi0: true });
    let policies = plan.seeds.iter().flat_map(|&seed| {
        plan.policies.iter().map(move |p| PlannedRun {
            dir: run_dir(out, &p.name, seed),
            iterations: plan.iterations,
            pi0: false,
        })
    });
    pi0.chain(policies).collect()
}

/// The completed iterations of each run's latest checkpoint (`None`: no checkpoint, or no
/// directory yet).
pub fn completed(runs: &[PlannedRun]) -> Result<Vec<Option<usize>>> {
    runs.iter()
        .map(|r| {
            if !r.dir.join("checkpoints").is_dir() {
                return Ok(None);
            }
            let what = || format!("the checkpoints in {}", r.dir.display());
            let dir = RunDir::create(&r.dir).map_err(|source| StudyError::Train { what: what(), source })?;
            dir.latest_iteration().map_err(|source| StudyError::Train { what: what(), source })
        })
        .collect()
}

/// The work left in a study.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub struct Remaining {
    /// Runs with no checkpoint (they start with behaviour cloning).
    pub fresh_runs: usize,
    /// RL iterations the checkpoints lack.
    pub iterations: usize,
    /// Mean-action evaluations of the plan's evaluation states still to run (after BC, every
    /// `eval_every`, and each π0's failure search).
    pub evaluations: usize,
}

impl Remaining {
    /// What is left when run `k` of `runs` has completed `done[k]` iterations (a finished run is
    /// read back: nothing is left of it but a π0's failure search).
    pub fn of(plan: &Plan, runs: &[PlannedRun], done: &[Option<usize>]) -> Remaining {
        let mut left = Remaining { fresh_runs: 0, iterations: 0, evaluations: 0 };
        for (r, d) in runs.iter().zip(done) {
            let d = d.map(|d| d.min(r.iterations));
            left.fresh_runs += usize::from(d.is_none());
            left.iterations += r.iterations - d.unwrap_or(0);
            left.evaluations +=
                plan.evaluations_to(r.iterations) - d.map_or(0, |d| plan.evaluations_to(d)) + usize::from(r.pi0);
        }
        left
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use crate::plan::{DemonstratorKind, Overrides, Scale};

    /// A small plan of 2 seeds, 24 iterations (π0 12), evaluated every 8: the fixture of this
    /// module's and `pace`'s tests.
    pub(crate) fn plan() -> Plan {
        let overrides =
            Overrides { iterations: Some(24), pi0_iterations: Some(12), eval_every: Some(8), ..Default::default() };
        Plan::new(Scale::Small, &overrides, 2, 123, 0, 1, DemonstratorKind::Human, None, Some("medium".into())).unwrap()
    }

    #[test]
    fn a_fresh_study_has_all_of_the_plan_left() {
        let plan = plan();
        let runs = planned_runs(&plan, Path::new("out"));
        assert_eq!(runs.len(), plan.run_count());
        assert_eq!(runs[0].dir, Path::new("out/runs/pi0-10-O"));
        assert!(runs[0].pi0 && !runs[2].pi0);
        assert_eq!(runs[2].dir, Path::new("out/runs/30-O/seed-123"));
        assert_eq!(runs.last().map(|r| r.dir.clone()), Some(PathBuf::from("out/runs/30-O-leap/seed-124")));
        let left = Remaining::of(&plan, &runs, &vec![None; runs.len()]);
        assert_eq!(left.fresh_runs, plan.run_count());
        assert_eq!(left.iterations, plan.total_iterations());
        assert_eq!(left.evaluations, plan.total_evaluations());
    }

    #[test]
    fn checkpoints_take_their_iterations_and_evaluations_off() {
        let plan = plan();
        let runs = planned_runs(&plan, Path::new("out"));
        // Both π0 done (12 of 12), the first policy at 8 of 24, the second at BC only, another
        // past the plan (a study grown and then re-run shorter), the rest fresh.
        let mut done = vec![None; runs.len()];
        done[0] = Some(12);
        done[1] = Some(12);
        done[2] = Some(8);
        done[3] = Some(0);
        done[4] = Some(40);
        let left = Remaining::of(&plan, &runs, &done);
        let fresh = runs.len() - 5;
        assert_eq!(left.fresh_runs, fresh);
        assert_eq!(left.iterations, 16 + 24 + fresh * 24);
        // Per policy run: BC + 24 / 8 = 4 evaluations. π0: only the failure searches are left.
        assert_eq!(left.evaluations, 2 + (4 - 2) + (4 - 1) + fresh * 4);
    }

    #[test]
    fn completed_reads_the_latest_checkpoint_name() {
        let dir = tempfile::tempdir().unwrap();
        let plan = plan();
        let runs = planned_runs(&plan, dir.path());
        let ck = runs[2].dir.join("checkpoints");
        std::fs::create_dir_all(&ck).unwrap();
        for k in [8, 16] {
            std::fs::write(ck.join(format!("iter_{k:05}.policy.json")), "{}").unwrap();
            std::fs::write(ck.join(format!("iter_{k:05}.state.json")), "{}").unwrap();
        }
        // A state file without its policy file is an interrupted write, not a checkpoint.
        std::fs::write(ck.join("iter_00024.state.json"), "{}").unwrap();
        let done = completed(&runs).unwrap();
        assert_eq!(done[2], Some(16));
        assert!(done.iter().enumerate().all(|(k, d)| k == 2 || d.is_none()), "{done:?}");
    }
}
