//! The four Adroit hand tasks of hand_dapg — relocate, door, hammer and pen — exactly as DAPG
//! was designed and measured on them (mj_envs `*-v0`), on MuJoCo 3.17 through `mujoco-rs`.
//!
//! This crate owns the simulation: loading each task's model, resetting to initial states,
//! stepping with a normalised action, observations, rewards, goals, success, the full
//! environment state, the v0 reset distributions and, for relocate, the three initial-state
//! spaces of the corrective-demonstrations paper; the `dapg-gaussian-mlp-v1` policy format and
//! the four bundled experts, parallel policy evaluation, and the joint tracker that turns joint
//! targets into relocate's actions. It owns no networking, no files beyond the JSON it is handed,
//! no hand tracking and no demonstrators: those live in `recordings`, `retarget`,
//! `demonstrators` (the scripted controller, the simulated person, the LeapMotion-like sensor
//! model) and the `dexrec` binary.
//!
//! There is one environment, [`TaskEnv`]; [`RelocateEnv`] is its relocate façade with
//! fixed-size arrays for the code written against relocate alone.
//!
//! # Layout
//!
//! - [`task`]: [`Task`], the four hand_dapg tasks as data ([`TaskSpec`]: model, dimensions,
//!   horizon, success rule, arm joints), [`TaskState`] (each task's `get_env_state` keys), the
//!   v0 reset distributions and mj_envs' quaternion/euler conventions.
//! - [`task_model`]: [`TaskModel`], a task's embedded model loaded once with the v0 actuator
//!   gains; its ids ([`TaskIds`]), actuated joints and actuator ranges.
//! - [`task_env`]: [`TaskEnv`], one simulation instance of any task (its own `MjModel` copy and
//!   `MjData`), and [`TaskEnvState`] (`get_env_state` / `set_env_state`).
//! - `task_reward` (private): each task's observation, reward with the v0 bonuses, goal and done.
//! - [`task_states`]: files of any task's initial states (`get_env_state` keys).
//! - [`model`]: [`AdroitModel`], relocate's [`TaskModel`] with relocate's fixed sizes and ids;
//!   [`limits_from_model`], its joint table as `retarget` takes it.
//! - [`env`]: [`RelocateEnv`], the relocate façade over [`TaskEnv`] ([`Action`],
//!   [`Observation`] arrays, allocation-free steps).
//! - [`state`]: [`InitState`] (ball and target) and [`EnvState`] (DAPG's `init_state_dict`).
//! - [`spaces`]: relocate's original / restrictive / full initial-state spaces and evaluation
//!   sets.
//! - [`hash`]: FNV-1a, the one stable hash (seeds from names, digests of demos).
//! - [`rng`]: [`Rng`], the portable seeded generator every sampler here uses.
//! - [`policy`]: [`GaussianMlpPolicy`], the `dapg-gaussian-mlp-v1` JSON format (any sizes,
//!   checked against a task's).
//! - [`expert`]: the four bundled DAPG experts ([`expert_policy_for`], [`expert_policy`] for
//!   relocate) and [`PolicySource`].
//! - [`rollout`]: episodes and deterministic multi-threaded evaluation, of relocate
//!   ([`Evaluator`]) and of any task ([`TaskEvaluator`]).
//! - [`scene`]: [`scene::Scene`], the static geometry a viewer draws (visible geoms and one mesh
//!   blob, from the compiled model).
//! - [`tracker`]: [`JointTracker`], joint targets to the actions that make the servos reach them
//!   (the daemon's teleoperation and the demonstrators both drive the arm through it).
//! - [`threads`]: the one resolution of `--threads` (a count, or every core).
//! - [`error`]: [`SimError`], what the crate refuses, and the parsers' errors it wraps
//!   ([`PolicyError`], [`InitStatesError`], [`UnknownSpace`]).
//!
//! The relocate joint names are `retarget::JOINT_NAMES` (qpos order = actuator order); every
//! task's are [`TaskModel::joint_names`]. The 3-vector helpers are `retarget::linalg`.
//!
//! # Example
//!
//! ```no_run
//! use sim::{Rng, Task, TaskEnv, TaskModel, task::sample_v0};
//! let model = TaskModel::load(Task::Door)?;
//! let mut env = TaskEnv::new(&model);
//! let init = sample_v0(Task::Door, &mut Rng::seed_from(0));
//! let obs = env.reset(&init)?;
//! let step = env.step(&vec![0.0; model.spec().act_dim])?;
//! println!("reward {} goal {} done {}", step.reward, step.goal_achieved, step.done);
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
pub mod task_env;
pub mod task_model;
mod task_reward;
pub mod task_states;
pub mod threads;
pub mod tracker;

pub use env::{Action, Observation, RelocateEnv, StepOutcome};
pub use error::{InitStatesError, PolicyError, SimError, UnknownSpace};
pub use expert::{PolicySource, expert_policy, expert_policy_for};
pub use model::{AdroitModel, ModelIds, limits_from_model};
pub use policy::GaussianMlpPolicy;
pub use rng::Rng;
pub use rollout::EvalSummary;
pub use rollout::{EpisodeResult, Evaluator, TaskEpisodeResult, TaskEvaluator};
pub use spaces::{InitSpace, load_init_states, save_init_states};
pub use state::{EnvState, InitState};
pub use task::{DoorState, HammerState, PenState, Task, TaskSpec, TaskState, UnknownTask};
pub use task_env::{TaskEnv, TaskEnvState, TaskStep};
pub use task_model::{TaskIds, TaskModel};
pub use task_states::{load_task_states, parse_task_states, save_task_states};
pub use tracker::JointTracker;

/// relocate's action dimension: 6 arm + 24 hand actuators (every task's: [`TaskSpec::act_dim`]).
pub const ACT_DIM: usize = 30;
/// relocate's observation dimension: hand qpos (30) + palm−obj, palm−target, obj−target.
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
