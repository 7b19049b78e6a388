//! [`HumanDemonstrator`]: a simulated person demonstrating relocate, the stand-in for the paper's
//! human demonstrators. [`HumanModel`] (one number, `skill`) draws each episode's person
//! ([`HumanTraits`]) from a seeded stream; the person then acts on what they see on the screen and
//! keeps correcting what they see.
//!
//! # What it sees and how it acts
//!
//! It sees positions: the robot's palm (the `S_grasp` site), its own hand's posture, the ball and
//! the target — never joint velocities, forces or contacts. It knows the task's motor plan (reach
//! above the ball, come down in front of it, close the hand, lift, carry, hold; drop the ball →
//! open and start over), which it runs on the scripted controller's planner
//! ([`ScriptedDemonstrator`]: its waypoints, palm IK, the expert's pre-shape and power grasp), but
//! it moves differently from the script in three ways:
//!
//! - **Visual pursuit** ([`Pursuit`]). Each step the person heads for the current waypoint from
//!   where they *see* the robot's palm: their hand leads it by a share of the remaining distance
//!   (`lead_fraction`, capped at `max_lead_m`). The script instead follows a timed minimum-jerk
//!   path whatever the robot does. Pursuit is the person's adaptation: whatever comes between
//!   their hand and the robot's — the tracker's lag and sag, the retargeter's offsets, the
//!   sensor's jitter — shows as a palm that is not where they head for, and the next step takes it
//!   out. It also makes the command a function of what a policy observes too (palm − ball,
//!   palm − target, joint angles) instead of the time since a segment began.
//! - **Reach-to-grasp coupling.** The hand starts closing while it comes down, as a person's grip
//!   aperture shrinks with the distance to the object: not at all at `preclose_far_m` from the
//!   grasp point, halfway 5 cm nearer; the close finishes from there.
//! - **Position targets only.** Its pose goes to the robot as joint targets through the daemon's
//!   [`JointTracker`] (light velocity gain, no damping feed-forward) in every phase; the script
//!   switches to near-critical damping once the ball is in hand, which makes its actions mostly
//!   velocity feedback that no policy can reproduce.
//!
//! In the glove condition the pose is the robot's joint target; in the LeapMotion condition
//! ([`crate::demonstrate`] with noise) the same pose is rendered as Leap frames, seen by the
//! LeapMotion-like sensor and retargeted, like a person's hand; the person still watches the
//! robot's palm and pursues from there.
//!
//! # Human variability (per episode, from [`HumanModel::draw`])
//!
//! With `u = 1 − skill` and a pace factor `exp(σ·z)` (σ = 0.1 + 0.2·u):
//! - speed: `lead_fraction = (0.5 + 0.25·skill)·pace` in [0.3, 1], `max_lead_m = 0.15·pace` m in
//!   [0.08, 0.25]; the plan's segment times (which gate when it moves on) use
//!   `(0.8 + 0.6·skill)·pace` m/s for reaching and 0.8× that for carrying;
//! - approach path: reach and carry bow out by a random vector (σ = 1 + 3·u cm sideways, the same
//!   upward, half-normal) at mid-move, `sin(π·progress)`-shaped;
//! - grasp: the palm aims at the ball with an error (σ = 2·u mm per axis), comes down from a
//!   pre-grasp point 5–7 cm above and 2–4 cm behind it in 0.12–(0.15 + 0.1·u) s, starts closing
//!   7–9 cm from the grasp point, closes in 0.1–(0.1 + 0.1·u) s and hesitates 0–(0.02 + 0.1·u) s
//!   before lifting;
//! - overshoot: the carry heads past the target by a half-normal distance (σ = 0.5 + 3·u cm)
//!   along its direction, taken back with a 0.15 s time constant once holding;
//! - tremor: an Ornstein–Uhlenbeck wobble of where the hand heads (σ = 0.5 + 1.5·u mm, 0.1 s).
//!
//! The model was fixed from the demonstrator's own observable behaviour (its success on
//! `InitSpace::Full.sample_n(100, 0)` and how well 25 of its demos clone), before any study ran
//! with it; see the README's demonstrator table for its figures.
//!
//! # Determinism
//!
//! Episode i's person and tremor draw from [`human_stream`]`(seed, i)`, a stream apart from the
//! sensor's `Rng::substream(seed, i)`, so the same (seed, i) gives the same person in both
//! conditions.

