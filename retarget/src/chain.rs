//! Fitting a serial chain of revolute joints to observed bone directions: the thumb's five joints
//! and the little finger's five (metacarpal cup included), where a closed form would have to
//! guess the one joint a hand tracker sees least.
//!
//! Each joint turns about a fixed axis of the frame left by the joints before it (MuJoCo's
//! convention); a bone's direction is the z axis of the frame after a given joint. Only rotations
//! matter, so positions never enter. The fit is a bounded Levenberg–Marquardt over
//! Σ |d_b(θ) − o_b|² + Σ w_k² (θ_k − m_k)²: the second sum is a weak prior that decides the joints
//! the bones leave undetermined (e.g. the roll of a straight thumb).

use crate::frame::Vec3;
use crate::linalg::{Mat3, axis_angle, col, cross, mul, mul_vec};

/// A chain of `N` revolute joints.
#[derive(Debug, Clone)]
pub(crate) struct Chain<const N: usize> {
    /// Orientation of the chain's base in the frame the observations are expressed in.
    pub base: Mat3,
    /// Joint axes, each in the frame after the joints before it (unit).
    pub axes: [Vec3; N],
    /// For each observed bone: the index of the last joint that moves it.
    pub bone_after: [usize; 3],
    /// Joint bounds (lo, hi).
    pub bounds: [[f64; 2]; N],
}

/// A prior on the joints: weights (0 for none) and the values they pull toward.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Prior<const N: usize> {
    pub weight: [f64; N],
    pub mean: [f64; N],
}

impl<const N: usize> Chain<N> {
    /// Frames after each joint and world joint axes.
    fn forward(&self, theta: &[f64; N]) -> ([Mat3; N], [Vec3; N]) {
        let mut r = self.base;
        let mut frames = [[[0.0; 3]; 3]; N];
        let mut axes = [[0.0; 3]; N];
        for k in 0..N {
            axes[k] = mul_vec(&r, self.axes[k]);
            r = mul(&r, &axis_angle(self.axes[k], theta[k]));
            frames[k] = r;
        }
        (frames, axes)
    }

    /// Predicted bone directions.
    #[cfg(test)]
    pub fn directions(&self, theta: &[f64; N]) -> [Vec3; 3] {
        let (frames, _) = self.forward(theta);
        std::array::from_fn(|b| col(&frames[self.bone_after[b]], 2))
    }

    /// Cost, frames after each joint and world axes at `theta`.
    fn eval(&self, theta: &[f64; N], obs: &[Vec3; 3], prior: &Prior<N>) -> (f64, [Mat3; N], [Vec3; N]) {
        let (frames, axes) = self.forward(theta);
        let mut c = 0.0;
        for b in 0..3 {
            let d = col(&frames[self.bone_after[b]], 2);
            for i in 0..3 {
                c += (d[i] - obs[b][i]).powi(2);
            }
        }
        for k in 0..N {
            c += (prior.weight[k] * (theta[k] - prior.mean[k])).powi(2);
        }
        (c, frames, axes)
    }

    fn clamp(&self, theta: &mut [f64; N]) {
        for (t, [lo, hi]) in theta.iter_mut().zip(&self.bounds) {
            *t = t.clamp(*lo, *hi);
        }
    }

    /// Fits the joints to the observed unit bone directions, starting from `init`. Stops when a
    /// step moves no joint by more than [`STEP_TOL_RAD`], after `max_iter` steps, or when no
    /// damped step lowers the cost.
    pub fn fit(&self, init: [f64; N], obs: &[Vec3; 3], prior: &Prior<N>, max_iter: usize) -> [f64; N] {
        let mut theta = init;
        self.clamp(&mut theta);
        let (mut cost, mut frames, mut axes) = self.eval(&theta, obs, prior);
        let mut mu = 1e-6;
        'outer: for _ in 0..max_iter {
            if cost < 1e-28 {
                break;
            }
            // Normal equations JᵀJ δ = −Jᵀr, with ∂d_b/∂θ_k = ω_k × d_b for joints before the bone.
            let mut jtj = [[0.0; N]; N];
            let mut jtr = [0.0; N];
            for b in 0..3 {
                let d = col(&frames[self.bone_after[b]], 2);
                let r = [d[0] - obs[b][0], d[1] - obs[b][1], d[2] - obs[b][2]];
                let mut jac = [[0.0; 3]; N];
                for (k, j) in jac.iter_mut().enumerate().take(self.bone_after[b] + 1) {
                    *j = cross(axes[k], d);
                }
                for k in 0..N {
                    jtr[k] += jac[k][0] * r[0] + jac[k][1] * r[1] + jac[k][2] * r[2];
                    for l in 0..N {
                        jtj[k][l] += jac[k][0] * jac[l][0] + jac[k][1] * jac[l][1] + jac[k][2] * jac[l][2];
                    }
                }
            }
            for k in 0..N {
                let w2 = prior.weight[k] * prior.weight[k];
                jtj[k][k] += w2;
                jtr[k] += w2 * (theta[k] - prior.mean[k]);
            }
            for _ in 0..8 {
                let mut a = jtj;
                for (k, row) in a.iter_mut().enumerate() {
                    row[k] += mu * (1.0 + jtj[k][k]);
                }
                let Some(step) = solve(a, jtr.map(|x| -x)) else {
                    mu *= 10.0;
                    continue;
                };
                let mut next = theta;
                for k in 0..N {
                    next[k] += step[k];
                }
                self.clamp(&mut next);
                let moved = (0..N).map(|k| (next[k] - theta[k]).abs()).fold(0.0, f64::max);
                if moved < STEP_TOL_RAD {
                    // Converged: the step is below what the cost can resolve.
                    theta = next;
                    break 'outer;
                }
                let (c, f, x) = self.eval(&next, obs, prior);
                if c < cost {
                    (theta, cost, frames, axes) = (next, c, f, x);
                    mu = (mu * 0.3).max(1e-12);
                    continue 'outer;
                }
                mu *= 10.0;
            }
            break;
        }
        theta
    }
}

