//! The bounds a job's configuration must keep so that any worker can run it ([`check_config`]):
//! beyond `train::TrainConfig::validate` (which says what is meaningful), how much a job may ask
//! of a worker's memory and time. `docs/protocol.md` ("Job configuration") states each bound and
//! why; `dexrec train` on one's own machine is not bound by them. A ranking job's states and K
//! are bound here too ([`check_rank`]).

use train::TrainConfig;

use crate::error::JobError;
use crate::model::RankConfig;

/// Most RL iterations (hand_dapg's relocate default is 100): each adds a point to the job's
/// curve and a line to its log, which the job object and every `job` message carry.
pub const MAX_ITERATIONS: usize = 10_000;
/// Most trajectories per iteration (hand_dapg: 200).
pub const MAX_TRAJ_PER_ITER: usize = 5_000;
/// Longest trajectory, steps (the task's is 200, the daemon records at most 1000 by default).
pub const MAX_HORIZON: usize = 1_000;
/// Most samples per iteration (`traj_per_iter × horizon`; hand_dapg: 40 000): an iteration holds
/// all of them, with both networks' activations over them, at once.
pub const MAX_SAMPLES_PER_ITER: usize = 200_000;
/// Most hidden layers of the policy and of the value network (hand_dapg: 2).
pub const MAX_LAYERS: usize = 3;
/// Widest hidden layer (hand_dapg: 32 for the policy, 128 for the value network). With
/// [`MAX_LAYERS`] and [`MAX_SAMPLES_PER_ITER`], one pass over an iteration's samples keeps at
/// most 200 000 × 768 values × 8 B ≈ 1.2 GB of activations per network.
pub const MAX_WIDTH: usize = 256;
/// Most training threads (the field is replaced by each worker's own `--threads`).
pub const MAX_THREADS: usize = 1_024;
/// Most passes of behaviour cloning or of a value fit (hand_dapg: 5 and 2).
pub const MAX_EPOCHS: usize = 1_000;
/// Largest minibatch of behaviour cloning or of a value fit (hand_dapg: 32 and 64).
pub const MAX_BATCH_SIZE: usize = 100_000;
/// Most conjugate-gradient iterations (hand_dapg: 10).
pub const MAX_CG_ITERS: usize = 1_000;
/// Most evaluation episodes (hand_dapg: 25), each a full horizon with the mean action.
pub const MAX_EVAL_EPISODES: usize = 1_000;
/// Largest Adam learning rate, NPG step size, damping, CG tolerance and weight decay: an Adam
/// step moves each weight by about the learning rate, and weights of a tanh network live within a
/// few units, so a rate above 1 only diverges (hand_dapg: 1e-3, 0.05, 1e-4, 1e-10, 1e-3).
pub const MAX_RATE: f64 = 1.0;
/// Largest DAPG demo weight lam_0 (hand_dapg: 0.01).
pub const MAX_LAM_0: f64 = 100.0;
/// Range of the policy's log standard deviations (hand_dapg: 0 and −3): actions are in
/// [−1, 1], so a std from 4.5e-5 to 7.4 covers every useful one.
pub const LOG_STD_RANGE: (f64, f64) = (-10.0, 2.0);

/// Most evaluation states of a ranking job (the paper's evaluation set is 1000): each is one
/// mean-action episode of 200 steps, about 0.15 s of one core (release build; `dexrec failures
/// --threads 1`, the expert on 100 full-space states: 14.5 s of CPU), so 10 000 keep a
/// one-thread worker about 25 minutes — the sampling of 50 of hand_dapg's iterations.
pub const MAX_RANK_STATES: usize = 10_000;

fn over(field: &str, value: impl std::fmt::Display, bound: impl std::fmt::Display, why: &str) -> JobError {
    JobError::Invalid(format!("config.{field} = {value}: at most {bound} ({why}); change that field in `config`"))
}

fn at_most(field: &str, value: usize, max: usize, why: &str) -> Result<(), JobError> {
    if value <= max { Ok(()) } else { Err(over(field, value, max, why)) }
}

