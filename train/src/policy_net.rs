//! [`PolicyNet`]: the trainable form of mjrl's Gaussian MLP policy, convertible to and from the
//! `dapg-gaussian-mlp-v1` file form ([`sim::GaussianMlpPolicy`]).
//!
//! mean = net((obs − in_shift) / (in_scale + 1e-8)) ⊙ out_scale + out_shift, with `net` a tanh
//! MLP; the standard deviation is exp(log_std), state-independent. The trainable parameter vector
//! is mjrl's: the network's parameters ([`Mlp`] layout) followed by `log_std`. The normalisation
//! vectors are fixed during RL (mjrl's DAPG does not update them).

use sim::policy::Layer;
use sim::{ACT_DIM, GaussianMlpPolicy, OBS_DIM, Rng};

use crate::TrainError;
use crate::mlp::{Activation, Mlp};

/// mjrl's `MLP(..., min_log_std=-3)`.
pub const MIN_LOG_STD: f64 = -3.0;

/// Input and output normalisation: mjrl's `set_transformations(in_shift, in_scale, out_shift,
/// out_scale)`.
#[derive(Debug, Clone, PartialEq)]
pub struct Transformations {
    /// Subtracted from observations (39).
    pub in_shift: Vec<f64>,
    /// Divides observations, after the shift, plus 1e-8 (39).
    pub in_scale: Vec<f64>,
    /// Added to the network output (30).
    pub out_shift: Vec<f64>,
    /// Multiplies the network output (30).
    pub out_scale: Vec<f64>,
}

impl Transformations {
    /// No normalisation (mjrl's default when none is set).
    pub fn identity() -> Self {
        Transformations {
            in_shift: vec![0.0; OBS_DIM],
            in_scale: vec![1.0; OBS_DIM],
            out_shift: vec![0.0; ACT_DIM],
            out_scale: vec![1.0; ACT_DIM],
        }
    }

    /// mjrl BC's `compute_transformations`: per-dimension mean and population standard deviation
    /// of the observations and of the actions (`obs`: n × 39, `act`: n × 30 row-major).
    pub fn from_data(obs: &[f64], act: &[f64]) -> Self {
        let (in_shift, in_scale) = mean_std(obs, OBS_DIM);
        let (out_shift, out_scale) = mean_std(act, ACT_DIM);
        Transformations { in_shift, in_scale, out_shift, out_scale }
    }
}

/// Column means and population standard deviations (numpy `mean`, `std` with ddof 0).
pub(crate) fn mean_std(rows: &[f64], width: usize) -> (Vec<f64>, Vec<f64>) {
    let n = (rows.len() / width).max(1) as f64;
    let mut mean = vec![0.0; width];
    for r in rows.chunks_exact(width) {
        crate::mlp::axpy(1.0, r, &mut mean);
    }
    mean.iter_mut().for_each(|m| *m /= n);
    let mut var = vec![0.0; width];
    for r in rows.chunks_exact(width) {
        for ((v, x), m) in var.iter_mut().zip(r).zip(&mean) {
            *v += (x - m) * (x - m);
        }
    }
    (mean, var.into_iter().map(|v| (v / n).sqrt()).collect())
}

/// A Gaussian MLP policy being trained.
#[derive(Debug, Clone, PartialEq)]
pub struct PolicyNet {
    /// The tanh network from normalised observation to normalised action.
    pub net: Mlp,
    /// log standard deviation (30), kept ≥ `min_log_std`.
    pub log_std: Vec<f64>,
    /// Normalisation.
    pub transforms: Transformations,
    /// Lower bound enforced whenever parameters are set.
    pub min_log_std: f64,
}

impl PolicyNet {
    /// mjrl's `MLP(env_spec, hidden_sizes, min_log_std, init_log_std)`: PyTorch default layer
    /// initialisation, then the last layer's weight and bias scaled by 1e-2; log_std =
    /// `init_log_std`; no normalisation.
    pub fn new_mjrl(hidden: &[usize], init_log_std: f64, min_log_std: f64, rng: &mut Rng) -> Self {
        let mut sizes = vec![OBS_DIM];
        sizes.extend_from_slice(hidden);
        sizes.push(ACT_DIM);
        let mut net = Mlp::new_torch_default(&sizes, Activation::Tanh, rng);
        let last = net.layer_offset(net.n_layers() - 1);
        net.params[last..].iter_mut().for_each(|p| *p *= 1e-2);
        PolicyNet {
            net,
            log_std: vec![init_log_std.max(min_log_std); ACT_DIM],
            transforms: Transformations::identity(),
            min_log_std,
        }
    }

