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

use std::sync::Arc;

use mujoco_rs::prelude::*;
use serde::Serialize;

use crate::env::{Action, RelocateEnv};
use crate::model::{AdroitModel, ModelIds};
use crate::rng::Rng;
use crate::rollout::{EpisodeResult, Trajectory, parallel_map};
use crate::state::InitState;
use crate::tracker::JointTracker;
use crate::tracker::{ARM, ARM_WRIST};
use crate::{ACT_DIM, NQ, STEP_S, SimError};

/// The power grasp the expert closes on the ball: its mean finger, little-finger and thumb
/// *controls* (joint units, qpos indices 8..30) while holding the ball (see the module docs).
/// Controls, not positions: the ball stops the fingers short of them, and the difference is the
/// grip (finger servos have kp = 1).
pub const GRASP_FINGERS_RAD: [f64; 22] = [
    -0.01, 0.80, 0.86, 1.14, // FFJ3..0
    0.13, 0.79, 0.93, 0.81, // MFJ3..0
    -0.08, 0.46, 0.99, 1.04, // RFJ3..0
    0.68, -0.27, 0.72, 1.51, 1.09, // LFJ4..0
    0.77, 1.18, 0.21, -0.28, -0.53, // THJ4..0
];

/// The open hand while reaching: fingers lightly flexed, thumb swung out (the expert's joint
/// positions on its way to the ball, about 0.25 s into an original-space episode, rounded).
pub const PRESHAPE_FINGERS_RAD: [f64; 22] = [
    0.25, 0.45, 0.15, 0.05, // FFJ3..0
    0.05, 0.10, 0.25, 0.15, // MFJ3..0
    -0.15, 0.05, 0.45, 0.35, // RFJ3..0
    0.05, -0.30, 0.05, 0.30, 0.25, // LFJ4..0
    -1.00, 0.50, 0.15, 0.15, -0.05, // THJ4..0
];

/// Tunable parameters of the script (lengths in metres, times in seconds).
#[derive(Debug, Clone, PartialEq)]
pub struct ScriptedParams {
    /// Palm site − ball centre when grasped (world frame): the expert's mean while holding.
    pub grasp_offset_m: [f64; 3],
    /// Height of the pre-grasp point above the grasp point.
    pub pregrasp_height_m: f64,
    /// How far the pre-grasp point lies behind the grasp point (toward the arm, −y), so the
    /// fingers come down in front of the ball instead of landing on it.
    pub pregrasp_back_m: f64,
    /// Mean palm speed while reaching.
    pub speed_m_per_s: f64,
    /// Mean palm speed while carrying the ball.
    pub carry_speed_m_per_s: f64,
    /// The palm counts as arrived at a waypoint within this distance.
    pub arrive_tolerance_m: f64,
    /// Longest wait for the palm to arrive after its reference has (then the script goes on).
    pub arrive_timeout_s: f64,
    /// Shortest reach or carry segment.
    pub min_move_s: f64,
    /// Descent from the pre-grasp point to the grasp point.
    pub descend_s: f64,
    /// Closing the fingers from the pre-shape to the grasp.
    pub close_s: f64,
    /// Extra time holding still after closing, before lifting.
    pub settle_s: f64,
    /// Straight-up lift before the carry starts.
    pub lift_height_m: f64,
    /// Duration of that lift.
    pub lift_s: f64,
    /// Gain (1/s) of the integral correction that pulls the ball onto the target while holding.
    pub hold_gain_per_s: f64,
    /// Limit of that correction.
    pub hold_correction_max_m: f64,
    /// Arm rotations (ARRx ARRy ARRz) the IK prefers while grasping. ARRx pitches the hand down;
    /// 0.235 rad puts the palm site at the ball's centre height with the vertical slide at 0.
    pub nominal_arm_rot_rad: [f64; 3],
    /// IK cost of moving each arm joint while reaching and grasping: the rotations cost more, so
    /// the slides position the palm and the hand keeps the orientation it grasps with.
    pub grasp_ik_weight: [f64; ARM],
    /// IK cost per arm joint while lifting, carrying and holding: the vertical slide costs more,
    /// because its servo barely lifts the arm against gravity; pitching the arm (ARRx) lifts.
    pub carry_ik_weight: [f64; ARM],
    /// Wrist (WRJ1 WRJ0) target throughout.
    pub wrist_rad: [f64; 2],
    /// Highest ARTy (vertical slide) target: near its 0.2 m limit the servo cannot hold the arm up.
    pub arty_max_m: f64,
    /// Ball further than this from its grasped place in the hand counts as dropped (then regrasp).
    pub drop_distance_m: f64,
    /// How the palm reference moves: `None` along the planned minimum-jerk segments (the
    /// script), or by visual pursuit of each waypoint from where the palm is seen ([`Pursuit`]).
    pub pursuit: Option<Pursuit>,
    /// Reach-to-grasp coupling: while descending, the hand starts closing as the palm nears the
    /// grasp point — not at all at the first distance (m), halfway at the second — and the close
    /// goes on from there. `None`: the hand stays open until the close phase (the script).
    pub grasp_coupling_m: Option<(f64, f64)>,
}

