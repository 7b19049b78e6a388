//! The demonstration sets one study trains from ([`DemoSets`]): the originals, the random extras
//! and the LeapMotion-like originals, recorded before any training, and the corrective sets,
//! recorded at π0's failures; and which of them each Table I (or H1) policy trains on, in
//! training order ([`DemoSets::for_policy`]).

use std::collections::BTreeMap;

use demonstrators::LeapNoise;
use sim::EnvState;
use sim::rollout::Trajectory;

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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::plan::{DemonstratorKind, Overrides, Scale, h1_policy, table_policies};
    use sim::InitState;

    /// A set of `n` empty demonstrations whose states tell the set (`tag`) and the index apart.
    fn set(name: &str, tag: f64, n: usize) -> DemoSet {
        let states: Vec<InitState> = (0..n).map(|i| InitState::new([tag, 0.001 * i as f64], [0.0, 0.0, 0.2])).collect();
        let demos = states.iter().map(|s| Trajectory::new(s, 0)).collect();
        let reset_states = states
            .iter()
            .map(|s| EnvState {
                hand_qpos: Vec::new(),
                obj_pos: s.obj_pos,
                target_pos: s.target_pos,
                palm_pos: [0.0; 3],
                qpos: Vec::new(),
                qvel: Vec::new(),
            })
            .collect();
        let summary = DemoSetSummary {
            name: name.into(),
            demonstrator: "scripted",
            through_retarget: false,
            noise: None,
            noise_seed: 0,
            count: n,
            steps: 0,
            successes: n,
            mean_return: 0.0,
            seconds: 3.0 * n as f64,
        };
        DemoSet { name: name.into(), states, demos, reset_states, summary }
    }

    fn sets() -> DemoSets {
        let corrective = BTreeMap::from([(10, set("corrective-10-O", 0.3, 20)), (20, set("corrective-20-O", 0.4, 10))]);
        DemoSets { originals: set("originals", 0.1, 30), random: set("random", 0.2, 20), leap: None, corrective }
    }

    fn spec(name: &str) -> PolicySpec {
        table_policies().into_iter().find(|p| p.name == name).unwrap()
    }

    /// (set tag, index) of a demonstration's or reset state's ball position.
    type Origin = (f64, usize);

    /// The origin of each demonstration and of each reset state.
    fn origins(d: &PolicyDemos) -> (Vec<Origin>, Vec<Origin>) {
        let of = |p: [f64; 3]| (p[0], (p[1] / 0.001).round() as usize);
        (d.demos.iter().map(|t| of(t.init.obj_pos)).collect(), d.resets.iter().map(|r| of(r.obj_pos)).collect())
    }

    #[test]
    fn a_policy_trains_on_its_prefix_of_the_originals_then_its_extras() {
        let s = sets();
        let a = s.for_policy(&spec("10-O+20-C")).unwrap();
        assert_eq!(a.sources, [("originals".to_string(), 10), ("corrective-10-O".to_string(), 20)]);
        let want: Vec<Origin> = (0..10).map(|i| (0.1, i)).chain((0..20).map(|i| (0.3, i))).collect();
        assert_eq!(origins(&a), (want.clone(), want));

        let b = s.for_policy(&spec("20-O+10-R")).unwrap();
        assert_eq!(b.sources, [("originals".to_string(), 20), ("random".to_string(), 10)]);
        let want: Vec<Origin> = (0..20).map(|i| (0.1, i)).chain((0..10).map(|i| (0.2, i))).collect();
        assert_eq!(origins(&b), (want.clone(), want));

        let o = s.for_policy(&spec("30-O")).unwrap();
        assert_eq!(o.sources, [("originals".to_string(), 30)]);
        assert_eq!(o.demos.len(), 30);
        assert_eq!(s.demo_s(), 3.0);
        let names: Vec<String> = s.summaries().into_iter().map(|x| x.name).collect();
        assert_eq!(names, ["originals", "random"]);
    }

    #[test]
    fn a_missing_or_short_set_is_refused() {
        let mut s = sets();
        let err = s.for_policy(&h1_policy()).err().unwrap().to_string();
        assert!(err.contains("needs the LeapMotion-like originals"), "{err}");
        s.corrective.insert(20, set("corrective-20-O", 0.4, 9));
        let err = s.for_policy(&spec("20-O+10-C")).err().unwrap().to_string();
        assert_eq!(err, "20-O+10-C: 9 corrective demos recorded, 10 needed");
        s.corrective.clear();
        let err = s.for_policy(&spec("10-O+20-C")).err().unwrap().to_string();
        assert_eq!(err, "10-O+20-C: no corrective set for its originals");
        s.random = set("random", 0.2, 15);
        let err = s.for_policy(&spec("10-O+20-R")).err().unwrap().to_string();
        assert_eq!(err, "10-O+20-R: 25 demos, Table I says 30");
    }

    #[test]
    fn conditions_a_and_b_must_add_as_many_extras() {
        let plan = Plan::new(Scale::Small, &Overrides::default(), 1, 123, 1, 2, DemonstratorKind::Scripted, None, None)
            .unwrap();
        let mut s = sets();
        s.check_extras(&plan).unwrap();
        s.random = set("random", 0.2, 15);
        let err = s.check_extras(&plan).err().unwrap().to_string();
        assert_eq!(err, "10-O+20-C and 10-O+20-R must use the same number of extra demos");
        s = sets();
        s.corrective.remove(&20);
        let err = s.check_extras(&plan).err().unwrap().to_string();
        assert_eq!(err, "20-O+10-C: None corrective demos, 10 needed");
    }
}