    /// The trainable form of a policy file's contents. Fails if the layers do not chain from 39
    /// inputs to 30 outputs (a hand-built [`GaussianMlpPolicy`] need not be consistent).
    pub fn from_policy(p: &GaussianMlpPolicy, min_log_std: f64) -> Result<Self, TrainError> {
        let mut sizes = vec![OBS_DIM];
        let mut params = Vec::new();
        for (i, l) in p.layers.iter().enumerate() {
            let n_in = sizes[sizes.len() - 1];
            if l.n_in != n_in || l.weight.len() != l.n_in * l.n_out || l.bias.len() != l.n_out {
                return Err(TrainError::Policy(format!(
                    "layer {i} is {}×{} with {} weights and {} biases; expected {} inputs",
                    l.n_out,
                    l.n_in,
                    l.weight.len(),
                    l.bias.len(),
                    n_in
                )));
            }
            sizes.push(l.n_out);
            params.extend_from_slice(&l.weight);
            params.extend_from_slice(&l.bias);
        }
        if sizes.len() < 2 || sizes[sizes.len() - 1] != ACT_DIM {
            return Err(TrainError::Policy(format!(
                "the layers end in {} outputs; expected {ACT_DIM}",
                sizes[sizes.len() - 1]
            )));
        }
        let net = Mlp::from_params(&sizes, Activation::Tanh, params)
            .ok_or_else(|| TrainError::Policy("layer sizes and parameter count disagree".into()))?;
        Ok(PolicyNet {
            net,
            log_std: p.log_std.iter().map(|l| l.max(min_log_std)).collect(),
            transforms: Transformations {
                in_shift: p.in_shift.to_vec(),
                in_scale: p.in_scale.to_vec(),
                out_shift: p.out_shift.to_vec(),
                out_scale: p.out_scale.to_vec(),
            },
            min_log_std,
        })
    }

    /// The file form, with a provenance string.
    pub fn to_policy(&self, source: &str) -> GaussianMlpPolicy {
        let a39 = |v: &[f64]| -> Vec<f64> { v[..OBS_DIM].to_vec() };
        let a30 = |v: &[f64]| -> Vec<f64> { v[..ACT_DIM].to_vec() };
        let layers = (0..self.net.n_layers())
            .map(|l| {
                let (w, b) = self.net.split(&self.net.params, l);
                Layer { n_out: b.len(), n_in: self.net.sizes()[l], weight: w.to_vec(), bias: b.to_vec() }
            })
            .collect();
        GaussianMlpPolicy {
            in_shift: a39(&self.transforms.in_shift),
            in_scale: a39(&self.transforms.in_scale),
            layers,
            out_shift: a30(&self.transforms.out_shift),
            out_scale: a30(&self.transforms.out_scale),
            log_std: a30(&self.log_std),
            source: source.to_string(),
        }
    }

    /// Number of trainable parameters (network + log_std).
    pub fn n_params(&self) -> usize {
        self.net.params.len() + ACT_DIM
    }

    /// The flat trainable vector (mjrl's `get_param_values`).
    pub fn params(&self) -> Vec<f64> {
        let mut p = self.net.params.clone();
        p.extend_from_slice(&self.log_std);
        p
    }

    /// Sets the flat trainable vector, clamping log_std at `min_log_std` (mjrl's
    /// `set_param_values`).
    pub fn set_params(&mut self, p: &[f64]) {
        let n = self.net.params.len();
        self.net.params.copy_from_slice(&p[..n]);
        for (l, v) in self.log_std.iter_mut().zip(&p[n..]) {
            *l = v.max(self.min_log_std);
        }
    }

    /// Sets log_std from a standard deviation per action (mjrl BC's `set_variance_with_data`:
    /// log(std + 1e-12), then the clamp).
    pub fn set_std(&mut self, std: &[f64]) {
        for (l, s) in self.log_std.iter_mut().zip(std) {
            *l = (s + 1e-12).ln().max(self.min_log_std);
        }
    }

