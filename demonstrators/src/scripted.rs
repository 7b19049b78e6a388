//! [`ScriptedDemonstrator`]: a privileged reach → descend → grasp → lift → carry → hold controller
//! for the relocate task, the simulated demonstrator that gives corrective demos where a policy
//! fails and drives the project's own fixture recording.
//!
//! It reads what a policy cannot: the ball's and the target's world positions, the palm site
//! `S_grasp`, joint positions and velocities. Each step it plans a palm point (minimum-jerk
//! segments between waypoints relative to the ball and the target), solves the arm's six joints
//! for it with a small damped least-squares IK on a kinematics-only copy of the model, and sets the
//! fingers to a pre-shape or to a power grasp. The result is a full *joint target* (30 values in
//! joint units, see [`ScriptedDemonstrator::joint_targets`]) plus the normalised [`Action`] that
//! makes this environment's servos reach it ([`JointTracker`]).
//!
//! # Layout
//!
//! - this module: [`ScriptedDemonstrator`], the controller — its state, the phase transitions and
//!   each step's palm reference, fingers, IK and action.
//! - [`params`]: [`ScriptedParams`], [`Pursuit`] and the expert's two finger postures.
//! - [`plan`]: the [`Phase`]s, the waypoints relative to ball and target, and the minimum-jerk
//!   segments between them.
//! - `ik` (private): the damped least-squares palm IK over the six arm joints.
//! - [`episode`]: whole episodes ([`ScriptedEpisode`]) and parallel evaluation
//!   ([`evaluate_scripted`]).
//!
//! The finger postures and the palm-to-ball grasp offset come from logging the DAPG expert policy
//! (`data/policies/dapg-relocate-v0-policy.json`, mean actions): its finger/thumb controls and
//! its palm − ball offset while it holds the ball (step 180 of its successful episodes among 30
//! original-space states, seed 2), and its finger positions on the way to the ball.
//!
//! Why its velocity gain is small until the ball is in hand: the demonstrations are there to be
//! cloned, and a policy sees joint positions but no velocities (the 39-d observation). With
//! near-critical damping ([`JointTracker::near_critical`]) throughout, most of each arm action is
//! `−kd·q̇`, which no policy can reproduce: behaviour cloning on 30 restrictive-space demos
//! (100 epochs) succeeded on 0–3 of 50 restrictive-space episodes (4 BC seeds). Reaching,
//! descending and closing now use [`JointTracker::new`] (a tenth of that velocity gain, no damping
//! feed-forward); lifting, carrying and holding keep near-critical damping, which keeps the ball in
//! hand. Measured with 6 BC seeds: 1–14 of 50 (mean 6.7), while the script succeeds on 199 and 196
//! of 200 full-space states (seeds 1, 3). Low gains throughout clone best (mean 15.5 of 50 over 8
//! seeds) but drop the script to 183–188 of 200 and to 7 of 10 on the states the expert fails, too
//! few for corrective demonstrations.

pub mod episode;
mod ik;
pub mod params;
pub mod plan;

use retarget::linalg::{add, norm, sub};
use sim::tracker::{ARM, ARM_WRIST};
use sim::{ACT_DIM, Action, AdroitModel, JointTracker, ModelIds, RelocateEnv, Rng, STEP_S};

pub use self::episode::{ScriptedEpisode, ScriptedResult, evaluate_scripted, run_scripted_episode};
use self::ik::PalmIk;
pub use self::params::{GRASP_FINGERS_RAD, PRESHAPE_FINGERS_RAD, Pursuit, ScriptedParams};
pub use self::plan::Phase;
use self::plan::{Segment, blend, steps_of};

/// The privileged scripted demonstrator. Create one per thread; [`reset`](Self::reset) it at the
/// start of every episode, then call [`act`](Self::act) once per step with the environment.
#[derive(Debug)]
pub struct ScriptedDemonstrator {
    params: ScriptedParams,
    ids: ModelIds,
    ik: PalmIk,
    tracker: JointTracker,
    /// The tracker once the ball is in hand (lift, carry, hold): near-critical damping.
    grasp_tracker: JointTracker,
    noise: Option<(Rng, f64)>,
    step: usize,
    phase: Phase,
    phase_start: usize,
    segment: Segment,
    palm_ref: [f64; 3],
    hold_offset: [f64; 3],
    hold_correction: [f64; 3],
    target: [f64; ACT_DIM],
    fingers_from: [f64; 22],
    regrasps: usize,
    /// Added to the palm reference before the IK (see [`Self::set_palm_offset`]).
    palm_offset: [f64; 3],
    /// How far the hand has closed from the pre-shape toward the grasp (0..1).
    closure: f64,
    /// `closure` when the close phase began.
    closure_at_close: f64,
}

