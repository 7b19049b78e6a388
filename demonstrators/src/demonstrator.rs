//! Simulated demonstrators: [`demonstrate`] records episodes of an expert policy, of the
//! scripted controller or of a simulated person, either driving the environment directly or closed-loop through the whole
//! teleoperation bridge, optionally seen by a LeapMotion-like sensor ([`LeapNoise`]).
//!
//! # Demonstrators
//!
//! - [`Demonstrator::Scripted`]: [`ScriptedDemonstrator`], the privileged reach–grasp–lift–carry
//!   controller. Its intended pose each step is its joint target
//!   ([`ScriptedDemonstrator::joint_targets`]).
//! - [`Demonstrator::Human`]: [`HumanDemonstrator`], a simulated person drawn per episode from a
//!   [`HumanModel`]; its intended pose is the pose its hand holds
//!   ([`HumanDemonstrator::joint_targets`]), the glove reading.
//! - [`Demonstrator::Expert`]: a `dapg-gaussian-mlp-v1` policy's mean actions. Its intended pose
//!   is the configuration its controls command ([`ExpertPose`]). The finger and thumb actuators
//!   are position servos (kp = 1): their commanded pose is the control itself, which the ball
//!   stops short of (the difference is the grip), and the tracker passes it on unchanged. The arm
//!   actuators are affine (`force = 500·ctrl − 200·q`) and loaded by gravity (the arm at rest
//!   sags `qfrc_bias/200`, 0.24 m on the vertical slide — more than its range — which the
//!   expert's controls allow for), and the expert drives them as force sources: it commands far
//!   beyond where it means to be and lets the soft, underdamped servo carry the arm there. So the
//!   default, [`ExpertPose::TrackerTarget`], shows the sensor the arm and wrist pose that makes the
//!   joint tracker apply the expert's own force now: `q* = q + (gain·ctrl + bias·q − qfrc_bias +
//!   kd·q̇)/kp` (a hand leading the robot's by the force it wants, over the tracker's stiffness).
//!   Through a perfect sensor and an unfiltered retargeter the tracker then applies the expert's
//!   own actions, except where the retargeter clamps the pose to the joint limits (the expert
//!   pushes the vertical slide into its lower stop, which holds the arm the same) and by its
//!   little-finger and thumb fit error (≤ 0.04 of an action). The servos' static equilibrium,
//!   [`ExpertPose::Equilibrium`] (`q = (gain·ctrl − qfrc_bias)/200`), is the literal reading but
//!   fails: the stiff tracker reaches that far-off pose much faster than the expert's own
//!   actuators would. On `InitSpace::Full.sample_n(100, 0)`: 71 successes direct, 69 through the
//!   retargeter with the tracker target, 10 with the equilibrium (`tests/demonstrator.rs`,
//!   `success_table`).
//!
//! # Direct and bridged
//!
//! Direct: the demonstrator's own action is applied ([`ScriptedDemonstrator::act`]'s tracker
//! action, or the policy's mean action as given; the environment clips it).
//!
//! Through the retargeter ([`DemoOptions::through_retarget`]), like the daemon: the intended pose
//! → a [`Synthesizer`] Leap frame (100 frames/s, device time [`FRAME_T0_US`] + 10 ms per step) →
//! `retarget::Retargeter` (One-Euro filter on, the daemon's default configuration) → the joint
//! targets it outputs → [`JointTracker`] actions toward them, moving at the arm's target velocity
//! between consecutive frames (the daemon's pipeline holds each target with zero velocity, as
//! frames arrive there at the device's own pace) → the environment. The recorded action is
//! the tracker's, the one applied. With [`DemoOptions::noise`] the frames come from a
//! [`LeapSensor`] (jitter, dropouts, roll blindness); noise implies the bridge.
//!
//! # Measured
//!
//! Successes on `InitSpace::Full.sample_n(100, 0)` (`success_table` in `tests/demonstrator.rs`):
//! scripted 98 direct, 90 through the retargeter (90 unfiltered), 84 with roll blindness alone,
//! 71 / 40 / 19 with low / medium / high noise (medium without joint jitter 47, without hand-pose
//! jitter 65, without dropouts 40); expert 71 direct, 74 through the retargeter, 45 / 15 / 0 with
//! low / medium / high noise. Through the retargeter the tracker has the light velocity gain in
//! every phase (it stands for the daemon's, which cannot know the script's phase), where the
//! direct script switches to near-critical damping once the ball is in hand; with near-critical
//! damping throughout the bridge gave 98 (and 95 / 66 / 27 with noise) but demonstrations that
//! behaviour cloning cannot learn (see [`crate::scripted`]). The simulated person
//! ([`crate::human`], `tests/human.rs`): 97 direct, 97 through the retargeter, 95 / 62 with low /
//! medium noise.
//!
//! # Determinism
//!
//! Episode i runs from `inits[i]` on a freshly reset environment, retargeter and demonstrator,
//! and its sensor noise draws from `Rng::substream(opts.seed, i)`; so the output is the same for
//! any thread count, and episode i's randomness depends on (seed, i) only.

