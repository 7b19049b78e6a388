//! The demonstration sets one study trains from ([`DemoSets`]): the originals, the random extras
//! and the LeapMotion-like originals, recorded before any training, and the corrective sets,
//! recorded at π0's failures; and which of them each Table I (or H1) policy trains on, in
//! training order ([`DemoSets::for_policy`]).

use std::collections::BTreeMap;

use sim::rollout::Trajectory;
use sim::{EnvState, LeapNoise};

use crate::demos::{DemoSet, DemoSetSummary, Recorder};
use crate::error::{Result, StudyError};
use crate::plan::{DemoQuality, Plan, PolicySpec};

/// Every demonstration set of a study.
pub struct DemoSets {
    /// O: the 30 originals in the restrictive space (10-O and 20-O are their prefixes).
    pub originals: DemoSet,
    /// R: the random full-space extras.
    pub random: DemoSet,
    /// The originals' states demonstrated through the LeapMotion-like sensor (H1), if it runs.
    pub leap: Option<DemoSet>,
    /// C: by originals count, the demos at the worst failures of the π0 trained on those
    /// originals (empty until the π0 runs are ranked).
    pub corrective: BTreeMap<usize, DemoSet>,
}

/// A policy's demonstrations in training order, their reset states, and (set, count) sources.
pub struct PolicyDemos {
    /// The demonstrations.
    pub demos: Vec<Trajectory>,
    /// The environment state each started from.
    pub resets: Vec<EnvState>,
    /// Which sets they came from, in order, and how many of each.
    pub sources: Vec<(String, usize)>,
}

impl DemoSets {
    /// Records the originals, the random extras and, with `noise`, the originals' states through
    /// the LeapMotion-like sensor; no corrective set yet.
    pub fn record(recorder: &Recorder, plan: &Plan, noise: Option<&LeapNoise>) -> Result<DemoSets> {
        let originals = recorder.record("originals", &plan.original_states(), None)?;
        let random = recorder.record("random", &plan.random_states(), None)?;
        let leap = match noise {
            Some(n) => Some(recorder.record("originals-leap", &originals.states, Some(n))?),
            None => None,
        };
        Ok(DemoSets { originals, random, leap, corrective: BTreeMap::new() })
    }

    /// Seconds per recorded demonstration, from the originals.
    pub fn demo_s(&self) -> f64 {
        self.originals.summary.seconds / self.originals.demos.len().max(1) as f64
    }

    /// The summaries of the sets recorded before training: originals, random, LeapMotion-like.
    pub fn summaries(&self) -> Vec<DemoSetSummary> {
        let mut out = vec![self.originals.summary.clone(), self.random.summary.clone()];
        out.extend(self.leap.iter().map(|l| l.summary.clone()));
        out
    }

    /// `spec`'s demonstrations: its prefix of O (or of the LeapMotion-like O), then its prefix of
    /// R, then the corrective set of its originals; refused when a set is missing or the count is
    /// not Table I's.
    pub fn for_policy(&self, spec: &PolicySpec) -> Result<PolicyDemos> {
        let o = match spec.quality {
            DemoQuality::Clean => &self.originals,
            DemoQuality::Leap => self
                .leap
                .as_ref()
                .ok_or_else(|| StudyError::Inconsistent("the H1 policy needs the LeapMotion-like originals".into()))?,
        };
        let mut demos = o.first(spec.originals).to_vec();
        let mut resets = o.first_states(spec.originals).to_vec();
        let mut sources = vec![(o.name.clone(), spec.originals)];
        if spec.random > 0 {
            demos.extend_from_slice(self.random.first(spec.random));
            resets.extend_from_slice(self.random.first_states(spec.random));
            sources.push((self.random.name.clone(), spec.random));
        }
        if spec.corrective > 0 {
            let c = self.corrective.get(&spec.originals).ok_or_else(|| {
                StudyError::Inconsistent(format!("{}: no corrective set for its originals", spec.name))
            })?;
            if c.demos.len() != spec.corrective {
                return Err(StudyError::Inconsistent(format!(
                    "{}: {} corrective demos recorded, {} needed",
                    spec.name,
                    c.demos.len(),
                    spec.corrective
                )));
            }
            demos.extend_from_slice(&c.demos);
            resets.extend_from_slice(&c.reset_states);
            sources.push((c.name.clone(), spec.corrective));
        }
        if demos.len() != spec.total() {
            return Err(StudyError::Inconsistent(format!(
                "{}: {} demos, Table I says {}",
                spec.name,
                demos.len(),
                spec.total()
            )));
        }
        Ok(PolicyDemos { demos, resets, sources })
    }

    /// Condition A and B use the same number of extra demos: every corrective policy has its
    /// corrective set, and its random twin (same originals and quality) as many random extras.
    pub fn check_extras(&self, plan: &Plan) -> Result<()> {
        for a in plan.policies.iter().filter(|p| p.corrective > 0) {
            let b = plan.policies.iter().find(|b| b.random > 0 && b.originals == a.originals && b.quality == a.quality);
            let c = self.corrective.get(&a.originals).map(|c| c.demos.len());
            if c != Some(a.corrective) {
                return Err(StudyError::Inconsistent(format!(
                    "{}: {c:?} corrective demos, {} needed",
                    a.name, a.corrective
                )));
            }
            if let Some(b) = b
                && !(b.random == a.corrective && self.random.first(b.random).len() == a.corrective)
            {
                return Err(StudyError::Inconsistent(format!(
                    "{} and {} must use the same number of extra demos",
                    a.name, b.name
                )));
            }
        }
        Ok(())
    }
}

