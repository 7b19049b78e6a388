//! How fast a study's iterations went: [`LoggedPace`], read from the checkpoints in a study
//! directory, prices what a `--resume` has left at the times its own runs logged.
//!
//! The estimate's probe times one iteration straight after behaviour cloning, of a policy that
//! never grasps. Once policies grasp, every sampled episode simulates contact: the medium study's
//! runs averaged 1.2 to 2.6 times the probe's iteration on the same machine (8.4–17.2 s against
//! 6.5–7.8 s), their last 32 iterations up to 3.5 times. A resumed study can do better than that
//! floor, because its checkpoints hold the time of every iteration they trained. It is still a
//! floor: a run that succeeds sooner than the runs that logged it, or an hour when the machine is
//! slower, takes longer (the README's re-run: 30.0 min logged, 37.9 and 60.7 min taken).

use train::{IterationRecord, RunDir};

use crate::error::{Result, StudyError};
use crate::plan::Plan;
use crate::resume::PlannedRun;

/// Seconds of one RL iteration and of one sampled trajectory.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pace {
    /// One iteration: sampling, advantages, NPG step and value fit (not evaluation).
    pub iteration_s: f64,
    /// Wall-clock seconds per trajectory sampled in it (the cost of one evaluation episode).
    pub trajectory_s: f64,
}

impl Pace {
    /// The pace of one logged iteration of a run that sampled `traj_per_iter` trajectories.
    pub fn of(r: &IterationRecord, traj_per_iter: usize) -> Pace {
        Pace {
            iteration_s: r.time_sampling_s + r.time_advantages_s + r.time_npg_s + r.time_vf_s,
            trajectory_s: r.time_sampling_s / traj_per_iter.max(1) as f64,
        }
    }
}

/// For each RL iteration (by index from 0), the median pace over the logs that reach it: the
/// median, because a sitting shared with other work logs some iterations several times slower.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct LoggedPace {
    by_iteration: Vec<Pace>,
    /// Logs the medians are over.
    pub runs: usize,
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    let n = v.len();
    if n % 2 == 1 { v[n / 2] } else { (v[n / 2 - 1] + v[n / 2]) / 2.0 }
}

impl LoggedPace {
    /// The medians over `logs` (each one run's iterations, in order).
    pub fn from_logs(logs: &[Vec<Pace>]) -> LoggedPace {
        let longest = logs.iter().map(Vec::len).max().unwrap_or(0);
        let by_iteration = (0..longest)
            .map(|i| {
                let at: Vec<Pace> = logs.iter().filter_map(|l| l.get(i).copied()).collect();
                Pace {
                    iteration_s: median(at.iter().map(|p| p.iteration_s).collect()),
                    trajectory_s: median(at.iter().map(|p| p.trajectory_s).collect()),
                }
            })
            .collect();
        LoggedPace { by_iteration, runs: logs.iter().filter(|l| !l.is_empty()).count() }
    }

    /// The logs of the latest checkpoints (`done`, as [`crate::resume::completed`] reads them) of
    /// the runs trained on `threads` threads; a run trained on another count says nothing about
    /// this one's pace.
    pub fn read(runs: &[PlannedRun], done: &[Option<usize>], threads: usize) -> Result<LoggedPace> {
        let mut logs = Vec::new();
        for (r, d) in runs.iter().zip(done) {
            let Some(d) = d.filter(|&d| d > 0) else { continue };
            let what = || format!("the checkpoint after {d} iterations in {}", r.dir.display());
            let ckpt = RunDir::create(&r.dir)
                .and_then(|dir| dir.load_checkpoint(d))
                .map_err(|source| StudyError::Train { what: what(), source })?;
            let c = &ckpt.state.config;
            if c.threads == threads {
                logs.push(ckpt.state.log.iter().take(d).map(|l| Pace::of(l, c.traj_per_iter)).collect());
            }
        }
        Ok(LoggedPace::from_logs(&logs))
    }

    /// The pace of iteration `i` (from 0): the logged median, or `probe` past the longest log.
    pub fn at(&self, i: usize, probe: Pace) -> Pace {
        self.by_iteration.get(i).copied().unwrap_or(probe)
    }