impl ScriptedDemonstrator {
    /// A demonstrator with the default parameters.
    pub fn new(model: &AdroitModel) -> Self {
        Self::with_params(model, ScriptedParams::default())
    }

    /// A demonstrator with explicit parameters.
    pub fn with_params(model: &AdroitModel, params: ScriptedParams) -> Self {
        let ik = PalmIk::new(model, params.arty_max_m);
        let seg = Segment { from: [0.0; 3], start_step: 0, steps: 1 };
        ScriptedDemonstrator {
            ids: model.ids(),
            ik,
            tracker: JointTracker::new(model),
            grasp_tracker: JointTracker::near_critical(model),
            noise: None,
            step: 0,
            phase: Phase::Reach,
            phase_start: 0,
            segment: seg,
            palm_ref: [0.0; 3],
            hold_offset: params.grasp_offset_m,
            hold_correction: [0.0; 3],
            target: [0.0; ACT_DIM],
            fingers_from: PRESHAPE_FINGERS_RAD,
            regrasps: 0,
            palm_offset: [0.0; 3],
            closure: 0.0,
            closure_at_close: 0.0,
            params,
        }
    }

    /// Adds Gaussian noise of standard deviation `std` (in normalised action units) to every
    /// action, drawn from `rng` (seed it per episode, e.g. `Rng::substream(seed, i)`).
    pub fn with_action_noise(mut self, std: f64, rng: Rng) -> Self {
        self.noise = Some((rng, std));
        self
    }

    /// The joint tracker of the reach, descend and close phases (its gains can be changed); the
    /// grasped phases use [`JointTracker::near_critical`].
    pub fn tracker_mut(&mut self) -> &mut JointTracker {
        &mut self.tracker
    }

    /// The tracker of the grasped phases (lift, carry, hold); [`JointTracker::near_critical`]
    /// unless replaced.
    pub fn grasp_tracker_mut(&mut self) -> &mut JointTracker {
        &mut self.grasp_tracker
    }

    /// The parameters in use.
    pub fn params(&self) -> &ScriptedParams {
        &self.params
    }

    /// An offset (world, m) added to the palm reference before the IK from the next
    /// [`act`](Self::act) on, until changed: how a layer above the plan (a simulated person's
    /// path curvature, tremor and corrections) moves the hand without replanning.
    pub fn set_palm_offset(&mut self, offset_m: [f64; 3]) {
        self.palm_offset = offset_m;
    }

    /// Share of the current phase's planned segment that has elapsed, in [0, 1] (1 while
    /// holding and once a segment's time is up).
    pub fn segment_progress(&self) -> f64 {
        let done = self.step.saturating_sub(self.segment.start_step) as f64;
        (done / self.segment.steps.max(1) as f64).min(1.0)
    }

    /// The palm-site point the plan heads for in the current phase (world, m), before any offset.
    pub fn waypoint_m(&self, env: &RelocateEnv) -> [f64; 3] {
        match self.phase {
            Phase::Reach => self.reach_point(env),
            Phase::Descend | Phase::Close => self.grasp_point(env),
            Phase::Lift => {
                let mut up = self.segment.from;
                up[2] += self.params.lift_height_m;
                up
            }
            Phase::Carry | Phase::Hold => add(self.points(env).2, self.hold_offset),
        }
    }

    /// Starts a new episode. `env` must already be reset to the episode's initial state (the
    /// script starts from the hand's configuration there).
    pub fn reset(&mut self, env: &RelocateEnv) {
        self.step = 0;
        self.phase = Phase::Reach;
        self.phase_start = 0;
        self.hold_offset = self.params.grasp_offset_m;
        self.hold_correction = [0.0; 3];
        self.regrasps = 0;
        self.palm_offset = [0.0; 3];
        self.closure = 0.0;
        let q = env.qpos();
        self.target.copy_from_slice(&q[..ACT_DIM]);
        self.fingers_from.copy_from_slice(&q[ARM_WRIST..ACT_DIM]);
        let palm = self.points(env).1;
        self.palm_ref = palm;
        self.segment = self.move_from(palm, self.reach_point(env), 0, self.params.speed_m_per_s);
    }

    /// The current phase.
    pub fn phase(&self) -> Phase {
        self.phase
    }

    /// How many times the ball was dropped and grasped again this episode.
    pub fn regrasps(&self) -> usize {
        self.regrasps
    }