use retarget::{HandFrame, RetargetConfig, Retargeter, TrackStatus};
use sim::rollout::{EpisodeResult, Trajectory, map_with, validate_inits};
use sim::tracker::{ARM, ARM_WRIST};
use sim::{
    ACT_DIM, Action, AdroitModel, EnvState, GaussianMlpPolicy, HORIZON, InitState, JointTracker, RelocateEnv, Rng,
    SimError, limits_from_model,
};

use crate::error::{DemoError, OptionsError};
use crate::human::{HumanDemonstrator, HumanModel, human_stream};
use crate::leap_noise::{LeapNoise, LeapSensor};
use crate::scripted::ScriptedDemonstrator;
use crate::synth::Synthesizer;

/// Device time of the first synthesized frame of an episode, µs (later frames 10 ms apart).
pub const FRAME_T0_US: i64 = 1_000_000;
/// Time between frames (and env steps), µs.
pub const FRAME_DT_US: i64 = 10_000;

/// Who demonstrates.
// One value per collection, never stored in bulk: the policy stays inline so callers can match
// on `Expert(policy)` directly.
#[allow(clippy::large_enum_variant)]
#[derive(Debug, Clone)]
pub enum Demonstrator {
    /// A policy's mean actions (e.g. the DAPG expert).
    Expert(GaussianMlpPolicy),
    /// The privileged scripted controller.
    Scripted,
    /// A simulated person ([`HumanDemonstrator`]), a new one drawn from the model each episode.
    Human(HumanModel),
}

impl Demonstrator {
    /// `expert`, `scripted` or `human` (tags, reports).
    pub fn name(&self) -> &'static str {
        match self {
            Demonstrator::Expert(_) => "expert",
            Demonstrator::Scripted => "scripted",
            Demonstrator::Human(_) => "human",
        }
    }
}

/// How to demonstrate.
#[derive(Debug, Clone, PartialEq)]
pub struct DemoOptions {
    /// Closed loop through synthesized frames, the retargeter and the joint tracker.
    pub through_retarget: bool,
    /// A LeapMotion-like sensor over the synthesized frames (implies `through_retarget`).
    pub noise: Option<LeapNoise>,
    /// Steps per episode.
    pub horizon: usize,
    /// Seed of the sensor noise (episode i uses `Rng::substream(seed, i)`).
    pub seed: u64,
    /// The retargeter's configuration (default: the daemon's, One-Euro filter on).
    pub retarget: RetargetConfig,
    /// How an expert's action becomes the pose it shows the sensor.
    pub expert_pose: ExpertPose,
}

/// How an expert policy's action becomes an intended pose (bridged runs only).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ExpertPose {
    /// The actuators' static equilibrium under the current bias forces.
    Equilibrium,
    /// The target that makes the joint tracker apply the expert's own action in the current
    /// state: `q* = q + (gain·ctrl + bias·q − qfrc_bias + kd·q̇)/kp` for the arm and wrist (the
    /// expert's actuator force, minus what the tracker adds by itself, over its stiffness),
    /// `q* = ctrl` for the fingers.
    TrackerTarget,
}

