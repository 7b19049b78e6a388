//! [`ValueBaseline`]: mjrl's `MLPBaseline` as hand_dapg configures it — a ReLU MLP on the features
//! [clip(obs, −10, 10)/10, (t/1000)^k for k = 1..4] → 128 → 128 → 1, fitted to discounted returns
//! by Adam (lr 1e-3, weight decay 1e-3) with mean squared error, 2 epochs of minibatches of 64.
//! As mjrl's `fit_data`, each epoch shuffles the rows and runs ⌊N/64⌋ − 1 minibatches. The
//! optimiser persists across iterations (and across a resume: its state is saved). The feature
//! width is the task's observation width + 4 ([`feature_width`]).

use serde::{Deserialize, Serialize};
use sim::{OBS_DIM, Rng};

use crate::TrainError;
use crate::adam::Adam;
use crate::demos::Demo;
use crate::mlp::{Activation, Mlp};
use crate::parallel::{chunks, map_indexed};
use crate::rng_streams::permutation;

/// Relocate's feature width: 39 clipped observations plus 4 powers of time.
pub const FEATURES: usize = feature_width(OBS_DIM);

/// Feature width for `obs_dim` observations: the clipped observations plus 4 powers of time.
pub const fn feature_width(obs_dim: usize) -> usize {
    obs_dim + 4
}

/// Value-baseline hyperparameters (hand_dapg: 128 × 128, lr 1e-3, reg 1e-3, 2 epochs, batch 64).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ValueConfig {
    /// Hidden layer widths.
    pub hidden: Vec<usize>,
    /// Adam learning rate.
    pub learning_rate: f64,
    /// Adam weight decay (L2 added to the gradient).
    pub weight_decay: f64,
    /// Passes per fit.
    pub epochs: usize,
    /// Rows per minibatch.
    pub batch_size: usize,
}

impl Default for ValueConfig {
    fn default() -> Self {
        ValueConfig { hidden: vec![128, 128], learning_rate: 1e-3, weight_decay: 1e-3, epochs: 2, batch_size: 64 }
    }
}

/// Appends the features of a trajectory's steps (T × (obs_dim + 4)) to `out`.
pub fn push_features<D: Demo>(traj: &D, out: &mut Vec<f64>) {
    for (t, o) in traj.observation_rows().enumerate() {
        out.extend(o.iter().map(|v| v.clamp(-10.0, 10.0) / 10.0));
        let s = t as f64 / 1000.0;
        out.extend_from_slice(&[s, s.powi(2), s.powi(3), s.powi(4)]);
    }
}

/// Features of all steps of all trajectories, in order.
pub fn features<D: Demo>(trajs: &[D]) -> Vec<f64> {
    let width = trajs.iter().find_map(|t| t.observation_rows().next()).map_or(0, |o| feature_width(o.len()));
    let mut out = Vec::with_capacity(trajs.iter().map(|t| t.observation_rows().len()).sum::<usize>() * width);
    trajs.iter().for_each(|t| push_features(t, &mut out));
    out
}

/// mjrl's logged fit error: Σ(y − ŷ)² / (Σ y² + 1e-8).
pub fn relative_error(pred: &[f64], returns: &[f64]) -> f64 {
    let num: f64 = pred.iter().zip(returns).map(|(p, y)| (y - p) * (y - p)).sum();
    num / (returns.iter().map(|y| y * y).sum::<f64>() + 1e-8)
}

/// The serialisable state: network parameters and the optimiser's moments.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct BaselineState {
    /// Hidden widths the parameters are for.
    pub hidden: Vec<usize>,
    /// Flat parameters.
    pub params: Vec<f64>,
    /// Adam state.
    pub adam: Adam,
}

/// The value function.
#[derive(Debug, Clone, PartialEq)]
pub struct ValueBaseline {
    net: Mlp,
    adam: Adam,
    cfg: ValueConfig,
    features: usize,
}

impl ValueBaseline {
    /// A fresh baseline for relocate's observations ([`Self::new_for`] with 39).
    pub fn new(cfg: &ValueConfig, rng: &mut Rng) -> Self {
        Self::new_for(OBS_DIM, cfg, rng)
    }

