//! Training runs and where they run. A [`RunJob`] is everything one DAPG run needs (its name,
//! seed, output directory, `TrainConfig` and demonstrations); an [`Executor`] takes jobs as soon
//! as their demos exist and hands back each run's record and final policy when asked.
//! [`InProcess`] trains here with `train::train` (or `train::resume` from the run's latest
//! checkpoint); `super::pool::Pool` submits the same jobs to a daemon's workers. [`eval_points`]
//! reads the mean-action evaluations back out of a run's log.

use std::path::PathBuf;
use std::sync::Mutex;
use std::time::Instant;

use indicatif::ProgressBar;
use serde::Serialize;
use sim::rollout::Trajectory;
use sim::{GaussianMlpPolicy, InitSpace};
use train::trainer::{EvalFigures, TrainerState};
use train::{Algorithm, Checkpoint, EvalConfig, IterationRecord, Observer, Outcomes, Progress, RunDir, TrainConfig};

use crate::error::{Result, StudyError};
use crate::plan::{EVAL_SET_SEED, Plan};

/// One training run.
pub struct RunJob {
    /// Policy name (`10-O+20-C`, `pi0-10-O`).
    pub name: String,
    /// Training seed.
    pub seed: u64,
    /// Output directory (a `train::RunDir`).
    pub dir: PathBuf,
    /// The run's configuration.
    pub config: TrainConfig,
    /// Its demonstrations, in training order.
    pub demos: Vec<Trajectory>,
    /// The environment state each demo started from (a pool uploads the demos with them).
    pub reset_states: Vec<sim::EnvState>,
}

/// The `TrainConfig` of a study run (relocate: the study is over its initial-state spaces): DAPG with RL in the full space (the paper trains π0 and
/// every Table I policy "in the full operating space"), hand_dapg's hyperparameters, mean-action
/// evaluation on the plan's prefix of the 1000-state set after BC and every `eval_every`
/// iterations, a checkpoint at each evaluation.
pub fn train_config(plan: &Plan, iterations: usize, seed: u64) -> TrainConfig {
    let mut c = TrainConfig {
        task: sim::Task::Relocate,
        algorithm: Algorithm::Dapg,
        space: InitSpace::Full,
        iterations,
        traj_per_iter: plan.traj_per_iter,
        horizon: plan.horizon,
        seed,
        threads: plan.threads,
        checkpoint_every: plan.eval_every,
        eval: EvalConfig {
            episodes: plan.eval_states,
            every: plan.eval_every,
            space: Some(InitSpace::Full),
            seed: Some(EVAL_SET_SEED),
        },
        ..TrainConfig::default()
    };
    c.bc.epochs = plan.bc_epochs;
    c
}

/// Where runs are trained. Jobs are submitted as soon as their demos exist and waited for when
/// their results are needed, so an executor with many workers can train independent runs at
/// once; [`InProcess`] trains each one when it is waited for.
pub trait Executor {
    /// Queues a run; returns its ticket.
    fn submit(&self, job: RunJob) -> Result<usize>;
    /// Waits for a run (training it, for [`InProcess`]), reporting progress to `bar`.
    fn wait(&self, ticket: usize, bar: &StudyBar) -> Result<(RunRecord, GaussianMlpPolicy)>;
    /// Where runs go, for the manifest (`in-process`, or a daemon URL).
    fn describe(&self) -> String;
}

/// Trains in this process on the plan's threads, one run at a time.
pub struct InProcess {
    resume: bool,
    jobs: Mutex<Vec<Option<RunJob>>>,
}

impl InProcess {
    /// `resume`: continue a run from its latest checkpoint when it has one (a finished run is
    /// read back without training).
    pub fn new(resume: bool) -> Self {
        InProcess { resume, jobs: Mutex::new(Vec::new()) }
    }

    fn train(&self, job: &RunJob, observer: &dyn Observer) -> Result<Checkpoint> {
        let what = || format!("run {} (seed {}) in {}", job.name, job.seed, job.dir.display());
        let failed = |source| StudyError::Train { what: what(), source };
        let dir = RunDir::create(&job.dir).map_err(failed)?;
        let obs = dir.observer(observer);
        let latest = if self.resume { dir.latest_checkpoint().map_err(failed)? } else { None };
        let outcome = match latest {
            Some(ckpt) => {
                tracing::info!(run = %job.name, seed = job.seed, from = ckpt.state.completed_iterations, "resuming");
                train::resume(&job.config, &job.demos, ckpt, &obs)
            }
            None => train::train(&job.config, &job.demos, &obs),
        }
        .map_err(failed)?;
        Ok(outcome.checkpoint)
    }
}

impl Executor for InProcess {
    fn submit(&self, job: RunJob) -> Result<usize> {
        let mut jobs = self.jobs.lock().unwrap_or_else(|p| p.into_inner());
        jobs.push(Some(job));
        Ok(jobs.len() - 1)
    }

    fn wait(&self, ticket: usize, bar: &StudyBar) -> Result<(RunRecord, GaussianMlpPolicy)> {
        let job = self
            .jobs
            .lock()
            .unwrap_or_else(|p| p.into_inner())
            .get_mut(ticket)
            .and_then(Option::take)
            .ok_or_else(|| StudyError::Inconsistent(format!("no pending run with ticket {ticket}")))?;
        let started = Instant::now();
        let (iterations, demos) = (job.config.iterations, job.demos.len());
        tracing::info!(run = %job.name, seed = job.seed, iterations, demos, "training");
        let ckpt = self.train(&job, bar)?;
        let record = RunRecord {
            name: job.name.clone(),
            seed: job.seed,
            dir: job.dir.clone(),
            iterations: ckpt.state.completed_iterations,
            evals: eval_points(&ckpt.state),
            seconds: started.elapsed().as_secs_f64(),
            mean_iteration_s: mean_iteration_s(&ckpt.state.log),
        };
        record.log_done();
        Ok((record, ckpt.policy))
    }

