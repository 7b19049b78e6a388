//! Returns and advantages as mjrl's `process_samples`: discounted returns, generalised advantage
//! estimation (γ = 0.995, λ = 0.97 in hand_dapg) and whitening over the batch.
//!
//! The value after a path's last step is `0.0 if path["terminated"] else b[-1]`
//! (`mjrl/utils/process_samples.py`, `compute_advantages`). mjrl runs relocate under gym's
//! `TimeLimit` (`max_episode_steps` 200), which reports `done` at the horizon, so every path the
//! sampler returns is terminated and bootstraps with 0: [`PathEnd::Terminated`].

/// How a path ended, which decides the value bootstrapped after its last step.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PathEnd {
    /// `done` was reported (for relocate: the time limit): the value after the last step is 0.
    Terminated,
    /// Cut off without `done`: the baseline's last prediction stands in for the next value.
    Truncated,
}

/// `y[t] = Σ_{k ≥ t} γ^{k−t} x[k]`.
pub fn discount_sum(x: &[f64], gamma: f64) -> Vec<f64> {
    let mut y = vec![0.0; x.len()];
    let mut run = 0.0;
    for t in (0..x.len()).rev() {
        run = x[t] + gamma * run;
        y[t] = run;
    }
    y
}

/// GAE advantages of one trajectory from its rewards and the baseline's values:
/// `δ_t = r_t + γ·b_{t+1} − b_t` with `b_T` given by `end`, then `A = discount_sum(δ, γλ)`.
pub fn gae(rewards: &[f64], values: &[f64], gamma: f64, lambda: f64, end: PathEnd) -> Vec<f64> {
    let n = rewards.len();
    let last = match end {
        PathEnd::Terminated => 0.0,
        PathEnd::Truncated => values.last().copied().unwrap_or(0.0),
    };
    let next = |t: usize| if t + 1 < n { values[t + 1] } else { last };
    let deltas: Vec<f64> = (0..n).map(|t| rewards[t] + gamma * next(t) - values[t]).collect();
    discount_sum(&deltas, gamma * lambda)
}

/// Mean and population standard deviation.
pub fn mean_std(x: &[f64]) -> (f64, f64) {
    let n = x.len().max(1) as f64;
    let mean = x.iter().sum::<f64>() / n;
    let var = x.iter().map(|v| (v - mean) * (v - mean)).sum::<f64>() / n;
    (mean, var.sqrt())
}

/// mjrl's advantage whitening: (a − mean) / (std + 1e-6).
pub fn whiten(x: &[f64]) -> Vec<f64> {
    let (m, s) = mean_std(x);
    x.iter().map(|v| (v - m) / (s + 1e-6)).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn discounted_sums_by_hand() {
        assert_eq!(discount_sum(&[1.0, 2.0, 4.0], 0.5), vec![1.0 + 1.0 + 1.0, 2.0 + 2.0, 4.0]);
    }

    #[test]
    fn gae_with_lambda_one_is_return_minus_value_plus_bootstrap() {
        let r = [1.0, 0.0, 2.0];
        let v = [0.5, 0.25, 1.0];
        let g = 0.9;
        let ret = discount_sum(&r, g);
        // λ = 1, truncated: A_t = Σ γ^k r_{t+k} + γ^{n−t} v_last − v_t.
        let a = gae(&r, &v, g, 1.0, PathEnd::Truncated);
        // λ = 1, terminated: A_t = Σ γ^k r_{t+k} − v_t (nothing after the last step).
        let at = gae(&r, &v, g, 1.0, PathEnd::Terminated);
        for t in 0..3 {
            let want = ret[t] + g.powi((3 - t) as i32) * v[2] - v[t];
            assert!((a[t] - want).abs() < 1e-12, "{t}: {} vs {want}", a[t]);
            assert!((at[t] - (ret[t] - v[t])).abs() < 1e-12, "{t}: {} vs {}", at[t], ret[t] - v[t]);
        }
        // λ = 0: one-step TD errors; only the last differs between the two ends.
        let a0 = gae(&r, &v, g, 0.0, PathEnd::Truncated);
        let t0 = gae(&r, &v, g, 0.0, PathEnd::Terminated);
        assert!((a0[0] - (1.0 + 0.9 * 0.25 - 0.5)).abs() < 1e-12);
        assert_eq!(a0[0], t0[0]);
        assert!((a0[2] - (2.0 + 0.9 * 1.0 - 1.0)).abs() < 1e-12);
        assert!((t0[2] - (2.0 - 1.0)).abs() < 1e-12);
    }

    /// mjrl's `compute_advantages` written out for a 200-step terminated path, term by term:
    /// `b1 = append(b, 0.0)`, `δ = r + γ·b1[1:] − b1[:-1]`, `A_t = Σ_k (γλ)^k δ_{t+k}`, with
    /// hand_dapg's γ and λ and values large enough (≈ 30 at the end, a successful episode's
    /// value scale) that bootstrapping with `b[-1]` would move the last advantages by γ·b_T.
    #[test]
    fn a_200_step_path_matches_mjrl_compute_advantages() {
        let (g, l) = (0.995, 0.97);
        let n = 200;
        let r: Vec<f64> = (0..n).map(|t| if t > 120 { 30.0 } else { -0.1 + 0.01 * (t as f64).sin() }).collect();
        let b: Vec<f64> = (0..n).map(|t| 30.0 * (t as f64 / n as f64) + 0.3 * (t as f64 * 0.7).cos()).collect();
        let mut b1 = b.clone();
        b1.push(0.0);
        let delta: Vec<f64> = (0..n).map(|t| r[t] + g * b1[t + 1] - b1[t]).collect();
        let want: Vec<f64> =
            (0..n).map(|t| (t..n).map(|k| (g * l).powi((k - t) as i32) * delta[k]).sum::<f64>()).collect();
        let got = gae(&r, &b, g, l, PathEnd::Terminated);
        for t in 0..n {
            assert!((got[t] - want[t]).abs() < 1e-9 * want[t].abs().max(1.0), "t = {t}: {} vs {}", got[t], want[t]);
        }
        // The other bootstrap differs at the last step by exactly γ·b[-1] (≈ 29.8 here).
        let trunc = gae(&r, &b, g, l, PathEnd::Truncated);
        assert!((trunc[n - 1] - got[n - 1] - g * b[n - 1]).abs() < 1e-9);
        assert!(g * b[n - 1] > 29.0);
    }

    #[test]
    fn whitened_has_zero_mean_unit_std() {
        let w = whiten(&[1.0, 2.0, 3.0, 10.0]);
        let (m, s) = mean_std(&w);
        assert!(m.abs() < 1e-12 && (s - 1.0).abs() < 1e-5);
    }
}