use retarget::linalg::{norm, sub};
use serde::Serialize;
use sim::{ACT_DIM, Action, AdroitModel, JointTracker, RelocateEnv, Rng, STEP_S};

use crate::error::HumanError;
use crate::scripted::ScriptedDemonstrator;
use crate::scripted::params::{Pursuit, ScriptedParams};
use crate::scripted::plan::Phase;

/// How much nearer than `preclose_far_m` the palm is when the hand is half closed (m).
const PRECLOSE_HALF_M: f64 = 0.05;
/// Time constant of taking an overshoot back (s).
const OVERSHOOT_RETURN_S: f64 = 0.15;
/// Mixed into the seed of the human streams so they differ from the sensor's.
const HUMAN_STREAM_KEY: u64 = 0x4855_4D41_4E5F_4445; // "HUMAN_DE"

/// The random stream of episode `index`'s person under `seed`.
pub fn human_stream(seed: u64, index: u64) -> Rng {
    Rng::substream(seed ^ HUMAN_STREAM_KEY, index)
}

/// A population of demonstrators: how skilled they are.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct HumanModel {
    /// 0 (clumsy: slow, wobbly, curved paths, large overshoots) to 1 (fast, steady, straight);
    /// see the module docs for what it scales.
    pub skill: f64,
}

impl Default for HumanModel {
    /// Skill 0.8: a practised demonstrator.
    fn default() -> Self {
        HumanModel { skill: 0.8 }
    }
}

/// One episode's person: what [`HumanModel::draw`] chose.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct HumanTraits {
    /// Mean palm speed while reaching (m/s).
    pub reach_speed_m_per_s: f64,
    /// Mean palm speed while carrying the ball (m/s).
    pub carry_speed_m_per_s: f64,
    /// Peak bow of the reach and carry paths (world x, y, z; m).
    pub bow_m: [f64; 3],
    /// Error of where the palm aims relative to the ball when grasping (m).
    pub aim_error_m: [f64; 3],
    /// Pre-grasp point above the grasp point (m).
    pub pregrasp_height_m: f64,
    /// Pre-grasp point behind the grasp point (m).
    pub pregrasp_back_m: f64,
    /// Share of the distance to the waypoint the hand leads the seen palm by (see
    /// [`Pursuit`]): how fast this person moves.
    pub lead_fraction: f64,
    /// Longest lead (m).
    pub max_lead_m: f64,
    /// Palm-to-grasp-point distance at which the hand starts closing while coming down (m).
    pub preclose_far_m: f64,
    /// Time to lower the palm onto the ball (s).
    pub descend_s: f64,
    /// Time to close the hand (s).
    pub close_s: f64,
    /// Pause after closing, before lifting (s).
    pub hesitate_s: f64,
    /// How far the carry overshoots the target (m).
    pub overshoot_m: f64,
    /// Standard deviation of the palm tremor (m).
    pub tremor_m: f64,
    /// Correlation time of the tremor (s).
    pub tremor_s: f64,
}

impl HumanModel {
    /// Checks the skill.
    pub fn validate(&self) -> Result<(), HumanError> {
        if self.skill.is_finite() && (0.0..=1.0).contains(&self.skill) {
            Ok(())
        } else {
            Err(HumanError::Skill { skill: self.skill })
        }
    }

