//! One natural-policy-gradient step, as mjrl's `DAPG.train_from_paths` (and `NPG` without demos):
//!
//! 1. vanilla gradient g of the CPI surrogate mean(ratio · adv) at the old policy, i.e.
//!    mean(adv · ∇log π). With demonstrations (DAPG), the on-policy advantages become
//!    1e-2 · adv / (std(adv) + 1e-8), every demonstration row gets 1e-2 · lam_0 · lam_1^k, the mean
//!    runs over on-policy + demo rows and is scaled by N_all / N_rl — all as mjrl writes it;
//! 2. x ≈ F⁻¹ g by conjugate gradient (10 iterations from 0) with F the exact mean-KL Hessian on
//!    the on-policy rows plus 1e-4 · I;
//! 3. α = sqrt(|δ / (gᵀx + 1e-20)|), δ = 0.05; θ ← θ + α x; log_std clamped at its minimum.
//!
//! The overall scale of g cancels in α·x, so the 1e-2 factors change only the reported α.

use serde::{Deserialize, Serialize};

use crate::TrainError;
use crate::cg::conjugate_gradient;
use crate::gae::mean_std;
use crate::gaussian::{Batch, Evaluated, mean_kl};
use crate::mlp::dot;
use crate::policy_net::PolicyNet;

/// NPG hyperparameters (hand_dapg: rl_step_size 0.05, 10 CG iterations, damping 1e-4).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct NpgConfig {
    /// Normalised step size δ (twice the target KL).
    pub step_size: f64,
    /// Conjugate-gradient iterations.
    pub cg_iters: usize,
    /// CG stops once rᵀr falls below this.
    pub cg_residual_tol: f64,
    /// Added to the Fisher matrix's diagonal.
    pub damping: f64,
}

impl Default for NpgConfig {
    fn default() -> Self {
        NpgConfig { step_size: 0.05, cg_iters: 10, cg_residual_tol: 1e-10, damping: 1e-4 }
    }
}

/// Demonstration rows and the advantage each gets this iteration (lam_0 · lam_1^k).
#[derive(Debug, Clone, Copy)]
pub struct DemoTerm<'a> {
    /// The demonstration rows.
    pub batch: &'a Batch,
    /// Advantage given to every row, before mjrl's 1e-2 factor.
    pub advantage: f64,
}

/// What the step did (mjrl's logged `alpha`, `delta`, `kl_dist`, `surr_improvement`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct NpgStep {
    /// Step length α.
    pub alpha: f64,
    /// Normalised step size δ.
    pub delta: f64,
    /// gᵀx.
    pub g_dot_x: f64,
    /// Mean KL(old ‖ new) on the on-policy rows after the step.
    pub kl: f64,
    /// CPI surrogate after minus before (whitened advantages).
    pub surr_improvement: f64,
    /// CG iterations run.
    pub cg_iterations: usize,
    /// CG's final rᵀr.
    pub cg_residual_sq: f64,
    /// |g|.
    pub grad_norm: f64,
}

/// The vanilla (DAPG-augmented when `demo` is given) gradient at the current policy.
pub fn policy_gradient(
    policy: &PolicyNet,
    rl: &Evaluated<'_>,
    adv: &[f64],
    demo: Option<DemoTerm<'_>>,
    threads: usize,
) -> Vec<f64> {
    match demo {
        Some(d) if !d.batch.is_empty() => {
            let (_, std) = mean_std(adv);
            let w_rl: Vec<f64> = adv.iter().map(|a| 1e-2 * a / (std + 1e-8)).collect();
            let w_demo = vec![1e-2 * d.advantage; d.batch.len()];
            let ev_demo = Evaluated::new(policy, d.batch, threads);
            let mut g = rl.weighted_ll_grad(&w_rl);
            crate::mlp::axpy(1.0, &ev_demo.weighted_ll_grad(&w_demo), &mut g);
            let n_all = (rl.len() + d.batch.len()) as f64;
            let sample_coef = n_all / rl.len() as f64;
            g.iter_mut().for_each(|x| *x *= sample_coef / n_all);
            g
        }
        _ => {
            let mut g = rl.weighted_ll_grad(adv);
            let inv_n = 1.0 / rl.len().max(1) as f64;
            g.iter_mut().for_each(|x| *x *= inv_n);
            g
        }
    }
}

/// mean(exp(LL_new − LL_old) · adv) for a policy on rows whose old log-likelihoods are given.
pub fn cpi_surrogate(ev_new: &Evaluated<'_>, old_ll: &[f64], adv: &[f64]) -> f64 {
    let ll = ev_new.log_likelihoods();
    ll.iter().zip(old_ll).zip(adv).map(|((n, o), a)| (n - o).exp() * a).sum::<f64>() / adv.len().max(1) as f64
}

/// One NPG/DAPG step on `policy` from on-policy rows `rl` with whitened advantages `adv`.
pub fn npg_step(
    policy: &mut PolicyNet,
    rl: &Batch,
    adv: &[f64],
    demo: Option<DemoTerm<'_>>,
    cfg: &NpgConfig,
    threads: usize,
    iteration: usize,
) -> Result<NpgStep, TrainError> {
    let bad = |what: &'static str, value: f64| TrainError::Numerics { iteration, what, value };
    let (g, sol, old_mean, old_ll) = {
        let ev = Evaluated::new(policy, rl, threads);
        let g = policy_gradient(policy, &ev, adv, demo, threads);
        let sol = conjugate_gradient(
            |v| {
                let mut f = ev.fisher_vector_product(v);
                crate::mlp::axpy(cfg.damping, v, &mut f);
                f
            },
            &g,
            cfg.cg_iters,
            cfg.cg_residual_tol,
        );
        (g, sol, ev.means(), ev.log_likelihoods())
    };
    let grad_norm = dot(&g, &g).sqrt();
    if !grad_norm.is_finite() {
        return Err(bad("the policy gradient norm", grad_norm));
    }
    let g_dot_x = dot(&g, &sol.x);
    let alpha = (cfg.step_size / (g_dot_x + 1e-20)).abs().sqrt();
    if !alpha.is_finite() || sol.x.iter().any(|v| !v.is_finite()) {
        return Err(bad("the step length α (gᵀF⁻¹g not finite)", alpha));
    }
    let old_log_std = policy.log_std.clone();
    let mut theta = policy.params();
    crate::mlp::axpy(alpha, &sol.x, &mut theta);
    policy.set_params(&theta);
    let ev_new = Evaluated::new(policy, rl, threads);
    let kl = mean_kl(&old_mean, &old_log_std, &ev_new.means(), &policy.log_std);
    let surr_before = adv.iter().sum::<f64>() / adv.len().max(1) as f64;
    let surr_improvement = cpi_surrogate(&ev_new, &old_ll, adv) - surr_before;
    Ok(NpgStep {
        alpha,
        delta: cfg.step_size,
        g_dot_x,
        kl,
        surr_improvement,
        cg_iterations: sol.iterations,
        cg_residual_sq: sol.residual_sq,
        grad_norm,
    })
}
