//! [`DemoError`]: what recording a demonstration can refuse, and the parameter checks it wraps —
//! [`HumanError`] (a simulated person's population), [`NoiseError`] (a sensor model's levels) and
//! [`OptionsError`] (the options of a run) — each naming the field and the value.

use sim::SimError;

/// Errors of the `demonstrators` crate.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum DemoError {
    /// The simulation refused (an initial state, a configuration's length, the model's names).
    #[error(transparent)]
    Sim(#[from] SimError),
    /// The simulated person's population is out of range.
    #[error("<human demonstrator>: {0}")]
    Human(#[from] HumanError),
    /// A sensor model's parameters are out of range.
    #[error("<leap noise>: {0}")]
    Noise(#[from] NoiseError),
    /// The options of a run are unusable.
    #[error("<demonstration options>: {0}")]
    Options(#[from] OptionsError),
}

/// A [`crate::HumanModel`] that describes no population.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum HumanError {
    /// `skill` outside [0, 1] (or not a number).
    #[error("skill = {skill} must be a number in [0, 1]")]
    Skill {
        /// The value given.
        skill: f64,
    },
}

/// A [`crate::LeapNoise`] level that is unknown or whose numbers make no sensor.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum NoiseError {
    /// A name that is not one of the levels.
    #[error("unknown noise level `{name}`: use low, medium or high")]
    UnknownLevel {
        /// The name given.
        name: String,
    },
    /// A spread, rate or duration below 0 (or not a number).
    #[error("{field} = {value} must be a number ≥ 0")]
    Negative {
        /// The field, e.g. `palm_sigma_mm` or `dropout_s.1`.
        field: &'static str,
        /// Its value.
        value: f64,
    },
    /// A correlation time that is not positive.
    #[error("correlation_s = {value} must be a positive number")]
    Correlation {
        /// Its value.
        value: f64,
    },
    /// The longest dropout shorter than the shortest.
    #[error("dropout_s = {dropout_s:?}: the longest is shorter than the shortest")]
    DropoutOrder {
        /// (shortest, longest), s.
        dropout_s: (f64, f64),
    },
}

/// [`crate::DemoOptions`] a run cannot use.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum OptionsError {
    /// `horizon` is 0.
    #[error("horizon is 0; an episode needs at least one step")]
    ZeroHorizon,
    /// The retargeter's configuration is out of range.
    #[error("retarget: {0}")]
    Retarget(#[from] retarget::ConfigError),
    /// The sensor model's parameters are out of range.
    #[error("noise: {0}")]
    Noise(#[from] NoiseError),
}
