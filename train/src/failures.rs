//! Failure ranking for corrective demonstrations: roll a policy out with its mean action on a set
//! of initial states and list the failed episodes, lowest return first (the paper's choice of
//! where to record corrections).
//!
//! - [`rank`] / [`rank_failures`]: the failures, worst first ([`FailureReport`], `dexrec failures`).
//! - [`correction_queue`]: exactly `worst` states to correct — the failures worst first, and when
//!   there are fewer failures, the lowest-return successes after them ([`CorrectionQueue`], the
//!   ranking job's result).
//! - [`evaluate_stoppable`]: the mean-action rollouts in chunks, stoppable between chunks (a
//!   ranking job that is cancelled or handed back stops within a chunk).
//!
//! Ranking works on the episodes of any task ([`Episode`]: relocate's [`EpisodeResult`], any
//! task's [`TaskEpisodeResult`]); [`rank_task_failures`] and [`evaluate_task_stoppable`] roll out
//! through a [`TaskEvaluator`].

use serde::Serialize;
use sim::rollout::{ActionMode, EpisodeResult};
use sim::{Evaluator, GaussianMlpPolicy, InitState, TaskEpisodeResult, TaskEvaluator, TaskState};

use crate::TrainError;

/// One evaluated episode, as ranking reads it.
pub trait Episode: Clone {
    /// Position in the list of initial states.
    fn index(&self) -> usize;
    /// Whether it met the task's success rule.
    fn success(&self) -> bool;
    /// Its return.
    fn total_return(&self) -> f64;
    /// The same episode at another position (results of a chunk placed in the whole list).
    fn at(self, index: usize) -> Self;
}

impl Episode for EpisodeResult {
    fn index(&self) -> usize {
        self.index
    }
    fn success(&self) -> bool {
        self.success
    }
    fn total_return(&self) -> f64 {
        self.total_return
    }
    fn at(self, index: usize) -> Self {
        EpisodeResult { index, ..self }
    }
}

impl Episode for TaskEpisodeResult {
    fn index(&self) -> usize {
        self.index
    }
    fn success(&self) -> bool {
        self.success
    }
    fn total_return(&self) -> f64 {
        self.total_return
    }
    fn at(self, index: usize) -> Self {
        TaskEpisodeResult { index, ..self }
    }
}

/// The evaluation and its ranked failures.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct FailureReport<E = EpisodeResult> {
    /// Episodes run.
    pub episodes: usize,
    /// Episodes that failed (goal held on no more than the task's `success_min_goal_steps`).
    pub failures: usize,
    /// failures / episodes.
    pub failure_rate: f64,
    /// Failed episodes by return ascending (ties: by index), at most `worst` of them.
    pub ranked: Vec<E>,
}

/// The episodes of `results` whose success is `success`, by return ascending, ties by index.
fn by_return<E: Episode>(results: &[E], success: bool) -> Vec<E> {
    let mut picked: Vec<E> = results.iter().filter(|r| r.success() == success).cloned().collect();
    picked.sort_by(|a, b| a.total_return().total_cmp(&b.total_return()).then(a.index().cmp(&b.index())));
    picked
}

/// Sorts failed episodes by return ascending, ties broken by index, and keeps the first `worst`.
pub fn rank<E: Episode>(results: &[E], worst: Option<usize>) -> FailureReport<E> {
    let mut failed = by_return(results, false);
    let failures = failed.len();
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

/// Rolls `policy` out (mean action) from every state of the evaluator's task and ranks the
/// failures.
pub fn rank_task_failures(
    evaluator: &TaskEvaluator,
    policy: &GaussianMlpPolicy,
    inits: &[TaskState],
    worst: Option<usize>,
    on_done: impl Fn() + Sync,
) -> Result<FailureReport<TaskEpisodeResult>, TrainError> {
    let results = evaluator.evaluate(policy, inits, ActionMode::Mean, on_done)?;
    Ok(rank(&results, worst))
}

/// The states to record corrective demonstrations at, in order.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct CorrectionQueue<E = EpisodeResult> {
    /// Episodes run.
    pub episodes: usize,
    /// Episodes that succeeded.
    pub successes: usize,
    /// The failed episodes by return ascending (ties: by index), at most `worst`; then, when
    /// there were fewer failures than `worst`, the successes by return ascending (ties: by index)
    /// until there are `worst` entries (or every episode is listed).
    pub entries: Vec<E>,
    /// How many of `entries` (the last ones) are successes filling up.
    pub filled_with_successes: usize,
}

