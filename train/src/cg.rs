//! Conjugate gradient for `A x = b` with a symmetric positive-definite `A` given as a product
//! function — mjrl's `cg_solve`: start from x = 0 (mjrl ignores its `x_0`), stop after
//! `max_iters` iterations or once rᵀr < `residual_tol`.

use crate::mlp::dot;

/// What CG ended with.
#[derive(Debug, Clone, PartialEq)]
pub struct CgSolution {
    /// The approximate solution.
    pub x: Vec<f64>,
    /// Iterations run.
    pub iterations: usize,
    /// rᵀr at the end.
    pub residual_sq: f64,
}

/// Solves `A x = b` for `a_times(v) = A v`.
pub fn conjugate_gradient(
    mut a_times: impl FnMut(&[f64]) -> Vec<f64>,
    b: &[f64],
    max_iters: usize,
    residual_tol: f64,
) -> CgSolution {
    let mut x = vec![0.0; b.len()];
    let mut r = b.to_vec();
    let mut p = r.clone();
    let mut rdotr = dot(&r, &r);
    let mut iterations = 0;
    for _ in 0..max_iters {
        if rdotr < residual_tol {
            break;
        }
        let z = a_times(&p);
        let v = rdotr / dot(&p, &z);
        crate::mlp::axpy(v, &p, &mut x);
        crate::mlp::axpy(-v, &z, &mut r);
        let new_rdotr = dot(&r, &r);
        let mu = new_rdotr / rdotr;
        for (p, r) in p.iter_mut().zip(&r) {
            *p = r + mu * *p;
        }
        rdotr = new_rdotr;
        iterations += 1;
    }
    CgSolution { x, iterations, residual_sq: rdotr }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn matvec(a: &[Vec<f64>], v: &[f64]) -> Vec<f64> {
        a.iter().map(|row| dot(row, v)).collect()
    }

    #[test]
    fn solves_a_known_spd_system_to_tolerance() {
        // A = MᵀM + I for a fixed M; x* known, b = A x*.
        let n = 8;
        let mut r = sim::Rng::seed_from(2);
        let m: Vec<Vec<f64>> = (0..n).map(|_| (0..n).map(|_| r.normal()).collect()).collect();
        let a: Vec<Vec<f64>> = (0..n)
            .map(|i| (0..n).map(|j| (0..n).map(|k| m[k][i] * m[k][j]).sum::<f64>() + f64::from(i == j)).collect())
            .collect();
        let x_star: Vec<f64> = (0..n).map(|i| i as f64 - 3.5).collect();
        let b = matvec(&a, &x_star);
        let sol = conjugate_gradient(|v| matvec(&a, v), &b, 50, 1e-20);
        assert!(sol.residual_sq < 1e-20, "{}", sol.residual_sq);
        assert!(sol.iterations <= n + 2, "{} iterations", sol.iterations);
        for (x, want) in sol.x.iter().zip(&x_star) {
            assert!((x - want).abs() < 1e-8, "{x} vs {want}");
        }
        // The iteration cap holds, and the residual reported is the real one.
        let short = conjugate_gradient(|v| matvec(&a, v), &b, 2, 1e-20);
        assert_eq!(short.iterations, 2);
        let res: Vec<f64> = matvec(&a, &short.x).iter().zip(&b).map(|(ax, b)| b - ax).collect();
        assert!((dot(&res, &res) - short.residual_sq).abs() < 1e-8 * short.residual_sq.max(1.0));
    }

    #[test]
    fn diagonal_system_converges_in_as_many_steps_as_distinct_eigenvalues() {
        let d = [2.0, 2.0, 5.0, 5.0];
        let b = [1.0, -1.0, 3.0, 0.5];
        let sol = conjugate_gradient(|v| v.iter().zip(&d).map(|(v, d)| v * d).collect(), &b, 10, 1e-10);
        assert_eq!(sol.iterations, 2);
        assert!((sol.x[2] - 0.6).abs() < 1e-12);
    }
}
