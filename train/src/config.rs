//! [`TrainConfig`]: every hyperparameter of a run, with hand_dapg's `dapg.txt` values as defaults,
//! serialisable (unknown fields are refused) and checked by [`TrainConfig::validate`] before any
//! work starts. A run is of one [`Task`] (`task`, relocate when absent); a file without `horizon`
//! gets the task's (pen 100, the others 200).

use serde::{Deserialize, Serialize};
use sim::{InitSpace, Task};

use crate::TrainError;
use crate::baseline::ValueConfig;
use crate::bc::BcConfig;
use crate::config_diff::{ConfigDifference, differences};
use crate::error::UnknownAlgorithm;
use crate::npg::NpgConfig;
use crate::policy_net::MIN_LOG_STD;

/// Which member of hand_dapg's family to train (`job_script.py`'s `algorithm`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Algorithm {
    /// Behaviour cloning, then NPG with the demo-augmented gradient.
    Dapg,
    /// Behaviour cloning, then plain NPG (demos dropped after BC).
    Bcrl,
    /// Plain NPG from a fresh policy (no demos, no normalisation).
    Npg,
}

impl Algorithm {
    /// Lower-case name.
    pub fn name(self) -> &'static str {
        match self {
            Algorithm::Dapg => "dapg",
            Algorithm::Bcrl => "bcrl",
            Algorithm::Npg => "npg",
        }
    }

    /// Whether behaviour cloning runs first (and demonstrations are required).
    pub fn uses_bc(self) -> bool {
        !matches!(self, Algorithm::Npg)
    }
}

impl std::str::FromStr for Algorithm {
    type Err = UnknownAlgorithm;
    fn from_str(s: &str) -> Result<Self, UnknownAlgorithm> {
        match s {
            "dapg" => Ok(Algorithm::Dapg),
            "bcrl" => Ok(Algorithm::Bcrl),
            "npg" => Ok(Algorithm::Npg),
            other => Err(UnknownAlgorithm { given: other.to_string() }),
        }
    }
}

/// The policy network (mjrl `MLP(hidden_sizes=(32, 32), init_log_std=0, min_log_std=-3)`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PolicyConfig {
    /// Hidden tanh layer widths.
    pub hidden: Vec<usize>,
    /// Initial log standard deviation (before BC sets it from the demos).
    pub init_log_std: f64,
    /// log_std never goes below this.
    pub min_log_std: f64,
}

impl Default for PolicyConfig {
    fn default() -> Self {
        PolicyConfig { hidden: vec![32, 32], init_log_std: 0.0, min_log_std: MIN_LOG_STD }
    }
}

/// Evaluation with the mean action on a fixed set of initial states (mjrl's
/// `evaluation_rollouts`, hand_dapg: 25 every iteration).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct EvalConfig {
    /// Episodes per evaluation; 0 turns evaluation off.
    pub episodes: usize,
    /// Evaluate after every `every`-th iteration (and after BC).
    pub every: usize,
    /// Space of the evaluation states; the training space when absent.
    pub space: Option<InitSpace>,
    /// Seed of the evaluation states; the run's seed when absent.
    pub seed: Option<u64>,
}

impl Default for EvalConfig {
    fn default() -> Self {
        EvalConfig { episodes: 25, every: 1, space: None, seed: None }
    }
}

/// A training run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(from = "TrainConfigFile")]
pub struct TrainConfig {
    /// The hand_dapg task (relocate, door, hammer, pen): the env, the dimensions, the success rule.
    pub task: Task,
    /// DAPG, BC + NPG, or NPG alone.
    pub algorithm: Algorithm,
    /// Initial-state space of the on-policy samples (relocate's; the other tasks draw their v0
    /// resets and take only `original`).
    pub space: InitSpace,
    /// RL iterations after BC (0: BC only).
    pub iterations: usize,
    /// Trajectories per iteration (hand_dapg `rl_num_traj`).
    pub traj_per_iter: usize,
    /// Steps per trajectory (the task's horizon when a file leaves it out).
    pub horizon: usize,
    /// The run's seed (every random stream derives from it, see [`crate::rng_streams`]).
    pub seed: u64,
    /// Worker threads; results do not depend on it. 0 = all available cores.
    pub threads: usize,
    /// Policy network.
    pub policy: PolicyConfig,
    /// Behaviour cloning.
    pub bc: BcConfig,
    /// Natural gradient step.
    pub npg: NpgConfig,
    /// Value baseline.
    pub value: ValueConfig,
    /// Discount γ.
    pub gamma: f64,
    /// GAE λ.
    pub gae_lambda: f64,
    /// DAPG demo weight lam_0.
    pub lam_0: f64,
    /// DAPG demo weight decay lam_1 (per iteration).
    pub lam_1: f64,
    /// Checkpoint after every `checkpoint_every`-th iteration (0: only at the end).
    pub checkpoint_every: usize,
    /// Mean-action evaluation.
    pub eval: EvalConfig,
}

