//! [`Outcomes`]: which evaluation states one evaluation succeeded on, in state order — what a
//! paired test over evaluation states needs. Stored as a string of `0`s and `1`s (1000 states:
//! 1000 bytes in a log line), so logs and checkpoints stay readable JSON.

use std::fmt;

use serde::de::{self, Deserializer, Visitor};
use serde::{Deserialize, Serialize, Serializer};
use sim::EpisodeResult;

/// Success per evaluation state, in the evaluation set's order.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct Outcomes(Vec<bool>);

impl Outcomes {
    /// From per-state successes.
    pub fn new(success: Vec<bool>) -> Self {
        Outcomes(success)
    }

    /// From an evaluation's episode results (item i belongs to state i).
    pub fn of(results: &[EpisodeResult]) -> Self {
        Outcomes(results.iter().map(|r| r.success).collect())
    }

    /// Per-state successes.
    pub fn as_slice(&self) -> &[bool] {
        &self.0
    }

    /// States evaluated.
    pub fn len(&self) -> usize {
        self.0.len()
    }

    /// No states (evaluations logged before outcomes were kept).
    pub fn is_empty(&self) -> bool {
        self.0.is_empty()
    }

    /// States succeeded on.
    pub fn successes(&self) -> usize {
        self.0.iter().filter(|s| **s).count()
    }
}

impl Serialize for Outcomes {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_str(&self.0.iter().map(|&b| if b { '1' } else { '0' }).collect::<String>())
    }
}

impl<'de> Deserialize<'de> for Outcomes {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct Bits;
        impl Visitor<'_> for Bits {
            type Value = Outcomes;
            fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
                f.write_str("a string of 0s and 1s, one per evaluation state")
            }
            fn visit_str<E: de::Error>(self, v: &str) -> Result<Outcomes, E> {
                v.chars()
                    .enumerate()
                    .map(|(i, c)| match c {
                        '0' => Ok(false),
                        '1' => Ok(true),
                        other => Err(E::custom(format!(
                            "outcomes: character {i} is {other:?}; only 0 (failed) and 1 (succeeded) are allowed"
                        ))),
                    })
                    .collect::<Result<Vec<_>, _>>()
                    .map(Outcomes)
            }
        }
        d.deserialize_str(Bits)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn round_trips_as_a_bit_string_and_refuses_other_characters() {
        let o = Outcomes::new(vec![true, false, false, true]);
        let json = serde_json::to_string(&o).unwrap();
        assert_eq!(json, r#""1001""#);
        assert_eq!(serde_json::from_str::<Outcomes>(&json).unwrap(), o);
        assert_eq!((o.len(), o.successes()), (4, 2));
        let err = serde_json::from_str::<Outcomes>(r#""10x1""#).unwrap_err().to_string();
        assert!(err.contains("character 2") && err.contains("'x'"), "{err}");
    }
}
