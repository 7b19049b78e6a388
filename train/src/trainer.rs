//! [`Trainer`]: the training loop (mjrl's `train_agent` + `train_step`), its per-iteration
//! [`IterationRecord`], the [`Observer`] through which callers see progress and receive
//! checkpoints, and [`Checkpoint`] (the policy plus everything needed to resume).
//!
//! One iteration: sample T trajectories with the current policy → discounted returns and GAE
//! advantages from the current baseline → whiten → NPG/DAPG step → fit the baseline to the
//! returns → optional mean-action evaluation. A run resumed from a checkpoint continues exactly
//! as the uninterrupted run would have (every random stream is a function of seed and iteration,
//! and the baseline's optimiser state is saved).

use std::time::Instant;

use serde::{Deserialize, Serialize};
use sim::rollout::{ActionMode, EvalSummary, Trajectory};
use sim::{EpisodeResult, GaussianMlpPolicy, InitState, Rng, TaskEpisodeResult, TaskEvaluator, TaskModel, TaskState};

use crate::TrainError;
use crate::baseline::{BaselineState, ValueBaseline, features, relative_error};
use crate::bc::{BcReport, behaviour_clone, prepare_from_demos};
use crate::config::{Algorithm, TrainConfig};
use crate::demos::{Demo, check_task, to_batch_of, validate_demos};
use crate::gae::{PathEnd, discount_sum, gae, mean_std, whiten};
use crate::gaussian::Batch;
use crate::npg::{DemoTerm, npg_step};
use crate::outcomes::Outcomes;
use crate::policy_net::PolicyNet;
use crate::rng_streams::{BASELINE_FIT, BASELINE_INIT, BC_MINIBATCH, POLICY_INIT};
use crate::sampler::{SampleSpec, sample_task_batch};

/// The format tag of trainer-state files.
pub const STATE_FORMAT: &str = "dexrec-trainer-state-v1";

/// Success and return of a set of episodes.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EvalFigures {
    /// Episodes run.
    pub episodes: usize,
    /// Episodes with more than the task's `success_min_goal_steps` goal steps (25; pen 20).
    pub successes: usize,
    /// successes / episodes (mjrl reports this ×100 as a percentage).
    pub success_rate: f64,
    /// Mean episode return.
    pub mean_return: f64,
    /// Success per evaluation state, in order (empty in files written before it was kept).
    #[serde(default, skip_serializing_if = "Outcomes::is_empty")]
    pub outcomes: Outcomes,
}

impl EvalFigures {
    /// The figures of an evaluation's episode results (item i from evaluation state i).
    pub fn of(results: &[EpisodeResult]) -> Self {
        let s = EvalSummary::of(results);
        EvalFigures {
            episodes: s.episodes,
            successes: s.successes,
            success_rate: s.success_rate,
            mean_return: s.mean_return,
            outcomes: Outcomes::of(results),
        }
    }

    /// The figures of an evaluation of any task (item i from evaluation state i).
    pub fn of_tasks(results: &[TaskEpisodeResult]) -> Self {
        let s = EvalSummary::of_tasks(results);
        EvalFigures {
            episodes: s.episodes,
            successes: s.successes,
            success_rate: s.success_rate,
            mean_return: s.mean_return,
            outcomes: Outcomes::new(results.iter().map(|r| r.success).collect()),
        }
    }
}

/// Behaviour cloning's report plus the BC policy's evaluation.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct BcSummary {
    /// What BC did.
    pub report: BcReport,
    /// Mean-action evaluation of the BC policy (when evaluation is on).
    pub eval: Option<EvalFigures>,
}