    fn describe(&self) -> String {
        "in-process".into()
    }
}

/// One mean-action evaluation of a run.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct EvalPoint {
    /// RL iterations done (0 = right after behaviour cloning).
    pub iteration: usize,
    /// Episodes.
    pub episodes: usize,
    /// Successful episodes.
    pub successes: usize,
    /// Success in percent.
    pub success_pct: f64,
    /// Mean return.
    pub mean_return: f64,
    /// Success per evaluation state (empty when the log predates it). Kept out of
    /// `manifest.json`: the run's own log holds it.
    #[serde(skip)]
    pub outcomes: Outcomes,
}

/// The evaluations in a run's state: after BC, then each evaluated iteration.
pub fn eval_points(state: &TrainerState) -> Vec<EvalPoint> {
    evals_of(state.bc.as_ref().and_then(|b| b.eval.as_ref()), &state.log, state.config.eval.episodes)
}

/// The evaluations of a BC evaluation and an iteration log (`episodes` per evaluation).
pub fn evals_of(bc: Option<&EvalFigures>, log: &[IterationRecord], episodes: usize) -> Vec<EvalPoint> {
    let mut out = Vec::new();
    if let Some(e) = bc {
        out.push(EvalPoint {
            iteration: 0,
            episodes: e.episodes,
            successes: e.successes,
            success_pct: 100.0 * e.success_rate,
            mean_return: e.mean_return,
            outcomes: e.outcomes.clone(),
        });
    }
    for r in log {
        if let (Some(rate), Some(ret)) = (r.eval_success_rate, r.eval_mean_return) {
            out.push(EvalPoint {
                iteration: r.iteration + 1,
                episodes,
                successes: (rate * episodes as f64).round() as usize,
                success_pct: 100.0 * rate,
                mean_return: ret,
                outcomes: r.eval_outcomes.clone().unwrap_or_default(),
            });
        }
    }
    out
}

/// A finished run as the study keeps it.
#[derive(Debug, Clone, Serialize)]
pub struct RunRecord {
    /// Policy name.
    pub name: String,
    /// Training seed.
    pub seed: u64,
    /// Output directory.
    pub dir: PathBuf,
    /// RL iterations done.
    pub iterations: usize,
    /// Its evaluations.
    pub evals: Vec<EvalPoint>,
    /// Wall-clock seconds of this session (0 when it was already complete).
    pub seconds: f64,
    /// Mean seconds per RL iteration in its log (sampling + NPG + value fit + evaluation).
    pub mean_iteration_s: f64,
}

impl RunRecord {
    fn log_done(&self) {
        if let Some(last) = self.evals.last() {
            tracing::info!(
                run = %self.name,
                seed = self.seed,
                iteration = last.iteration,
                success_pct = last.success_pct,
                seconds = self.seconds,
                "trained"
            );
        }
    }
}

/// Mean seconds per logged iteration.
pub fn mean_iteration_s(log: &[IterationRecord]) -> f64 {
    let n = log.len().max(1) as f64;
    log.iter()
        .map(|r| r.time_sampling_s + r.time_advantages_s + r.time_npg_s + r.time_vf_s + r.time_eval_s)
        .sum::<f64>()
        / n
}

/// The study's progress: one bar over every RL iteration of every run.
pub struct StudyBar {
    /// The bar (hidden off a terminal).
    pub bar: ProgressBar,
    /// The run being trained, for the bar's message.
    pub run: std::sync::Mutex<String>,
}

impl StudyBar {
    /// A bar of `iterations` steps.
    pub fn new(iterations: usize) -> Self {
        StudyBar { bar: train::progress::bar(iterations as u64, "study"), run: std::sync::Mutex::new(String::new()) }
    }

    /// Counts `n` iterations done elsewhere (a pool's workers).
    pub fn advance(&self, n: usize) {
        self.bar.inc(n as u64);
    }

    /// Names the run now training.
    pub fn start(&self, name: &str, seed: u64) {
        let label = format!("{name} s{seed}");
        self.bar.set_message(label.clone());
        if let Ok(mut r) = self.run.lock() {
            *r = label;
        }
    }
}

impl Observer for StudyBar {
    fn progress(&self, event: &Progress<'_>) {
        match event {
            Progress::BcDone(s) => {
                if let Some(e) = &s.eval {
                    tracing::debug!(success = e.success_rate, "after BC");
                }
            }
            Progress::Iteration(rec) => {
                self.bar.inc(1);
                let run = self.run.lock().map(|r| r.clone()).unwrap_or_default();
                match rec.eval_success_rate {
                    Some(e) => tracing::info!(
                        run,
                        iteration = rec.iteration + 1,
                        eval_success_pct = 100.0 * e,
                        sampled_success_pct = 100.0 * rec.sampled_success_rate,
                        "evaluated"
                    ),
                    None => tracing::debug!(run, iteration = rec.iteration + 1, "iteration"),
                }
            }
            _ => {}
        }
    }
}