/// A number as the error shows it: 1e308 rather than its 309 digits.
fn readable(v: f64) -> String {
    if v != 0.0 && !(1e-6..1e9).contains(&v.abs()) { format!("{v:e}") } else { format!("{v}") }
}

fn rate(field: &str, value: f64, max: f64) -> Result<(), JobError> {
    if value <= max { Ok(()) } else { Err(over(field, readable(value), max, "a larger one only diverges")) }
}

fn layers(field: &str, hidden: &[usize]) -> Result<(), JobError> {
    if hidden.len() > MAX_LAYERS {
        return Err(over(field, format!("{hidden:?}"), format!("{MAX_LAYERS} layers"), "a worker's memory"));
    }
    for (i, &w) in hidden.iter().enumerate() {
        at_most(&format!("{field}[{i}]"), w, MAX_WIDTH, "a worker's memory")?;
    }
    Ok(())
}

/// Checks a configuration that passed `TrainConfig::validate` against the bounds of this module;
/// the error (422) names the field, its value, the bound and why.
pub fn check_config(c: &TrainConfig) -> Result<(), JobError> {
    at_most("iterations", c.iterations, MAX_ITERATIONS, "each is a point of the job's curve")?;
    at_most("traj_per_iter", c.traj_per_iter, MAX_TRAJ_PER_ITER, "a worker's memory")?;
    at_most("horizon", c.horizon, MAX_HORIZON, "the task's episodes are 200 steps")?;
    let samples = c.traj_per_iter.saturating_mul(c.horizon);
    if samples > MAX_SAMPLES_PER_ITER {
        return Err(over(
            "traj_per_iter × horizon",
            format!("{} × {} = {samples}", c.traj_per_iter, c.horizon),
            MAX_SAMPLES_PER_ITER,
            "an iteration holds every sample at once",
        ));
    }
    at_most("threads", c.threads, MAX_THREADS, "each worker uses its own --threads")?;
    layers("policy.hidden", &c.policy.hidden)?;
    layers("value.hidden", &c.value.hidden)?;
    let (lo, hi) = LOG_STD_RANGE;
    for (field, v) in [("policy.init_log_std", c.policy.init_log_std), ("policy.min_log_std", c.policy.min_log_std)] {
        if !(lo..=hi).contains(&v) {
            let v = readable(v);
            return Err(JobError::Invalid(format!(
                "config.{field} = {v}: give a log standard deviation within [{lo}, {hi}]; change that field in `config`"
            )));
        }
    }
    at_most("bc.epochs", c.bc.epochs, MAX_EPOCHS, "a worker's time")?;
    at_most("bc.batch_size", c.bc.batch_size, MAX_BATCH_SIZE, "a worker's memory")?;
    at_most("value.epochs", c.value.epochs, MAX_EPOCHS, "a worker's time")?;
    at_most("value.batch_size", c.value.batch_size, MAX_BATCH_SIZE, "a worker's memory")?;
    at_most("npg.cg_iters", c.npg.cg_iters, MAX_CG_ITERS, "a worker's time")?;
    at_most("eval.episodes", c.eval.episodes, MAX_EVAL_EPISODES, "a worker's time")?;
    rate("bc.learning_rate", c.bc.learning_rate, MAX_RATE)?;
    rate("value.learning_rate", c.value.learning_rate, MAX_RATE)?;
    rate("value.weight_decay", c.value.weight_decay, MAX_RATE)?;
    rate("npg.step_size", c.npg.step_size, MAX_RATE)?;
    rate("npg.damping", c.npg.damping, MAX_RATE)?;
    rate("npg.cg_residual_tol", c.npg.cg_residual_tol, MAX_RATE)?;
    if c.lam_0 > MAX_LAM_0 {
        return Err(over("lam_0", readable(c.lam_0), MAX_LAM_0, "the demo term would drown the policy gradient"));
    }
    Ok(())
}