/// One RL iteration's log line (`Default`: all zeros, for fixtures).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct IterationRecord {
    /// 0-based iteration.
    pub iteration: usize,
    /// Fraction of the sampled trajectories that succeeded (mjrl's `success_rate`, as a fraction).
    pub sampled_success_rate: f64,
    /// Mean return of the sampled trajectories (mjrl `stoc_pol_mean`).
    pub sampled_mean_return: f64,
    /// Standard deviation of the sampled returns.
    pub sampled_std_return: f64,
    /// Lowest sampled return.
    pub sampled_min_return: f64,
    /// Highest sampled return.
    pub sampled_max_return: f64,
    /// 0.9 · previous + 0.1 · mean return (mjrl `running_score`).
    pub running_score: f64,
    /// Mean-action success rate on the evaluation set, when evaluated this iteration.
    pub eval_success_rate: Option<f64>,
    /// Mean-action mean return on the evaluation set.
    pub eval_mean_return: Option<f64>,
    /// Mean-action success per evaluation state, when evaluated (absent in older logs).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub eval_outcomes: Option<Outcomes>,
    /// Mean KL(old ‖ new) after the step.
    pub kl: f64,
    /// Step length α.
    pub alpha: f64,
    /// Normalised step size δ.
    pub delta: f64,
    /// Surrogate improvement.
    pub surr_improvement: f64,
    /// CG iterations run.
    pub cg_iterations: usize,
    /// Demo advantage lam_0 · lam_1^k (DAPG only).
    pub demo_advantage: Option<f64>,
    /// Value-function relative error before the fit.
    pub vf_error_before: f64,
    /// … and after it.
    pub vf_error_after: f64,
    /// On-policy rows.
    pub samples: usize,
    /// Seconds sampling trajectories.
    pub time_sampling_s: f64,
    /// Seconds computing baseline predictions, returns and advantages.
    pub time_advantages_s: f64,
    /// Seconds in the NPG step (gradient, CG, update, KL).
    pub time_npg_s: f64,
    /// Seconds fitting the value function.
    pub time_vf_s: f64,
    /// Seconds evaluating.
    pub time_eval_s: f64,
}

/// Everything beyond the policy that a resumed run needs.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TrainerState {
    /// [`STATE_FORMAT`].
    pub format: String,
    /// RL iterations done.
    pub completed_iterations: usize,
    /// The run's configuration.
    pub config: TrainConfig,
    /// Value baseline with its optimiser.
    pub baseline: BaselineState,
    /// mjrl's running score.
    pub running_score: Option<f64>,
    /// Demonstration rows the run was started with.
    pub demo_rows: usize,
    /// A digest of the demonstration numbers (FNV-1a over their bits).
    pub demo_digest: String,
    /// Behaviour cloning's summary.
    pub bc: Option<BcSummary>,
    /// Every iteration so far.
    pub log: Vec<IterationRecord>,
}

/// A resumable snapshot: the policy (saved as `dapg-gaussian-mlp-v1`) and the trainer state.
#[derive(Debug, Clone, PartialEq)]
pub struct Checkpoint {
    /// The policy after `state.completed_iterations` iterations.
    pub policy: GaussianMlpPolicy,
    /// The rest.
    pub state: TrainerState,
}