/// Visual pursuit: each step the palm reference is the palm as seen plus a share of the way to
/// the current waypoint, capped — a hand that heads for what it looks at, so the command is a
/// function of where the palm, ball and target are (what a policy observes too) rather than of
/// the time since a segment started.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pursuit {
    /// Share of the distance to the waypoint the reference leads the palm by.
    pub lead_fraction: f64,
    /// Longest lead (m).
    pub max_lead_m: f64,
}

impl Default for ScriptedParams {
    fn default() -> Self {
        ScriptedParams {
            grasp_offset_m: [0.005, -0.033, 0.0],
            pregrasp_height_m: 0.06,
            pregrasp_back_m: 0.03,
            speed_m_per_s: 1.5,
            carry_speed_m_per_s: 1.5,
            arrive_tolerance_m: 0.015,
            arrive_timeout_s: 0.1,
            min_move_s: 0.15,
            descend_s: 0.1,
            close_s: 0.1,
            settle_s: 0.03,
            lift_height_m: 0.03,
            lift_s: 0.08,
            hold_gain_per_s: 3.0,
            hold_correction_max_m: 0.05,
            nominal_arm_rot_rad: [0.235, 0.0, 0.05],
            grasp_ik_weight: [1.0, 1.0, 1.0, 6.0, 6.0, 6.0],
            carry_ik_weight: [1.0, 6.0, 1.0, 1.0, 6.0, 6.0],
            wrist_rad: [0.07, -0.03],
            arty_max_m: 0.17,
            drop_distance_m: 0.06,
            pursuit: None,
            grasp_coupling_m: None,
        }
    }
}

/// What the script is doing.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Phase {
    /// Moving the open hand to the pre-grasp point above the ball.
    Reach,
    /// Lowering the palm onto the ball.
    Descend,
    /// Closing the fingers and thumb around the ball.
    Close,
    /// Lifting the ball straight up.
    Lift,
    /// Carrying the ball to the target.
    Carry,
    /// Holding the ball at the target until the episode ends.
    Hold,
}

/// A minimum-jerk segment of the palm reference from `from` toward a (possibly moving) end point.
#[derive(Debug, Clone, Copy)]
struct Segment {
    from: [f64; 3],
    start_step: usize,
    steps: usize,
}

impl Segment {
    fn point(&self, step: usize, to: [f64; 3]) -> [f64; 3] {
        let tau = ((step.saturating_sub(self.start_step)) as f64 / self.steps.max(1) as f64).min(1.0);
        let s = tau * tau * tau * (10.0 - 15.0 * tau + 6.0 * tau * tau);
        std::array::from_fn(|k| self.from[k] + s * (to[k] - self.from[k]))
    }