/// Checks a ranking job's configuration: 1 to [`MAX_RANK_STATES`] states, K at most their
/// count; the error (422) names the field (`rank.eval.count`, `rank.worst`).
pub fn check_rank(r: &RankConfig) -> Result<(), JobError> {
    let count = r.eval.count;
    if count == 0 || count > MAX_RANK_STATES {
        return Err(JobError::Invalid(format!(
            "rank.eval.count = {count}: give 1 to {MAX_RANK_STATES} evaluation states (each is one 200-step \
             episode); change that field in `rank`"
        )));
    }
    if r.worst > count {
        return Err(JobError::Invalid(format!(
            "rank.worst = {}: at most rank.eval.count ({count}): the ranking lists at most every state once; \
             change that field in `rank`",
            r.worst
        )));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn field_of(e: JobError) -> String {
        assert_eq!(e.status(), 422, "{e}");
        let text = e.to_string();
        text.strip_prefix("config.").and_then(|t| t.split(" = ").next()).unwrap_or(&text).to_string()
    }

    fn refused(change: impl FnOnce(&mut TrainConfig)) -> String {
        let mut c = TrainConfig::default();
        change(&mut c);
        c.validate().expect("the probe is meaningful; only its size is refused");
        field_of(check_config(&c).unwrap_err())
    }

    #[test]
    fn hand_dapgs_configuration_and_the_bounds_themselves_are_accepted() {
        check_config(&TrainConfig::default()).unwrap();
        let mut c = TrainConfig {
            iterations: MAX_ITERATIONS,
            traj_per_iter: MAX_SAMPLES_PER_ITER / MAX_HORIZON,
            horizon: MAX_HORIZON,
            threads: MAX_THREADS,
            ..TrainConfig::default()
        };
        c.policy.hidden = vec![MAX_WIDTH; MAX_LAYERS];
        c.value.hidden = vec![MAX_WIDTH; MAX_LAYERS];
        c.bc.learning_rate = MAX_RATE;
        c.policy.init_log_std = LOG_STD_RANGE.1;
        c.policy.min_log_std = LOG_STD_RANGE.0;
        check_config(&c).unwrap();
    }

    #[test]
    fn what_no_worker_can_run_is_refused_naming_the_field() {
        assert_eq!(refused(|c| c.iterations = 1_000_000_000_000), "iterations");
        assert_eq!(refused(|c| c.horizon = 1_000_000_000_000_000), "horizon");
        assert_eq!(refused(|c| c.traj_per_iter = 10_000), "traj_per_iter");
        assert_eq!(refused(|c| (c.traj_per_iter, c.horizon) = (1_000, 1_000)), "traj_per_iter × horizon");
        assert_eq!(refused(|c| c.policy.hidden = vec![100_000, 100_000]), "policy.hidden[0]");
        assert_eq!(refused(|c| c.value.hidden = vec![64, 64, 64, 64]), "value.hidden");
        assert_eq!(refused(|c| c.value.hidden = vec![64, 257]), "value.hidden[1]");
        assert_eq!(refused(|c| c.threads = 10_000), "threads");
        assert_eq!(refused(|c| c.bc.learning_rate = 1e308), "bc.learning_rate");
        let mut c = TrainConfig::default();
        c.bc.learning_rate = 1e308;
        assert!(check_config(&c).unwrap_err().to_string().starts_with("config.bc.learning_rate = 1e308: at most 1"));
        assert_eq!(refused(|c| c.value.learning_rate = 2.0), "value.learning_rate");
        assert_eq!(refused(|c| c.npg.step_size = 1e300), "npg.step_size");
        assert_eq!(refused(|c| c.npg.cg_iters = 1_000_000), "npg.cg_iters");
        assert_eq!(refused(|c| c.bc.epochs = 1_000_000), "bc.epochs");
        assert_eq!(refused(|c| c.eval.episodes = 1_000_000), "eval.episodes");
        assert_eq!(refused(|c| c.lam_0 = 1e10), "lam_0");
        assert_eq!(refused(|c| c.policy.init_log_std = 50.0), "policy.init_log_std");
        let c = TrainConfig { iterations: 1_000_000_000_000, ..TrainConfig::default() };
        c.validate().unwrap();
        let e = check_config(&c).unwrap_err().to_string();
        assert_eq!(
            e,
            "config.iterations = 1000000000000: at most 10000 (each is a point of the job's curve); change that field in `config`"
        );
    }
}