    /// Draws one episode's person from `rng` (see the module docs for the distributions).
    pub fn draw(&self, rng: &mut Rng) -> HumanTraits {
        let skill = self.skill.clamp(0.0, 1.0);
        let u = 1.0 - skill;
        let pace = ((0.1 + 0.2 * u) * rng.normal()).exp();
        let speed = (0.8 + 0.6 * skill) * pace;
        let bow_sigma = 0.01 + 0.03 * u;
        let aim_sigma = 0.002 * u;
        HumanTraits {
            lead_fraction: ((0.5 + 0.25 * skill) * pace).clamp(0.3, 1.0),
            max_lead_m: (0.15 * pace).clamp(0.08, 0.25),
            preclose_far_m: rng.uniform(0.07, 0.09),
            reach_speed_m_per_s: speed,
            carry_speed_m_per_s: 0.8 * speed,
            bow_m: [bow_sigma * rng.normal(), 0.0, (bow_sigma * rng.normal()).abs()],
            aim_error_m: [aim_sigma * rng.normal(), aim_sigma * rng.normal(), aim_sigma * rng.normal()],
            pregrasp_height_m: rng.uniform(0.05, 0.07),
            pregrasp_back_m: rng.uniform(0.02, 0.04),
            descend_s: rng.uniform(0.12, 0.15 + 0.1 * u),
            close_s: rng.uniform(0.1, 0.1 + 0.1 * u),
            hesitate_s: rng.uniform(0.0, 0.02 + 0.1 * u),
            overshoot_m: ((0.005 + 0.03 * u) * rng.normal()).abs(),
            tremor_m: 0.0005 + 0.0015 * u,
            tremor_s: 0.1,
        }
    }

    /// The plan's parameters for a person with `traits`.
    fn params(&self, traits: &HumanTraits) -> ScriptedParams {
        let base = ScriptedParams::default();
        ScriptedParams {
            grasp_offset_m: std::array::from_fn(|k| base.grasp_offset_m[k] + traits.aim_error_m[k]),
            pregrasp_height_m: traits.pregrasp_height_m,
            pregrasp_back_m: traits.pregrasp_back_m,
            speed_m_per_s: traits.reach_speed_m_per_s,
            carry_speed_m_per_s: traits.carry_speed_m_per_s,
            close_s: traits.close_s,
            settle_s: traits.hesitate_s,
            descend_s: traits.descend_s,
            grasp_coupling_m: Some((traits.preclose_far_m, traits.preclose_far_m - PRECLOSE_HALF_M)),
            pursuit: Some(Pursuit { lead_fraction: traits.lead_fraction, max_lead_m: traits.max_lead_m }),
            ..base
        }
    }
}

/// The simulated person. Create one per thread; [`reset`](Self::reset) it at the start of every
/// episode, then call [`act`](Self::act) once per step.
#[derive(Debug)]
pub struct HumanDemonstrator {
    model: AdroitModel,
    human: HumanModel,
    plan: ScriptedDemonstrator,
    traits: HumanTraits,
    rng: Rng,
    tremor_m: [f64; 3],
    overshoot_m: [f64; 3],
    carry_from_m: Option<[f64; 3]>,
}

impl HumanDemonstrator {
    /// A person from the population `human` (traits drawn at each [`reset`](Self::reset)).
    pub fn new(model: &AdroitModel, human: HumanModel) -> Self {
        let mut rng = human_stream(0, 0);
        let traits = human.draw(&mut rng);
        HumanDemonstrator {
            plan: Self::plan_for(model, &human, &traits),
            model: model.clone(),
            human,
            traits,
            rng,
            tremor_m: [0.0; 3],
            overshoot_m: [0.0; 3],
            carry_from_m: None,
        }
    }

    fn plan_for(model: &AdroitModel, human: &HumanModel, traits: &HumanTraits) -> ScriptedDemonstrator {
        let mut plan = ScriptedDemonstrator::with_params(model, human.params(traits));
        *plan.tracker_mut() = JointTracker::new(model);
        *plan.grasp_tracker_mut() = JointTracker::new(model);
        plan
    }

    /// Starts a new episode with a new person drawn from `rng` (use [`human_stream`]). `env` must
    /// already be reset to the episode's initial state.
    pub fn reset(&mut self, env: &RelocateEnv, mut rng: Rng) {
        self.traits = self.human.draw(&mut rng);
        self.rng = rng;
        self.plan = Self::plan_for(&self.model, &self.human, &self.traits);
        self.plan.reset(env);
        self.tremor_m = [0.0; 3];
        self.overshoot_m = [0.0; 3];
        self.carry_from_m = None;
    }

    /// This episode's person.
    pub fn traits(&self) -> &HumanTraits {
        &self.traits
    }

    /// The pose the person's hand held at the last [`act`](Self::act) (30 joints, m and rad):
    /// what a glove reads and what a Leap frame renders.
    pub fn joint_targets(&self) -> [f64; ACT_DIM] {
        self.plan.joint_targets()
    }

