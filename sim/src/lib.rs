//! The Adroit hand relocate task exactly as DAPG was designed and measured on it (mj_envs
//! `relocate-v0`), on MuJoCo 3.17 through `mujoco-rs`.
//!
//! This crate owns the simulation: loading the model, resetting to initial states, stepping with a
//! 30-d normalised action, observations, reward, success, the full environment state, the three
//! initial-state spaces of the corrective-demonstrations paper, the `dapg-gaussian-mlp-v1` policy
//! format, and parallel policy evaluation. It owns no networking, no files beyond the JSON it is
//! handed, and no hand tracking: those live in `recordings`, `retarget` and the `dexrec` binary.
//!
//! # Layout
//!
//! - [`model`]: the embedded Adroit model, loaded once with DAPG's actuator gains; cached ids.
//! - [`env`]: [`RelocateEnv`], one simulation instance (its own `MjModel` copy and `MjData`).
//! - [`state`]: [`InitState`] (ball and target) and [`EnvState`] (DAPG's `init_state_dict`).
//! - [`spaces`]: the original / restrictive / full initial-state spaces and evaluation sets.
//! - [`hash`]: FNV-1a, the one stable hash (seeds from names, digests of demos).
//! - [`rng`]: [`Rng`], the portable seeded generator every sampler here uses.
//! - [`policy`]: [`GaussianMlpPolicy`], the `dapg-gaussian-mlp-v1` JSON format.
//! - [`expert`]: the bundled DAPG relocate expert ([`expert_policy`]) and [`PolicySource`].
//! - [`rollout`]: episodes and deterministic multi-threaded evaluation.
//! - [`scene`]: [`scene::Scene`], the static geometry a viewer draws (visible geoms and one mesh
//!   blob, from the compiled model).
//! - [`scripted`]: [`ScriptedDemonstrator`], the privileged reach–grasp–lift–carry controller.
//! - [`human`]: [`HumanDemonstrator`], a simulated person (seeded, with a skill parameter) who
//!   pursues what they see on the screen; the stand-in for the paper's human demonstrators.
//! - [`demonstrator`]: [`demonstrate`], simulated demonstrations (expert policy, scripted or
//!   human), direct or closed-loop through synthesized frames, the retargeter and the joint tracker.
//! - [`demo_stats`]: [`DemoStats`], how a demonstration moves (palm path, time to goal, action
//!   smoothness).
//! - [`leap_noise`]: [`LeapNoise`] and [`LeapSensor`], a LeapMotion-like sensor model (jitter,
//!   dropouts, thumb/little-finger roll blindness) over synthesized frames.
//! - [`synth`]: [`Synthesizer`], Leap-like hand frames from joint configurations (MuJoCo forward
//!   kinematics), the inverse of `retarget`'s mapping; [`limits_from_model`].
//! - [`threads`]: the one resolution of `--threads` (a count, or every core).
//! - [`tracker`]: [`JointTracker`], joint targets to the actions that make the servos reach them.
//! - [`error`]: [`SimError`], what the crate refuses.
//!
//! # Example
//!
//! ```no_run
//! use sim::{AdroitModel, RelocateEnv, InitSpace, Rng, Action};
//! let model = AdroitModel::load()?;
//! let mut env = RelocateEnv::new(&model);
//! let init = InitSpace::Original.sample(&mut Rng::seed_from(0));
//! let obs = env.reset(&init)?;
//! let step = env.step(&Action::zeros())?;
//! println!("reward {} goal {}", step.reward, step.goal_achieved);
//! # let _ = obs; Ok::<(), sim::SimError>(())
//! ```
#![deny(missing_docs)]

pub mod demo_stats;
pub mod demonstrator;
pub mod env;
pub mod error;
pub mod expert;
pub mod hash;
pub mod human;
pub mod leap_noise;
pub mod model;
pub mod policy;
pub mod rng;
pub mod rollout;
pub mod scene;
pub mod scripted;
pub mod spaces;
pub mod state;
pub mod synth;
pub mod threads;
pub mod tracker;

pub use demo_stats::{DemoStats, DemoStatsSummary};
pub use demonstrator::{DemoOptions, Demonstration, Demonstrator, demonstrate};
pub use env::{Action, Observation, RelocateEnv, StepOutcome};
pub use error::SimError;
pub use expert::{PolicySource, expert_policy};
pub use human::{HumanDemonstrator, HumanModel, HumanTraits};
pub use leap_noise::{LeapNoise, LeapSensor};
pub use model::AdroitModel;
pub use policy::GaussianMlpPolicy;
pub use rng::Rng;
pub use rollout::EvalSummary;
pub use rollout::{EpisodeResult, Evaluator};
pub use scripted::{ScriptedDemonstrator, run_scripted_episode};
pub use spaces::{InitSpace, load_init_states, save_init_states};
pub use state::{EnvState, InitState};
pub use synth::{Synthesizer, limits_from_model};
pub use tracker::JointTracker;

/// Action dimension: 6 arm + 24 hand actuators.
pub const ACT_DIM: usize = 30;
/// Observation dimension: hand qpos (30) + palm−obj, palm−target, obj−target.
pub const OBS_DIM: usize = 39;
/// Generalised coordinates: 30 hand/arm joints + 6 object joints.
pub const NQ: usize = 36;
/// MuJoCo steps per environment step (0.002 s × 5 = 0.01 s).
pub const FRAME_SKIP: usize = 5;
/// Seconds per environment step: the model's 0.002 s timestep × [`FRAME_SKIP`].
pub const STEP_S: f64 = 0.002 * FRAME_SKIP as f64;
/// Environment steps per episode.
pub const HORIZON: usize = 200;
/// An episode succeeds when the goal holds on more than this many of its steps.
pub const SUCCESS_MIN_GOAL_STEPS: usize = 25;

/// The 30 actuated joints in qpos order, as named in the model.
pub const JOINT_NAMES: [&str; ACT_DIM] = [
    "ARTx", "ARTy", "ARTz", "ARRx", "ARRy", "ARRz", "WRJ1", "WRJ0", "FFJ3", "FFJ2", "FFJ1", "FFJ0", "MFJ3", "MFJ2",
    "MFJ1", "MFJ0", "RFJ3", "RFJ2", "RFJ1", "RFJ0", "LFJ4", "LFJ3", "LFJ2", "LFJ1", "LFJ0", "THJ4", "THJ3", "THJ2",
    "THJ1", "THJ0",
];
