//! The study's plan: the scales, every number a run uses, the policies of the paper's Table I and
//! the H1 comparison, the initial-state sets, and the paper's own figures. Everything here is fixed
//! (and checked) before any work starts; the same plan gives the same numbers on every rerun.
//!
//! Initial states (all drawn with `sim::InitSpace::sample_n`, so a prefix of a longer draw is the
//! shorter draw):
//!
//! | set | states |
//! | --- | --- |
//! | originals O | `Restrictive.sample_n(30, demo_seed)`; 10-O and 20-O are its first 10 and 20 |
//! | random extras R | `Full.sample_n(20, demo_seed + 1)`; 10-R is its first 10 |
//! | evaluation | the first `eval_states` of `Full.sample_n(1000, 0)` (`dexrec spaces sample --space full --n 1000`) |
//! | corrective C | the K worst failures of π0 on the evaluation states (K = 20 after 10-O, 10 after 20-O) |

use std::path::PathBuf;

use serde::Serialize;
use sim::{InitSpace, InitState, PolicySource};

/// The paper's evaluation set: 1000 full-space states from seed 0.
pub const EVAL_SET_SIZE: usize = 1000;
/// Longest simulated recording, in steps (20 s).
pub const MAX_DEMO_STEPS: usize = 2000;
/// Seed of the evaluation set.
pub const EVAL_SET_SEED: u64 = 0;
/// Demonstrations per policy (Table I: every policy has 30).
pub const DEMOS_PER_POLICY: usize = 30;
/// The paper's Table III columns.
pub const PAPER_CHECKPOINTS: [usize; 4] = [200, 400, 600, 800];
/// The paper's Table III: success % in the full space at 200/400/600/800 iterations.
pub const PAPER_TABLE_III: [(&str, [f64; 4]); 5] = [
    ("30-O", [1.1, 21.2, 72.6, 88.0]),
    ("10-O+20-R", [7.0, 36.0, 75.6, 93.9]),
    ("10-O+20-C", [66.6, 92.7, 97.9, 99.3]),
    ("20-O+10-R", [3.2, 59.4, 96.0, 99.2]),
    ("20-O+10-C", [2.7, 55.8, 98.4, 100.0]),
];
/// The paper's Table II (H1): full-space success after 800 iterations from 25 demos,
/// CyberGlove III vs LeapMotion.
pub const PAPER_H1_800: (f64, f64) = (99.0, 98.1);
/// Name of the H1 row trained on LeapMotion-like demonstrations.
pub const NOISY_POLICY: &str = "30-O-leap";

/// How large the study is.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Scale {
    /// Minutes on 2 cores: a smoke run of the whole pipeline (runs as a test).
    Small,
    /// 15–40 min on 2 shared cores (release build): a first look at RL, too short for the
    /// conditions to separate (see the README's results).
    Medium,
    /// The paper's: 800 iterations × 200 trajectories, evaluation on all 1000 states.
    Full,
}

impl Scale {
    /// Lower-case name.
    pub fn name(self) -> &'static str {
        match self {
            Scale::Small => "small",
            Scale::Medium => "medium",
            Scale::Full => "full",
        }
    }

    /// (iterations, trajectories per iteration, evaluation states, evaluate every) of the scale.
    pub fn numbers(self) -> (usize, usize, usize, usize) {
        match self {
            Scale::Small => (4, 10, 20, 2),
            Scale::Medium => (80, 25, 100, 20),
            Scale::Full => (800, 200, EVAL_SET_SIZE, 100),
        }
    }
}

/// Who provides the demonstrations.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum DemonstratorKind {
    /// The privileged reach–grasp–lift–carry controller (succeeds where the expert fails).
    Scripted,
    /// A policy's mean action: the bundled DAPG expert, or `--policy FILE`.
    Expert,
    /// A simulated person (`demonstrators::HumanDemonstrator`, default skill): the stand-in for the
    /// paper's human demonstrators.
    Human,
}

/// Where a policy's demonstrations come from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum DemoQuality {
    /// Joint-level demonstrations, as a glove gives them.
    Clean,
    /// Through synthesized Leap frames and the real retargeting, with LeapMotion-like noise.
    Leap,
}

/// Which part of the paper a policy belongs to.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Group {
    /// Table I / Table III.
    Table,
    /// The H1 comparison (clean vs LeapMotion-like).
    H1,
}

