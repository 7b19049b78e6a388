//! [`GaussianMlpPolicy`]: the `dapg-gaussian-mlp-v1` JSON policy format (mjrl's Gaussian MLP).
//!
//! mean = ((W2·tanh(W1·tanh(W0·x̂ + b0) + b1) + b2) ⊙ out_scale + out_shift),
//! x̂ = (obs − in_shift) / (in_scale + 1e-8); a sampled action adds exp(log_std) ⊙ N(0, 1).
//! Any number of tanh hidden layers and any sizes are accepted; DAPG uses two of 32 (pen's expert
//! two of 64), and a policy is held to a task's sizes by [`GaussianMlpPolicy::check_task`].

use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::error::{PolicyError, SimError};
use crate::rng::Rng;
use crate::task::Task;
use crate::{ACT_DIM, OBS_DIM};

/// The format tag every policy file carries.
pub const POLICY_FORMAT: &str = "dapg-gaussian-mlp-v1";

/// One dense layer as stored: `weight[out][in]`, `bias[out]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LayerFile {
    /// Rows are output units.
    pub weight: Vec<Vec<f64>>,
    /// One per output unit.
    pub bias: Vec<f64>,
}

/// The JSON document, field for field.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PolicyFile {
    /// Must be [`POLICY_FORMAT`].
    pub format: String,
    /// Free text: where the policy came from.
    #[serde(default)]
    pub source: String,
    /// Observation normalisation shift (one per observation: 39 for relocate).
    pub in_shift: Vec<f64>,
    /// Observation normalisation scale.
    pub in_scale: Vec<f64>,
    /// Dense layers, input first.
    pub layers: Vec<LayerFile>,
    /// Action de-normalisation shift (one per action: 30 for relocate).
    pub out_shift: Vec<f64>,
    /// Action de-normalisation scale.
    pub out_scale: Vec<f64>,
    /// State-independent log standard deviation (one per action).
    pub log_std: Vec<f64>,
}

/// A dense layer in row-major form.
#[derive(Debug, Clone, PartialEq)]
pub struct Layer {
    /// Output units.
    pub n_out: usize,
    /// Input units.
    pub n_in: usize,
    /// Row-major `n_out × n_in`.
    pub weight: Vec<f64>,
    /// `n_out` biases.
    pub bias: Vec<f64>,
}

/// A validated Gaussian MLP policy: `in_shift.len()` observations to `out_shift.len()` actions
/// (any sizes; [`check_task`](GaussianMlpPolicy::check_task) holds it to a task's).
#[derive(Debug, Clone, PartialEq)]
pub struct GaussianMlpPolicy {
    /// Observation shift (one per observation).
    pub in_shift: Vec<f64>,
    /// Observation scale.
    pub in_scale: Vec<f64>,
    /// Layers, input first; tanh after all but the last.
    pub layers: Vec<Layer>,
    /// Action shift (one per action).
    pub out_shift: Vec<f64>,
    /// Action scale.
    pub out_scale: Vec<f64>,
    /// Log standard deviation.
    pub log_std: Vec<f64>,
    /// Provenance text.
    pub source: String,
}

impl GaussianMlpPolicy {
    /// Reads and validates a policy file; errors name the file and the field.
    pub fn load(path: &Path) -> Result<Self, SimError> {
        let text = std::fs::read_to_string(path).map_err(|source| SimError::Io { path: path.into(), source })?;
        Self::from_json(&text).map_err(|e| SimError::Policy { path: path.into(), source: Box::new(e) })
    }

    /// Parses and validates a policy document.
    pub fn from_json(text: &str) -> Result<Self, PolicyError> {
        let value: serde_json::Value = serde_json::from_str(text).map_err(PolicyError::Json)?;
        match value.get("format").and_then(|f| f.as_str()) {
            Some(POLICY_FORMAT) => {}
            Some(other) => return Err(PolicyError::WrongFormat { found: other.into(), expected: POLICY_FORMAT }),
            None => return Err(PolicyError::MissingFormat { expected: POLICY_FORMAT }),
        }
        let file: PolicyFile = serde_json::from_value(value).map_err(PolicyError::Shape)?;
        Self::from_file(file)
    }