    fn done(&self, step: usize) -> bool {
        step >= self.start_step + self.steps
    }
}

/// Damped least-squares IK of the palm site over the six arm joints, on a kinematics-only
/// `MjData` (forward kinematics + `mj_comPos` only, no collisions or dynamics).
#[derive(Debug)]
struct PalmIk {
    data: MjData<Arc<MjModel>>,
    site: usize,
    lo: [f64; ARM],
    hi: [f64; ARM],
}

/// Share of the distance to the nominal rotation covered per IK iteration (null space).
const IK_POSTURE_RATE: f64 = 0.2;

impl PalmIk {
    fn new(model: &AdroitModel, arty_max_m: f64) -> Self {
        let data = MjData::new(Arc::clone(&model.model));
        let range = model.joint_range();
        let margin = 0.01;
        let mut lo = [0.0; ARM];
        let mut hi = [0.0; ARM];
        for j in 0..ARM {
            lo[j] = range[j].0 + if j == 1 { 0.0 } else { margin };
            hi[j] = range[j].1 - margin;
        }
        hi[1] = hi[1].min(arty_max_m);
        PalmIk { data, site: model.ids.grasp_site, lo, hi }
    }

    /// Palm site position at hand configuration `q` (30 joints).
    fn palm_at(&mut self, q: &[f64; ACT_DIM]) -> [f64; 3] {
        let qpos = self.data.qpos_mut();
        qpos[..ACT_DIM].copy_from_slice(q);
        qpos[ACT_DIM..].fill(0.0);
        self.data.kinematics();
        self.data.com_pos();
        self.data.site_xpos()[self.site]
    }

    /// Moves `q[..6]` so the palm site approaches `target`; returns the remaining distance.
    fn solve(
        &mut self,
        target: [f64; 3],
        nominal_rot: [f64; 3],
        weight: &[f64; ARM],
        q: &mut [f64; ACT_DIM],
        iters: usize,
    ) -> f64 {
        let mut err = f64::INFINITY;
        for _ in 0..iters {
            let p = self.palm_at(q);
            let e: [f64; 3] = std::array::from_fn(|k| target[k] - p[k]);
            err = norm(&e);
            if err < 1e-5 {
                break;
            }
            let (jp, _) = self.data.jac_site(true, false, self.site);
            let nv = NQ;
            let jac = |r: usize, c: usize| jp[r * nv + c];
            // Posture step toward the nominal rotations, projected out of the palm task below.
            let mut post = [0.0; ARM];
            for k in 0..3 {
                post[3 + k] = IK_POSTURE_RATE * (nominal_rot[k] - q[3 + k]);
            }
            let mut free = [true; ARM];
            let mut dq = [0.0; ARM];
            for _ in 0..ARM {
                // Remaining task error after the fixed joints' and posture's contributions.
                let mut rem = e;
                for j in 0..ARM {
                    let d = if free[j] { post[j] } else { dq[j] };
                    for (r, v) in rem.iter_mut().enumerate() {
                        *v -= jac(r, j) * d;
                    }
                }
                let mut a = [[0.0; 3]; 3];
                for (r, row) in a.iter_mut().enumerate() {
                    for (c, cell) in row.iter_mut().enumerate() {
                        *cell = (0..ARM).filter(|&j| free[j]).map(|j| jac(r, j) * jac(c, j) / weight[j]).sum();
                    }
                    row[r] += 1e-6;
                }
                let x = solve3(&a, &rem);
                let mut clamped = false;
                for j in 0..ARM {
                    if !free[j] {
                        continue;
                    }
                    dq[j] = post[j] + (0..3).map(|r| jac(r, j) * x[r]).sum::<f64>() / weight[j];
                    let next = q[j] + dq[j];
                    if next < self.lo[j] || next > self.hi[j] {
                        dq[j] = next.clamp(self.lo[j], self.hi[j]) - q[j];
                        free[j] = false;
                        clamped = true;
                    }
                }
                if !clamped {
                    break;
                }
            }
            for j in 0..ARM {
                q[j] = (q[j] + dq[j]).clamp(self.lo[j], self.hi[j]);
            }
        }
        err
    }
}

