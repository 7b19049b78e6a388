//! Hand-written derivatives against central finite differences, on a small policy (39 → 6 → 5 →
//! 30) with non-trivial normalisation and log_std, and a small value network.

use sim::{ACT_DIM, OBS_DIM, Rng};
use train::baseline::{FEATURES, ValueBaseline, ValueConfig};
use train::gaussian::{Batch, Evaluated, mean_kl};
use train::mlp::dot;
use train::npg::{DemoTerm, cpi_surrogate, policy_gradient};
use train::policy_net::{MIN_LOG_STD, PolicyNet, Transformations};

const EPS: f64 = 1e-5;

fn normals(r: &mut Rng, n: usize, scale: f64) -> Vec<f64> {
    (0..n).map(|_| scale * r.normal()).collect()
}

/// A small policy with shifts, scales and log_std away from their defaults.
fn policy() -> PolicyNet {
    let mut r = Rng::seed_from(11);
    let mut p = PolicyNet::new_mjrl(&[6, 5], 0.0, MIN_LOG_STD, &mut r);
    // Make the last layer matter (mjrl's 1e-2 init would hide its curvature).
    let n = p.net.params.len();
    let last = p.net.layer_offset(2);
    for v in &mut p.net.params[last..n] {
        *v = 0.4 * r.normal();
    }
    p.transforms = Transformations {
        in_shift: normals(&mut r, OBS_DIM, 0.2),
        in_scale: (0..OBS_DIM).map(|_| r.uniform(0.5, 2.0)).collect(),
        out_shift: normals(&mut r, ACT_DIM, 0.1),
        out_scale: (0..ACT_DIM).map(|_| r.uniform(0.3, 1.5)).collect(),
    };
    p.log_std = (0..ACT_DIM).map(|_| r.uniform(-1.0, 0.3)).collect();
    p
}

fn batch(rows: usize, seed: u64) -> Batch {
    let mut r = Rng::seed_from(seed);
    Batch {
        obs: normals(&mut r, rows * OBS_DIM, 1.0),
        act: normals(&mut r, rows * ACT_DIM, 0.8),
        obs_dim: OBS_DIM,
        act_dim: ACT_DIM,
    }
}

fn with_params(p: &PolicyNet, theta: &[f64]) -> PolicyNet {
    let mut q = p.clone();
    q.set_params(theta);
    q
}

/// Central difference of `f` along coordinate `i`.
fn fd(theta: &[f64], i: usize, f: &dyn Fn(&[f64]) -> f64) -> f64 {
    let mut t = theta.to_vec();
    t[i] += EPS;
    let up = f(&t);
    t[i] -= 2.0 * EPS;
    (up - f(&t)) / (2.0 * EPS)
}

fn assert_close(what: &str, got: &[f64], want: &[f64], rel: f64) {
    assert_eq!(got.len(), want.len());
    let scale = want.iter().map(|v| v.abs()).fold(0.0, f64::max).max(1e-12);
    for (i, (g, w)) in got.iter().zip(want).enumerate() {
        assert!((g - w).abs() <= rel * scale, "{what}[{i}]: analytic {g}, numeric {w} (scale {scale})");
    }
}

#[test]
fn log_likelihood_gradient_matches_finite_differences() {
    let p = policy();
    let b = batch(12, 1);
    let mut r = Rng::seed_from(2);
    let w = normals(&mut r, b.len(), 1.0);
    let analytic = Evaluated::new(&p, &b, 2).weighted_ll_grad(&w);
    let theta = p.params();
    let f = |t: &[f64]| {
        let q = with_params(&p, t);
        dot(&Evaluated::new(&q, &b, 1).log_likelihoods(), &w)
    };
    let numeric: Vec<f64> = (0..theta.len()).map(|i| fd(&theta, i, &f)).collect();
    assert_close("∇ Σ w·LL", &analytic, &numeric, 1e-6);
    // The log_std part is not trivially zero.
    assert!(analytic[theta.len() - 1].abs() > 1e-3);
}

