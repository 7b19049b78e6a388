//! [`GaussianMlpPolicy`]: the `dapg-gaussian-mlp-v1` JSON policy format (mjrl's Gaussian MLP).
//!
//! mean = ((W2·tanh(W1·tanh(W0·x̂ + b0) + b1) + b2) ⊙ out_scale + out_shift),
//! x̂ = (obs − in_shift) / (in_scale + 1e-8); a sampled action adds exp(log_std) ⊙ N(0, 1).
//! Any number of tanh hidden layers is accepted; DAPG uses two of 32.

use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::error::{PolicyError, SimError};
use crate::rng::Rng;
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
    /// Observation normalisation shift (39).
    pub in_shift: Vec<f64>,
    /// Observation normalisation scale (39).
    pub in_scale: Vec<f64>,
    /// Dense layers, input first.
    pub layers: Vec<LayerFile>,
    /// Action de-normalisation shift (30).
    pub out_shift: Vec<f64>,
    /// Action de-normalisation scale (30).
    pub out_scale: Vec<f64>,
    /// State-independent log standard deviation (30).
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

/// A validated Gaussian MLP policy.
#[derive(Debug, Clone, PartialEq)]
pub struct GaussianMlpPolicy {
    /// Observation shift.
    pub in_shift: [f64; OBS_DIM],
    /// Observation scale.
    pub in_scale: [f64; OBS_DIM],
    /// Layers, input first; tanh after all but the last.
    pub layers: Vec<Layer>,
    /// Action shift.
    pub out_shift: [f64; ACT_DIM],
    /// Action scale.
    pub out_scale: [f64; ACT_DIM],
    /// Log standard deviation.
    pub log_std: [f64; ACT_DIM],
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
        fixed("in_shift", &f.in_shift, OBS_DIM)?;
        fixed("in_scale", &f.in_scale, OBS_DIM)?;
        fixed("out_shift", &f.out_shift, ACT_DIM)?;
        fixed("out_scale", &f.out_scale, ACT_DIM)?;
        fixed("log_std", &f.log_std, ACT_DIM)?;
        if f.layers.is_empty() {
            return Err(PolicyError::NoLayers);
        }
        let mut layers = Vec::with_capacity(f.layers.len());
        let mut n_in = OBS_DIM;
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
        if n_in != ACT_DIM {
            return Err(PolicyError::Outputs { got: n_in, expected: ACT_DIM });
        }
        let arr39 = |v: &[f64]| -> [f64; OBS_DIM] { std::array::from_fn(|i| v[i]) };
        let arr30 = |v: &[f64]| -> [f64; ACT_DIM] { std::array::from_fn(|i| v[i]) };
        Ok(GaussianMlpPolicy {
            in_shift: arr39(&f.in_shift),
            in_scale: arr39(&f.in_scale),
            layers,
            out_shift: arr30(&f.out_shift),
            out_scale: arr30(&f.out_scale),
            log_std: arr30(&f.log_std),
            source: f.source,
        })
    }

    /// The document form, for saving.
    pub fn to_file(&self) -> PolicyFile {
        PolicyFile {
            format: POLICY_FORMAT.into(),
            source: self.source.clone(),
            in_shift: self.in_shift.to_vec(),
            in_scale: self.in_scale.to_vec(),
            layers: self
                .layers
                .iter()
                .map(|l| LayerFile {
                    weight: l.weight.chunks(l.n_in).map(<[f64]>::to_vec).collect(),
                    bias: l.bias.clone(),
                })
                .collect(),
            out_shift: self.out_shift.to_vec(),
            out_scale: self.out_scale.to_vec(),
            log_std: self.log_std.to_vec(),
        }
    }

    /// Writes the policy as JSON.
    pub fn save(&self, path: &Path) -> Result<(), SimError> {
        let text =
            serde_json::to_string(&self.to_file()).map_err(|source| SimError::Format { path: path.into(), source })?;
        std::fs::write(path, text).map_err(|source| SimError::Io { path: path.into(), source })
    }

    /// The mean action for an observation.
    pub fn mean_action(&self, obs: &[f64; OBS_DIM]) -> [f64; ACT_DIM] {
        let mut h: Vec<f64> = (0..OBS_DIM).map(|i| (obs[i] - self.in_shift[i]) / (self.in_scale[i] + 1e-8)).collect();
        let last = self.layers.len() - 1;
        for (li, l) in self.layers.iter().enumerate() {
            let mut out = l.bias.clone();
            for (o, row) in out.iter_mut().zip(l.weight.chunks_exact(l.n_in)) {
                *o += row.iter().zip(&h).map(|(w, x)| w * x).sum::<f64>();
            }
            if li != last {
                out.iter_mut().for_each(|v| *v = v.tanh());
            }
            h = out;
        }
        std::array::from_fn(|i| h[i] * self.out_scale[i] + self.out_shift[i])
    }

    /// A sampled action: mean + exp(log_std) ⊙ z, z ~ N(0, I) from `rng`.
    pub fn sample_action(&self, obs: &[f64; OBS_DIM], rng: &mut Rng) -> [f64; ACT_DIM] {
        let mean = self.mean_action(obs);
        std::array::from_fn(|i| mean[i] + self.log_std[i].exp() * rng.normal())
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
