//! Behaviour cloning and DAPG for the four Adroit tasks of hand_dapg (relocate, door, hammer,
//! pen: [`sim::Task`], carried by [`TrainConfig`]), as hand_dapg + mjrl define them:
//! a tanh Gaussian MLP policy, BC on demonstrations, natural policy gradient with the exact
//! Fisher-vector product, conjugate gradient and a normalised step, the demo-augmented gradient,
//! an MLP value baseline with GAE, a deterministic multi-threaded sampler, checkpoints that resume
//! exactly, logs and plots, and failure ranking for corrective demonstrations.
//!
//! This crate owns the numerics and the training loop. It does not own the environment or the
//! policy file format (`sim`), demo file formats (`recordings` and the `dexrec` binary parse
//! pickles and MCAP into [`sim::rollout::Trajectory`]), the command line, or jobs and workers.
//! Gradients are written by hand for these small networks and checked against finite
//! differences in the tests.
//!
//! # Layout
//!
//! - [`config`]: [`TrainConfig`] (hand_dapg's `dapg.txt` defaults) and [`Algorithm`];
//!   [`config_diff`]: [`ConfigDifference`], the hyperparameters a refused resume names.
//! - [`trainer`]: [`Trainer`], [`train`] / [`train_from`] (demos of any task), [`resume`] /
//!   [`resume_from`], [`IterationRecord`], [`Checkpoint`], [`Observer`].
//! - [`run_dir`]: [`RunDir`], a run's output directory (checkpoints, logs, plot) and its observer.
//! - [`report`]: JSONL / CSV logs and the SVG success plot; [`svg`]: the line-chart writer it
//!   and the study's curves use.
//! - [`progress`]: progress bars for long work (training, evaluation) that draw only on a terminal.
//! - [`failures`]: [`rank_failures`] / [`rank_task_failures`], failed episodes by return;
//!   [`correction_queue`], the states to correct (failures, then the lowest-return successes);
//!   [`evaluate_stoppable`] / [`evaluate_task_stoppable`]; [`Episode`], what ranking reads.
//! - [`outcomes`]: [`Outcomes`], success per evaluation state (for paired tests over states).
//! - [`demos`]: [`demos::Demo`] (relocate's `Trajectory` or any task's `TaskTrajectory`),
//!   checking demonstrations and their task, building and flattening them; expert rollouts.
//! - [`policy_net`]: [`PolicyNet`], the trainable policy, to and from `sim::GaussianMlpPolicy`.
//! - [`mlp`]: [`mlp::Mlp`], dense networks with reverse- and forward-mode derivatives.
//! - [`gaussian`]: log-likelihoods, KL, and Fisher-vector products on a batch.
//! - [`bc`], [`npg`], [`cg`], [`baseline`], [`gae`], [`adam`]: the algorithm's parts.
//! - [`sampler`]: on-policy trajectories of any task (v0 reset draws, pen's early stop);
//!   [`parallel`]: deterministic chunked parallelism;
//!   [`rng_streams`]: where each random number comes from.
//! - [`error`]: [`TrainError`], what the crate refuses, and [`UnknownAlgorithm`].
//!
//! # Example
//!
//! ```no_run
//! use sim::{AdroitModel, GaussianMlpPolicy, InitSpace};
//! use train::{RunDir, TrainConfig, demos::collect_mean_action_demos};
//! let model = AdroitModel::load()?;
//! let expert = GaussianMlpPolicy::load("expert.json".as_ref())?;
//! let demos = collect_mean_action_demos(&model, &expert, &InitSpace::Original.sample_n(25, 0), 200, 2)?;
//! let config = TrainConfig { iterations: 10, traj_per_iter: 50, ..TrainConfig::default() };
//! let dir = RunDir::create("runs/demo")?;
//! let outcome = train::train(&config, &demos, &dir.observer(&()))?;
//! println!("{:?}", outcome.checkpoint.state.log.last());
//! # Ok::<(), train::TrainError>(())
//! ```
#![deny(missing_docs)]

pub mod adam;
pub mod baseline;
pub mod bc;
pub mod cg;
pub mod config;
pub mod config_diff;
pub mod demos;
pub mod error;
pub mod failures;
pub mod gae;
pub mod gaussian;
pub mod mlp;
pub mod npg;
pub mod outcomes;
pub mod parallel;
pub mod policy_net;
pub mod progress;
pub mod report;
pub mod rng_streams;
pub mod run_dir;
pub mod sampler;
pub mod svg;
pub mod trainer;

pub use config::{Algorithm, EvalConfig, PolicyConfig, TrainConfig};
pub use config_diff::ConfigDifference;
pub use error::{TrainError, UnknownAlgorithm};
pub use failures::{
    CorrectionQueue, Episode, FailureReport, correction_queue, evaluate_stoppable, evaluate_task_stoppable,
    rank_failures, rank_task_failures,
};
pub use outcomes::Outcomes;
pub use policy_net::PolicyNet;
pub use run_dir::RunDir;
pub use trainer::{
    Checkpoint, IterationRecord, Observer, Progress, TrainOutcome, Trainer, resume, resume_from, train, train_from,
};
