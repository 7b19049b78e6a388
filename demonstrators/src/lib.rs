//! Simulated demonstrators of the Adroit relocate task, and the LeapMotion they may be seen
//! through: what stands in for the paper's human demonstrators when there is no person at the
//! desk.
//!
//! This crate owns who demonstrates (the DAPG expert's mean actions, a privileged scripted
//! controller, a simulated person with a skill parameter), how their intended pose becomes the
//! frames a LeapMotion would report (frame synthesis by MuJoCo forward kinematics, a sensor model
//! with jitter, dropouts and roll blindness), and [`demonstrate`], which records episodes of them
//! directly or closed-loop through the real retargeter — deterministically, on any number of
//! threads. It owns no environment (that is `sim`: stepping, the joint tracker, initial states,
//! policies), no retargeting (`retarget`) and no files (`recordings`, the `dexrec` binary).
//!
//! # Layout
//!
//! - [`scripted`]: [`ScriptedDemonstrator`], the privileged reach–grasp–lift–carry controller
//!   (its parameters, plan, palm IK and episodes in submodules).
//! - [`human`]: [`HumanDemonstrator`], a simulated person (seeded, with a skill parameter) who
//!   pursues what they see on the screen, on the scripted controller's plan.
//! - [`synth`]: [`Synthesizer`], Leap-like hand frames from joint configurations, the inverse of
//!   `retarget`'s mapping.
//! - [`leap_noise`]: [`LeapNoise`] and [`LeapSensor`], a LeapMotion-like sensor model over
//!   synthesized frames.
//! - [`demonstrator`]: [`demonstrate`], simulated demonstrations (expert policy, scripted or
//!   human), direct or closed-loop through synthesized frames, the retargeter and the joint
//!   tracker; [`ExpertPoser`], the pose an expert's action shows a sensor.
//! - [`demo_stats`]: [`DemoStats`], how a demonstration moves (palm path, time to goal, action
//!   smoothness).
//! - [`error`]: [`DemoError`], what recording refuses, and the parameter checks it wraps
//!   ([`HumanError`], [`NoiseError`], [`OptionsError`]).
//!
//! # Example
//!
//! ```no_run
//! use demonstrators::{DemoOptions, Demonstrator, LeapNoise, demonstrate};
//! use sim::{AdroitModel, InitSpace};
//! let model = AdroitModel::load()?;
//! let inits = InitSpace::Full.sample_n(10, 0);
//! // The scripted controller seen through a LeapMotion-like sensor and the retargeter.
//! let opts = DemoOptions { noise: Some(LeapNoise::LOW), ..DemoOptions::default() };
//! let demos = demonstrate(&model, &Demonstrator::Scripted, &inits, &opts, 2)?;
//! println!("{} of {} succeeded", demos.iter().filter(|d| d.success()).count(), demos.len());
//! # Ok::<(), demonstrators::DemoError>(())
//! ```
#![deny(missing_docs)]

pub mod demo_stats;
pub mod demonstrator;
pub mod error;
pub mod human;
pub mod leap_noise;
pub mod scripted;
pub mod synth;

pub use demo_stats::{DemoStats, DemoStatsSummary};
pub use demonstrator::{
    DemoOptions, Demonstration, Demonstrator, ExpertPose, ExpertPoser, demonstrate, demonstrate_from,
};
pub use error::{DemoError, HumanError, NoiseError, OptionsError};
pub use human::{HumanDemonstrator, HumanModel, HumanTraits};
pub use leap_noise::{LeapNoise, LeapSensor};
pub use scripted::{ScriptedDemonstrator, run_scripted_episode};
pub use synth::Synthesizer;