#[test]
fn surrogate_gradient_is_the_vanilla_and_dapg_gradient() {
    let p = policy();
    let rl = batch(10, 3);
    let demo = batch(4, 4);
    let mut r = Rng::seed_from(5);
    let adv = train::gae::whiten(&normals(&mut r, rl.len(), 2.0));
    let theta = p.params();
    let ev = Evaluated::new(&p, &rl, 1);
    let old_rl = ev.log_likelihoods();
    let old_demo = Evaluated::new(&p, &demo, 1).log_likelihoods();

    // Plain NPG: ∇ mean(ratio · adv) at the old policy.
    let g = policy_gradient(&p, &ev, &adv, None, 1);
    let f = |t: &[f64]| cpi_surrogate(&Evaluated::new(&with_params(&p, t), &rl, 1), &old_rl, &adv);
    let numeric: Vec<f64> = (0..theta.len()).map(|i| fd(&theta, i, &f)).collect();
    assert_close("vpg", &g, &numeric, 1e-6);

    // DAPG, written as mjrl's dapg.py computes it: all_adv = 1e-2·[adv/(std+1e-8), demo_adv],
    // gradient of (N_all/N_rl)·mean_all(ratio·all_adv).
    let demo_adv = 0.01 * 0.95f64.powi(3);
    let g = policy_gradient(&p, &ev, &adv, Some(DemoTerm { batch: &demo, advantage: demo_adv }), 1);
    let std = train::gae::mean_std(&adv).1;
    let f = |t: &[f64]| {
        let q = with_params(&p, t);
        let lr = Evaluated::new(&q, &rl, 1).log_likelihoods();
        let ld = Evaluated::new(&q, &demo, 1).log_likelihoods();
        let mut s = 0.0;
        for n in 0..rl.len() {
            s += (lr[n] - old_rl[n]).exp() * 1e-2 * adv[n] / (std + 1e-8);
        }
        for n in 0..demo.len() {
            s += (ld[n] - old_demo[n]).exp() * 1e-2 * demo_adv;
        }
        let n_all = (rl.len() + demo.len()) as f64;
        (n_all / rl.len() as f64) * s / n_all
    };
    let numeric: Vec<f64> = (0..theta.len()).map(|i| fd(&theta, i, &f)).collect();
    assert_close("dapg", &g, &numeric, 1e-6);
}

#[test]
fn kl_gradient_matches_finite_differences_and_mean_kl() {
    let p_old = policy();
    let b = batch(9, 6);
    let old = Evaluated::new(&p_old, &b, 1);
    let old_mean = old.means();
    let mut r = Rng::seed_from(7);
    let theta0 = p_old.params();
    let theta: Vec<f64> = theta0.iter().map(|t| t + 0.05 * r.normal()).collect();
    let p_new = with_params(&p_old, &theta);
    let (kl, analytic) = Evaluated::new(&p_new, &b, 2).kl_and_grad(&old_mean, &p_old.log_std);
    let ev_new = Evaluated::new(&p_new, &b, 1);
    assert!((kl - mean_kl(&old_mean, &p_old.log_std, &ev_new.means(), &p_new.log_std)).abs() < 1e-12);
    assert!(kl > 1e-4, "the perturbation must move the policy: KL {kl}");
    let f = |t: &[f64]| {
        let q = with_params(&p_old, t);
        let e = Evaluated::new(&q, &b, 1);
        mean_kl(&old_mean, &p_old.log_std, &e.means(), &q.log_std)
    };
    let numeric: Vec<f64> = (0..theta.len()).map(|i| fd(&theta, i, &f)).collect();
    assert_close("∇KL", &analytic, &numeric, 1e-6);
    // At new = old the KL and its gradient vanish.
    let (kl0, g0) = old.kl_and_grad(&old_mean, &p_old.log_std);
    assert!(kl0.abs() < 1e-14 && g0.iter().all(|g| g.abs() < 1e-12));
}

#[test]
fn fisher_vector_product_is_the_kl_hessian() {
    let p = policy();
    let b = batch(15, 8);
    let ev = Evaluated::new(&p, &b, 1);
    let old_mean = ev.means();
    let theta = p.params();
    let grad_at = |t: &[f64]| {
        let q = with_params(&p, t);
        Evaluated::new(&q, &b, 1).kl_and_grad(&old_mean, &p.log_std).1
    };
    let mut r = Rng::seed_from(9);
    for trial in 0..3 {
        let v = normals(&mut r, theta.len(), 1.0);
        let fv = ev.fisher_vector_product(&v);
        let h = 1e-5;
        let up: Vec<f64> = theta.iter().zip(&v).map(|(t, v)| t + h * v).collect();
        let down: Vec<f64> = theta.iter().zip(&v).map(|(t, v)| t - h * v).collect();
        let numeric: Vec<f64> = grad_at(&up).iter().zip(grad_at(&down)).map(|(a, b)| (a - b) / (2.0 * h)).collect();
        assert_close(&format!("Fv (trial {trial})"), &fv, &numeric, 2e-6);
    }
    // Thread count does not change a bit.
    let v = normals(&mut r, theta.len(), 1.0);
    assert_eq!(ev.fisher_vector_product(&v), Evaluated::new(&p, &b, 3).fisher_vector_product(&v));
}

