//! Failure ranking for corrective demonstrations: roll a policy out with its mean action on a set
//! of initial states and list the failed episodes, lowest return first (the paper's choice of
//! where to record corrections).

use serde::Serialize;
use sim::rollout::{ActionMode, EpisodeResult};
use sim::{Evaluator, GaussianMlpPolicy, InitState};

use crate::TrainError;

/// The evaluation and its ranked failures.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct FailureReport {
    /// Episodes run.
    pub episodes: usize,
    /// Episodes that failed (goal held on 25 or fewer steps).
    pub failures: usize,
    /// failures / episodes.
    pub failure_rate: f64,
    /// Failed episodes by return ascending (ties: by index), at most `worst` of them.
    pub ranked: Vec<EpisodeResult>,
}

/// Sorts failed episodes by return ascending, ties broken by index, and keeps the first `worst`.
pub fn rank(results: &[EpisodeResult], worst: Option<usize>) -> FailureReport {
    let mut failed: Vec<EpisodeResult> = results.iter().filter(|r| !r.success).cloned().collect();
    let failures = failed.len();
    failed.sort_by(|a, b| a.total_return.total_cmp(&b.total_return).then(a.index.cmp(&b.index)));
    if let Some(k) = worst {
        failed.truncate(k);
    }
    FailureReport {
        episodes: results.len(),
        failures,
        failure_rate: failures as f64 / results.len().max(1) as f64,
        ranked: failed,
    }
}

/// Rolls `policy` out (mean action) from every state and ranks the failures.
pub fn rank_failures(
    evaluator: &Evaluator,
    policy: &GaussianMlpPolicy,
    inits: &[InitState],
    worst: Option<usize>,
    on_done: impl Fn() + Sync,
) -> Result<FailureReport, TrainError> {
    let results = evaluator.evaluate(policy, inits, ActionMode::Mean, on_done)?;
    Ok(rank(&results, worst))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ep(index: usize, ret: f64, success: bool) -> EpisodeResult {
        EpisodeResult {
            index,
            init: InitState::new([0.0, 0.0], [0.0, 0.0, 0.2]),
            total_return: ret,
            goal_steps: if success { 100 } else { 3 },
            success,
            steps: 200,
        }
    }

    #[test]
    fn failures_rank_by_return_then_index() {
        let r = [ep(0, 5.0, false), ep(1, -3.0, false), ep(2, -10.0, true), ep(3, 5.0, false), ep(4, 1.0, false)];
        let rep = rank(&r, None);
        assert_eq!(rep.failures, 4);
        assert_eq!(rep.failure_rate, 0.8);
        let order: Vec<usize> = rep.ranked.iter().map(|e| e.index).collect();
        assert_eq!(order, vec![1, 4, 0, 3]);
        assert_eq!(rank(&r, Some(2)).ranked.len(), 2);
        assert_eq!(rank(&r, Some(2)).failures, 4);
    }
}