impl Default for TrainConfig {
    fn default() -> Self {
        TrainConfig {
            task: Task::Relocate,
            algorithm: Algorithm::Dapg,
            space: InitSpace::Original,
            iterations: 100,
            traj_per_iter: 200,
            horizon: sim::HORIZON,
            seed: 123,
            threads: 0,
            policy: PolicyConfig::default(),
            bc: BcConfig::default(),
            npg: NpgConfig::default(),
            value: ValueConfig::default(),
            gamma: 0.995,
            gae_lambda: 0.97,
            lam_0: 1e-2,
            lam_1: 0.95,
            checkpoint_every: 25,
            eval: EvalConfig::default(),
        }
    }
}

/// [`TrainConfig`] as read from a file: the same fields, with `horizon` optional so that an
/// absent one is the task's.
#[derive(Deserialize)]
#[serde(default, deny_unknown_fields)]
struct TrainConfigFile {
    task: Task,
    algorithm: Algorithm,
    space: InitSpace,
    iterations: usize,
    traj_per_iter: usize,
    horizon: Option<usize>,
    seed: u64,
    threads: usize,
    policy: PolicyConfig,
    bc: BcConfig,
    npg: NpgConfig,
    value: ValueConfig,
    gamma: f64,
    gae_lambda: f64,
    lam_0: f64,
    lam_1: f64,
    checkpoint_every: usize,
    eval: EvalConfig,
}

impl Default for TrainConfigFile {
    fn default() -> Self {
        let d = TrainConfig::default();
        TrainConfigFile {
            task: d.task,
            algorithm: d.algorithm,
            space: d.space,
            iterations: d.iterations,
            traj_per_iter: d.traj_per_iter,
            horizon: None,
            seed: d.seed,
            threads: d.threads,
            policy: d.policy,
            bc: d.bc,
            npg: d.npg,
            value: d.value,
            gamma: d.gamma,
            gae_lambda: d.gae_lambda,
            lam_0: d.lam_0,
            lam_1: d.lam_1,
            checkpoint_every: d.checkpoint_every,
            eval: d.eval,
        }
    }
}

impl From<TrainConfigFile> for TrainConfig {
    fn from(f: TrainConfigFile) -> Self {
        TrainConfig {
            task: f.task,
            algorithm: f.algorithm,
            space: f.space,
            iterations: f.iterations,
            traj_per_iter: f.traj_per_iter,
            horizon: f.horizon.unwrap_or(f.task.spec().horizon),
            seed: f.seed,
            threads: f.threads,
            policy: f.policy,
            bc: f.bc,
            npg: f.npg,
            value: f.value,
            gamma: f.gamma,
            gae_lambda: f.gae_lambda,
            lam_0: f.lam_0,
            lam_1: f.lam_1,
            checkpoint_every: f.checkpoint_every,
            eval: f.eval,
        }
    }
}

fn positive(field: &'static str, v: f64) -> Result<(), TrainError> {
    if v.is_finite() && v > 0.0 { Ok(()) } else { Err(TrainError::config(field, v, "must be a finite number > 0")) }
}

fn unit(field: &'static str, v: f64) -> Result<(), TrainError> {
    if (0.0..=1.0).contains(&v) { Ok(()) } else { Err(TrainError::config(field, v, "must lie in [0, 1]")) }
}

fn at_least_one(field: &'static str, v: usize) -> Result<(), TrainError> {
    if v >= 1 { Ok(()) } else { Err(TrainError::config(field, v, "must be at least 1")) }
}

impl TrainConfig {
    /// hand_dapg's defaults for `task`: [`TrainConfig::default`] with the task and its horizon.
    pub fn for_task(task: Task) -> Self {
        TrainConfig { task, horizon: task.spec().horizon, ..TrainConfig::default() }
    }

