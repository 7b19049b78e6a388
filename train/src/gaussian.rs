//! The diagonal-Gaussian quantities NPG needs on a batch of (observation, action) rows, with
//! hand-written derivatives with respect to the policy's flat parameter vector:
//!
//! - log-likelihood `LL = −½ Σ z² − Σ log_std − ½·A·log 2π` (A the action dimension),
//!   z = (a − μ)/σ, and the weighted
//!   gradient `Σ_n w_n ∇LL_n` (reverse mode through the network);
//! - mean KL(old ‖ new) as mjrl's `mean_kl` (without its 1e-8 in the denominator) and its
//!   gradient in the new parameters;
//! - the Fisher-vector product: the exact Hessian of the mean KL at new = old,
//!   `F v = (1/N) Σ_n J_nᵀ diag(s²/σ²) J_n v_net  ⊕  2·v_log_std`, where J_n is the Jacobian of the
//!   raw network output and s = out_scale (forward mode for J v, reverse mode for Jᵀ u). At
//!   new = old the mean/log_std cross terms and the network-curvature terms vanish because the
//!   KL's first derivatives do.
//!
//! Rows are processed in fixed chunks ([`crate::parallel`]) so results do not depend on the
//! thread count.

use std::f64::consts::PI;

use crate::mlp::Forward;
use crate::parallel::{chunks, map_indexed, sum_in_order};
use crate::policy_net::PolicyNet;

/// Rows of observations (n × `obs_dim`) and actions (n × `act_dim`), row-major; the widths are
/// the task's (relocate 39 × 30, door 39 × 28, hammer 46 × 26, pen 45 × 24).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Batch {
    /// Observations.
    pub obs: Vec<f64>,
    /// Actions.
    pub act: Vec<f64>,
    /// Observation width.
    pub obs_dim: usize,
    /// Action width.
    pub act_dim: usize,
}

impl Batch {
    /// An empty batch of rows `obs_dim` × `act_dim` wide.
    pub fn empty(obs_dim: usize, act_dim: usize) -> Self {
        Batch { obs: Vec::new(), act: Vec::new(), obs_dim, act_dim }
    }

    /// Number of rows.
    pub fn len(&self) -> usize {
        self.act.len().checked_div(self.act_dim).unwrap_or(0)
    }

    /// No rows.
    pub fn is_empty(&self) -> bool {
        self.act.is_empty()
    }

    /// Appends another batch.
    pub fn extend(&mut self, other: &Batch) {
        self.obs.extend_from_slice(&other.obs);
        self.act.extend_from_slice(&other.act);
    }
}

struct Chunk {
    rows: std::ops::Range<usize>,
    fwd: Forward,
    mean: Vec<f64>,
}

/// A policy's forward pass over a batch, cached for repeated products (CG reuses it).
pub struct Evaluated<'a> {
    policy: &'a PolicyNet,
    act: &'a [f64],
    chunks: Vec<Chunk>,
    n: usize,
    threads: usize,
    act_dim: usize,
}

impl<'a> Evaluated<'a> {
    /// Runs `policy` over `batch` on `threads` threads.
    pub fn new(policy: &'a PolicyNet, batch: &'a Batch, threads: usize) -> Self {
        let ranges = chunks(batch.len());
        let chunks = map_indexed(ranges.len(), threads, |c| {
            let rows = ranges[c].clone();
            let od = policy.obs_dim();
            let x = policy.normalize(&batch.obs[rows.start * od..rows.end * od]);
            let fwd = policy.net.forward(&x);
            let mean = policy.denormalize(fwd.output());
            Chunk { rows, fwd, mean }
        });
        Evaluated { policy, act: &batch.act, chunks, n: batch.len(), threads, act_dim: policy.act_dim() }
    }

    /// Rows.
    pub fn len(&self) -> usize {
        self.n
    }

    /// No rows.
    pub fn is_empty(&self) -> bool {
        self.n == 0
    }

    /// Mean actions, n × `act_dim`.
    pub fn means(&self) -> Vec<f64> {
        self.chunks.iter().flat_map(|c| c.mean.iter().copied()).collect()
    }

    fn act_rows(&self, c: &Chunk) -> &[f64] {
        &self.act[c.rows.start * self.act_dim..c.rows.end * self.act_dim]
    }

    /// Log-likelihood of each row's action.
    pub fn log_likelihoods(&self) -> Vec<f64> {
        let ls = &self.policy.log_std;
        let act_dim = self.act_dim;
        let inv_std: Vec<f64> = ls.iter().map(|l| (-l).exp()).collect();
        let constant = -ls.iter().sum::<f64>() - 0.5 * act_dim as f64 * (2.0 * PI).ln();
        let mut out = Vec::with_capacity(self.n);
        for c in &self.chunks {
            for (a, m) in self.act_rows(c).chunks_exact(act_dim).zip(c.mean.chunks_exact(act_dim)) {
                let zz: f64 = (0..act_dim).map(|j| ((a[j] - m[j]) * inv_std[j]).powi(2)).sum();
                out.push(-0.5 * zz + constant);
            }
        }
        out
    }

