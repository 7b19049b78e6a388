//! [`RetargetConfig`]: every tunable of the retargeter, serde-serialisable, with documented
//! defaults. Missing fields in a stored config take their defaults.

use serde::{Deserialize, Serialize};

use crate::adroit::N_JOINTS;
use crate::filter::OneEuroConfig;

/// How the hand's geometry maps onto the Adroit (see [`crate::pose`] for the full mapping).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct MappingConfig {
    /// Metres the Adroit's palm moves per metre the hand's palm moves (default 1.5: the Adroit's
    /// reach, 0.8 m front to back, fits in the ±270 mm a LeapMotion sees).
    pub translation_gain: f64,
    /// ARTx, ARTy, ARTz (m) that the calibrated neutral palm position maps to, with the arm
    /// rotations and wrist at zero (default [0, 0.1, 0.1]: centred sideways, half-way up ARTy's
    /// [0, 0.2], 10 cm forward of the reset pose, so the hand can move down and back from it).
    pub neutral_arm_m: [f64; 3],
    /// Weight of the prior pulling THJ4 toward the opposition model, relative to bone-direction
    /// residuals (default 0.02: the bones decide wherever they determine THJ4).
    pub thumb_roll_prior: f64,
    /// Weight of the prior pulling LFJ4 toward the flexion/spread cup model (default 0.02).
    pub little_cup_prior: f64,
}

impl Default for MappingConfig {
    fn default() -> Self {
        MappingConfig {
            translation_gain: 1.5,
            neutral_arm_m: [0.0, 0.1, 0.1],
            thumb_roll_prior: 0.02,
            little_cup_prior: 0.02,
        }
    }
}

/// What happens when the hand is lost or poorly tracked.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct LostHandConfig {
    /// Hands with a lower tracking confidence count as lost (default 0.1; LeapC reports 0–1).
    pub min_confidence: f64,
    /// After the last good frame, hold its targets this long (default 0.5 s).
    pub hold_s: f64,
    /// Then ease to the safe pose over this long (smoothstep; default 1.0 s).
    pub ease_s: f64,
    /// When a hand is found again after easing began, blend from the current output to the
    /// hand over this long (default 0.25 s).
    pub reacquire_s: f64,
    /// The safe pose (30 joint targets, qpos order); `None` = [`crate::pose::neutral_targets`]:
    /// arm at `neutral_arm_m`, wrist straight, fingers and thumb open.
    pub safe_targets: Option<[f64; N_JOINTS]>,
}

impl Default for LostHandConfig {
    fn default() -> Self {
        LostHandConfig { min_confidence: 0.1, hold_s: 0.5, ease_s: 1.0, reacquire_s: 0.25, safe_targets: None }
    }
}

/// Which hand to follow when there is no right hand.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum LeftHand {
    /// Follow right hands only (default; the Adroit is a right hand).
    #[default]
    Ignore,
    /// Follow a left hand, mirrored through the sensor's y-z plane, when no right hand is seen.
    Mirror,
}

/// Which timestamp of a frame drives the filter and the timeouts.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum TimeSource {
    /// `device_time_us` (default: present in every source, recordings included).
    #[default]
    Device,
    /// `host_time_us` (live capture, when the device clock is not trusted).
    Host,
}

/// Everything the [`crate::Retargeter`] can be told.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
#[serde(default, deny_unknown_fields)]
pub struct RetargetConfig {
    /// Geometry.
    pub mapping: MappingConfig,
    /// The One-Euro filter over the 30 targets.
    pub filter: OneEuroConfig,
    /// Lost-hand behaviour.
    pub lost: LostHandConfig,
    /// Left hands.
    pub left_hand: LeftHand,
    /// Frame timestamp used.
    pub time_source: TimeSource,
}

/// A configuration value out of its domain.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{field} = {value}: {reason}")]
pub struct ConfigError {
    /// Dotted field path, e.g. `filter.min_cutoff_hz`.
    pub field: &'static str,
    /// The value given.
    pub value: f64,
    /// What it must be.
    pub reason: &'static str,
}

impl RetargetConfig {
    /// Checks every number against its domain (call after reading a stored config; the
    /// retargeter never produces NaN even from a bad one, but it would behave oddly).
    pub fn validate(&self) -> Result<(), ConfigError> {
        let check =
            |field, value: f64, ok: bool, reason| if ok { Ok(()) } else { Err(ConfigError { field, value, reason }) };
        let pos = |field, v: f64| check(field, v, v.is_finite() && v > 0.0, "must be a positive number");
        let nonneg = |field, v: f64| check(field, v, v.is_finite() && v >= 0.0, "must be a number ≥ 0");
        let m = &self.mapping;
        pos("mapping.translation_gain", m.translation_gain)?;
        for v in m.neutral_arm_m {
            check("mapping.neutral_arm_m", v, v.is_finite(), "must be finite")?;
        }
        nonneg("mapping.thumb_roll_prior", m.thumb_roll_prior)?;
        nonneg("mapping.little_cup_prior", m.little_cup_prior)?;
        pos("filter.min_cutoff_hz", self.filter.min_cutoff_hz)?;
        nonneg("filter.beta", self.filter.beta)?;
        pos("filter.d_cutoff_hz", self.filter.d_cutoff_hz)?;
        let l = &self.lost;
        check("lost.min_confidence", l.min_confidence, (0.0..=1.0).contains(&l.min_confidence), "must be in [0, 1]")?;
        nonneg("lost.hold_s", l.hold_s)?;
        nonneg("lost.ease_s", l.ease_s)?;
        nonneg("lost.reacquire_s", l.reacquire_s)?;
        for v in l.safe_targets.iter().flatten() {
            check("lost.safe_targets", *v, v.is_finite(), "must be finite")?;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn validation_names_the_bad_field() {
        RetargetConfig::default().validate().unwrap();
        let mut c = RetargetConfig::default();
        c.filter.min_cutoff_hz = 0.0;
        assert_eq!(c.validate().unwrap_err().field, "filter.min_cutoff_hz");
        let mut c = RetargetConfig::default();
        c.lost.min_confidence = f64::NAN;
        assert!(c.validate().unwrap_err().to_string().contains("lost.min_confidence"));
        let mut c = RetargetConfig::default();
        c.mapping.translation_gain = -1.0;
        assert!(c.validate().is_err());
    }

    #[test]
    fn a_partial_config_takes_defaults_and_round_trips() {
        let cfg: RetargetConfig = serde_json::from_str(r#"{"filter": {"beta": 2.0}, "left_hand": "mirror"}"#).unwrap();
        assert_eq!(cfg.filter.beta, 2.0);
        assert_eq!(cfg.filter.min_cutoff_hz, OneEuroConfig::default().min_cutoff_hz);
        assert_eq!(cfg.left_hand, LeftHand::Mirror);
        assert_eq!(cfg.lost, LostHandConfig::default());
        let back: RetargetConfig = serde_json::from_str(&serde_json::to_string(&cfg).unwrap()).unwrap();
        assert_eq!(back, cfg);
        assert!(serde_json::from_str::<RetargetConfig>(r#"{"filtr": {}}"#).is_err(), "typos are refused");
    }
}
