//! The Adroit hand relocate task exactly as DAPG was designed and measured on it (mj_envs
//! `relocate-v0`), on MuJoCo 3.17 through `mujoco-rs`.
//!
//! This crate owns the simulation: loading the model, resetting to initial states, stepping with a
//! 30-d normalised action, observations, reward, success, the full environment state, the three
//! initial-state spaces of the corrective-demonstrations paper, the `dapg-gaussian-mlp-v1` policy
//! format, parallel policy evaluation, and the joint tracker that turns joint targets into this
//! environment's actions. It owns no networking, no files beyond the JSON it is handed, no hand
//! tracking and no demonstrators: those live in `recordings`, `retarget`, `demonstrators` (the
//! scripted controller, the simulated person, the LeapMotion-like sensor model) and the `dexrec`
//! binary.
//!
//! # Layout
//!
//! - [`model`]: the embedded Adroit model, loaded once with DAPG's actuator gains; cached ids;
//!   [`limits_from_model`], its joint table as `retarget` takes it.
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
//! - [`tracker`]: [`JointTracker`], joint targets to the actions that make the servos reach them
//!   (the daemon's teleoperation and the demonstrators both drive the arm through it).
//! - [`task`]: [`Task`], the four hand_dapg tasks as data ([`TaskSpec`]: model, dimensions,
//!   horizon, success rule, arm joints), [`TaskState`] (each task's `get_env_state` keys) and the
//!   v0 reset distributions.
//! - [`threads`]: the one resolution of `--threads` (a count, or every core).
//! - [`error`]: [`SimError`], what the crate refuses, and the parsers' errors it wraps
//!   ([`PolicyError`], [`InitStatesError`], [`UnknownSpace`]).
//!
//! The joint names are `retarget::JOINT_NAMES` (qpos order = actuator order), and the 3-vector
//! helpers `retarget::linalg`.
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

pub mod env;
pub mod error;
pub mod expert;
pub mod hash;
pub mod model;
pub mod policy;
pub mod rng;
pub mod rollout;
pub mod scene;
pub mod spaces;
pub mod state;
pub mod task;
pub mod threads;
pub mod tracker;

pub use env::{Action, Observation, RelocateEnv, StepOutcome};
pub use error::{InitStatesError, PolicyError, SimError, UnknownSpace};
pub use expert::{PolicySource, expert_policy};
pub use model::{AdroitModel, ModelIds, limits_from_model};
pub use policy::GaussianMlpPolicy;
pub use rng::Rng;
pub use rollout::EvalSummary;
pub use rollout::{EpisodeResult, Evaluator};
pub use spaces::{InitSpace, load_init_states, save_init_states};
pub use state::{EnvState, InitState};
pub use task::{DoorState, HammerState, PenState, Task, TaskSpec, TaskState, UnknownTask};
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