/// Progress as training goes.
#[derive(Debug)]
#[non_exhaustive]
pub enum Progress<'a> {
    /// A behaviour-cloning epoch ended.
    BcEpoch {
        /// 0-based epoch.
        epoch: usize,
        /// Epochs in all.
        epochs: usize,
        /// Mean minibatch loss of the epoch.
        loss: f64,
    },
    /// Behaviour cloning (and its evaluation) finished.
    BcDone(&'a BcSummary),
    /// An RL iteration starts.
    IterationStart {
        /// 0-based iteration.
        iteration: usize,
        /// The run's iteration target.
        iterations: usize,
    },
    /// One sampled trajectory finished (called from a worker thread).
    TrajectoryDone {
        /// The iteration sampling it.
        iteration: usize,
    },
    /// An RL iteration finished.
    Iteration(&'a IterationRecord),
}

/// Receives progress and checkpoints. All methods have no-op defaults; `()` observes nothing.
pub trait Observer: Sync {
    /// A progress event (may be called from worker threads).
    fn progress(&self, _event: &Progress<'_>) {}
    /// A checkpoint is due: after every `checkpoint_every`-th iteration and at the end. An error
    /// stops training.
    fn checkpoint(&self, _checkpoint: &Checkpoint) -> Result<(), TrainError> {
        Ok(())
    }
    /// Polled between iterations: `true` ends the run early (after a checkpoint).
    fn should_stop(&self) -> bool {
        false
    }
}

impl Observer for () {}

/// What a finished (or stopped) run produced.
#[derive(Debug, Clone, PartialEq)]
pub struct TrainOutcome {
    /// The final checkpoint (its policy is the result).
    pub checkpoint: Checkpoint,
    /// Whether every configured iteration ran (false if the observer stopped the run).
    pub finished: bool,
}

/// FNV-1a over the bits of every demo number, as hex.
fn digest(b: &Batch) -> String {
    format!("{:016x}", sim::hash::fnv1a_f64(b.obs.iter().chain(&b.act)))
}

/// The training loop's state.
pub struct Trainer {
    config: TrainConfig,
    threads: usize,
    model: TaskModel,
    policy: PolicyNet,
    baseline: ValueBaseline,
    demos: Batch,
    completed: usize,
    running_score: Option<f64>,
    bc: Option<BcSummary>,
    log: Vec<IterationRecord>,
    eval_states: Vec<TaskState>,
}

impl Trainer {
    fn check_inputs<D: Demo>(config: &TrainConfig, demos: &[D]) -> Result<(), TrainError> {
        config.validate()?;
        validate_demos(demos)?;
        check_task(demos, config.task)?;
        if config.algorithm.uses_bc() && demos.is_empty() {
            return Err(TrainError::NoDemos { algorithm: config.algorithm.name() });
        }
        Ok(())
    }

    /// The fixed evaluation states: relocate's from its space, the other tasks' v0 reset draws.
    fn default_eval_states(config: &TrainConfig) -> Vec<TaskState> {
        let e = &config.eval;
        let seed = e.seed.unwrap_or(config.seed);
        match config.task {
            sim::Task::Relocate => e
                .space
                .unwrap_or(config.space)
                .sample_n(e.episodes, seed)
                .into_iter()
                .map(TaskState::Relocate)
                .collect(),
            task => sim::task::sample_v0_n(task, e.episodes, seed),
        }
    }

    /// [`Self::new_from`] with relocate's [`Trajectory`] demonstrations (or none).
    pub fn new(config: &TrainConfig, demos: &[Trajectory], observer: &dyn Observer) -> Result<Self, TrainError> {
        Self::new_from(config, demos, observer)
    }

    /// Checks the inputs (the demonstrations must be of the config's task), then builds the policy
    /// and (for DAPG and BC + NPG) behaviour-clones it.
    pub fn new_from<D: Demo>(config: &TrainConfig, demos: &[D], observer: &dyn Observer) -> Result<Self, TrainError> {
        Self::check_inputs(config, demos)?;
        let model = TaskModel::load(config.task)?;
        let spec = config.spec();
        let p = &config.policy;
        let mut policy = PolicyNet::new_mjrl_for(
            spec.obs_dim,
            spec.act_dim,
            &p.hidden,
            p.init_log_std,
            p.min_log_std,
            &mut Rng::substream(config.seed ^ POLICY_INIT, 0),
        );
        let baseline =
            ValueBaseline::new_for(spec.obs_dim, &config.value, &mut Rng::substream(config.seed ^ BASELINE_INIT, 0));
        let demo_batch = Self::demo_batch(config, demos);
        let mut t = Trainer {
            config: config.clone(),
            threads: config.thread_count(),
            model,
            policy: policy.clone(),
            baseline,
            demos: demo_batch,
            completed: 0,
            running_score: None,
            bc: None,
            log: Vec::new(),
            eval_states: Self::default_eval_states(config),
        };
        if config.algorithm.uses_bc() {
            prepare_from_demos(&mut policy, &t.demos);
            let epochs = config.bc.epochs;
            let report = behaviour_clone(
                &mut policy,
                &t.demos,
                &config.bc,
                &mut Rng::substream(config.seed ^ BC_MINIBATCH, 0),
                |epoch, loss| observer.progress(&Progress::BcEpoch { epoch, epochs, loss }),
            )?;
            t.policy = policy;
            let eval = if config.eval.episodes > 0 { Some(t.evaluate()?) } else { None };
            let summary = BcSummary { report, eval };
            observer.progress(&Progress::BcDone(&summary));
            t.bc = Some(summary);
        }
        Ok(t)
    }

    /// The demonstrations' rows, when the algorithm uses them (an empty batch of the task's widths
    /// otherwise).
    fn demo_batch<D: Demo>(config: &TrainConfig, demos: &[D]) -> Batch {
        let spec = config.spec();
        let used: &[D] = if config.algorithm.uses_bc() { demos } else { &[] };
        to_batch_of(used, spec.obs_dim, spec.act_dim)
    }

    /// Continues a run from a checkpoint. `config` may differ from the saved one only in thread
    /// count, iteration target, checkpoint period and evaluation; `demos` must be the same.
    pub fn resume(config: &TrainConfig, demos: &[Trajectory], checkpoint: Checkpoint) -> Result<Self, TrainError> {
        Self::resume_from(config, demos, checkpoint)
    }

    /// [`Self::resume`] with demonstrations of any task (those of the config's).
    pub fn resume_from<D: Demo>(config: &TrainConfig, demos: &[D], checkpoint: Checkpoint) -> Result<Self, TrainError> {
        Self::check_inputs(config, demos)?;
        let s = checkpoint.state;
        if s.format != STATE_FORMAT {
            return Err(TrainError::Checkpoint(format!("state format is `{}`; expected `{STATE_FORMAT}`", s.format)));
        }
        let differences = config.resume_differences(&s.config);
        if !differences.is_empty() {
            return Err(TrainError::Hyperparameters { differences });
        }
        let demo_batch = Self::demo_batch(config, demos);
        if s.demo_rows != demo_batch.len() || s.demo_digest != digest(&demo_batch) {
            return Err(TrainError::Checkpoint(format!(
                "the run started from {} demonstration rows (digest {}); these are {} rows (digest {})",
                s.demo_rows,
                s.demo_digest,
                demo_batch.len(),
                digest(&demo_batch)
            )));
        }
        let spec = config.spec();
        let widths: Vec<usize> = checkpoint.policy.layers.iter().map(|l| l.n_out).collect();
        let mut want = config.policy.hidden.clone();
        want.push(spec.act_dim);
        if widths != want {
            return Err(TrainError::Checkpoint(format!(
                "the policy has layer widths {widths:?}; the config needs {want:?}"
            )));
        }
        if checkpoint.policy.in_shift.len() != spec.obs_dim {
            return Err(TrainError::Checkpoint(format!(
                "the policy takes {} observations; a {} observation has {}",
                checkpoint.policy.in_shift.len(),
                config.task,
                spec.obs_dim
            )));
        }
        if s.log.len() != s.completed_iterations {
            return Err(TrainError::Checkpoint(format!(
                "the log holds {} iterations but the state says {} were completed",
                s.log.len(),
                s.completed_iterations
            )));
        }
        Ok(Trainer {
            config: config.clone(),
            threads: config.thread_count(),
            model: TaskModel::load(config.task)?,
            policy: PolicyNet::from_policy(&checkpoint.policy, config.policy.min_log_std)?,
            baseline: ValueBaseline::from_state_for(spec.obs_dim, &config.value, s.baseline)?,
            demos: demo_batch,
            completed: s.completed_iterations,
            running_score: s.running_score,
            bc: s.bc,
            log: s.log,
            eval_states: Self::default_eval_states(config),
        })
    }

    /// Evaluates on these relocate initial states instead of the configured sample (e.g. a fixed
    /// 1000-state set).
    pub fn with_eval_states(self, states: Vec<InitState>) -> Self {
        self.with_task_eval_states(states.into_iter().map(TaskState::Relocate).collect())
    }

    /// Evaluates on these initial states of the run's task instead of the configured sample.
    pub fn with_task_eval_states(mut self, states: Vec<TaskState>) -> Self {
        self.eval_states = states;
        self
    }

    /// The current policy in file form.
    pub fn policy(&self) -> GaussianMlpPolicy {
        let c = &self.config;
        self.policy.to_policy(&format!(
            "dexrec train: {} {} from {} demo rows, seed {}, {} RL iterations ({} traj/iter, {} space)",
            c.task,
            c.algorithm.name(),
            self.demos.len(),
            c.seed,
            self.completed,
            c.traj_per_iter,
            c.space
        ))
    }

    /// RL iterations done.
    pub fn completed_iterations(&self) -> usize {
        self.completed
    }

    /// The log so far.
    pub fn log(&self) -> &[IterationRecord] {
        &self.log
    }

    /// Behaviour cloning's summary.
    pub fn bc(&self) -> Option<&BcSummary> {
        self.bc.as_ref()
    }

    /// A snapshot to save.
    pub fn checkpoint(&self) -> Checkpoint {
        Checkpoint {
            policy: self.policy(),
            state: TrainerState {
                format: STATE_FORMAT.into(),
                completed_iterations: self.completed,
                config: self.config.clone(),
                baseline: self.baseline.state(),
                running_score: self.running_score,
                demo_rows: self.demos.len(),
                demo_digest: digest(&self.demos),
                bc: self.bc.clone(),
                log: self.log.clone(),
            },
        }
    }

    fn evaluate(&self) -> Result<EvalFigures, TrainError> {
        let ev = TaskEvaluator::new(self.model.clone(), self.threads).with_horizon(self.config.horizon);
        let res = ev.evaluate(&self.policy(), &self.eval_states, ActionMode::Mean, || {})?;
        Ok(EvalFigures::of_tasks(&res))
    }

    /// Runs one RL iteration.
    pub fn step(&mut self, observer: &dyn Observer) -> Result<&IterationRecord, TrainError> {
        let c = self.config.clone();
        let k = self.completed;
        observer.progress(&Progress::IterationStart { iteration: k, iterations: c.iterations });

        let t0 = Instant::now();
        let spec = SampleSpec {
            space: c.space,
            trajectories: c.traj_per_iter,
            horizon: c.horizon,
            seed: c.seed,
            first: (k * c.traj_per_iter) as u64,
        };
        let paths = sample_task_batch(&self.model, &self.policy(), &spec, self.threads, || {
            observer.progress(&Progress::TrajectoryDone { iteration: k });
        })?;
        let time_sampling_s = t0.elapsed().as_secs_f64();

        let t1 = Instant::now();
        let feats = features(&paths);
        let values = self.baseline.predict(&feats, self.threads);
        if let Some(v) = values.iter().find(|v| !v.is_finite()) {
            return Err(TrainError::Numerics { iteration: k, what: "a baseline prediction", value: *v });
        }
        let mut returns = Vec::with_capacity(values.len());
        let mut adv = Vec::with_capacity(values.len());
        let mut at = 0;
        for p in &paths {
            let n = p.rewards.len();
            returns.extend(discount_sum(&p.rewards, c.gamma));
            // A sampled path runs to the horizon, where mjrl's TimeLimit reports `done`, or ends
            // at the env's own `done` (pen dropped): terminal either way.
            adv.extend(gae(&p.rewards, &values[at..at + n], c.gamma, c.gae_lambda, PathEnd::Terminated));
            at += n;
        }
        let adv = whiten(&adv);
        let rl = to_batch_of(&paths, self.policy.obs_dim(), self.policy.act_dim());
        let time_advantages_s = t1.elapsed().as_secs_f64();

        let t2 = Instant::now();
        let demo_advantage =
            (c.algorithm == Algorithm::Dapg && c.lam_0 > 0.0).then(|| c.lam_0 * c.lam_1.powi(k as i32));
        let demo = demo_advantage.map(|advantage| DemoTerm { batch: &self.demos, advantage });
        let step = npg_step(&mut self.policy, &rl, &adv, demo, &c.npg, self.threads, k)?;
        let time_npg_s = t2.elapsed().as_secs_f64();

        let t3 = Instant::now();
        let vf_error_before = relative_error(&values, &returns);
        self.baseline.fit(&feats, &returns, &mut Rng::substream(c.seed ^ BASELINE_FIT, k as u64)).map_err(
            |e| match e {
                TrainError::Numerics { what, value, .. } => TrainError::Numerics { iteration: k, what, value },
                other => other,
            },
        )?;
        let vf_error_after = relative_error(&self.baseline.predict(&feats, self.threads), &returns);
        let time_vf_s = t3.elapsed().as_secs_f64();

        let t4 = Instant::now();
        let eval =
            if c.eval.episodes > 0 && (k + 1).is_multiple_of(c.eval.every) { Some(self.evaluate()?) } else { None };
        let time_eval_s = t4.elapsed().as_secs_f64();

        let path_returns: Vec<f64> = paths.iter().map(|p| p.rewards.iter().sum()).collect();
        let (mean_return, std_return) = mean_std(&path_returns);
        let successes = paths.iter().enumerate().filter(|(i, p)| p.summary(*i).success).count();
        let running_score = match self.running_score {
            None => mean_return,
            Some(r) => 0.9 * r + 0.1 * mean_return,
        };
        self.running_score = Some(running_score);
        self.log.push(IterationRecord {
            iteration: k,
            sampled_success_rate: successes as f64 / paths.len().max(1) as f64,
            sampled_mean_return: mean_return,
            sampled_std_return: std_return,
            sampled_min_return: path_returns.iter().copied().fold(f64::INFINITY, f64::min),
            sampled_max_return: path_returns.iter().copied().fold(f64::NEG_INFINITY, f64::max),
            running_score,
            eval_success_rate: eval.as_ref().map(|e| e.success_rate),
            eval_mean_return: eval.as_ref().map(|e| e.mean_return),
            eval_outcomes: eval.as_ref().map(|e| e.outcomes.clone()),
            kl: step.kl,
            alpha: step.alpha,
            delta: step.delta,
            surr_improvement: step.surr_improvement,
            cg_iterations: step.cg_iterations,
            demo_advantage,
            vf_error_before,
            vf_error_after,
            samples: rl.len(),
            time_sampling_s,
            time_advantages_s,
            time_npg_s,
            time_vf_s,
            time_eval_s,
        });
        self.completed += 1;
        let rec = &self.log[self.log.len() - 1];
        observer.progress(&Progress::Iteration(rec));
        Ok(rec)
    }

    /// Runs the remaining iterations, handing checkpoints to the observer; the final checkpoint
    /// is always handed over (also when the observer stops the run, and for BC only).
    pub fn run(&mut self, observer: &dyn Observer) -> Result<TrainOutcome, TrainError> {
        let every = self.config.checkpoint_every;
        let mut saved_at = None;
        let mut finished = true;
        while self.completed < self.config.iterations {
            if observer.should_stop() {
                finished = false;
                break;
            }
            self.step(observer)?;
            if every > 0 && self.completed.is_multiple_of(every) {
                observer.checkpoint(&self.checkpoint())?;
                saved_at = Some(self.completed);
            }
        }
        let checkpoint = self.checkpoint();
        if saved_at != Some(self.completed) {
            observer.checkpoint(&checkpoint)?;
        }
        Ok(TrainOutcome { checkpoint, finished })
    }
}

/// Checks the inputs, behaviour-clones, and runs every configured iteration.
pub fn train(config: &TrainConfig, demos: &[Trajectory], observer: &dyn Observer) -> Result<TrainOutcome, TrainError> {
    train_from(config, demos, observer)
}

/// [`train`] with demonstrations of any task (those of the config's).
pub fn train_from<D: Demo>(
    config: &TrainConfig,
    demos: &[D],
    observer: &dyn Observer,
) -> Result<TrainOutcome, TrainError> {
    Trainer::new_from(config, demos, observer)?.run(observer)
}

/// Continues a run from a checkpoint to `config.iterations`.
pub fn resume(
    config: &TrainConfig,
    demos: &[Trajectory],
    checkpoint: Checkpoint,
    observer: &dyn Observer,
) -> Result<TrainOutcome, TrainError> {
    resume_from(config, demos, checkpoint, observer)
}

/// [`resume`] with demonstrations of any task (those of the config's).
pub fn resume_from<D: Demo>(
    config: &TrainConfig,
    demos: &[D],
    checkpoint: Checkpoint,
    observer: &dyn Observer,
) -> Result<TrainOutcome, TrainError> {
    Trainer::resume_from(config, demos, checkpoint)?.run(observer)
}
