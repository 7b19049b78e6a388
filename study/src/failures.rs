//! π0's failure search: its K worst episodes on the evaluation states ([`worst_episodes`]), which
//! become Condition A's corrective initial states ([`Corrective`]), and what the manifest and
//! `table.md` keep of each search ([`FailureSearch`]). Pure: the study evaluates π0 and records
//! the corrective demonstrations.

use std::path::PathBuf;

use serde::Serialize;
use sim::InitState;
use sim::rollout::EpisodeResult;

use crate::plan::Pi0Spec;
use crate::run::RunRecord;

/// One corrective initial state: a failure of π0, by rank.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Corrective {
    /// 0 = the lowest return.
    pub rank: usize,
    /// Index in the evaluation set.
    pub eval_index: usize,
    /// π0's return there.
    #[serde(rename = "return")]
    pub total_return: f64,
    /// π0's goal steps there.
    pub goal_steps: usize,
    /// Whether π0 succeeded there (only when it failed on fewer states than needed).
    pub success: bool,
    /// The state.
    pub init: InitState,
}

/// π0's failure search.
#[derive(Debug, Clone, Serialize)]
pub struct FailureSearch {
    /// π0's run name.
    pub pi0: String,
    /// Its training seed.
    pub seed: u64,
    /// Its policy file.
    pub policy: PathBuf,
    /// Evaluation episodes.
    pub episodes: usize,
    /// Failed episodes.
    pub failures: usize,
    /// π0's success in percent on the evaluation states.
    pub success_pct: f64,
    /// Corrective demos wanted.
    pub wanted: usize,
    /// Successful episodes added (lowest return first) because π0 failed on fewer states.
    pub topped_up: usize,
    /// The corrective states, worst first.
    pub corrective: Vec<Corrective>,
}

impl FailureSearch {
    /// The search of `pi0` (trained as `record`) over its evaluation `results`: its
    /// `pi0.corrective` worst episodes (logged, with a warning when successes had to fill up).
    pub fn of(pi0: &Pi0Spec, record: &RunRecord, results: &[EpisodeResult]) -> FailureSearch {
        let (failures, topped_up, worst) = worst_episodes(results, pi0.corrective);
        if topped_up > 0 {
            tracing::warn!(
                pi0 = %pi0.name,
                failures,
                wanted = pi0.corrective,
                "π0 failed on fewer states than corrective demos are needed; the lowest-return successes fill up"
            );
        }
        tracing::info!(pi0 = %pi0.name, failures, episodes = results.len(), "failures ranked");
        FailureSearch {
            pi0: pi0.name.clone(),
            seed: record.seed,
            policy: record.dir.join("policy.json"),
            episodes: results.len(),
            failures,
            success_pct: 100.0 * (results.len() - failures) as f64 / results.len().max(1) as f64,
            wanted: pi0.corrective,
            topped_up,
            corrective: worst,
        }
    }

    /// The corrective initial states, worst first.
    pub fn states(&self) -> Vec<InitState> {
        self.corrective.iter().map(|c| c.init.clone()).collect()
    }
}

/// The K worst failures (lowest return first, ties by index — `train::failures::rank`), topped
/// up with the lowest-return successes when there are fewer than K failures.
pub fn worst_episodes(results: &[EpisodeResult], k: usize) -> (usize, usize, Vec<Corrective>) {
    let report = train::failures::rank(results, Some(k));
    let mut chosen: Vec<EpisodeResult> = report.ranked;
    let topped_up = k.saturating_sub(chosen.len());
    if topped_up > 0 {
        let mut ok: Vec<&EpisodeResult> = results.iter().filter(|r| r.success).collect();
        ok.sort_by(|a, b| a.total_return.total_cmp(&b.total_return).then(a.index.cmp(&b.index)));
        chosen.extend(ok.into_iter().take(topped_up).cloned());
    }
    let corrective = chosen
        .into_iter()
        .enumerate()
        .map(|(rank, r)| Corrective {
            rank,
            eval_index: r.index,
            total_return: r.total_return,
            goal_steps: r.goal_steps,
            success: r.success,
            init: r.init,
        })
        .collect();
    (report.failures, topped_up, corrective)
}

#[cfg(test)]
mod tests {
    use std::path::Path;

    use super::*;

    fn ep(index: usize, ret: f64, success: bool) -> EpisodeResult {
        EpisodeResult {
            index,
            init: InitState::new([0.01 * index as f64, 0.2], [0.0, 0.0, 0.2]),
            total_return: ret,
            goal_steps: if success { 100 } else { 0 },
            success,
            steps: 200,
        }
    }

    #[test]
    fn worst_episodes_rank_failures_then_top_up() {
        let r = [ep(0, 5.0, false), ep(1, -3.0, false), ep(2, -10.0, true), ep(3, 50.0, true), ep(4, 1.0, false)];
        let (f, up, w) = worst_episodes(&r, 2);
        assert_eq!((f, up), (3, 0));
        assert_eq!(w.iter().map(|c| c.eval_index).collect::<Vec<_>>(), vec![1, 4]);
        let (_, up, w) = worst_episodes(&r, 5);
        assert_eq!(up, 2);
        assert_eq!(w.iter().map(|c| c.eval_index).collect::<Vec<_>>(), vec![1, 4, 0, 2, 3]);
        assert_eq!(w.iter().map(|c| c.rank).collect::<Vec<_>>(), vec![0, 1, 2, 3, 4]);
    }

    #[test]
    fn a_search_keeps_pi0_s_success_and_its_worst_states() {
        let r = [ep(0, 5.0, false), ep(1, -3.0, false), ep(2, -10.0, true), ep(3, 50.0, true), ep(4, 1.0, false)];
        let pi0 = Pi0Spec { name: "pi0-10-O".into(), originals: 10, corrective: 4 };
        let record = RunRecord {
            name: pi0.name.clone(),
            seed: 123,
            dir: PathBuf::from("out/pi0/pi0-10-O"),
            iterations: 1,
            evals: Vec::new(),
            seconds: 0.0,
            mean_iteration_s: 0.0,
        };
        let s = FailureSearch::of(&pi0, &record, &r);
        assert_eq!(
            (s.pi0.as_str(), s.seed, s.policy.as_path()),
            ("pi0-10-O", 123, Path::new("out/pi0/pi0-10-O/policy.json"))
        );
        assert_eq!((s.episodes, s.failures, s.wanted, s.topped_up), (5, 3, 4, 1));
        assert_eq!(s.success_pct, 40.0);
        assert_eq!(s.corrective.iter().map(|c| c.eval_index).collect::<Vec<_>>(), vec![1, 4, 0, 2]);
        assert_eq!(s.states(), [1, 4, 0, 2].map(|i| r[i].init.clone()));
    }
}
