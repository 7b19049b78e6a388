//! The study's statistics: the sample mean and std over seeds ([`mean_std`]), the 95% confidence
//! interval of a mean ([`mean_ci95`], Student's t) and of a difference of two policies' means
//! ([`diff_ci95`], Welch), and the paired permutation test over evaluation states
//! ([`paired_permutation`]) the paper's comparisons need — all pure functions of the numbers given.

use serde::Serialize;
use sim::Rng;

/// Student's t 0.975 quantiles for 1..=30 degrees of freedom.
const T975: [f64; 30] = [
    12.706, 4.303, 3.182, 2.776, 2.571, 2.447, 2.365, 2.306, 2.262, 2.228, 2.201, 2.179, 2.160, 2.145, 2.131, 2.120,
    2.110, 2.101, 2.093, 2.086, 2.080, 2.074, 2.069, 2.064, 2.060, 2.056, 2.052, 2.048, 2.045, 2.042,
];
/// Beyond 30: (df, quantile) down to the normal's 1.960 at df = ∞.
const T975_TAIL: [(f64, f64); 3] = [(40.0, 2.021), (60.0, 2.000), (120.0, 1.980)];

/// The t distribution's 0.975 quantile at `df` degrees of freedom (≥ 1; fractional df, as
/// Welch's, interpolate linearly in 1/df between tabulated values).
pub fn t975(df: f64) -> f64 {
    let df = df.max(1.0);
    let mut points: Vec<(f64, f64)> = T975.iter().enumerate().map(|(i, t)| ((i + 1) as f64, *t)).collect();
    points.extend(T975_TAIL);
    if let Some(&(_, t)) = points.iter().find(|(d, _)| *d == df) {
        return t;
    }
    // Between two tabulated df (or past the last one, toward 1.960 at 1/df = 0).
    let (lo, hi) = match points.iter().position(|(d, _)| *d > df) {
        Some(k) => (points[k - 1], points[k]),
        None => (points[points.len() - 1], (f64::INFINITY, 1.960)),
    };
    let (x, x0, x1) = (1.0 / df, 1.0 / lo.0, 1.0 / hi.0);
    lo.1 + (x - x0) / (x1 - x0) * (hi.1 - lo.1)
}

/// A mean over seeds with its 95% confidence interval.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct MeanCi {
    /// Values.
    pub n: usize,
    /// Their mean.
    pub mean: f64,
    /// Half-width of the 95% interval (`None` for fewer than two values).
    pub half_width: Option<f64>,
}

/// Mean and sample standard deviation (n − 1; 0 for fewer than two values, 0 and 0 for none).
pub fn mean_std(v: &[f64]) -> (f64, f64) {
    let n = v.len();
    if n == 0 {
        return (0.0, 0.0);
    }
    let mean = v.iter().sum::<f64>() / n as f64;
    if n < 2 {
        return (mean, 0.0);
    }
    let var = v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1) as f64;
    (mean, var.sqrt())
}

/// Half-width t(0.975, n − 1) · s / √n of the 95% interval of a mean of `n` values whose sample
/// standard deviation is `std` (`None` for fewer than two values).
pub fn ci95_half_width(n: usize, std: f64) -> Option<f64> {
    (n >= 2).then(|| t975((n - 1) as f64) * std / (n as f64).sqrt())
}

/// Mean ± t(0.975, n − 1) · s / √n.
pub fn mean_ci95(v: &[f64]) -> MeanCi {
    let (mean, std) = mean_std(v);
    MeanCi { n: v.len(), mean, half_width: ci95_half_width(v.len(), std) }
}

/// The difference of two means with its 95% interval.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct DiffCi {
    /// mean(a) − mean(b).
    pub diff: f64,
    /// Half-width of Welch's 95% interval (`None` unless both sides have two values or more).
    pub half_width: Option<f64>,
    /// Welch–Satterthwaite degrees of freedom (`None` with the half-width).
    pub df: Option<f64>,
}

impl DiffCi {
    /// Whether the interval lies wholly above (1) or below (−1) zero, or holds it (0; also when
    /// there is no interval).
    pub fn sign(&self) -> i8 {
        match self.half_width {
            Some(h) if self.diff - h > 0.0 => 1,
            Some(h) if self.diff + h < 0.0 => -1,
            _ => 0,
        }
    }
}

/// mean(a) − mean(b) ± t(0.975, ν)·√(s²ₐ/nₐ + s²ᵦ/nᵦ), ν by Welch–Satterthwaite (seeds of two
/// policies are independent runs, not pairs). When both variances are 0 the interval is 0 wide.
pub fn diff_ci95(a: &[f64], b: &[f64]) -> DiffCi {
    let ((ma, sa), (mb, sb)) = (mean_std(a), mean_std(b));
    let diff = ma - mb;
    if a.len() < 2 || b.len() < 2 {
        return DiffCi { diff, half_width: None, df: None };
    }
    let (qa, qb) = (sa * sa / a.len() as f64, sb * sb / b.len() as f64);
    let se2 = qa + qb;
    if se2 == 0.0 {
        return DiffCi { diff, half_width: Some(0.0), df: Some((a.len() + b.len() - 2) as f64) };
    }
    let df = se2 * se2 / (qa * qa / (a.len() - 1) as f64 + qb * qb / (b.len() - 1) as f64);
    DiffCi { diff, half_width: Some(t975(df) * se2.sqrt()), df: Some(df) }
}