    /// Normalised network inputs for rows of 39 observations.
    pub fn normalize(&self, obs: &[f64]) -> Vec<f64> {
        let t = &self.transforms;
        let mut out = Vec::with_capacity(obs.len());
        for row in obs.chunks_exact(OBS_DIM) {
            out.extend(row.iter().zip(&t.in_shift).zip(&t.in_scale).map(|((o, s), c)| (o - s) / (c + 1e-8)));
        }
        out
    }

    /// Mean actions from the raw network outputs (rows of 30).
    pub fn denormalize(&self, out: &[f64]) -> Vec<f64> {
        let t = &self.transforms;
        let mut mean = Vec::with_capacity(out.len());
        for row in out.chunks_exact(ACT_DIM) {
            mean.extend(row.iter().zip(&t.out_scale).zip(&t.out_shift).map(|((y, s), c)| y * s + c));
        }
        mean
    }

    /// Mean actions for rows of observations.
    pub fn mean_actions(&self, obs: &[f64]) -> Vec<f64> {
        self.denormalize(self.net.forward(&self.normalize(obs)).output())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn expert() -> GaussianMlpPolicy {
        sim::expert_policy()
    }

    #[test]
    fn policy_file_round_trip_keeps_every_number_and_the_forward_pass() {
        let p = expert();
        let net = PolicyNet::from_policy(&p, MIN_LOG_STD).unwrap();
        assert_eq!(net.n_params(), 39 * 32 + 32 + 32 * 32 + 32 + 32 * 30 + 30 + 30);
        let back = net.to_policy(&p.source);
        assert_eq!(back, p);
        let mut broken = p.clone();
        broken.layers[1].n_in = 31;
        let e = PolicyNet::from_policy(&broken, MIN_LOG_STD).unwrap_err().to_string();
        assert!(e.contains("layer 1") && e.contains("expected 32 inputs"), "{e}");
        let mut r = Rng::seed_from(5);
        let obs: Vec<f64> = (0..3 * OBS_DIM).map(|_| 0.3 * r.normal()).collect();
        let ours = net.mean_actions(&obs);
        for (row, o) in obs.chunks_exact(OBS_DIM).zip(ours.chunks_exact(ACT_DIM)) {
            let theirs = p.mean_action(row.try_into().unwrap());
            for (a, b) in o.iter().zip(&theirs) {
                assert!((a - b).abs() < 1e-12, "{a} vs {b}");
            }
        }
    }

    #[test]
    fn mjrl_init_scales_the_last_layer_and_sets_log_std() {
        let p = PolicyNet::new_mjrl(&[32, 32], 0.0, MIN_LOG_STD, &mut Rng::seed_from(1));
        let (w2, b2) = p.net.split(&p.net.params, 2);
        let bound = 1e-2 / 32f64.sqrt();
        assert!(w2.iter().chain(b2).all(|v| v.abs() <= bound));
        assert!(w2.iter().any(|v| v.abs() > 0.5 * bound));
        let (w0, _) = p.net.split(&p.net.params, 0);
        assert!(w0.iter().any(|v| v.abs() > 0.5 / 39f64.sqrt()));
        assert_eq!(p.log_std, vec![0.0; ACT_DIM]);
    }

    #[test]
    fn set_params_clamps_log_std() {
        let mut p = PolicyNet::new_mjrl(&[4], 0.0, MIN_LOG_STD, &mut Rng::seed_from(1));
        let mut v = p.params();
        let n = v.len();
        v[n - 1] = -7.0;
        v[n - 2] = -1.5;
        p.set_params(&v);
        assert_eq!(p.log_std[29], -3.0);
        assert_eq!(p.log_std[28], -1.5);
        p.set_std(&[0.0; ACT_DIM]);
        assert_eq!(p.log_std[0], -3.0);
    }

    #[test]
    fn transformations_are_numpy_mean_and_population_std() {
        let obs: Vec<f64> = (0..2).flat_map(|r| (0..OBS_DIM).map(move |c| (r * 2 + c) as f64)).collect();
        let act: Vec<f64> = (0..2).flat_map(|r| vec![r as f64 * 4.0; ACT_DIM]).collect();
        let t = Transformations::from_data(&obs, &act);
        assert_eq!(t.in_shift[0], 1.0);
        assert_eq!(t.in_scale[5], 1.0);
        assert_eq!(t.out_shift[3], 2.0);
        assert_eq!(t.out_scale[3], 2.0);
    }
}