    /// A fresh baseline on the features of `obs_dim` observations, with PyTorch's default
    /// initialisation.
    pub fn new_for(obs_dim: usize, cfg: &ValueConfig, rng: &mut Rng) -> Self {
        let features = feature_width(obs_dim);
        let net = Mlp::new_torch_default(&Self::sizes(features, cfg), Activation::Relu, rng);
        let adam = Adam::new(net.params.len(), cfg.learning_rate, cfg.weight_decay);
        ValueBaseline { net, adam, cfg: cfg.clone(), features }
    }

    fn sizes(features: usize, cfg: &ValueConfig) -> Vec<usize> {
        let mut s = vec![features];
        s.extend_from_slice(&cfg.hidden);
        s.push(1);
        s
    }

    /// Restores a saved baseline of relocate's observations ([`Self::from_state_for`] with 39).
    pub fn from_state(cfg: &ValueConfig, state: BaselineState) -> Result<Self, TrainError> {
        Self::from_state_for(OBS_DIM, cfg, state)
    }

    /// Restores a saved baseline on the features of `obs_dim` observations.
    pub fn from_state_for(obs_dim: usize, cfg: &ValueConfig, state: BaselineState) -> Result<Self, TrainError> {
        let features = feature_width(obs_dim);
        if state.hidden != cfg.hidden {
            return Err(TrainError::Checkpoint(format!(
                "the baseline was saved with hidden widths {:?}; the config asks for {:?}",
                state.hidden, cfg.hidden
            )));
        }
        let n = state.params.len();
        let sizes = Self::sizes(features, cfg);
        let net = Mlp::from_params(&sizes, Activation::Relu, state.params).ok_or_else(|| {
            TrainError::Checkpoint(format!(
                "the baseline has {n} parameters; {:?} on {features} features needs {}",
                cfg.hidden,
                Mlp::count(&sizes)
            ))
        })?;
        if state.adam.m.len() != n || state.adam.v.len() != n {
            return Err(TrainError::Checkpoint("the baseline optimiser state does not match its parameters".into()));
        }
        if let Some(i) = net.params.iter().chain(&state.adam.m).chain(&state.adam.v).position(|v| !v.is_finite()) {
            return Err(TrainError::Checkpoint(format!("baseline state value {i} is not finite")));
        }
        let mut adam = state.adam;
        adam.learning_rate = cfg.learning_rate;
        adam.weight_decay = cfg.weight_decay;
        Ok(ValueBaseline { net, adam, cfg: cfg.clone(), features })
    }

    /// The state to save.
    pub fn state(&self) -> BaselineState {
        BaselineState { hidden: self.cfg.hidden.clone(), params: self.net.params.clone(), adam: self.adam.clone() }
    }

    /// The network (for gradient checks).
    pub fn net(&self) -> &Mlp {
        &self.net
    }

    /// Feature width of its inputs.
    pub fn feature_width(&self) -> usize {
        self.features
    }

    /// Predicted values for rows of features, on `threads` threads.
    pub fn predict(&self, feats: &[f64], threads: usize) -> Vec<f64> {
        let w = self.features;
        let ranges = chunks(feats.len() / w);
        map_indexed(ranges.len(), threads, |c| {
            let r = &ranges[c];
            self.net.forward(&feats[r.start * w..r.end * w]).layers.pop().unwrap_or_default()
        })
        .concat()
    }

    /// Fits to `returns` (one per feature row), shuffling with `rng`.
    pub fn fit(&mut self, feats: &[f64], returns: &[f64], rng: &mut Rng) -> Result<(), TrainError> {
        let n = returns.len();
        let b = self.cfg.batch_size;
        let steps = (n / b).saturating_sub(1);
        let w = self.features;
        let mut bx = vec![0.0; b * w];
        let mut grad = vec![0.0; self.net.params.len()];
        for _ in 0..self.cfg.epochs {
            let order = permutation(rng, n);
            for mb in 0..steps {
                let idx = &order[mb * b..(mb + 1) * b];
                for (r, &i) in idx.iter().enumerate() {
                    bx[r * w..(r + 1) * w].copy_from_slice(&feats[i * w..(i + 1) * w]);
                }
                let (loss, g) = self.loss_and_grad_into(&bx, idx.iter().map(|&i| returns[i]), &mut grad);
                if !loss.is_finite() {
                    return Err(TrainError::Numerics { iteration: 0, what: "value-fit loss", value: loss });
                }
                self.adam.step(&mut self.net.params, g);
            }
        }
        Ok(())
    }