    /// Validates a parsed document.
    pub fn from_file(f: PolicyFile) -> Result<Self, PolicyError> {
        let fixed = |name: &str, v: &[f64], n: usize| -> Result<(), PolicyError> {
            if v.len() != n {
                return Err(PolicyError::Length { field: name.into(), got: v.len(), expected: n });
            }
            match v.iter().position(|x| !x.is_finite()) {
                Some(i) => Err(PolicyError::NotFinite { field: format!("{name}[{i}]"), value: v[i] }),
                None => Ok(()),
            }
        };
        let (n_obs, n_act) = (f.in_shift.len(), f.out_shift.len());
        if n_obs == 0 {
            return Err(PolicyError::Length { field: "in_shift".into(), got: 0, expected: OBS_DIM });
        }
        fixed("in_shift", &f.in_shift, n_obs)?;
        fixed("in_scale", &f.in_scale, n_obs)?;
        fixed("out_shift", &f.out_shift, n_act)?;
        fixed("out_scale", &f.out_scale, n_act)?;
        fixed("log_std", &f.log_std, n_act)?;
        if f.layers.is_empty() {
            return Err(PolicyError::NoLayers);
        }
        let mut layers = Vec::with_capacity(f.layers.len());
        let mut n_in = n_obs;
        for (li, l) in f.layers.iter().enumerate() {
            let n_out = l.weight.len();
            if n_out == 0 {
                return Err(PolicyError::NoRows { layer: li });
            }
            let mut weight = Vec::with_capacity(n_out * n_in);
            for (r, row) in l.weight.iter().enumerate() {
                if row.len() != n_in {
                    return Err(PolicyError::Columns { layer: li, row: r, got: row.len(), expected: n_in });
                }
                weight.extend_from_slice(row);
            }
            fixed(&format!("layers[{li}].bias"), &l.bias, n_out)?;
            if let Some(i) = weight.iter().position(|x| !x.is_finite()) {
                let field = format!("layers[{li}].weight[{}][{}]", i / n_in, i % n_in);
                return Err(PolicyError::NotFinite { field, value: weight[i] });
            }
            layers.push(Layer { n_out, n_in, weight, bias: l.bias.clone() });
            n_in = n_out;
        }
        if n_in != n_act {
            return Err(PolicyError::Outputs { got: n_in, expected: n_act });
        }
        Ok(GaussianMlpPolicy {
            in_shift: f.in_shift,
            in_scale: f.in_scale,
            layers,
            out_shift: f.out_shift,
            out_scale: f.out_scale,
            log_std: f.log_std,
            source: f.source,
        })
    }

    /// Observations the policy takes.
    pub fn obs_dim(&self) -> usize {
        self.in_shift.len()
    }

    /// Actions the policy gives.
    pub fn act_dim(&self) -> usize {
        self.out_shift.len()
    }

    /// Refuses a policy whose sizes are not `task`'s observation and action dimensions, naming
    /// both and the task.
    pub fn check_task(&self, task: Task) -> Result<(), SimError> {
        let spec = task.spec();
        if self.obs_dim() == spec.obs_dim && self.act_dim() == spec.act_dim {
            return Ok(());
        }
        Err(SimError::PolicyTask {
            task: task.name(),
            policy_obs: self.obs_dim(),
            policy_act: self.act_dim(),
            task_obs: spec.obs_dim,
            task_act: spec.act_dim,
        })
    }

    /// The document form, for saving.
    pub fn to_file(&self) -> PolicyFile {
        PolicyFile {
            format: POLICY_FORMAT.into(),
            source: self.source.clone(),
            in_shift: self.in_shift.clone(),
            in_scale: self.in_scale.clone(),
            layers: self
                .layers
                .iter()
                .map(|l| LayerFile {
                    weight: l.weight.chunks(l.n_in).map(<[f64]>::to_vec).collect(),
                    bias: l.bias.clone(),
                })
                .collect(),
            out_shift: self.out_shift.clone(),
            out_scale: self.out_scale.clone(),
            log_std: self.log_std.clone(),
        }
    }

    /// Writes the policy as JSON.
    pub fn save(&self, path: &Path) -> Result<(), SimError> {
        let text =
            serde_json::to_string(&self.to_file()).map_err(|source| SimError::Format { path: path.into(), source })?;
        std::fs::write(path, text).map_err(|source| SimError::Io { path: path.into(), source })
    }

    /// The mean action for a relocate observation, for a relocate-sized policy (39 → 30; check
    /// with [`check_task`](Self::check_task)). Other sizes: [`mean_action_into`](Self::mean_action_into).
    ///
    /// # Panics
    /// If the policy is not 39 → 30.
    pub fn mean_action(&self, obs: &[f64; OBS_DIM]) -> [f64; ACT_DIM] {
        let mut out = [0.0; ACT_DIM];
        self.mean_action_into(obs, &mut out);
        out
    }

    /// The mean action for an observation of any task, as a new vector.
    pub fn mean_action_vec(&self, obs: &[f64]) -> Vec<f64> {
        let mut out = vec![0.0; self.act_dim()];
        self.mean_action_into(obs, &mut out);
        out
    }

    /// The mean action for `obs` (`obs_dim` long) into `out` (`act_dim` long).
    ///
    /// # Panics
    /// If `obs` or `out` is shorter than the policy's sizes.
    pub fn mean_action_into(&self, obs: &[f64], out: &mut [f64]) {
        let n_obs = self.obs_dim();
        let mut h: Vec<f64> = (0..n_obs).map(|i| (obs[i] - self.in_shift[i]) / (self.in_scale[i] + 1e-8)).collect();
        let last = self.layers.len() - 1;
        for (li, l) in self.layers.iter().enumerate() {
            let mut next = l.bias.clone();
            for (o, row) in next.iter_mut().zip(l.weight.chunks_exact(l.n_in)) {
                *o += row.iter().zip(&h).map(|(w, x)| w * x).sum::<f64>();
            }
            if li != last {
                next.iter_mut().for_each(|v| *v = v.tanh());
            }
            h = next;
        }
        for (i, o) in out.iter_mut().enumerate().take(self.act_dim()) {
            *o = h[i] * self.out_scale[i] + self.out_shift[i];
        }
    }