/// One policy of the study: how many demos of each kind it trains on.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct PolicySpec {
    /// The paper's name, e.g. `10-O+20-C`.
    pub name: String,
    /// Restrictive-space originals (a prefix of O).
    pub originals: usize,
    /// Random full-space extras (a prefix of R).
    pub random: usize,
    /// Corrective extras at the worst failures of π0 trained on the same originals.
    pub corrective: usize,
    /// Demonstration quality.
    pub quality: DemoQuality,
    /// Table or H1.
    pub group: Group,
}

impl PolicySpec {
    fn new(originals: usize, random: usize, corrective: usize) -> Self {
        let name = match (random, corrective) {
            (0, 0) => format!("{originals}-O"),
            (r, 0) => format!("{originals}-O+{r}-R"),
            (_, c) => format!("{originals}-O+{c}-C"),
        };
        PolicySpec { name, originals, random, corrective, quality: DemoQuality::Clean, group: Group::Table }
    }

    /// Demonstrations in all.
    pub fn total(&self) -> usize {
        self.originals + self.random + self.corrective
    }

    /// The paper's Table III row for this policy, if it has one.
    pub fn paper_row(&self) -> Option<[f64; 4]> {
        if self.group != Group::Table {
            return None;
        }
        PAPER_TABLE_III.iter().find(|(n, _)| *n == self.name).map(|(_, r)| *r)
    }
}

/// The five policies of Table I, in the paper's order.
pub fn table_policies() -> Vec<PolicySpec> {
    vec![
        PolicySpec::new(30, 0, 0),
        PolicySpec::new(10, 20, 0),
        PolicySpec::new(10, 0, 20),
        PolicySpec::new(20, 10, 0),
        PolicySpec::new(20, 0, 10),
    ]
}

/// The H1 row: 30-O from LeapMotion-like demonstrations (its clean twin is Table I's 30-O).
pub fn h1_policy() -> PolicySpec {
    PolicySpec {
        name: NOISY_POLICY.into(),
        originals: DEMOS_PER_POLICY,
        random: 0,
        corrective: 0,
        quality: DemoQuality::Leap,
        group: Group::H1,
    }
}

/// π0: the policy trained on `originals` restrictive demos whose failures get corrective demos.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Pi0Spec {
    /// Run name, e.g. `pi0-10-O`.
    pub name: String,
    /// Originals it trains on.
    pub originals: usize,
    /// Corrective demos taken at its worst failures.
    pub corrective: usize,
}

/// The π0 runs the corrective policies need: one per originals count.
pub fn pi0_runs(policies: &[PolicySpec]) -> Vec<Pi0Spec> {
    let mut out: Vec<Pi0Spec> = Vec::new();
    for p in policies.iter().filter(|p| p.corrective > 0) {
        if !out.iter().any(|q| q.originals == p.originals) {
            out.push(Pi0Spec {
                name: format!("pi0-{}-O", p.originals),
                originals: p.originals,
                corrective: p.corrective,
            });
        }
    }
    out
}

/// Every number the study uses.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Plan {
    /// The scale the numbers started from.
    pub scale: Scale,
    /// RL iterations of every Table I / H1 run.
    pub iterations: usize,
    /// RL iterations of π0 (the paper trains it like the others).
    pub pi0_iterations: usize,
    /// Trajectories per iteration.
    pub traj_per_iter: usize,
    /// Behaviour-cloning epochs before RL.
    pub bc_epochs: usize,
    /// Evaluation states: the first N of the 1000-state full-space set.
    pub eval_states: usize,
    /// Mean-action evaluation every this many iterations (and after BC): the curves' points.
    pub eval_every: usize,
    /// Iterations reported as table columns (multiples of `eval_every`).
    pub checkpoints: Vec<usize>,
    /// Training seeds: `seed`, `seed + 1`, … (`seeds` of them). π0 uses the first.
    pub seeds: Vec<u64>,
    /// Seed of the demonstration states (O and R) and of the demonstrators' noise.
    pub demo_seed: u64,
    /// Worker threads (results do not depend on it).
    pub threads: usize,
    /// Who demonstrates.
    pub demonstrator: DemonstratorKind,
    /// The expert's policy (for `expert`; none for `scripted`).
    pub policy: Option<PolicySource>,
    /// LeapMotion noise level of the H1 demos, or `None` when H1 is off.
    pub h1_noise: Option<String>,
    /// Steps per episode of training and evaluation (the task's 200).
    pub horizon: usize,
    /// Steps per demonstration: how long each simulated recording runs (default: `horizon`). The
    /// paper's demos run longer than the task (hand_dapg's 25 relocate glove demos hold about
    /// 10,000 transitions), and a person recording for 4 s keeps holding the ball at the target
    /// after the 2 s a policy gets, or has time for a second grasp.
    pub demo_steps: usize,
    /// The policies, Table I first.
    pub policies: Vec<PolicySpec>,
    /// The π0 runs.
    pub pi0: Vec<Pi0Spec>,
}

