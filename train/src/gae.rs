//! Returns and advantages as mjrl's `process_samples`: discounted returns, generalised advantage
//! estimation (γ = 0.995, λ = 0.97 in hand_dapg) and whitening over the batch.
//!
//! Relocate episodes end by the horizon, never by termination, so the value after the last step
//! is bootstrapped with the baseline's last prediction (mjrl: `b1 = append(b, b[-1])`).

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

/// GAE advantages of one trajectory from its rewards and the baseline's values.
pub fn gae(rewards: &[f64], values: &[f64], gamma: f64, lambda: f64) -> Vec<f64> {
    let n = rewards.len();
    let next = |t: usize| if t + 1 < n { values[t + 1] } else { values[n - 1] };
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
        // λ = 1: A_t = Σ γ^k r_{t+k} + γ^{n−t} v_last − v_t.
        let a = gae(&r, &v, g, 1.0);
        let ret = discount_sum(&r, g);
        for t in 0..3 {
            let want = ret[t] + g.powi((3 - t) as i32) * v[2] - v[t];
            assert!((a[t] - want).abs() < 1e-12, "{t}: {} vs {want}", a[t]);
        }
        // λ = 0: one-step TD errors.
        let a0 = gae(&r, &v, g, 0.0);
        assert!((a0[0] - (1.0 + 0.9 * 0.25 - 0.5)).abs() < 1e-12);
        assert!((a0[2] - (2.0 + 0.9 * 1.0 - 1.0)).abs() < 1e-12);
    }

    #[test]
    fn whitened_has_zero_mean_unit_std() {
        let w = whiten(&[1.0, 2.0, 3.0, 10.0]);
        let (m, s) = mean_std(&w);
        assert!(m.abs() < 1e-12 && (s - 1.0).abs() < 1e-5);
    }
}