/// A paired permutation (sign-flip) test over evaluation states.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct PermutationTest {
    /// Paired states.
    pub states: usize,
    /// Mean over states of a − b.
    pub mean_diff: f64,
    /// Two-sided p-value: (1 + flips with |mean| ≥ the observed) / (1 + flips).
    pub p_value: f64,
    /// Random sign flips drawn.
    pub permutations: usize,
}

/// Tests whether paired per-state values `a[i]`, `b[i]` (e.g. each policy's success on state i,
/// averaged over its seeds) differ: under the null the sign of each difference is a coin flip;
/// `permutations` random flips from `seed` give the two-sided p-value. `None` if the lengths
/// differ or there are no states.
pub fn paired_permutation(a: &[f64], b: &[f64], permutations: usize, seed: u64) -> Option<PermutationTest> {
    if a.len() != b.len() || a.is_empty() {
        return None;
    }
    let d: Vec<f64> = a.iter().zip(b).map(|(x, y)| x - y).collect();
    let n = d.len() as f64;
    let observed = d.iter().sum::<f64>() / n;
    // Compare sums with a tolerance: the flips give the same sums as the observation exactly
    // only up to rounding.
    let threshold = observed.abs() * n - 1e-9;
    let mut rng = Rng::seed_from(seed);
    let mut extreme = 0usize;
    for _ in 0..permutations {
        let sum: f64 = d.iter().map(|x| if rng.next_u64() & 1 == 1 { *x } else { -*x }).sum();
        if sum.abs() >= threshold {
            extreme += 1;
        }
    }
    Some(PermutationTest {
        states: d.len(),
        mean_diff: observed,
        p_value: (1 + extreme) as f64 / (1 + permutations) as f64,
        permutations,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn mean_std_is_the_sample_std() {
        assert_eq!(mean_std(&[]), (0.0, 0.0));
        assert_eq!(mean_std(&[40.0]), (40.0, 0.0));
        let (m, s) = mean_std(&[10.0, 20.0, 30.0]);
        assert!((m - 20.0).abs() < 1e-12 && (s - 10.0).abs() < 1e-12, "{m} {s}");
    }

    #[test]
    fn t_quantiles_are_the_tables_and_interpolate_toward_the_normal() {
        assert_eq!(t975(1.0), 12.706);
        assert_eq!(t975(2.0), 4.303);
        assert_eq!(t975(30.0), 2.042);
        let mid = t975(2.5);
        assert!(3.182 < mid && mid < 4.303, "{mid}");
        assert!((t975(1e9) - 1.960).abs() < 1e-6);
        assert!(t975(0.2) == 12.706, "below 1 df is clamped to 1");
    }

    #[test]
    fn confidence_intervals_of_known_samples() {
        // 10, 20, 30: mean 20, s = 10, half-width 4.303 · 10 / √3.
        let c = mean_ci95(&[10.0, 20.0, 30.0]);
        assert_eq!((c.n, c.mean), (3, 20.0));
        assert!((c.half_width.unwrap() - 4.303 * 10.0 / 3f64.sqrt()).abs() < 1e-9);
        assert_eq!(mean_ci95(&[5.0]).half_width, None);
        // Equal variances and sizes: Welch's df is 2(n − 1) = 4.
        let d = diff_ci95(&[10.0, 20.0, 30.0], &[0.0, 10.0, 20.0]);
        assert_eq!(d.diff, 10.0);
        assert!((d.df.unwrap() - 4.0).abs() < 1e-9);
        assert!((d.half_width.unwrap() - 2.776 * (200.0f64 / 3.0).sqrt()).abs() < 1e-9);
        assert_eq!(d.sign(), 0, "the interval holds 0");
        let clear = diff_ci95(&[60.0, 62.0, 64.0], &[5.0, 7.0, 9.0]);
        assert_eq!(clear.sign(), 1);
        assert_eq!(diff_ci95(&[5.0, 7.0, 9.0], &[60.0, 62.0, 64.0]).sign(), -1);
    }

    #[test]
    fn the_permutation_test_finds_a_real_difference_and_not_a_null_one() {
        // 200 states: a succeeds on 120, b on 40 of the same ones plus none else.
        let a: Vec<f64> = (0..200).map(|i| if i < 120 { 1.0 } else { 0.0 }).collect();
        let b: Vec<f64> = (0..200).map(|i| if i < 40 { 1.0 } else { 0.0 }).collect();
        let t = paired_permutation(&a, &b, 5000, 1).unwrap();
        assert_eq!(t.states, 200);
        assert!((t.mean_diff - 0.4).abs() < 1e-12);
        assert!(t.p_value < 0.001, "{t:?}");
        // Same number of wins each way: no evidence.
        let c: Vec<f64> = (0..200).map(|i| if i % 2 == 0 { 1.0 } else { 0.0 }).collect();
        let e: Vec<f64> = (0..200).map(|i| if i % 2 == 1 { 1.0 } else { 0.0 }).collect();
        let null = paired_permutation(&c, &e, 5000, 1).unwrap();
        assert!(null.p_value > 0.9, "{null:?}");
        // Identical results: every flip is as extreme as the observed 0.
        assert_eq!(paired_permutation(&a, &a, 100, 1).unwrap().p_value, 1.0);
        assert!(paired_permutation(&a, &b[..10], 100, 1).is_none());
        // A small, exactly known case: 3 states differ by +1, the rest 0; of the 8 sign
        // patterns, 2 reach |sum| = 3, so p → 1/4.
        let x = [1.0, 1.0, 1.0, 0.0, 0.0];
        let y = [0.0; 5];
        let p = paired_permutation(&x, &y, 40_000, 9).unwrap().p_value;
        assert!((p - 0.25).abs() < 0.01, "{p}");
    }
}