/// What the user may override on top of a scale.
#[derive(Debug, Clone, Default)]
pub struct Overrides {
    /// `--iterations`.
    pub iterations: Option<usize>,
    /// `--pi0-iterations`.
    pub pi0_iterations: Option<usize>,
    /// `--traj-per-iter`.
    pub traj_per_iter: Option<usize>,
    /// `--bc-epochs`.
    pub bc_epochs: Option<usize>,
    /// `--eval-states`.
    pub eval_states: Option<usize>,
    /// `--eval-every`.
    pub eval_every: Option<usize>,
    /// `--checkpoints`.
    pub checkpoints: Option<Vec<usize>>,
    /// `--demo-steps`.
    pub demo_steps: Option<usize>,
}

/// Why a plan was refused (before any work starts).
#[derive(Debug, thiserror::Error)]
#[error("{flag} {value}: {reason}")]
pub struct PlanError {
    /// The flag at fault.
    pub flag: &'static str,
    /// Its value.
    pub value: String,
    /// What is wrong and how to fix it.
    pub reason: String,
}

fn refuse(flag: &'static str, value: impl std::fmt::Display, reason: impl Into<String>) -> PlanError {
    PlanError { flag, value: value.to_string(), reason: reason.into() }
}

/// The checkpoints at the quarters of `iterations` (the paper's 200/400/600/800 of 800), each
/// rounded up to a multiple of `every`.
pub fn quarter_checkpoints(iterations: usize, every: usize) -> Vec<usize> {
    let mut out: Vec<usize> = (1..=4)
        .map(|q| (q * iterations).div_ceil(4).div_ceil(every.max(1)) * every.max(1))
        .map(|c| c.min(iterations))
        .filter(|c| *c > 0 && c.is_multiple_of(every.max(1)))
        .collect();
    out.dedup();
    out
}

impl Plan {
    /// Resolves a scale and the overrides into a checked plan.
    #[allow(clippy::too_many_arguments)]
    pub fn new(
        scale: Scale,
        o: &Overrides,
        seeds: usize,
        seed: u64,
        demo_seed: u64,
        threads: usize,
        demonstrator: DemonstratorKind,
        policy: Option<PathBuf>,
        h1_noise: Option<String>,
    ) -> Result<Plan, PlanError> {
        let policy = match (demonstrator, policy) {
            (DemonstratorKind::Expert, file) => Some(PolicySource::file_or_expert(file)),
            (DemonstratorKind::Scripted | DemonstratorKind::Human, None) => None,
            (DemonstratorKind::Scripted | DemonstratorKind::Human, Some(file)) => {
                return Err(refuse(
                    "--policy",
                    file.display(),
                    "is only read with --demonstrator expert; the scripted and human demonstrators need none",
                ));
            }
        };
        let (iters, traj, eval_n, every) = scale.numbers();
        let iterations = o.iterations.unwrap_or(iters);
        let eval_every =
            o.eval_every.unwrap_or(if o.iterations.is_some() { every.min(iterations.max(1)) } else { every });
        let plan = Plan {
            scale,
            iterations,
            pi0_iterations: o.pi0_iterations.unwrap_or(iterations),
            traj_per_iter: o.traj_per_iter.unwrap_or(traj),
            bc_epochs: o.bc_epochs.unwrap_or(5),
            eval_states: o.eval_states.unwrap_or(eval_n),
            eval_every,
            checkpoints: o.checkpoints.clone().unwrap_or_else(|| quarter_checkpoints(iterations, eval_every)),
            seeds: (0..seeds as u64).map(|i| seed.wrapping_add(i)).collect(),
            demo_seed,
            threads,
            demonstrator,
            policy,
            h1_noise: h1_noise.clone(),
            horizon: sim::HORIZON,
            demo_steps: o.demo_steps.unwrap_or(sim::HORIZON),
            policies: {
                let mut p = table_policies();
                if h1_noise.is_some() {
                    p.push(h1_policy());
                }
                p
            },
            pi0: pi0_runs(&table_policies()),
        };
        plan.validate()?;
        Ok(plan)
    }