/// Solves the symmetric positive-definite 3×3 system `a·x = b` (Cramer's rule).
fn solve3(a: &[[f64; 3]; 3], b: &[f64; 3]) -> [f64; 3] {
    let det = |m: &[[f64; 3]; 3]| {
        m[0][0] * (m[1][1] * m[2][2] - m[1][2] * m[2][1]) - m[0][1] * (m[1][0] * m[2][2] - m[1][2] * m[2][0])
            + m[0][2] * (m[1][0] * m[2][1] - m[1][1] * m[2][0])
    };
    let d = det(a);
    if d.abs() < 1e-18 {
        return [0.0; 3];
    }
    std::array::from_fn(|k| {
        let mut m = *a;
        for r in 0..3 {
            m[r][k] = b[r];
        }
        det(&m) / d
    })
}

pub(crate) fn norm(v: &[f64; 3]) -> f64 {
    (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt()
}

pub(crate) fn sub(a: &[f64; 3], b: &[f64; 3]) -> [f64; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

fn add(a: &[f64; 3], b: &[f64; 3]) -> [f64; 3] {
    [a[0] + b[0], a[1] + b[1], a[2] + b[2]]
}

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
            ids: model.ids,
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
            Phase::Carry | Phase::Hold => add(&self.points(env).2, &self.hold_offset),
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
        let d = env.mj_data();
        let sites = d.site_xpos();
        (d.xpos()[self.ids.obj_body], sites[self.ids.grasp_site], sites[self.ids.target_site])
    }

    fn grasp_point(&self, env: &RelocateEnv) -> [f64; 3] {
        add(&self.points(env).0, &self.params.grasp_offset_m)
    }

    fn reach_point(&self, env: &RelocateEnv) -> [f64; 3] {
        let mut p = self.grasp_point(env);
        p[1] -= self.params.pregrasp_back_m;
        p[2] += self.params.pregrasp_height_m;
        p
    }

    fn move_from(&self, from: [f64; 3], to: [f64; 3], step: usize, speed_m_per_s: f64) -> Segment {
        let secs = (norm(&sub(&to, &from)) / speed_m_per_s).max(self.params.min_move_s);
        Segment { from, start_step: step, steps: (secs / STEP_S).round() as usize }
    }

    fn steps_of(secs: f64) -> usize {
        (secs / STEP_S).round().max(1.0) as usize
    }

    fn enter(&mut self, phase: Phase, segment: Segment) {
        self.phase = phase;
        self.phase_start = self.step;
        self.segment = segment;
    }

    /// Chooses this step's action from the environment's current state and advances the script.
    pub fn act(&mut self, env: &RelocateEnv) -> Action {
        let (ball, palm, target) = self.points(env);
        let p = self.params.clone();
        let t = self.step;
        let in_phase = t - self.phase_start;
        let seg = |s: &Self, secs: f64| Segment { from: s.palm_ref, start_step: t, steps: Self::steps_of(secs) };
        let wait = self.segment.steps + Self::steps_of(p.arrive_timeout_s);

        // Phase transitions.
        match self.phase {
            Phase::Reach => {
                let to = self.reach_point(env);
                if self.segment.done(t) && (norm(&sub(&palm, &to)) < 2.0 * p.arrive_tolerance_m || in_phase > wait) {
                    let s = seg(self, p.descend_s);
                    self.enter(Phase::Descend, s);
                }
            }
            Phase::Descend => {
                let to = self.grasp_point(env);
                if self.segment.done(t) && (norm(&sub(&palm, &to)) < p.arrive_tolerance_m || in_phase > wait) {
                    let s = seg(self, 0.0);
                    self.enter(Phase::Close, s);
                }
            }
            Phase::Close => {
                if in_phase >= Self::steps_of(p.close_s + p.settle_s) {
                    self.hold_offset = sub(&palm, &ball);
                    let s = seg(self, p.lift_s);
                    self.enter(Phase::Lift, s);
                }
            }
            Phase::Lift | Phase::Carry | Phase::Hold => {
                let in_hand = sub(&palm, &ball);
                if norm(&sub(&in_hand, &self.hold_offset)) > p.drop_distance_m {
                    // Dropped: open and start over from where the hand is.
                    self.regrasps += 1;
                    self.fingers_from.copy_from_slice(&self.target[ARM_WRIST..]);
                    let s = self.move_from(self.palm_ref, self.reach_point(env), t, p.speed_m_per_s);
                    self.enter(Phase::Reach, s);
                } else if self.phase == Phase::Lift && self.segment.done(t) {
                    let goal = add(&target, &self.hold_offset);
                    let s = self.move_from(self.palm_ref, goal, t, p.carry_speed_m_per_s);
                    self.enter(Phase::Carry, s);
                } else if self.phase == Phase::Carry && self.segment.done(t) {
                    self.enter(Phase::Hold, self.segment);
                }
            }
        }

        // Palm reference and fingers for the current phase: the planned point, or in pursuit the
        // seen palm led toward the phase's (offset) waypoint.
        let pursue = |s: &Self, planned: [f64; 3], goal: [f64; 3]| -> [f64; 3] {
            match s.params.pursuit {
                None => planned,
                Some(ps) => {
                    let e = sub(&add(&goal, &s.palm_offset), &palm);
                    let scale = ps.lead_fraction.min(ps.max_lead_m / norm(&e).max(1e-9));
                    std::array::from_fn(|k| palm[k] + scale * e[k])
                }
            }
        };
        let in_phase = t - self.phase_start;
        let fingers: [f64; 22] = match self.phase {
            Phase::Reach => {
                let goal = self.reach_point(env);
                self.palm_ref = pursue(self, self.segment.point(t, goal), goal);
                self.closure = 0.0;
                let w = (in_phase as f64 / Self::steps_of(0.15) as f64).min(1.0);
                blend(&self.fingers_from, &PRESHAPE_FINGERS_RAD, w)
            }
            Phase::Descend => {
                let goal = self.grasp_point(env);
                self.palm_ref = pursue(self, self.segment.point(t, goal), goal);
                if let Some((far, near)) = p.grasp_coupling_m {
                    let x = ((far - norm(&sub(&palm, &goal))) / (far - near).max(1e-6)).clamp(0.0, 2.0) / 2.0;
                    self.closure = self.closure.max(x * x * (3.0 - 2.0 * x));
                }
                blend(&PRESHAPE_FINGERS_RAD, &GRASP_FINGERS_RAD, self.closure)
            }
            Phase::Close => {
                // From where descending left the hand (0 for the script), in the same time.
                if in_phase == 0 {
                    self.closure_at_close = self.closure;
                }
                let w = in_phase as f64 / Self::steps_of(p.close_s) as f64;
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
                let goal = add(&target, &self.hold_offset);
                self.palm_ref = pursue(self, self.segment.point(t, goal), goal);
                GRASP_FINGERS_RAD
            }
            Phase::Hold => {
                let err = sub(&target, &ball);
                for (c, e) in self.hold_correction.iter_mut().zip(err) {
                    *c = (*c + p.hold_gain_per_s * STEP_S * e).clamp(-p.hold_correction_max_m, p.hold_correction_max_m);
                }
                let goal = add(&add(&target, &self.hold_offset), &self.hold_correction);
                self.palm_ref = pursue(self, goal, goal);
                GRASP_FINGERS_RAD
            }
        };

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
        let aim = if p.pursuit.is_some() { self.palm_ref } else { add(&self.palm_ref, &self.palm_offset) };
        self.ik.solve(aim, nominal_rot, weight, &mut q, 4);
        let vel: [f64; ACT_DIM] =
            std::array::from_fn(|j| if j < ARM && t > 0 { (q[j] - self.target[j]) / STEP_S } else { 0.0 });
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

    /// Runs one episode of `horizon` steps from `init` and returns it with the joint targets of
    /// every step.
    pub fn run_episode(
        &mut self,
        env: &mut RelocateEnv,
        init: &InitState,
        horizon: usize,
    ) -> Result<ScriptedEpisode, SimError> {
        let mut obs = env.reset(init)?;
        self.reset(env);
        let mut traj = Trajectory::new(init, horizon);
        let mut joint_targets = Vec::with_capacity(horizon);
        let mut palm_refs_m = Vec::with_capacity(horizon);
        let mut phases = Vec::with_capacity(horizon);
        for _ in 0..horizon {
            let a = self.act(env);
            let out = env.step(&a)?;
            traj.push(&obs, a.0, &out);
            joint_targets.push(self.target);
            palm_refs_m.push(self.palm_ref);
            phases.push(self.phase);
            obs = out.obs;
        }
        Ok(ScriptedEpisode { trajectory: traj, joint_targets, palm_refs_m, phases, regrasps: self.regrasps })
    }
}

fn blend(a: &[f64; 22], b: &[f64; 22], w: f64) -> [f64; 22] {
    std::array::from_fn(|i| a[i] + w * (b[i] - a[i]))
}

/// One scripted episode: the DAPG-layout trajectory plus what the script commanded.
#[derive(Debug, Clone, PartialEq)]
pub struct ScriptedEpisode {
    /// Observations, actions, rewards and goal flags, as [`crate::rollout::run_episode`] records.
    pub trajectory: Trajectory,
    /// The joint targets of each step (`joint_targets[t]` is what `actions[t]` drives toward).
    pub joint_targets: Vec<[f64; ACT_DIM]>,
    /// The palm-site reference of each step (world, m); the arm part of `joint_targets[t]` is
    /// the IK solution for it.
    pub palm_refs_m: Vec<[f64; 3]>,
    /// The phase of each step.
    pub phases: Vec<Phase>,
    /// Drops followed by a new grasp.
    pub regrasps: usize,
}

impl ScriptedEpisode {
    /// The first step whose goal flag is set (|ball − target| < 0.1 m), if any.
    pub fn first_goal_step(&self) -> Option<usize> {
        self.trajectory.goal_achieved.iter().position(|g| *g)
    }
}

/// Runs one default scripted episode of the task's horizon from `init`.
pub fn run_scripted_episode(
    model: &AdroitModel,
    env: &mut RelocateEnv,
    init: &InitState,
) -> Result<Trajectory, SimError> {
    Ok(ScriptedDemonstrator::new(model).run_episode(env, init, crate::HORIZON)?.trajectory)
}

/// What [`evaluate_scripted`] keeps of each episode.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ScriptedResult {
    /// Return, goal steps and success, as for a policy.
    pub episode: EpisodeResult,
    /// First step with |ball − target| < 0.1 m.
    pub first_goal_step: Option<usize>,
    /// Drops followed by a new grasp.
    pub regrasps: usize,
}

/// Runs the default scripted demonstrator on every state in `inits` on `threads` threads; item i
/// of the result belongs to `inits[i]`. Same states, same results, whatever the thread count.
pub fn evaluate_scripted(
    model: &AdroitModel,
    inits: &[InitState],
    threads: usize,
    on_done: impl Fn() + Sync,
) -> Result<Vec<ScriptedResult>, SimError> {
    crate::rollout::validate_inits(inits)?;
    parallel_map(
        model,
        inits.len(),
        threads,
        |env, i| {
            let ep = ScriptedDemonstrator::new(model).run_episode(env, &inits[i], crate::HORIZON)?;
            Ok(ScriptedResult {
                episode: ep.trajectory.summary(i),
                first_goal_step: ep.first_goal_step(),
                regrasps: ep.regrasps,
            })
        },
        on_done,
    )
    .into_iter()
    .collect()
}