    /// Seconds at this pace of the RL iterations and evaluations that
    /// [`crate::resume::Remaining::of`] counts for the same `runs` and `done`: iteration `i` at
    /// its median, an evaluation after `k` iterations at the trajectory time of iteration `k − 1`
    /// (after BC: of iteration 0), a π0's failure search at that of its last.
    pub fn price(&self, plan: &Plan, runs: &[PlannedRun], done: &[Option<usize>], probe: Pace) -> f64 {
        let episode_s = |k: usize| plan.eval_states as f64 * self.at(k.saturating_sub(1), probe).trajectory_s;
        runs.iter()
            .zip(done)
            .map(|(r, d)| {
                let d = d.map(|d| d.min(r.iterations));
                let training: f64 = (d.unwrap_or(0)..r.iterations).map(|i| self.at(i, probe).iteration_s).sum();
                let evaluations = plan.evaluation_points(r.iterations).filter(|&k| d.is_none_or(|d| k > d));
                let search = r.pi0.then_some(r.iterations);
                training + evaluations.chain(search).map(episode_s).sum::<f64>()
            })
            .sum()
    }
}

#[cfg(test)]
mod tests {
    use std::path::Path;

    use super::*;
    use crate::resume::tests::plan;
    use crate::resume::{Remaining, planned_runs};

    fn pace(iteration_s: f64, trajectory_s: f64) -> Pace {
        Pace { iteration_s, trajectory_s }
    }

    #[test]
    fn medians_are_taken_over_the_logs_that_reach_each_iteration() {
        let logs = vec![
            vec![pace(1.0, 0.1), pace(2.0, 0.2), pace(9.0, 0.9)],
            vec![pace(3.0, 0.3), pace(4.0, 0.4)],
            vec![pace(100.0, 10.0)],
            vec![],
        ];
        let p = LoggedPace::from_logs(&logs);
        assert_eq!(p.runs, 3);
        let probe = pace(0.5, 0.05);
        // Iteration 0: 1, 3, 100 → 3 (the slow sitting's 100 does not drag it); 1: 2, 4 → 3;
        // 2: 9 alone; 3: nothing logged, the probe's.
        let close = |a: Pace, b: Pace| {
            (a.iteration_s - b.iteration_s).abs() < 1e-12 && (a.trajectory_s - b.trajectory_s).abs() < 1e-12
        };
        assert!(close(p.at(0, probe), pace(3.0, 0.3)), "{:?}", p.at(0, probe));
        assert!(close(p.at(1, probe), pace(3.0, 0.3)), "{:?}", p.at(1, probe));
        assert!(close(p.at(2, probe), pace(9.0, 0.9)), "{:?}", p.at(2, probe));
        assert_eq!(p.at(3, probe), probe);
    }

    #[test]
    fn with_nothing_logged_the_price_is_the_probes_for_what_is_left() {
        let plan = plan();
        let runs = planned_runs(&plan, Path::new("out"));
        let mut done = vec![None; runs.len()];
        done[0] = Some(12);
        done[2] = Some(8);
        done[3] = Some(40);
        let left = Remaining::of(&plan, &runs, &done);
        let probe = pace(2.0, 0.25);
        let want = left.iterations as f64 * 2.0 + (left.evaluations * plan.eval_states) as f64 * 0.25;
        let got = LoggedPace::default().price(&plan, &runs, &done, probe);
        assert!((got - want).abs() < 1e-9, "{got} vs {want}");
    }

    #[test]
    fn logged_iterations_price_the_runs_that_still_need_them() {
        let plan = plan();
        let runs = planned_runs(&plan, Path::new("out"));
        // Iteration i logged at i + 1 seconds, 0.01 · (i + 1) per trajectory, to iteration 16.
        let log: Vec<Pace> = (0..16).map(|i| pace(i as f64 + 1.0, 0.01 * (i as f64 + 1.0))).collect();
        let p = LoggedPace::from_logs(&[log]);
        let probe = pace(50.0, 1.0);
        // Every run but the second policy is done; it has 8 of 24: iterations 8..16 logged (9 +
        // 10 + … + 16 = 100 s), 16..24 at the probe's 50 s; evaluations after 16 (iteration 15's
        // 0.16 s a trajectory) and 24 (the probe's 1 s); each π0's failure search after 12 (0.12 s).
        let mut done: Vec<Option<usize>> = runs.iter().map(|r| Some(r.iterations)).collect();
        done[3] = Some(8);
        let n = plan.eval_states as f64;
        let want = 100.0 + 8.0 * 50.0 + n * (0.16 + 1.0) + 2.0 * n * 0.12;
        let got = p.price(&plan, &runs, &done, probe);
        assert!((got - want).abs() < 1e-9, "{got} vs {want}");
    }
}