    /// The joint configuration commanded at the last [`act`](Self::act) (30 values in qpos
    /// order, m or rad): what a hand-frame synthesizer should render.
    pub fn joint_targets(&self) -> [f64; ACT_DIM] {
        self.target
    }

    /// The palm-site reference point of the last step (world, m).
    pub fn palm_reference_m(&self) -> [f64; 3] {
        self.palm_ref
    }

    /// (ball, palm site, target) world positions.
    fn points(&self, env: &RelocateEnv) -> ([f64; 3], [f64; 3], [f64; 3]) {
        plan::points(env, &self.ids)
    }

    fn grasp_point(&self, env: &RelocateEnv) -> [f64; 3] {
        plan::grasp_point(self.points(env).0, &self.params)
    }

    fn reach_point(&self, env: &RelocateEnv) -> [f64; 3] {
        plan::reach_point(self.points(env).0, &self.params)
    }

    fn move_from(&self, from: [f64; 3], to: [f64; 3], step: usize, speed_m_per_s: f64) -> Segment {
        Segment::moving(from, to, step, speed_m_per_s, self.params.min_move_s)
    }

    fn enter(&mut self, phase: Phase, segment: Segment) {
        self.phase = phase;
        self.phase_start = self.step;
        self.segment = segment;
    }

    /// Chooses this step's action from the environment's current state and advances the script.
    pub fn act(&mut self, env: &RelocateEnv) -> Action {
        let seen = self.points(env);
        self.advance_phase(env, seen);
        let fingers = self.steer(env, seen);
        let (q, vel) = self.solve_arm(fingers);
        self.target = q;
        self.step += 1;

        let tracker = if matches!(self.phase, Phase::Lift | Phase::Carry | Phase::Hold) {
            &self.grasp_tracker
        } else {
            &self.tracker
        };
        let mut action = tracker.action(env, &self.target, &vel);
        if let Some((rng, std)) = self.noise.as_mut() {
            for a in action.0.iter_mut() {
                *a = (*a + *std * rng.normal()).clamp(-1.0, 1.0);
            }
        }
        action
    }

    /// The phase transitions of this step, from the (ball, palm, target) positions `seen`.
    fn advance_phase(&mut self, env: &RelocateEnv, (ball, palm, target): ([f64; 3], [f64; 3], [f64; 3])) {
        let p = self.params.clone();
        let t = self.step;
        let in_phase = t - self.phase_start;
        let seg = |s: &Self, secs: f64| Segment::lasting(s.palm_ref, t, secs);
        let wait = self.segment.steps + steps_of(p.arrive_timeout_s);

        match self.phase {
            Phase::Reach => {
                let to = self.reach_point(env);
                if self.segment.done(t) && (norm(sub(palm, to)) < 2.0 * p.arrive_tolerance_m || in_phase > wait) {
                    let s = seg(self, p.descend_s);
                    self.enter(Phase::Descend, s);
                }
            }
            Phase::Descend => {
                let to = self.grasp_point(env);
                if self.segment.done(t) && (norm(sub(palm, to)) < p.arrive_tolerance_m || in_phase > wait) {
                    let s = seg(self, 0.0);
                    self.enter(Phase::Close, s);
                }
            }
            Phase::Close => {
                if in_phase >= steps_of(p.close_s + p.settle_s) {
                    self.hold_offset = sub(palm, ball);
                    let s = seg(self, p.lift_s);
                    self.enter(Phase::Lift, s);
                }
            }
            Phase::Lift | Phase::Carry | Phase::Hold => {
                let in_hand = sub(palm, ball);
                if norm(sub(in_hand, self.hold_offset)) > p.drop_distance_m {
                    // Dropped: open and start over from where the hand is.
                    self.regrasps += 1;
                    self.fingers_from.copy_from_slice(&self.target[ARM_WRIST..]);
                    let s = self.move_from(self.palm_ref, self.reach_point(env), t, p.speed_m_per_s);
                    self.enter(Phase::Reach, s);
                } else if self.phase == Phase::Lift && self.segment.done(t) {
                    let goal = add(target, self.hold_offset);
                    let s = self.move_from(self.palm_ref, goal, t, p.carry_speed_m_per_s);
                    self.enter(Phase::Carry, s);
                } else if self.phase == Phase::Carry && self.segment.done(t) {
                    self.enter(Phase::Hold, self.segment);
                }
            }
        }
    }