    /// Checks every number; the error names the flag and says what to change.
    pub fn validate(&self) -> Result<(), PlanError> {
        if self.seeds.is_empty() {
            return Err(refuse("--seeds", 0, "must be at least 1: each seed trains every policy once"));
        }
        if self.iterations == 0 {
            return Err(refuse("--iterations", 0, "must be at least 1: the study compares RL progress"));
        }
        if self.pi0_iterations == 0 {
            return Err(refuse("--pi0-iterations", 0, "must be at least 1: π0 is trained with DAPG like the others"));
        }
        if self.traj_per_iter == 0 {
            return Err(refuse("--traj-per-iter", 0, "must be at least 1"));
        }
        if self.demo_steps == 0 || self.demo_steps > MAX_DEMO_STEPS {
            return Err(refuse(
                "--demo-steps",
                self.demo_steps,
                format!(
                    "must lie in 1..={MAX_DEMO_STEPS} (steps of 10 ms: 200 is the task's 2 s, 400 a 4 s recording)"
                ),
            ));
        }
        if self.eval_states == 0 || self.eval_states > EVAL_SET_SIZE {
            return Err(refuse(
                "--eval-states",
                self.eval_states,
                format!("must lie in 1..={EVAL_SET_SIZE} (a prefix of the 1000-state full-space set)"),
            ));
        }
        let most_corrective = self.pi0.iter().map(|p| p.corrective).max().unwrap_or(0);
        if self.eval_states < most_corrective {
            return Err(refuse(
                "--eval-states",
                self.eval_states,
                format!("must be at least {most_corrective}: the corrective demos are π0's worst episodes there"),
            ));
        }
        if self.eval_every == 0 || self.eval_every > self.iterations {
            return Err(refuse(
                "--eval-every",
                self.eval_every,
                format!("must lie in 1..={} (the iterations)", self.iterations),
            ));
        }
        if self.checkpoints.is_empty() {
            return Err(refuse("--checkpoints", "(none)", "name at least one iteration, e.g. 200,400,600,800"));
        }
        for c in &self.checkpoints {
            if *c == 0 || *c > self.iterations || !c.is_multiple_of(self.eval_every) {
                return Err(refuse(
                    "--checkpoints",
                    c,
                    format!(
                        "each checkpoint must be a multiple of --eval-every {} in 1..={} (--iterations)",
                        self.eval_every, self.iterations
                    ),
                ));
            }
        }
        if self.checkpoints.windows(2).any(|w| w[0] >= w[1]) {
            return Err(refuse("--checkpoints", format!("{:?}", self.checkpoints), "must be strictly increasing"));
        }
        for p in &self.policies {
            if p.total() != DEMOS_PER_POLICY {
                return Err(refuse("policy", &p.name, format!("has {} demos; Table I gives each 30", p.total())));
            }
        }
        Ok(())
    }

    /// Training runs in all (π0s once, the others once per seed).
    pub fn run_count(&self) -> usize {
        self.pi0.len() + self.policies.len() * self.seeds.len()
    }

    /// RL iterations in all.
    pub fn total_iterations(&self) -> usize {
        self.pi0.len() * self.pi0_iterations + self.policies.len() * self.seeds.len() * self.iterations
    }

    /// Mean-action evaluations of `eval_states` episodes in all (after BC, every `eval_every`,
    /// and one failure search per π0).
    pub fn total_evaluations(&self) -> usize {
        self.pi0.len() * (self.evaluations_to(self.pi0_iterations) + 1)
            + self.policies.len() * self.seeds.len() * self.evaluations_to(self.iterations)
    }

    /// The evaluations a run has had once it completed `iterations`: after BC and every
    /// `eval_every`.
    pub fn evaluations_to(&self, iterations: usize) -> usize {
        self.evaluation_points(iterations).count()
    }

    /// The completed iterations at which a run trained to `iterations` is evaluated: 0 (after
    /// BC), then every `eval_every`.
    pub fn evaluation_points(&self, iterations: usize) -> impl Iterator<Item = usize> {
        (0..=iterations).step_by(self.eval_every.max(1))
    }

    /// The originals' initial states (30, restrictive space).
    pub fn original_states(&self) -> Vec<InitState> {
        InitSpace::Restrictive.sample_n(DEMOS_PER_POLICY, self.demo_seed)
    }

    /// The random extras' initial states (the most any policy uses, full space).
    pub fn random_states(&self) -> Vec<InitState> {
        let n = self.policies.iter().map(|p| p.random).max().unwrap_or(0);
        InitSpace::Full.sample_n(n, self.demo_seed.wrapping_add(1))
    }

