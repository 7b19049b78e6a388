//! Behaviour cloning as mjrl's `BC(loss_type='MSE')` in hand_dapg's job script: normalisation and
//! log_std from the demonstration statistics, then Adam on the mean squared error between the
//! policy's mean action (in action units, i.e. after `out_scale`/`out_shift`, as mjrl's
//! `policy.model(obs)` returns it) and the demonstrated action. Each epoch takes ⌊N / batch⌋
//! minibatches of `batch` rows drawn uniformly *with replacement* (mjrl's `np.random.choice`).

use std::time::Instant;

use serde::{Deserialize, Serialize};
use sim::Rng;

use crate::TrainError;
use crate::adam::Adam;
use crate::gaussian::Batch;
use crate::policy_net::{PolicyNet, Transformations};
use crate::rng_streams::index_below;

/// Behaviour-cloning hyperparameters (hand_dapg `dapg.txt`: 5 epochs, batch 32, lr 1e-3).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct BcConfig {
    /// Passes over the demonstrations.
    pub epochs: usize,
    /// Rows per minibatch.
    pub batch_size: usize,
    /// Adam learning rate.
    pub learning_rate: f64,
}

impl Default for BcConfig {
    fn default() -> Self {
        BcConfig { epochs: 5, batch_size: 32, learning_rate: 1e-3 }
    }
}

/// What behaviour cloning did.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct BcReport {
    /// Epochs run.
    pub epochs: usize,
    /// Demonstration rows.
    pub samples: usize,
    /// Adam steps taken.
    pub steps: usize,
    /// MSE over all rows before training.
    pub loss_before: f64,
    /// MSE over all rows after training.
    pub loss_after: f64,
    /// Wall-clock time.
    pub seconds: f64,
}

/// mjrl BC's `set_transformations` + `set_variance_with_data`: normalisation from the demo
/// statistics, log_std = log(std of the demo actions), clamped at the policy's minimum.
pub fn prepare_from_demos(policy: &mut PolicyNet, demos: &Batch) {
    let t = Transformations::from_rows(&demos.obs, &demos.act, policy.obs_dim(), policy.act_dim());
    policy.set_std(&t.out_scale);
    policy.transforms = t;
}

/// Mean squared error of the mean action over rows `xhat` (normalised) / `act`.
fn mse(policy: &PolicyNet, xhat: &[f64], act: &[f64]) -> f64 {
    let mean = policy.denormalize(policy.net.forward(xhat).output());
    mean.iter().zip(act).map(|(m, a)| (m - a) * (m - a)).sum::<f64>() / mean.len().max(1) as f64
}

/// Trains `policy`'s network on `demos` (call [`prepare_from_demos`] first). `on_epoch(epoch,
/// mean minibatch loss)` is called after each epoch.
pub fn behaviour_clone(
    policy: &mut PolicyNet,
    demos: &Batch,
    cfg: &BcConfig,
    rng: &mut Rng,
    mut on_epoch: impl FnMut(usize, f64),
) -> Result<BcReport, TrainError> {
    let start = Instant::now();
    let n = demos.len();
    let xhat = policy.normalize(&demos.obs);
    let loss_before = mse(policy, &xhat, &demos.act);
    let mut adam = Adam::new(policy.net.params.len(), cfg.learning_rate, 0.0);
    let b = cfg.batch_size;
    let per_epoch = n / b;
    let s = policy.transforms.out_scale.clone();
    let (od, ad) = (policy.obs_dim(), policy.act_dim());
    let mut bx = vec![0.0; b * od];
    let mut ba = vec![0.0; b * ad];
    let mut steps = 0;
    for epoch in 0..cfg.epochs {
        let mut total = 0.0;
        for _ in 0..per_epoch {
            for r in 0..b {
                let i = index_below(rng, n);
                bx[r * od..(r + 1) * od].copy_from_slice(&xhat[i * od..(i + 1) * od]);
                ba[r * ad..(r + 1) * ad].copy_from_slice(&demos.act[i * ad..(i + 1) * ad]);
            }
            let fwd = policy.net.forward(&bx);
            let mean = policy.denormalize(fwd.output());
            let scale = 2.0 / (b * ad) as f64;
            let mut loss = 0.0;
            let mut d_out = vec![0.0; b * ad];
            for (k, ((m, a), d)) in mean.iter().zip(&ba).zip(&mut d_out).enumerate() {
                let e = m - a;
                loss += e * e;
                *d = scale * e * s[k % ad];
            }
            let loss = loss / (b * ad) as f64;
            if !loss.is_finite() {
                return Err(TrainError::Numerics {
                    iteration: usize::MAX,
                    what: "behaviour-cloning loss",
                    value: loss,
                });
            }
            total += loss;
            let mut grad = vec![0.0; policy.net.params.len()];
            policy.net.backward(&fwd, &d_out, &mut grad);
            adam.step(&mut policy.net.params, &grad);
            steps += 1;
        }
        on_epoch(epoch, total / per_epoch.max(1) as f64);
    }
    let loss_after = mse(policy, &xhat, &demos.act);
    Ok(BcReport {
        epochs: cfg.epochs,
        samples: n,
        steps,
        loss_before,
        loss_after,
        seconds: start.elapsed().as_secs_f64(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::policy_net::MIN_LOG_STD;
    use sim::{ACT_DIM, OBS_DIM};

    /// Demonstrations from a fixed linear "expert": BC must fit them far better than at the start.
    #[test]
    fn bc_fits_a_smooth_expert_and_is_deterministic() {
        let mut r = Rng::seed_from(8);
        let n = 640;
        let obs: Vec<f64> = (0..n * OBS_DIM).map(|_| r.normal()).collect();
        let act: Vec<f64> = obs
            .chunks_exact(OBS_DIM)
            .flat_map(|o| (0..ACT_DIM).map(move |j| 0.3 * (o[j] + 0.5 * o[j + 9]).tanh() + 0.01 * j as f64))
            .collect();
        let demos = Batch { obs, act, obs_dim: OBS_DIM, act_dim: ACT_DIM };
        let run = || {
            let mut p = PolicyNet::new_mjrl(&[32, 32], 0.0, MIN_LOG_STD, &mut Rng::seed_from(1));
            prepare_from_demos(&mut p, &demos);
            let mut epochs = Vec::new();
            let cfg = BcConfig { epochs: 20, ..BcConfig::default() };
            let rep =
                behaviour_clone(&mut p, &demos, &cfg, &mut Rng::seed_from(2), |e, l| epochs.push((e, l))).unwrap();
            (p, rep, epochs)
        };
        let (p, rep, epochs) = run();
        assert_eq!(rep.steps, 20 * (640 / 32));
        assert_eq!(epochs.len(), 20);
        assert!(rep.loss_after < 0.5 * rep.loss_before, "{rep:?}");
        // log_std = log(std of demo actions).
        let (_, std) = crate::policy_net::mean_std(&demos.act, ACT_DIM);
        assert!((p.log_std[4] - std[4].ln()).abs() < 1e-9);
        let (p2, rep2, _) = run();
        assert_eq!(p, p2);
        assert_eq!(rep.loss_after, rep2.loss_after);
    }
}