    /// A sampled relocate action: mean + exp(log_std) ⊙ z, z ~ N(0, I) from `rng` (a 39 → 30
    /// policy, as [`mean_action`](Self::mean_action)).
    pub fn sample_action(&self, obs: &[f64; OBS_DIM], rng: &mut Rng) -> [f64; ACT_DIM] {
        let mut out = [0.0; ACT_DIM];
        self.sample_action_into(obs, rng, &mut out);
        out
    }

    /// A sampled action for an observation of any task into `out`: mean + exp(log_std) ⊙ z,
    /// one normal draw per action in order.
    pub fn sample_action_into(&self, obs: &[f64], rng: &mut Rng, out: &mut [f64]) {
        self.mean_action_into(obs, out);
        for (o, l) in out.iter_mut().zip(&self.log_std) {
            *o += l.exp() * rng.normal();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tiny() -> PolicyFile {
        PolicyFile {
            format: POLICY_FORMAT.into(),
            source: String::new(),
            in_shift: vec![0.0; OBS_DIM],
            in_scale: vec![1.0; OBS_DIM],
            layers: vec![
                LayerFile { weight: vec![vec![0.1; OBS_DIM]; 4], bias: vec![0.0, 0.1, 0.2, 0.3] },
                LayerFile { weight: vec![vec![1.0; 4]; ACT_DIM], bias: vec![0.5; ACT_DIM] },
            ],
            out_shift: vec![1.0; ACT_DIM],
            out_scale: vec![2.0; ACT_DIM],
            log_std: vec![-1.0; ACT_DIM],
        }
    }

    #[test]
    fn mean_action_is_the_documented_forward_pass() {
        let p = GaussianMlpPolicy::from_file(tiny()).unwrap();
        let obs = [0.5; OBS_DIM];
        // hidden_j = tanh(0.1·0.5·39 + b_j); out = Σ hidden + 0.5; action = out·2 + 1.
        let h: f64 = [0.0, 0.1, 0.2, 0.3].iter().map(|b| (0.1 * 0.5 * 39.0 + b as &f64).tanh()).sum();
        let expected = (h + 0.5) * 2.0 + 1.0;
        let a = p.mean_action(&obs);
        assert!((a[0] - expected).abs() < 1e-6, "{} vs {expected}", a[0]);
        assert!((a[29] - expected).abs() < 1e-6);
    }

    #[test]
    fn sampled_actions_spread_by_exp_log_std() {
        let p = GaussianMlpPolicy::from_file(tiny()).unwrap();
        let obs = [0.0; OBS_DIM];
        let mean = p.mean_action(&obs);
        let mut rng = Rng::seed_from(1);
        let n = 20_000;
        let var: f64 = (0..n).map(|_| (p.sample_action(&obs, &mut rng)[3] - mean[3]).powi(2)).sum::<f64>() / n as f64;
        let expected = (-2.0f64).exp();
        assert!((var - expected).abs() < 0.05 * expected, "{var} vs {expected}");
    }

    #[test]
    fn wrong_shapes_name_the_field() {
        let mut f = tiny();
        f.in_scale.pop();
        let e = GaussianMlpPolicy::from_file(f).unwrap_err();
        assert!(matches!(&e, PolicyError::Length { field, got: 38, expected: 39 } if field == "in_scale"), "{e:?}");
        assert!(e.to_string().contains("in_scale"), "{e}");
        let mut f = tiny();
        f.layers[1].weight[7].push(0.0);
        let e = GaussianMlpPolicy::from_file(f).unwrap_err().to_string();
        assert!(e.contains("layers[1].weight[7]") && e.contains("expected 4"), "{e}");
        let mut f = tiny();
        f.layers[1].weight.pop();
        f.layers[1].bias.pop();
        assert!(GaussianMlpPolicy::from_file(f).unwrap_err().to_string().contains("29 outputs"));
        let mut f = tiny();
        f.log_std[3] = f64::NAN;
        let e = GaussianMlpPolicy::from_file(f).unwrap_err();
        assert!(
            matches!(&e, PolicyError::NotFinite { field, value } if field == "log_std[3]" && value.is_nan()),
            "{e:?}"
        );
        let mut text = serde_json::to_value(tiny()).unwrap();
        text["format"] = "torch-state-dict".into();
        let e = GaussianMlpPolicy::from_json(&text.to_string()).unwrap_err().to_string();
        assert!(e.contains("torch-state-dict"), "{e}");
        assert!(GaussianMlpPolicy::from_json("{").unwrap_err().to_string().contains("not valid JSON"));
    }

    #[test]
    fn save_load_round_trip() {
        let p = GaussianMlpPolicy::from_file(tiny()).unwrap();
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("p.json");
        p.save(&path).unwrap();
        assert_eq!(GaussianMlpPolicy::load(&path).unwrap(), p);
    }
}