    fn loss_and_grad_into<'g>(&self, x: &[f64], y: impl Iterator<Item = f64>, grad: &'g mut [f64]) -> (f64, &'g [f64]) {
        let fwd = self.net.forward(x);
        let pred = fwd.output();
        let inv_b = 1.0 / pred.len().max(1) as f64;
        let mut loss = 0.0;
        let d: Vec<f64> = pred
            .iter()
            .zip(y)
            .map(|(p, y)| {
                loss += (p - y) * (p - y);
                2.0 * (p - y) * inv_b
            })
            .collect();
        grad.iter_mut().for_each(|g| *g = 0.0);
        self.net.backward(&fwd, &d, grad);
        (loss * inv_b, grad)
    }

    /// Minibatch MSE and its gradient in the network parameters (for gradient checks).
    pub fn loss_and_grad(&self, x: &[f64], y: &[f64]) -> (f64, Vec<f64>) {
        let mut g = vec![0.0; self.net.params.len()];
        let (l, _) = self.loss_and_grad_into(x, y.iter().copied(), &mut g);
        (l, g)
    }

    /// Replaces the network parameters (for gradient checks).
    pub fn set_params(&mut self, p: &[f64]) {
        self.net.params.copy_from_slice(p);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use sim::rollout::Trajectory;

    #[test]
    fn features_clip_scale_and_add_time_powers() {
        let mut obs = [0.5; OBS_DIM];
        obs[0] = 25.0;
        obs[1] = -11.0;
        let t = Trajectory {
            init: sim::InitState::new([0.0, 0.0], [0.0, 0.0, 0.2]),
            observations: vec![obs; 3],
            actions: vec![[0.0; 30]; 3],
            rewards: vec![0.0; 3],
            goal_achieved: vec![false; 3],
        };
        let f = features(&[t]);
        assert_eq!(f.len(), 3 * FEATURES);
        assert_eq!(&f[..3], &[1.0, -1.0, 0.05]);
        assert_eq!(&f[FEATURES..FEATURES + 1], &[1.0]);
        let row2 = &f[2 * FEATURES + OBS_DIM..3 * FEATURES];
        assert_eq!(row2, &[0.002, 0.002f64.powi(2), 0.002f64.powi(3), 0.002f64.powi(4)]);
    }

    #[test]
    fn fitting_reduces_the_error_on_a_smooth_target() {
        let mut r = Rng::seed_from(1);
        let n = 2000;
        let feats: Vec<f64> = (0..n * FEATURES).map(|_| r.uniform(-1.0, 1.0)).collect();
        let y: Vec<f64> = feats.chunks_exact(FEATURES).map(|f| 50.0 + 20.0 * f[0] - 10.0 * f[3] * f[4]).collect();
        let cfg = ValueConfig { hidden: vec![32, 32], ..ValueConfig::default() };
        let mut b = ValueBaseline::new(&cfg, &mut Rng::seed_from(2));
        let before = relative_error(&b.predict(&feats, 1), &y);
        for k in 0..5 {
            b.fit(&feats, &y, &mut Rng::substream(3, k)).unwrap();
        }
        let after = relative_error(&b.predict(&feats, 2), &y);
        assert!(after < 0.5 * before && before > 0.5, "{before} -> {after}");
        assert_eq!(b.adam.steps, 5 * 2 * (n as u64 / 64 - 1));
        let restored = ValueBaseline::from_state(&cfg, b.state()).unwrap();
        assert_eq!(restored, b);
        let wrong = ValueConfig::default();
        assert!(ValueBaseline::from_state(&wrong, b.state()).unwrap_err().to_string().contains("hidden"));
    }
}