    /// The evaluation states: a prefix of the 1000-state full-space set.
    pub fn eval_states(&self) -> Vec<InitState> {
        InitSpace::Full.sample_n(self.eval_states, EVAL_SET_SEED)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn plan(o: Overrides, seeds: usize) -> Result<Plan, PlanError> {
        Plan::new(Scale::Small, &o, seeds, 123, 1, 2, DemonstratorKind::Scripted, None, Some("medium".into()))
    }

    #[test]
    fn table_one_policies_have_thirty_demos_and_the_paper_rows() {
        let p = table_policies();
        let names: Vec<&str> = p.iter().map(|p| p.name.as_str()).collect();
        assert_eq!(names, ["30-O", "10-O+20-R", "10-O+20-C", "20-O+10-R", "20-O+10-C"]);
        assert!(p.iter().all(|p| p.total() == 30));
        assert_eq!(p[2].paper_row(), Some([66.6, 92.7, 97.9, 99.3]));
        let pi0 = pi0_runs(&p);
        assert_eq!(pi0.len(), 2);
        assert_eq!((pi0[0].originals, pi0[0].corrective, pi0[1].originals, pi0[1].corrective), (10, 20, 20, 10));
        assert_eq!(h1_policy().paper_row(), None);
    }

    #[test]
    fn checkpoints_default_to_quarters() {
        assert_eq!(quarter_checkpoints(800, 100), vec![200, 400, 600, 800]);
        assert_eq!(quarter_checkpoints(4, 2), vec![2, 4]);
        assert_eq!(quarter_checkpoints(3, 1), vec![1, 2, 3]);
        assert_eq!(quarter_checkpoints(80, 20), vec![20, 40, 60, 80]);
        let p = plan(Overrides { iterations: Some(3), ..Default::default() }, 1).unwrap();
        assert_eq!((p.eval_every, p.checkpoints.clone()), (2, vec![2]));
    }

    #[test]
    fn demos_last_the_task_unless_told_and_their_length_is_bounded() {
        let p = plan(Overrides::default(), 1).unwrap();
        assert_eq!((p.demo_steps, p.horizon), (sim::HORIZON, sim::HORIZON));
        let p = plan(Overrides { demo_steps: Some(400), ..Default::default() }, 1).unwrap();
        assert_eq!((p.demo_steps, p.horizon), (400, sim::HORIZON), "training episodes keep the task's length");
        for bad in [0, MAX_DEMO_STEPS + 1] {
            let e = plan(Overrides { demo_steps: Some(bad), ..Default::default() }, 1).unwrap_err().to_string();
            assert!(e.contains(&format!("--demo-steps {bad}")) && e.contains("1..=2000"), "{e}");
        }
    }

    #[test]
    fn bad_numbers_name_the_flag() {
        let e = plan(Overrides::default(), 0).unwrap_err().to_string();
        assert!(e.contains("--seeds 0"), "{e}");
        let e = plan(Overrides { checkpoints: Some(vec![3]), ..Default::default() }, 1).unwrap_err().to_string();
        assert!(e.contains("--checkpoints 3") && e.contains("multiple of --eval-every 2"), "{e}");
        let e = plan(Overrides { eval_states: Some(5), ..Default::default() }, 1).unwrap_err().to_string();
        assert!(e.contains("at least 20"), "{e}");
        let e = Plan::new(
            Scale::Small,
            &Overrides::default(),
            1,
            0,
            1,
            1,
            DemonstratorKind::Scripted,
            Some("expert.json".into()),
            None,
        )
        .unwrap_err()
        .to_string();
        assert!(e.contains("--policy expert.json") && e.contains("only read with --demonstrator expert"), "{e}");
        // An expert without --policy is the bundled one.
        let p =
            Plan::new(Scale::Small, &Overrides::default(), 1, 0, 1, 1, DemonstratorKind::Expert, None, None).unwrap();
        assert_eq!(p.policy, Some(PolicySource::BundledExpert));
    }

    #[test]
    fn state_sets_are_prefixes_and_disjoint_from_the_eval_set() {
        let p = plan(Overrides::default(), 2).unwrap();
        assert_eq!(p.seeds, vec![123, 124]);
        let eval = p.eval_states();
        assert_eq!(eval, InitSpace::Full.sample_n(1000, 0)[..20].to_vec());
        let r = p.random_states();
        assert_eq!(r.len(), 20);
        assert!(r.iter().all(|s| !eval.contains(s)));
        assert!(
            p.original_states().iter().all(|s| InitSpace::Restrictive.contains_obj_xy([s.obj_pos[0], s.obj_pos[1]]))
        );
    }
}