/// The `worst` states to correct: [`rank`]'s failures, then the lowest-return successes when
/// the failures are fewer than `worst`.
pub fn correction_queue<E: Episode>(results: &[E], worst: usize) -> CorrectionQueue<E> {
    let mut entries = rank(results, Some(worst)).ranked;
    let fill: Vec<E> = by_return(results, true).into_iter().take(worst - entries.len()).collect();
    let filled_with_successes = fill.len();
    entries.extend(fill);
    CorrectionQueue {
        episodes: results.len(),
        successes: results.iter().filter(|r| r.success()).count(),
        entries,
        filled_with_successes,
    }
}

/// Rolls `policy` out (mean action) from every state, `chunk` states at a time on the
/// evaluator's threads; `None` when `should_stop` said so between two chunks. The results are
/// those of [`Evaluator::evaluate`] on the whole list (each episode depends only on its state),
/// indexed by position in `inits`.
pub fn evaluate_stoppable(
    evaluator: &Evaluator,
    policy: &GaussianMlpPolicy,
    inits: &[InitState],
    chunk: usize,
    should_stop: impl Fn() -> bool,
    on_done: impl Fn() + Sync,
) -> Result<Option<Vec<EpisodeResult>>, TrainError> {
    let mut results = Vec::with_capacity(inits.len());
    for (c, part) in inits.chunks(chunk.max(1)).enumerate() {
        if should_stop() {
            return Ok(None);
        }
        let offset = c * chunk.max(1);
        let done = evaluator.evaluate(policy, part, ActionMode::Mean, &on_done)?;
        results.extend(done.into_iter().map(|r| EpisodeResult { index: r.index + offset, ..r }));
    }
    Ok(Some(results))
}

/// [`evaluate_stoppable`] for any task, through a [`TaskEvaluator`].
pub fn evaluate_task_stoppable(
    evaluator: &TaskEvaluator,
    policy: &GaussianMlpPolicy,
    inits: &[TaskState],
    chunk: usize,
    should_stop: impl Fn() -> bool,
    on_done: impl Fn() + Sync,
) -> Result<Option<Vec<TaskEpisodeResult>>, TrainError> {
    let mut results = Vec::with_capacity(inits.len());
    for (c, part) in inits.chunks(chunk.max(1)).enumerate() {
        if should_stop() {
            return Ok(None);
        }
        let offset = c * chunk.max(1);
        let done = evaluator.evaluate(policy, part, ActionMode::Mean, &on_done)?;
        results.extend(done.into_iter().map(|r| {
            let index = r.index + offset;
            r.at(index)
        }));
    }
    Ok(Some(results))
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

    #[test]
    fn a_queue_of_more_than_the_failures_fills_up_with_the_lowest_return_successes() {
        let r = [ep(0, 5.0, true), ep(1, -3.0, false), ep(2, -10.0, true), ep(3, 2.0, true), ep(4, 1.0, false)];
        let q = correction_queue(&r, 4);
        let order: Vec<(usize, bool)> = q.entries.iter().map(|e| (e.index, e.success)).collect();
        assert_eq!(order, vec![(1, false), (4, false), (2, true), (3, true)]);
        assert_eq!((q.episodes, q.successes, q.filled_with_successes), (5, 3, 2));
        let q = correction_queue(&r, 1);
        assert_eq!((q.entries.len(), q.entries[0].index, q.filled_with_successes), (1, 1, 0));
        let q = correction_queue(&r, 9);
        assert_eq!((q.entries.len(), q.filled_with_successes), (5, 3), "every episode, no more");
        assert!(correction_queue(&r, 0).entries.is_empty());
    }
}
