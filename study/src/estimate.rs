//! The study's measured cost, before any run trains: one behaviour cloning and one DAPG
//! iteration on the originals ([`Estimate`]), priced over the whole plan and over what a
//! `--resume` still has to do (at the probe's pace and at the pace the checkpoints logged), and
//! the line that announces it.

use std::path::Path;
use std::time::Instant;

use serde::Serialize;
use sim::rollout::Trajectory;
use train::Trainer;

use crate::error::{Result, StudyError};
use crate::pace::{LoggedPace, Pace};
use crate::plan::Plan;
use crate::resume::{PlannedRun, Remaining, completed, planned_runs};
use crate::run::train_config;

/// The measured cost of the plan.
#[derive(Debug, Clone, Serialize)]
pub struct Estimate {
    /// Threads the probe ran on.
    pub threads: usize,
    /// Seconds of behaviour cloning on 30 demos.
    pub bc_s: f64,
    /// Seconds of one DAPG iteration (sampling, advantages, NPG, value fit).
    pub iteration_s: f64,
    /// Wall-clock seconds per sampled trajectory (the cost of one evaluation episode).
    pub trajectory_s: f64,
    /// Seconds per recorded demonstration (from the originals).
    pub demo_s: f64,
    /// Training runs.
    pub runs: usize,
    /// RL iterations in all.
    pub iterations: usize,
    /// Evaluation episodes in all.
    pub eval_episodes: usize,
    /// The expected wall time of the whole study.
    pub expected_s: f64,
    /// RL iterations the run directories' checkpoints already hold (0 without `--resume`).
    pub done_iterations: usize,
    /// The expected wall time of what is left of it at the probe's pace (`expected_s` without
    /// `--resume`).
    pub remaining_s: f64,
    /// Checkpointed runs on this thread count whose logged iteration times price
    /// `remaining_logged_s`.
    pub logged_runs: usize,
    /// What is left at the pace those runs logged, iteration by iteration (the probe's past
    /// their longest log); `None` without such runs. Grasping policies iterate more slowly than
    /// the probe's, so this is the closer figure once a study has run a while.
    pub remaining_logged_s: Option<f64>,
}

/// What a study directory holds: the plan's runs, their checkpoints' iterations, what is left and
/// the pace the checkpoints logged.
pub(crate) struct Checkpointed {
    runs: Vec<PlannedRun>,
    done: Vec<Option<usize>>,
    /// What is left of the plan.
    pub(crate) left: Remaining,
    pace: LoggedPace,
}

impl Checkpointed {
    /// Reads the checkpoints of the plan's runs in `out` (none without `resume`).
    pub(crate) fn read(plan: &Plan, out: &Path, resume: bool) -> Result<Checkpointed> {
        let runs = planned_runs(plan, out);
        let done = if resume { completed(&runs)? } else { vec![None; runs.len()] };
        let left = Remaining::of(plan, &runs, &done);
        let pace = LoggedPace::read(&runs, &done, plan.threads)?;
        Ok(Checkpointed { runs, done, left, pace })
    }
}

/// Measures one behaviour cloning on `demos` and one DAPG iteration, and prices the plan and
/// what `held` leaves of it (`demo_s`: seconds per recorded demonstration).
pub(crate) fn probe(plan: &Plan, demos: &[Trajectory], demo_s: f64, held: &Checkpointed) -> Result<Estimate> {
    let left = &held.left;
    let mut cfg = train_config(plan, 1, plan.seeds[0]);
    cfg.eval.episodes = 0;
    cfg.checkpoint_every = 0;
    let t0 = Instant::now();
    let failed = |source| StudyError::Train { what: "the timing probe".into(), source };
    let mut trainer = Trainer::new(&cfg, demos, &()).map_err(failed)?;
    let bc_s = t0.elapsed().as_secs_f64();
    let r = trainer.step(&()).map_err(failed)?;
    let iteration_s = r.time_sampling_s + r.time_advantages_s + r.time_npg_s + r.time_vf_s;
    let trajectory_s = r.time_sampling_s / plan.traj_per_iter as f64;
    let eval_episodes = plan.total_evaluations() * plan.eval_states;
    let corrective: usize = plan.pi0.iter().map(|p| p.corrective).sum();
    let cost = |runs: usize, iterations: usize, episodes: usize| {
        runs as f64 * bc_s
            + iterations as f64 * iteration_s
            + episodes as f64 * trajectory_s
            + corrective as f64 * demo_s
    };
    let expected_s = cost(plan.run_count(), plan.total_iterations(), eval_episodes);
    let remaining_s = cost(left.fresh_runs, left.iterations, left.evaluations * plan.eval_states);
    let logged = &held.pace;
    let remaining_logged_s = (logged.runs > 0).then(|| {
        let at_probe = Pace { iteration_s, trajectory_s };
        cost(left.fresh_runs, 0, 0) + logged.price(plan, &held.runs, &held.done, at_probe)
    });
    Ok(Estimate {
        threads: plan.threads,
        bc_s,
        iteration_s,
        trajectory_s,
        demo_s,
        runs: plan.run_count(),
        iterations: plan.total_iterations(),
        eval_episodes,
        expected_s,
        done_iterations: plan.total_iterations() - left.iterations,
        remaining_s,
        logged_runs: logged.runs,
        remaining_logged_s,
    })
}

/// Prints the estimate on stderr (before any training, so a long study can be stopped in time)
/// and logs it.
pub(crate) fn announce(plan: &Plan, estimate: &Estimate) {
    let resumed = if estimate.done_iterations > 0 {
        format!(
            "; --resume: the checkpoints hold {} of those iterations, {} remain{}",
            estimate.done_iterations,
            human_duration(estimate.remaining_s),
            logged_remainder(estimate)
        )
    } else {
        String::new()
    };
    eprintln!(
        "dexrec experiment paper ({}): {} runs, {} DAPG iterations × {} trajectories, {} evaluation episodes; \
         one iteration took {:.2} s on {} threads → expected wall time {}{resumed}",
        plan.scale.name(),
        estimate.runs,
        estimate.iterations,
        plan.traj_per_iter,
        estimate.eval_episodes,
        estimate.iteration_s,
        estimate.threads,
        human_duration(estimate.expected_s)
    );
    tracing::info!(
        expected_s = estimate.expected_s,
        remaining_s = estimate.remaining_s,
        done_iterations = estimate.done_iterations,
        iteration_s = estimate.iteration_s,
        "estimate"
    );
}

/// `" (4 h 10 min at the pace its 14 checkpointed runs logged)"`, or nothing without such runs.
pub fn logged_remainder(e: &Estimate) -> String {
    match e.remaining_logged_s {
        Some(s) => format!(" ({} at the pace its {} checkpointed runs logged)", human_duration(s), e.logged_runs),
        None => String::new(),
    }
}

/// `1 h 05 min`, `3 min 20 s`, `12 s`.
pub fn human_duration(s: f64) -> String {
    let s = s.max(0.0).round() as u64;
    match s {
        0..60 => format!("{s} s"),
        60..3600 => format!("{} min {:02} s", s / 60, s % 60),
        _ => format!("{} h {:02} min", s / 3600, (s % 3600) / 60),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn durations_read_well() {
        assert_eq!(human_duration(12.4), "12 s");
        assert_eq!(human_duration(200.0), "3 min 20 s");
        assert_eq!(human_duration(3900.0), "1 h 05 min");
    }
}
