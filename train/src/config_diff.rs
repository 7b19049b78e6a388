//! [`ConfigDifference`]: one hyperparameter whose value in a checkpoint differs from the
//! configuration given now, and [`differences`], which lists them between two configurations
//! serialised as JSON. What a refused resume names ([`crate::TrainError::Hyperparameters`]).

use serde_json::Value;

/// One hyperparameter whose value in a checkpoint differs from the configuration given now.
/// Shown as `bc.epochs: checkpoint 5, now 10`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ConfigDifference {
    /// Field path, e.g. `bc.epochs` or `policy.hidden`.
    pub field: String,
    /// The checkpoint's value, as JSON (`absent` if the field is missing there).
    pub checkpoint: String,
    /// The value given now, as JSON (`absent` if the field is missing).
    pub now: String,
}

impl std::fmt::Display for ConfigDifference {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}: checkpoint {}, now {}", self.field, self.checkpoint, self.now)
    }
}

/// Every leaf where `was` and `now` differ, by path, sorted by it: objects are compared key by
/// key, anything else (numbers, strings, arrays) as a whole.
pub fn differences(was: &Value, now: &Value) -> Vec<ConfigDifference> {
    let mut out = Vec::new();
    diff_values("", was, now, &mut out);
    out.sort_by(|a, b| a.field.cmp(&b.field));
    out
}

fn diff_values(path: &str, was: &Value, now: &Value, out: &mut Vec<ConfigDifference>) {
    if let (Value::Object(a), Value::Object(b)) = (was, now) {
        let join = |k: &str| if path.is_empty() { k.to_string() } else { format!("{path}.{k}") };
        for (k, va) in a {
            match b.get(k) {
                Some(vb) => diff_values(&join(k), va, vb, out),
                None => out.push(ConfigDifference { field: join(k), checkpoint: va.to_string(), now: "absent".into() }),
            }
        }
        for (k, vb) in b.iter().filter(|(k, _)| !a.contains_key(*k)) {
            out.push(ConfigDifference { field: join(k), checkpoint: "absent".into(), now: vb.to_string() });
        }
    } else if was != now {
        out.push(ConfigDifference { field: path.to_string(), checkpoint: was.to_string(), now: now.to_string() });
    }
}