impl Default for DemoOptions {
    /// Direct, no noise, [`HORIZON`] steps, seed 0.
    fn default() -> Self {
        DemoOptions {
            through_retarget: false,
            noise: None,
            horizon: HORIZON,
            seed: 0,
            retarget: RetargetConfig::default(),
            expert_pose: ExpertPose::TrackerTarget,
        }
    }
}

impl DemoOptions {
    /// Whether episodes go through the retargeter (asked for, or implied by noise).
    pub fn bridged(&self) -> bool {
        self.through_retarget || self.noise.is_some()
    }

    /// Checks the horizon, the retargeter's configuration and the noise levels.
    pub fn validate(&self) -> Result<(), OptionsError> {
        if self.horizon == 0 {
            return Err(OptionsError::ZeroHorizon);
        }
        self.retarget.validate()?;
        if let Some(n) = &self.noise {
            n.validate()?;
        }
        Ok(())
    }
}

/// One demonstrated episode.
#[derive(Debug, Clone, PartialEq)]
pub struct Demonstration {
    /// DAPG's layout: `observations[t]` is what `actions[t]` was chosen from, `actions[t]` was
    /// applied (the tracker's action when bridged), `rewards[t]` and `goal_achieved[t]` are the
    /// step's outcome; `init` is the initial state.
    pub trajectory: Trajectory,
    /// `states[t]`: the environment state `actions[t]` was applied to (`states[0]` is the reset
    /// state, DAPG's `init_state_dict`).
    pub states: Vec<EnvState>,
    /// The state after the last step.
    pub final_state: EnvState,
    /// `frames[t]`: the frame seen before step t (frame id t + 1); empty when direct.
    pub frames: Vec<HandFrame>,
    /// `intended[t]`: the pose the demonstrator meant at step t (30 joints, m and rad).
    pub intended: Vec<[f64; ACT_DIM]>,
    /// `targets[t]`: the joint targets the retargeter produced for step t (bridged only).
    pub targets: Vec<[f64; ACT_DIM]>,
    /// `tracked[t]`: whether the retargeter followed a hand at step t (bridged only).
    pub tracked: Vec<bool>,
}

impl Demonstration {
    /// Return, goal steps and success, as for a policy episode.
    pub fn summary(&self, index: usize) -> EpisodeResult {
        self.trajectory.summary(index)
    }

    /// More than 25 goal steps.
    pub fn success(&self) -> bool {
        self.summary(0).success
    }
}

/// Runs episode i from `inits[i]` for every i on `threads` threads; item i of the result is
/// episode i. Identical output for any thread count (see the module docs).
pub fn demonstrate(
    model: &AdroitModel,
    who: &Demonstrator,
    inits: &[InitState],
    opts: &DemoOptions,
    threads: usize,
) -> Result<Vec<Demonstration>, DemoError> {
    demonstrate_from(model, who, inits, 0, opts, threads, || {})
}

/// [`demonstrate`] for a slice of a longer list: `inits[k]` is episode `first_index + k` (its
/// noise stream is `Rng::substream(opts.seed, first_index + k)`), so a long collection can run
/// in chunks and give what one call would. `on_done` runs after each episode.
pub fn demonstrate_from(
    model: &AdroitModel,
    who: &Demonstrator,
    inits: &[InitState],
    first_index: u64,
    opts: &DemoOptions,
    threads: usize,
    on_done: impl Fn() + Sync,
) -> Result<Vec<Demonstration>, DemoError> {
    validate_inits(inits)?;
    opts.validate()?;
    if let Demonstrator::Human(h) = who {
        h.validate()?;
    }
    map_with(
        inits.len(),
        threads,
        || DemoRunner::new(model, who, opts),
        |runner, k| match runner {
            Ok(r) => r.run(&inits[k], first_index + k as u64),
            // Each item reports the thread's failure; the error itself is not `Clone`.
            Err(e) => Err(SimError::Model(e.to_string()).into()),
        },
        on_done,
    )
    .into_iter()
    .collect()
}