    /// Moves the palm reference for the current phase — the planned point, or in pursuit the
    /// seen palm led toward the phase's (offset) waypoint — and returns the fingers' targets.
    fn steer(&mut self, env: &RelocateEnv, (ball, palm, target): ([f64; 3], [f64; 3], [f64; 3])) -> [f64; 22] {
        let p = self.params.clone();
        let t = self.step;
        let pursue = |s: &Self, planned: [f64; 3], goal: [f64; 3]| -> [f64; 3] {
            match s.params.pursuit {
                None => planned,
                Some(ps) => {
                    let e = sub(add(goal, s.palm_offset), palm);
                    let scale = ps.lead_fraction.min(ps.max_lead_m / norm(e).max(1e-9));
                    std::array::from_fn(|k| palm[k] + scale * e[k])
                }
            }
        };
        let in_phase = t - self.phase_start;
        match self.phase {
            Phase::Reach => {
                let goal = self.reach_point(env);
                self.palm_ref = pursue(self, self.segment.point(t, goal), goal);
                self.closure = 0.0;
                let w = (in_phase as f64 / steps_of(0.15) as f64).min(1.0);
                blend(&self.fingers_from, &PRESHAPE_FINGERS_RAD, w)
            }
            Phase::Descend => {
                let goal = self.grasp_point(env);
                self.palm_ref = pursue(self, self.segment.point(t, goal), goal);
                if let Some((far, near)) = p.grasp_coupling_m {
                    let x = ((far - norm(sub(palm, goal))) / (far - near).max(1e-6)).clamp(0.0, 2.0) / 2.0;
                    self.closure = self.closure.max(x * x * (3.0 - 2.0 * x));
                }
                blend(&PRESHAPE_FINGERS_RAD, &GRASP_FINGERS_RAD, self.closure)
            }
            Phase::Close => {
                // From where descending left the hand (0 for the script), in the same time.
                if in_phase == 0 {
                    self.closure_at_close = self.closure;
                }
                let w = in_phase as f64 / steps_of(p.close_s) as f64;
                self.closure = (self.closure_at_close + w).min(1.0);
                blend(&PRESHAPE_FINGERS_RAD, &GRASP_FINGERS_RAD, self.closure)
            }
            Phase::Lift => {
                let mut up = self.segment.from;
                up[2] += p.lift_height_m;
                self.palm_ref = pursue(self, self.segment.point(t, up), up);
                GRASP_FINGERS_RAD
            }
            Phase::Carry => {
                let goal = add(target, self.hold_offset);
                self.palm_ref = pursue(self, self.segment.point(t, goal), goal);
                GRASP_FINGERS_RAD
            }
            Phase::Hold => {
                let err = sub(target, ball);
                for (c, e) in self.hold_correction.iter_mut().zip(err) {
                    *c = (*c + p.hold_gain_per_s * STEP_S * e).clamp(-p.hold_correction_max_m, p.hold_correction_max_m);
                }
                let goal = add(add(target, self.hold_offset), self.hold_correction);
                self.palm_ref = pursue(self, goal, goal);
                GRASP_FINGERS_RAD
            }
        }
    }

    /// The joint target of this step — the last one with the wrist and `fingers` set and the arm
    /// solved for the palm reference — and the arm's velocity toward it (joint units per second).
    fn solve_arm(&mut self, fingers: [f64; 22]) -> ([f64; ACT_DIM], [f64; ACT_DIM]) {
        let p = &self.params;
        let t = self.step;
        let mut q = self.target;
        q[6] = p.wrist_rad[0];
        q[7] = p.wrist_rad[1];
        q[ARM_WRIST..].copy_from_slice(&fingers);
        let (weight, nominal_rot) = match self.phase {
            Phase::Reach | Phase::Descend | Phase::Close => (&p.grasp_ik_weight, p.nominal_arm_rot_rad),
            // While carrying, the posture pull keeps only the yaw and roll; pitch is free.
            Phase::Lift | Phase::Carry | Phase::Hold => {
                (&p.carry_ik_weight, [q[3], p.nominal_arm_rot_rad[1], p.nominal_arm_rot_rad[2]])
            }
        };
        // In pursuit the offset moved the waypoint already.
        let aim = if p.pursuit.is_some() { self.palm_ref } else { add(self.palm_ref, self.palm_offset) };
        self.ik.solve(aim, nominal_rot, weight, &mut q, 4);
        let vel: [f64; ACT_DIM] =
            std::array::from_fn(|j| if j < ARM && t > 0 { (q[j] - self.target[j]) / STEP_S } else { 0.0 });
        (q, vel)
    }
}