    /// The task's numbers (dimensions, horizon, success rule).
    pub fn spec(&self) -> &'static sim::TaskSpec {
        self.task.spec()
    }

    /// Checks every field; the error names the field, its value and the rule.
    pub fn validate(&self) -> Result<(), TrainError> {
        if self.task != Task::Relocate {
            const ONLY_RELOCATE: &str = "restrictive and full are relocate's initial-state spaces; door, hammer \
                                         and pen start from their v0 reset draws: leave it out or set it to \
                                         `original`";
            if self.space != InitSpace::Original {
                return Err(TrainError::config("space", self.space, ONLY_RELOCATE));
            }
            if let Some(space) = self.eval.space.filter(|s| *s != InitSpace::Original) {
                return Err(TrainError::config("eval.space", space, ONLY_RELOCATE));
            }
        }
        at_least_one("traj_per_iter", self.traj_per_iter)?;
        at_least_one("horizon", self.horizon)?;
        if self.policy.hidden.is_empty() || self.policy.hidden.contains(&0) {
            return Err(TrainError::config(
                "policy.hidden",
                format!("{:?}", self.policy.hidden),
                "needs ≥ 1 layer, none of width 0",
            ));
        }
        if !self.policy.init_log_std.is_finite() {
            return Err(TrainError::config("policy.init_log_std", self.policy.init_log_std, "must be finite"));
        }
        if !self.policy.min_log_std.is_finite() {
            return Err(TrainError::config("policy.min_log_std", self.policy.min_log_std, "must be finite"));
        }
        at_least_one("bc.batch_size", self.bc.batch_size)?;
        positive("bc.learning_rate", self.bc.learning_rate)?;
        positive("npg.step_size", self.npg.step_size)?;
        at_least_one("npg.cg_iters", self.npg.cg_iters)?;
        if !(self.npg.damping.is_finite() && self.npg.damping >= 0.0) {
            return Err(TrainError::config("npg.damping", self.npg.damping, "must be a finite number ≥ 0"));
        }
        if !(self.npg.cg_residual_tol.is_finite() && self.npg.cg_residual_tol >= 0.0) {
            return Err(TrainError::config(
                "npg.cg_residual_tol",
                self.npg.cg_residual_tol,
                "must be a finite number ≥ 0",
            ));
        }
        if self.value.hidden.is_empty() || self.value.hidden.contains(&0) {
            return Err(TrainError::config(
                "value.hidden",
                format!("{:?}", self.value.hidden),
                "needs ≥ 1 layer, none of width 0",
            ));
        }
        positive("value.learning_rate", self.value.learning_rate)?;
        if !(self.value.weight_decay.is_finite() && self.value.weight_decay >= 0.0) {
            return Err(TrainError::config(
                "value.weight_decay",
                self.value.weight_decay,
                "must be a finite number ≥ 0",
            ));
        }
        at_least_one("value.batch_size", self.value.batch_size)?;
        unit("gamma", self.gamma)?;
        unit("gae_lambda", self.gae_lambda)?;
        unit("lam_1", self.lam_1)?;
        if !(self.lam_0.is_finite() && self.lam_0 >= 0.0) {
            return Err(TrainError::config("lam_0", self.lam_0, "must be a finite number ≥ 0"));
        }
        if self.eval.episodes > 0 {
            at_least_one("eval.every", self.eval.every)?;
        }
        Ok(())
    }

    /// Worker threads to use (resolving 0 to the available cores).
    pub fn thread_count(&self) -> usize {
        sim::threads::from_flag(Some(self.threads))
    }

    /// The fields that determine results: a resumed run must agree on them. Thread count,
    /// iteration target, checkpoint period and evaluation may change between sessions.
    pub fn result_fingerprint(&self) -> serde_json::Value {
        let mut c = self.clone();
        c.threads = 0;
        c.iterations = 0;
        c.checkpoint_every = 0;
        c.eval = EvalConfig::default();
        serde_json::to_value(c).unwrap_or_default()
    }

    /// The result-determining fields ([`Self::result_fingerprint`]) in which `self` (the
    /// configuration given now) differs from `checkpoint`'s (the one a run was trained with), by
    /// their path (`bc.epochs`), sorted by it; empty when a resume may go ahead.
    pub fn resume_differences(&self, checkpoint: &TrainConfig) -> Vec<ConfigDifference> {
        differences(&checkpoint.result_fingerprint(), &self.result_fingerprint())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_are_hand_dapg_and_validate() {
        let c = TrainConfig::default();
        c.validate().unwrap();
        assert_eq!((c.bc.epochs, c.bc.batch_size, c.traj_per_iter), (5, 32, 200));
        assert_eq!((c.value.epochs, c.value.batch_size), (2, 64));
        assert_eq!((c.lam_0, c.lam_1, c.npg.step_size), (1e-2, 0.95, 0.05));
    }

    #[test]
    fn the_task_defaults_to_relocate_and_gives_an_absent_horizon() {
        let old: TrainConfig = serde_json::from_str(r#"{"iterations": 3}"#).unwrap();
        assert_eq!((old.task, old.horizon), (Task::Relocate, 200), "a file without a task is relocate's");
        assert_eq!(old, TrainConfig { iterations: 3, ..TrainConfig::default() });
        let pen: TrainConfig = serde_json::from_str(r#"{"task": "pen"}"#).unwrap();
        assert_eq!((pen.task, pen.horizon), (Task::Pen, 100));
        assert_eq!(pen, TrainConfig::for_task(Task::Pen));
        let short: TrainConfig = serde_json::from_str(r#"{"task": "door", "horizon": 40}"#).unwrap();
        assert_eq!((short.task, short.horizon), (Task::Door, 40));
        let back: TrainConfig = serde_json::from_value(serde_json::to_value(&short).unwrap()).unwrap();
        assert_eq!(back, short);
        let e = serde_json::from_str::<TrainConfig>(r#"{"task": "drawer"}"#).unwrap_err().to_string();
        assert!(e.contains("drawer") && e.contains("relocate"), "{e}");
        for t in Task::ALL {
            TrainConfig::for_task(t).validate().unwrap();
        }
        let e = TrainConfig { space: InitSpace::Full, ..TrainConfig::for_task(Task::Door) }.validate().unwrap_err();
        assert!(e.to_string().contains("`space` = full") && e.to_string().contains("relocate's"), "{e}");
        let mut c = TrainConfig::for_task(Task::Hammer);
        c.eval.space = Some(InitSpace::Restrictive);
        assert!(c.validate().unwrap_err().to_string().contains("`eval.space` = restrictive"));
        let mut was = TrainConfig::default();
        let now = TrainConfig::for_task(Task::Door);
        was.horizon = now.horizon;
        let shown: Vec<String> = now.resume_differences(&was).iter().map(ToString::to_string).collect();
        assert_eq!(shown, vec![r#"task: checkpoint "relocate", now "door""#]);
    }

    #[test]
    fn algorithms_parse_by_name_and_an_unknown_one_is_named() {
        for a in [Algorithm::Dapg, Algorithm::Bcrl, Algorithm::Npg] {
            assert_eq!(a.name().parse::<Algorithm>().unwrap(), a);
        }
        let e = "ppo".parse::<Algorithm>().unwrap_err();
        assert_eq!(e.given, "ppo");
        assert_eq!(e.to_string(), "unknown algorithm `ppo`: use dapg, bcrl or npg");
    }

    #[test]
    fn bad_values_are_named_and_unknown_fields_refused() {
        let c = TrainConfig { gamma: 1.5, ..TrainConfig::default() };
        let e = c.validate().unwrap_err().to_string();
        assert!(e.contains("`gamma` = 1.5") && e.contains("[0, 1]"), "{e}");
        let mut c = TrainConfig::default();
        c.bc.learning_rate = f64::NAN;
        assert!(c.validate().unwrap_err().to_string().contains("bc.learning_rate"));
        let partial: TrainConfig = serde_json::from_str(r#"{"iterations": 3, "bc": {"epochs": 50}}"#).unwrap();
        assert_eq!((partial.iterations, partial.bc.epochs, partial.bc.batch_size), (3, 50, 32));
        let e = serde_json::from_str::<TrainConfig>(r#"{"iteratons": 3}"#).unwrap_err().to_string();
        assert!(e.contains("iteratons"), "{e}");
    }

    #[test]
    fn resume_differences_name_each_result_field_with_both_values_and_ignore_the_free_ones() {
        let was = TrainConfig::default();
        let mut now = TrainConfig { iterations: 500, threads: 3, checkpoint_every: 1, ..TrainConfig::default() };
        now.eval.episodes = 0;
        assert_eq!(now.resume_differences(&was), vec![], "threads, iterations, checkpoint_every, eval may change");
        now.seed = 7;
        now.bc.epochs = 9;
        now.policy.hidden = vec![64, 64];
        now.space = InitSpace::Full;
        let shown: Vec<String> = now.resume_differences(&was).iter().map(ToString::to_string).collect();
        assert_eq!(
            shown,
            vec![
                "bc.epochs: checkpoint 5, now 9",
                "policy.hidden: checkpoint [32,32], now [64,64]",
                "seed: checkpoint 123, now 7",
                r#"space: checkpoint "original", now "full""#,
            ]
        );
    }
}
