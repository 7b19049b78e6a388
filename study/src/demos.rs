//! The study's demonstrations: simulated demonstrators ([`demonstrators::demonstrate`]) at the plan's
//! initial states, clean (joint-level, as a glove gives them) or LeapMotion-like (through
//! synthesized frames, the real retargeting and a noisy sensor model). Every set is recorded once
//! per study and shared by all training seeds.

use std::time::Instant;

use demonstrators::{DemoOptions, Demonstrator, HumanModel, LeapNoise, demonstrate_from};
use serde::Serialize;
use sim::rollout::Trajectory;
use sim::{AdroitModel, EnvState, InitState, PolicySource};

use crate::error::{Result, StudyError};
use crate::plan::{DemonstratorKind, Plan};
use train::progress;

/// A named set of demonstrations and how it went.
#[derive(Debug, Clone)]
pub struct DemoSet {
    /// e.g. `originals`, `random`, `corrective-10-O`, `originals-leap`.
    pub name: String,
    /// Where each demo starts.
    pub states: Vec<InitState>,
    /// One trajectory per state.
    pub demos: Vec<Trajectory>,
    /// The environment state each demo started from (DAPG's `init_state_dict`, for uploads).
    pub reset_states: Vec<EnvState>,
    /// What the manifest keeps.
    pub summary: DemoSetSummary,
}

/// A demo set as the manifest records it.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct DemoSetSummary {
    /// Set name.
    pub name: String,
    /// `scripted` or `expert`.
    pub demonstrator: &'static str,
    /// Through the retargeter.
    pub through_retarget: bool,
    /// LeapMotion noise level, if any.
    pub noise: Option<String>,
    /// Seed of the sensor noise stream.
    pub noise_seed: u64,
    /// Demonstrations.
    pub count: usize,
    /// Steps each (the plan's `demo_steps`).
    pub steps: usize,
    /// Of which successful (more than 25 goal steps).
    pub successes: usize,
    /// Mean return.
    pub mean_return: f64,
    /// Wall-clock seconds recording them.
    pub seconds: f64,
}

impl DemoSet {
    /// The first `n` demonstrations (O and R sets are nested: 10-O is the first 10 of 30-O).
    pub fn first(&self, n: usize) -> &[Trajectory] {
        &self.demos[..n.min(self.demos.len())]
    }

    /// The reset states of the first `n` demonstrations.
    pub fn first_states(&self, n: usize) -> &[EnvState] {
        &self.reset_states[..n.min(self.reset_states.len())]
    }
}

/// Records demo sets with the plan's demonstrator.
pub struct Recorder {
    model: AdroitModel,
    who: Demonstrator,
    threads: usize,
    demo_seed: u64,
    /// Steps per demonstration (the plan's `demo_steps`).
    demo_steps: usize,
}

/// FNV-1a of a set's name: each set's noise stream differs, and does not depend on the others.
fn tag(name: &str) -> u64 {
    sim::hash::fnv1a(name.bytes())
}

impl Recorder {
    /// Loads the expert policy if the plan needs one (the error names the file).
    pub fn new(model: &AdroitModel, plan: &Plan) -> Result<Self> {
        let who = match plan.demonstrator {
            DemonstratorKind::Scripted => Demonstrator::Scripted,
            DemonstratorKind::Human => Demonstrator::Human(HumanModel::default()),
            DemonstratorKind::Expert => {
                let source = plan.policy.clone().unwrap_or(PolicySource::BundledExpert);
                Demonstrator::Expert(source.load().map_err(StudyError::sim(format!(
                    "--policy {source}: the expert demonstrator needs a dapg-gaussian-mlp-v1 policy"
                )))?)
            }
        };
        Ok(Recorder {
            model: model.clone(),
            who,
            threads: plan.threads,
            demo_seed: plan.demo_seed,
            demo_steps: plan.demo_steps,
        })
    }

    /// Demonstrates from every state: joint-level (`noise: None`) or LeapMotion-like (through the
    /// retargeter with sensor noise).
    pub fn record(&self, name: &str, states: &[InitState], noise: Option<&LeapNoise>) -> Result<DemoSet> {
        let opts = DemoOptions {
            through_retarget: noise.is_some(),
            noise: noise.cloned(),
            horizon: self.demo_steps,
            seed: self.demo_seed ^ tag(name),
            ..DemoOptions::default()
        };
        let started = Instant::now();
        let bar = progress::bar(states.len() as u64, name);
        let out = demonstrate_from(&self.model, &self.who, states, 0, &opts, self.threads, || bar.inc(1))
            .map_err(StudyError::demo(format!("recording the `{name}` demonstrations")))?;
        bar.finish_and_clear();
        let reset_states: Vec<EnvState> =
            out.iter().map(|d| d.states.first().cloned().unwrap_or_else(|| d.final_state.clone())).collect();
        let demos: Vec<Trajectory> = out.into_iter().map(|d| d.trajectory).collect();
        let summaries: Vec<_> = demos.iter().enumerate().map(|(i, t)| t.summary(i)).collect();
        let successes = summaries.iter().filter(|s| s.success).count();
        let mean_return = summaries.iter().map(|s| s.total_return).sum::<f64>() / summaries.len().max(1) as f64;
        let summary = DemoSetSummary {
            name: name.into(),
            demonstrator: self.who.name(),
            through_retarget: opts.bridged(),
            noise: noise.map(|n| n.name.to_string()),
            noise_seed: opts.seed,
            count: demos.len(),
            steps: self.demo_steps,
            successes,
            mean_return,
            seconds: started.elapsed().as_secs_f64(),
        };
        if successes < demos.len() {
            tracing::warn!(set = name, successes, count = demos.len(), "some demonstrations failed; they are kept");
        }
        tracing::info!(
            set = name,
            successes,
            count = demos.len(),
            seconds = summary.seconds,
            "demonstrations recorded"
        );
        Ok(DemoSet { name: name.into(), states: states.to_vec(), demos, reset_states, summary })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::plan::{Overrides, Scale};

    #[test]
    fn demonstrations_run_for_the_plan_s_demo_steps_not_the_task_s() {
        let model = AdroitModel::load().unwrap();
        let o = Overrides { demo_steps: Some(230), ..Default::default() };
        let plan = Plan::new(Scale::Small, &o, 1, 123, 1, 2, DemonstratorKind::Scripted, None, None).unwrap();
        let states = sim::InitSpace::Restrictive.sample_n(2, 1);
        let set = Recorder::new(&model, &plan).unwrap().record("originals", &states, None).unwrap();
        assert_eq!(set.demos.iter().map(|d| d.actions.len()).collect::<Vec<_>>(), [230, 230]);
        assert_eq!(set.summary.steps, 230);
        // The script holds the ball at the target after the task's 200 steps: the extra 30 are
        // goal steps too.
        for d in &set.demos {
            assert!(d.goal_achieved[200..].iter().all(|g| *g), "the ball left the target after step 200");
        }
    }
}