/// A fit stops once a step moves no joint by more than this.
pub(crate) const STEP_TOL_RAD: f64 = 1e-10;

/// Solves a·x = b for a small symmetric positive definite `a` (Gaussian elimination with
/// partial pivoting); `None` when singular.
fn solve<const N: usize>(mut a: [[f64; N]; N], mut b: [f64; N]) -> Option<[f64; N]> {
    for c in 0..N {
        let p = (c..N).max_by(|&i, &j| a[i][c].abs().total_cmp(&a[j][c].abs()))?;
        if a[p][c].is_nan() || a[p][c].abs() <= 1e-300 {
            return None;
        }
        a.swap(c, p);
        b.swap(c, p);
        for r in c + 1..N {
            let f = a[r][c] / a[c][c];
            for k in c..N {
                a[r][k] -= f * a[c][k];
            }
            b[r] -= f * b[c];
        }
    }
    let mut x = [0.0; N];
    for r in (0..N).rev() {
        let s: f64 = (r + 1..N).map(|k| a[r][k] * x[k]).sum();
        x[r] = (b[r] - s) / a[r][r];
    }
    x.iter().all(|v| v.is_finite()).then_some(x)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::linalg::IDENTITY;

    fn finger() -> Chain<4> {
        Chain {
            base: IDENTITY,
            axes: [[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [1.0, 0.0, 0.0], [1.0, 0.0, 0.0]],
            bone_after: [1, 2, 3],
            bounds: [[-0.5, 0.5], [0.0, 1.6], [0.0, 1.6], [0.0, 1.6]],
        }
    }

    #[test]
    fn recovers_a_finger_pose_from_a_far_start() {
        let c = finger();
        let truth = [0.3, 0.9, 0.4, 1.2];
        let obs = c.directions(&truth);
        let none = Prior { weight: [0.0; 4], mean: [0.0; 4] };
        let got = c.fit([0.0, 0.2, 0.2, 0.2], &obs, &none, 50);
        for k in 0..4 {
            assert!((got[k] - truth[k]).abs() < 1e-9, "joint {k}: {got:?}");
        }
    }

    #[test]
    fn stays_inside_the_bounds() {
        let c = finger();
        // A hyperextended finger (negative flexion) is fitted at the lower bound, not beyond.
        let mut wide = finger();
        wide.bounds = [[-1.0, 1.0], [-1.0, 1.6], [-1.0, 1.6], [-1.0, 1.6]];
        let obs = wide.directions(&[0.0, -0.4, 0.0, 0.0]);
        let none = Prior { weight: [0.0; 4], mean: [0.0; 4] };
        let got = c.fit([0.1, 0.5, 0.5, 0.5], &obs, &none, 50);
        assert!(got[1] >= 0.0 && got[1] < 1e-9, "{got:?}");
    }

    #[test]
    fn the_prior_decides_an_unobservable_joint() {
        // Roll about the bone itself (first axis = z) is invisible when the chain is straight.
        let c = Chain::<2> {
            base: IDENTITY,
            axes: [[0.0, 0.0, 1.0], [1.0, 0.0, 0.0]],
            bone_after: [1, 1, 1],
            bounds: [[-1.0, 1.0], [0.0, 1.0]],
        };
        let obs = c.directions(&[0.7, 0.0]);
        let prior = Prior { weight: [0.1, 0.0], mean: [-0.2, 0.0] };
        let got = c.fit([0.5, 0.3], &obs, &prior, 100);
        assert!((got[0] + 0.2).abs() < 1e-6 && got[1].abs() < 1e-6, "{got:?}");
    }
}