/// The bridge: synthesized frames → retargeter (→ the runner's joint tracker).
#[derive(Debug)]
struct Bridge {
    synth: Synthesizer,
    retargeter: Retargeter,
}

/// Runs demonstrations one after another on one thread (one environment, demonstrator and
/// bridge, reset for every episode).
#[derive(Debug)]
pub struct DemoRunner<'a> {
    model: &'a AdroitModel,
    who: &'a Demonstrator,
    opts: &'a DemoOptions,
    env: RelocateEnv,
    tracker: JointTracker,
    scripted: Option<ScriptedDemonstrator>,
    human: Option<HumanDemonstrator>,
    bridge: Option<Bridge>,
    poser: ExpertPoser,
}

/// How an expert policy's action becomes the pose it shows a sensor ([`ExpertPose`], see the
/// module docs) on one model: what [`demonstrate`]'s bridged runs and the daemon's live
/// simulated demonstrator render.
#[derive(Debug, Clone)]
pub struct ExpertPoser {
    model: AdroitModel,
    mode: ExpertPose,
    tracker: JointTracker,
    range: Vec<(f64, f64)>,
    gain: [f64; ARM_WRIST],
    bias_q: [f64; ARM_WRIST],
}

impl ExpertPoser {
    /// A poser for `model` (the joint tracker's stiffness and damping are the daemon's,
    /// `JointTracker::new`).
    pub fn new(model: &AdroitModel, mode: ExpertPose) -> Self {
        let m = model.mj_model();
        ExpertPoser {
            model: model.clone(),
            mode,
            tracker: JointTracker::new(model),
            range: model.joint_range(),
            gain: std::array::from_fn(|i| m.actuator_gainprm()[i][0]),
            bias_q: std::array::from_fn(|i| m.actuator_biasprm()[i][1]),
        }
    }

    /// The pose `action` commands in `env`'s current state, clamped to the joint ranges.
    pub fn pose(&self, env: &RelocateEnv, action: &[f64; ACT_DIM]) -> [f64; ACT_DIM] {
        let ctrl = self.model.action_to_ctrl(&action.map(|a| a.clamp(-1.0, 1.0)));
        let bias = env.mj_data().qfrc_bias();
        let mut q = ctrl;
        if self.mode == ExpertPose::TrackerTarget {
            let (qpos, qvel) = (env.qpos(), env.mj_data().qvel());
            for j in 0..ARM_WRIST {
                let force = self.gain[j] * ctrl[j] + self.bias_q[j] * qpos[j];
                q[j] = qpos[j] + (force - bias[j] + self.tracker.kd[j] * qvel[j]) / self.tracker.kp[j];
            }
            return self.clamp(q);
        }
        for j in 0..ARM_WRIST {
            if self.bias_q[j] != 0.0 {
                q[j] = (bias[j] - self.gain[j] * ctrl[j]) / self.bias_q[j];
            }
        }
        self.clamp(q)
    }

    /// `q` clamped to the model's joint ranges.
    pub fn clamp(&self, q: [f64; ACT_DIM]) -> [f64; ACT_DIM] {
        std::array::from_fn(|j| q[j].clamp(self.range[j].0, self.range[j].1))
    }
}

impl<'a> DemoRunner<'a> {
    /// A runner for `who` with `opts`.
    pub fn new(model: &'a AdroitModel, who: &'a Demonstrator, opts: &'a DemoOptions) -> Result<Self, SimError> {
        let bridge = if opts.bridged() {
            let limits = limits_from_model(model)?;
            Some(Bridge {
                synth: Synthesizer::new(model)?,
                retargeter: Retargeter::new(limits).with_config(opts.retarget.clone()),
            })
        } else {
            None
        };
        Ok(DemoRunner {
            model,
            who,
            opts,
            env: RelocateEnv::new(model),
            tracker: JointTracker::new(model),
            scripted: matches!(who, Demonstrator::Scripted).then(|| ScriptedDemonstrator::new(model)),
            human: match who {
                Demonstrator::Human(h) => Some(HumanDemonstrator::new(model, *h)),
                _ => None,
            },
            bridge,
            poser: ExpertPoser::new(model, opts.expert_pose),
        })
    }