    /// `Σ_n w_n ∇θ LL_n` in the flat layout (network, then log_std). `weights` has one per row.
    pub fn weighted_ll_grad(&self, weights: &[f64]) -> Vec<f64> {
        let p = self.policy;
        let s = &p.transforms.out_scale;
        let inv_var: Vec<f64> = p.log_std.iter().map(|l| (-2.0 * l).exp()).collect();
        let n_net = p.net.params.len();
        let act_dim = self.act_dim;
        let parts = map_indexed(self.chunks.len(), self.threads, |ci| {
            let c = &self.chunks[ci];
            let mut d_out = vec![0.0; c.mean.len()];
            let mut g = vec![0.0; n_net + act_dim];
            for (r, ((a, m), d)) in self
                .act_rows(c)
                .chunks_exact(act_dim)
                .zip(c.mean.chunks_exact(act_dim))
                .zip(d_out.chunks_exact_mut(act_dim))
                .enumerate()
            {
                let w = weights[c.rows.start + r];
                for j in 0..act_dim {
                    let diff = a[j] - m[j];
                    d[j] = w * s[j] * diff * inv_var[j];
                    g[n_net + j] += w * (diff * diff * inv_var[j] - 1.0);
                }
            }
            p.net.backward(&c.fwd, &d_out, &mut g[..n_net]);
            g
        });
        sum_in_order(parts, n_net + act_dim)
    }

    /// The mean-KL Hessian (Fisher) times `v`, without damping.
    pub fn fisher_vector_product(&self, v: &[f64]) -> Vec<f64> {
        let p = self.policy;
        let n_net = p.net.params.len();
        let s = &p.transforms.out_scale;
        let w: Vec<f64> = p.log_std.iter().zip(s).map(|(l, s)| s * s * (-2.0 * l).exp()).collect();
        let parts = map_indexed(self.chunks.len(), self.threads, |ci| {
            let c = &self.chunks[ci];
            let mut u = p.net.jvp(&c.fwd, &v[..n_net]);
            for row in u.chunks_exact_mut(self.act_dim) {
                row.iter_mut().zip(&w).for_each(|(x, w)| *x *= w);
            }
            let mut g = vec![0.0; n_net];
            p.net.backward(&c.fwd, &u, &mut g);
            g
        });
        let mut out = sum_in_order(parts, n_net);
        let inv_n = 1.0 / self.n.max(1) as f64;
        out.iter_mut().for_each(|x| *x *= inv_n);
        out.extend(v[n_net..].iter().map(|x| 2.0 * x));
        out
    }

    /// Mean KL(old ‖ this policy) and its gradient in this policy's parameters, given the old
    /// policy's means (n × `act_dim`) and log_std on the same rows.
    pub fn kl_and_grad(&self, old_mean: &[f64], old_log_std: &[f64]) -> (f64, Vec<f64>) {
        let p = self.policy;
        let n_net = p.net.params.len();
        let s = &p.transforms.out_scale;
        let inv_n = 1.0 / self.n.max(1) as f64;
        let new_var: Vec<f64> = p.log_std.iter().map(|l| (2.0 * l).exp()).collect();
        let old_var: Vec<f64> = old_log_std.iter().map(|l| (2.0 * l).exp()).collect();
        let act_dim = self.act_dim;
        let parts = map_indexed(self.chunks.len(), self.threads, |ci| {
            let c = &self.chunks[ci];
            let mut d_out = vec![0.0; c.mean.len()];
            let mut g = vec![0.0; n_net + act_dim + 1];
            let old = &old_mean[c.rows.start * act_dim..c.rows.end * act_dim];
            for ((mn, mo), d) in
                c.mean.chunks_exact(act_dim).zip(old.chunks_exact(act_dim)).zip(d_out.chunks_exact_mut(act_dim))
            {
                for j in 0..act_dim {
                    let delta = mn[j] - mo[j];
                    let num = old_var[j] + delta * delta;
                    g[n_net + act_dim] += p.log_std[j] - old_log_std[j] + num / (2.0 * new_var[j]) - 0.5;
                    d[j] = inv_n * s[j] * delta / new_var[j];
                    g[n_net + j] += inv_n * (1.0 - num / new_var[j]);
                }
            }
            p.net.backward(&c.fwd, &d_out, &mut g[..n_net]);
            g
        });
        let mut g = sum_in_order(parts, n_net + act_dim + 1);
        let kl = g.pop().unwrap_or(0.0) * inv_n;
        (kl, g)
    }
}

/// Mean over rows of KL(old ‖ new) between diagonal Gaussians; the action width is the length
/// of `old_log_std`.
pub fn mean_kl(old_mean: &[f64], old_log_std: &[f64], new_mean: &[f64], new_log_std: &[f64]) -> f64 {
    let act_dim = old_log_std.len().max(1);
    let n = (old_mean.len() / act_dim).max(1) as f64;
    let mut total = 0.0;
    for (mo, mn) in old_mean.chunks_exact(act_dim).zip(new_mean.chunks_exact(act_dim)) {
        for j in 0..old_log_std.len() {
            let (vo, vn) = ((2.0 * old_log_std[j]).exp(), (2.0 * new_log_std[j]).exp());
            let d = mo[j] - mn[j];
            total += new_log_std[j] - old_log_std[j] + (vo + d * d) / (2.0 * vn) - 0.5;
        }
    }
    total / n
}