/// Cholesky factorisation; `None` if a pivot is not positive.
fn cholesky(a: &[Vec<f64>]) -> Option<Vec<Vec<f64>>> {
    let n = a.len();
    let mut l = vec![vec![0.0; n]; n];
    for i in 0..n {
        for j in 0..=i {
            let s: f64 = (0..j).map(|k| l[i][k] * l[j][k]).sum();
            if i == j {
                let d = a[i][i] - s;
                if d <= 0.0 {
                    return None;
                }
                l[i][i] = d.sqrt();
            } else {
                l[i][j] = (a[i][j] - s) / l[j][j];
            }
        }
    }
    Some(l)
}

#[test]
fn dense_fisher_matrix_is_symmetric_positive_definite() {
    let p = policy();
    // Each row's Jacobian has rank ≤ 5 in the first two layers' 275 parameters (they act through
    // the 5-wide second hidden layer), so 100 rows are needed for JᵀDJ to have full rank.
    let b = batch(100, 10);
    let ev = Evaluated::new(&p, &b, 2);
    let n = p.n_params();
    let cols: Vec<Vec<f64>> = (0..n)
        .map(|i| {
            let mut e = vec![0.0; n];
            e[i] = 1.0;
            ev.fisher_vector_product(&e)
        })
        .collect();
    let scale = cols.iter().flatten().map(|v| v.abs()).fold(0.0, f64::max);
    for (i, ci) in cols.iter().enumerate() {
        for (j, cj) in cols.iter().enumerate().take(i) {
            assert!((ci[j] - cj[i]).abs() <= 1e-12 * scale, "F[{i}][{j}] = {} vs {}", ci[j], cj[i]);
        }
    }
    // The log_std block is 2·I.
    let ls = n - ACT_DIM;
    assert_eq!(cols[ls][ls], 2.0);
    assert_eq!(cols[ls][ls + 1], 0.0);
    assert_eq!(cols[ls][0], 0.0);
    assert!(cholesky(&cols).is_some(), "F is not positive definite");
    // With fewer rows than parameters the undamped matrix is singular; damping restores it.
    let few = batch(2, 12);
    let ev = Evaluated::new(&p, &few, 1);
    let f: Vec<Vec<f64>> = (0..n)
        .map(|i| {
            let mut e = vec![0.0; n];
            e[i] = 1.0;
            ev.fisher_vector_product(&e)
        })
        .collect();
    let damped: Vec<Vec<f64>> = f
        .iter()
        .enumerate()
        .map(|(i, c)| c.iter().enumerate().map(|(j, v)| v + if i == j { 1e-4 } else { 0.0 }).collect())
        .collect();
    assert!(cholesky(&damped).is_some(), "F + 1e-4·I is not positive definite");
}

#[test]
fn value_loss_gradient_matches_finite_differences() {
    let cfg = ValueConfig { hidden: vec![8, 7], ..ValueConfig::default() };
    let mut b = ValueBaseline::new(&cfg, &mut Rng::seed_from(13));
    let mut r = Rng::seed_from(14);
    let rows = 16;
    let x: Vec<f64> = (0..rows * FEATURES).map(|_| r.uniform(-1.0, 1.0)).collect();
    let y = normals(&mut r, rows, 3.0);
    let (_, analytic) = b.loss_and_grad(&x, &y);
    let theta = b.net().params.clone();
    let numeric: Vec<f64> = (0..theta.len())
        .map(|i| {
            let mut t = theta.clone();
            t[i] += EPS;
            b.set_params(&t);
            let up = b.loss_and_grad(&x, &y).0;
            t[i] -= 2.0 * EPS;
            b.set_params(&t);
            (up - b.loss_and_grad(&x, &y).0) / (2.0 * EPS)
        })
        .collect();
    assert_close("∇ value MSE", &analytic, &numeric, 1e-6);
}