    /// Runs episode `index` from `init`.
    pub fn run(&mut self, init: &InitState, index: u64) -> Result<Demonstration, DemoError> {
        let horizon = self.opts.horizon;
        let mut obs = self.env.reset(init)?;
        if let Some(s) = self.scripted.as_mut() {
            s.reset(&self.env);
        }
        if let Some(h) = self.human.as_mut() {
            h.reset(&self.env, human_stream(self.opts.seed, index));
        }
        let mut sensor = match &self.opts.noise {
            Some(n) => Some(LeapSensor::new(
                self.model,
                n.clone(),
                FRAME_DT_US as f64 * 1e-6,
                Rng::substream(self.opts.seed, index),
            )?),
            None => None,
        };
        if let Some(b) = self.bridge.as_mut() {
            b.retargeter.reset();
        }
        let mut demo = Demonstration {
            trajectory: Trajectory::new(init, horizon),
            states: Vec::with_capacity(horizon),
            final_state: self.env.env_state(),
            frames: Vec::new(),
            intended: Vec::with_capacity(horizon),
            targets: Vec::new(),
            tracked: Vec::new(),
        };
        for t in 0..horizon {
            let state = self.env.env_state();
            let (intended, own_action) = if let Some(s) = self.scripted.as_mut() {
                let a = s.act(&self.env);
                (s.joint_targets(), a.0)
            } else if let Some(h) = self.human.as_mut() {
                let a = h.act(&self.env);
                (h.joint_targets(), a.0)
            } else if let Demonstrator::Expert(policy) = self.who {
                let a = policy.mean_action(&obs.0);
                (self.poser.pose(&self.env, &a), a)
            } else {
                unreachable!("a scripted or human runner holds its demonstrator")
            };
            let intended = self.poser.clamp(intended);
            let action = match self.bridge.as_mut() {
                None => own_action,
                Some(b) => {
                    let frame_id = t as u64 + 1;
                    let time_us = FRAME_T0_US + t as i64 * FRAME_DT_US;
                    let frame = match sensor.as_mut() {
                        Some(s) => s.observe(&mut b.synth, &intended, frame_id, time_us)?.frame,
                        None => b.synth.frame(&intended, frame_id, time_us)?,
                    };
                    let out = b.retargeter.update(&frame);
                    let vel = target_velocity(demo.targets.last(), &out.targets.0);
                    let a = self.tracker.action(&self.env, &out.targets.0, &vel).0;
                    demo.frames.push(frame);
                    demo.targets.push(out.targets.0);
                    demo.tracked.push(out.status == TrackStatus::Tracked);
                    a
                }
            };
            demo.intended.push(intended);
            demo.states.push(state);
            let out = self.env.step(&Action(action))?;
            demo.trajectory.push(&obs, action, &out);
            obs = out.obs;
        }
        demo.final_state = self.env.env_state();
        Ok(demo)
    }
}

/// The arm's target velocity (joint units per second) between two consecutive retargeted targets,
/// one frame apart; zero for the first frame and for the wrist and fingers (the tracker uses
/// only the arm's). Tracking the motion instead of each pose as a standstill keeps the arm from
/// lagging behind the hand: 37 of 40 full-space scripted episodes succeed through the retargeter
/// with it, 33 without.
fn target_velocity(previous: Option<&[f64; ACT_DIM]>, now: &[f64; ACT_DIM]) -> [f64; ACT_DIM] {
    let dt_s = FRAME_DT_US as f64 * 1e-6;
    std::array::from_fn(|j| match previous {
        Some(p) if j < ARM => (now[j] - p[j]) / dt_s,
        _ => 0.0,
    })
}
