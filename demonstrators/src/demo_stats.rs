//! How a demonstration moves: the palm's path length, the time to reach the goal, and how
//! smoothly the actions change — the figures that tell a person's demos from a policy's or a
//! script's ([`DemoStats`], and their means over a set, [`DemoStatsSummary`]).

use retarget::linalg::dist;
use serde::Serialize;
use sim::rollout::Trajectory;
use sim::{ACT_DIM, OBS_DIM, STEP_S};

/// One demonstration's movement.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct DemoStats {
    /// Distance the palm site travelled over the episode (m), from the observations' palm − target.
    pub path_length_m: f64,
    /// Time of the first step with the ball within 0.1 m of the target (s), if any.
    pub time_to_goal_s: Option<f64>,
    /// Root mean square of the change of the action between consecutive steps, over all steps
    /// and the 30 action dimensions (normalised action units per step): 0 for constant actions.
    pub action_change_rms: f64,
}

impl DemoStats {
    /// The figures of `t`.
    pub fn of(t: &Trajectory) -> DemoStats {
        let palm = |o: &[f64; OBS_DIM]| [o[33], o[34], o[35]];
        let path_length_m = t.observations.windows(2).map(|w| dist(palm(&w[1]), palm(&w[0]))).sum();
        let time_to_goal_s = t.goal_achieved.iter().position(|g| *g).map(|i| i as f64 * STEP_S);
        let (sum, n) = t.actions.windows(2).fold((0.0, 0usize), |(s, n), w| {
            let d: f64 = (0..ACT_DIM).map(|j| (w[1][j].clamp(-1.0, 1.0) - w[0][j].clamp(-1.0, 1.0)).powi(2)).sum();
            (s + d, n + ACT_DIM)
        });
        DemoStats {
            path_length_m,
            time_to_goal_s,
            action_change_rms: if n == 0 { 0.0 } else { (sum / n as f64).sqrt() },
        }
    }
}

/// Means over a set of demonstrations.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct DemoStatsSummary {
    /// Demonstrations summarised.
    pub n: usize,
    /// Mean palm path length (m).
    pub mean_path_length_m: f64,
    /// Mean time to the goal over the demonstrations that reach it (s); `None` if none does.
    pub mean_time_to_goal_s: Option<f64>,
    /// Demonstrations that reach the goal at all.
    pub reached_goal: usize,
    /// Mean of the per-demonstration action change RMS.
    pub mean_action_change_rms: f64,
}

impl DemoStatsSummary {
    /// The means of `stats` (zeros for an empty set).
    pub fn of(stats: &[DemoStats]) -> DemoStatsSummary {
        let n = stats.len();
        let mean =
            |f: &dyn Fn(&DemoStats) -> f64| if n == 0 { 0.0 } else { stats.iter().map(f).sum::<f64>() / n as f64 };
        let times: Vec<f64> = stats.iter().filter_map(|s| s.time_to_goal_s).collect();
        DemoStatsSummary {
            n,
            mean_path_length_m: mean(&|s| s.path_length_m),
            mean_time_to_goal_s: (!times.is_empty()).then(|| times.iter().sum::<f64>() / times.len() as f64),
            reached_goal: times.len(),
            mean_action_change_rms: mean(&|s| s.action_change_rms),
        }
    }
}

#[cfg(test)]
mod tests {
    use sim::InitState;

    use super::*;

    fn trajectory(palm_x: &[f64], actions: &[f64], goals: &[bool]) -> Trajectory {
        let init = InitState { obj_pos: [0.0, 0.0, 0.035], target_pos: [0.0, 0.0, 0.2], qpos: None, qvel: None };
        let mut t = Trajectory::new(&init, palm_x.len());
        for ((x, a), g) in palm_x.iter().zip(actions).zip(goals) {
            let mut o = [0.0; OBS_DIM];
            o[33] = *x;
            t.observations.push(o);
            t.actions.push([*a; ACT_DIM]);
            t.rewards.push(0.0);
            t.goal_achieved.push(*g);
        }
        t
    }

    #[test]
    fn path_time_and_smoothness_of_a_known_episode() {
        let t = trajectory(&[0.0, 0.1, 0.3, 0.2], &[0.0, 0.5, 0.5, 2.0], &[false, false, true, true]);
        let s = DemoStats::of(&t);
        assert!((s.path_length_m - 0.4).abs() < 1e-12, "{}", s.path_length_m);
        assert_eq!(s.time_to_goal_s, Some(0.02));
        // Changes 0.5, 0, 0.5 (the last action clipped to 1) in every dimension.
        assert!((s.action_change_rms - (0.5f64 / 3.0).sqrt()).abs() < 1e-12, "{}", s.action_change_rms);
        let never = DemoStats::of(&trajectory(&[0.0, 0.0], &[0.1, 0.1], &[false, false]));
        assert_eq!((never.time_to_goal_s, never.action_change_rms), (None, 0.0));
        let sum = DemoStatsSummary::of(&[s, never]);
        assert_eq!((sum.n, sum.reached_goal, sum.mean_time_to_goal_s), (2, 1, Some(0.02)));
        assert!((sum.mean_path_length_m - 0.2).abs() < 1e-12);
    }
}