    /// The plan's current phase.
    pub fn phase(&self) -> Phase {
        self.plan.phase()
    }

    /// Drops followed by a new grasp this episode.
    pub fn regrasps(&self) -> usize {
        self.plan.regrasps()
    }

    /// Looks at the scene, moves the hand, and returns the glove condition's action (the
    /// tracker's action toward the new pose).
    pub fn act(&mut self, env: &RelocateEnv) -> Action {
        let palm = env.mj_data().site_xpos()[self.model.ids().grasp_site];
        let phase = self.plan.phase();
        let progress = self.plan.segment_progress();

        // The path's bow on the moves between waypoints.
        let bow = match phase {
            Phase::Reach | Phase::Carry => (std::f64::consts::PI * progress).sin(),
            _ => 0.0,
        };
        // Overshoot: the carry heads past the target along its direction, then comes back.
        match phase {
            Phase::Carry => {
                let from = *self.carry_from_m.get_or_insert(palm);
                let dir = sub(self.plan.waypoint_m(env), from);
                let len = norm(dir).max(1e-9);
                let s = smoothstep(progress);
                self.overshoot_m = std::array::from_fn(|k| dir[k] / len * self.traits.overshoot_m * s);
            }
            Phase::Hold => {
                let decay = (-STEP_S / OVERSHOOT_RETURN_S).exp();
                self.overshoot_m = self.overshoot_m.map(|o| o * decay);
            }
            _ => {
                self.carry_from_m = None;
                self.overshoot_m = [0.0; 3];
            }
        }
        // Tremor (Ornstein–Uhlenbeck, stationary standard deviation `tremor_m`).
        let a = (-STEP_S / self.traits.tremor_s).exp();
        let b = self.traits.tremor_m * (1.0 - a * a).sqrt();
        for t in self.tremor_m.iter_mut() {
            *t = a * *t + b * self.rng.normal();
        }

        let offset: [f64; 3] =
            std::array::from_fn(|k| bow * self.traits.bow_m[k] + self.overshoot_m[k] + self.tremor_m[k]);
        self.plan.set_palm_offset(offset);
        self.plan.act(env)
    }
}

fn smoothstep(x: f64) -> f64 {
    let x = x.clamp(0.0, 1.0);
    x * x * (3.0 - 2.0 * x)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn skill_scales_the_spread_of_the_traits() {
        let spread = |skill: f64| {
            let m = HumanModel { skill };
            let speeds: Vec<f64> = (0..400).map(|i| m.draw(&mut human_stream(1, i)).reach_speed_m_per_s).collect();
            let mean = speeds.iter().sum::<f64>() / speeds.len() as f64;
            let var = speeds.iter().map(|s| (s - mean).powi(2)).sum::<f64>() / speeds.len() as f64;
            (mean, var.sqrt() / mean)
        };
        let (fast, steady) = spread(1.0);
        let (slow, wobbly) = spread(0.2);
        assert!(fast > slow + 0.3, "skill 1 reaches at {fast:.2} m/s, skill 0.2 at {slow:.2}");
        assert!(wobbly > 2.0 * steady, "speed spread {wobbly:.3} (skill 0.2) vs {steady:.3} (skill 1)");
    }

    #[test]
    fn the_same_seed_and_index_give_the_same_person() {
        let m = HumanModel::default();
        assert_eq!(m.draw(&mut human_stream(4, 7)), m.draw(&mut human_stream(4, 7)));
        assert_ne!(m.draw(&mut human_stream(4, 7)), m.draw(&mut human_stream(4, 8)));
        assert_ne!(human_stream(4, 7).next_u64(), Rng::substream(4, 7).next_u64());
    }

    #[test]
    fn skill_outside_zero_to_one_is_refused() {
        assert_eq!(HumanModel { skill: 1.5 }.validate(), Err(HumanError::Skill { skill: 1.5 }));
        assert_eq!(
            HumanModel { skill: 1.5 }.validate().unwrap_err().to_string(),
            "skill = 1.5 must be a number in [0, 1]"
        );
        assert!(HumanModel { skill: f64::NAN }.validate().is_err());
        assert!(HumanModel { skill: 0.0 }.validate().is_ok());
    }
}
