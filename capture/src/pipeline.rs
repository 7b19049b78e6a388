//! [`Pipeline`]: one tick of the capture pipeline — latest hand frame → teleop action → env step
//! → step record — shared by the real-time daemon loop and headless replay, so both produce the
//! same episode from the same frames.
//!
//! Episode phases: `Free` (the hand drives the sim, nothing is recorded) → `Armed` (reset to the
//! chosen initial state, physics held) → `Recording` (every tick steps and records) → `Stopped`
//! (held until saved or discarded) → `Free`.

use retarget::{HandFrame, LostReason, TrackStatus};
use serde::{Deserialize, Serialize};
use sim::JointTracker;
use sim::{ACT_DIM, Action, AdroitModel, InitState, OBS_DIM, RelocateEnv, SUCCESS_MIN_GOAL_STEPS};

/// Maps hand frames to env actions (implemented over `retarget::Retargeter`).
pub trait Teleop: Send {
    /// A new frame arrived; returns the action to apply from now on.
    fn on_frame(&mut self, frame: &HandFrame) -> TeleopOutput;

    /// A calibrator for this teleop's mapping, if it can be calibrated.
    fn calibrator(&self) -> Option<retarget::Calibrator> {
        None
    }

    /// Uses `calibration` from the next frame on; false if this teleop takes none.
    fn set_calibration(&mut self, calibration: retarget::Calibration) -> bool {
        let _ = calibration;
        false
    }
}

/// What the teleop produced for a frame.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TeleopOutput {
    /// Joint targets (30, qpos order; m and rad): the configuration the hand shows.
    pub targets: [f64; ACT_DIM],
    /// Normalised 30-d action of a plain servo mapping (ctrl = target).
    pub action: [f64; ACT_DIM],
    /// Whether a hand is being followed right now (false while holding or easing).
    pub tracked: bool,
    /// The retargeter's state and why it is not tracking.
    pub status: TeleopStatus,
}

/// The teleop's tracking state as data: produced on the loop without allocating, turned into
/// text for viewers off it ([`std::fmt::Display`]: `tracked`, `held: no hand in view`, …).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TeleopStatus {
    /// Tracked, held, easing or safe; `None` before the first frame.
    pub state: Option<TrackStatus>,
    /// Why the hand is not tracked, when it is not.
    pub reason: Option<LostReason>,
}

impl TeleopStatus {
    /// Before any frame.
    pub const WAITING: TeleopStatus = TeleopStatus { state: None, reason: None };
}

impl std::fmt::Display for TeleopStatus {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let state = match self.state {
            None => return f.write_str("waiting for a hand"),
            Some(TrackStatus::Tracked) => "tracked",
            Some(TrackStatus::Held) => "held",
            Some(TrackStatus::Easing) => "easing",
            Some(TrackStatus::Safe) => "safe",
        };
        match &self.reason {
            Some(r) => write!(f, "{state}: {r}"),
            None => f.write_str(state),
        }
    }
}

/// How an episode's initial state was chosen.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ResetMode {
    /// Sampled from DAPG's original space.
    Original,
    /// Sampled from the paper's restrictive space.
    Restrictive,
    /// Sampled from the paper's full space.
    Full,
    /// Given by the caller.
    Explicit,
    /// The next entry of the corrective queue.
    Corrective,
}

impl ResetMode {
    /// Every mode, in the order the page lists them.
    pub const ALL: [ResetMode; 5] =
        [ResetMode::Original, ResetMode::Restrictive, ResetMode::Full, ResetMode::Explicit, ResetMode::Corrective];

    /// The name on the wire and in episode files.
    pub fn as_str(self) -> &'static str {
        match self {
            ResetMode::Original => "original",
            ResetMode::Restrictive => "restrictive",
            ResetMode::Full => "full",
            ResetMode::Explicit => "explicit",
            ResetMode::Corrective => "corrective",
        }
    }

    /// The space a sampled mode draws from.
    pub fn space(self) -> Option<sim::InitSpace> {
        match self {
            ResetMode::Original => Some(sim::InitSpace::Original),
            ResetMode::Restrictive => Some(sim::InitSpace::Restrictive),
            ResetMode::Full => Some(sim::InitSpace::Full),
            ResetMode::Explicit | ResetMode::Corrective => None,
        }
    }

    /// The sampled mode of a space.
    pub fn of_space(space: sim::InitSpace) -> Self {
        match space {
            sim::InitSpace::Original => ResetMode::Original,
            sim::InitSpace::Restrictive => ResetMode::Restrictive,
            sim::InitSpace::Full => ResetMode::Full,
        }
    }
}

/// A reset mode's name that is none of [`ResetMode::ALL`]'s.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("unknown mode `{name}`; modes are original, restrictive, full, explicit, corrective")]
pub struct UnknownMode {
    /// The name given.
    pub name: String,
}

impl std::str::FromStr for ResetMode {
    type Err = UnknownMode;

    fn from_str(s: &str) -> Result<Self, UnknownMode> {
        ResetMode::ALL.into_iter().find(|m| m.as_str() == s).ok_or_else(|| UnknownMode { name: s.to_string() })
    }
}

impl std::fmt::Display for ResetMode {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.as_str())
    }
}

/// Where the episode is.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Phase {
    /// The hand moves the sim; nothing is recorded.
    Free,
    /// Reset to an initial state; waiting for start.
    Armed,
    /// Recording steps.
    Recording,
    /// Recording ended; waiting for save or discard.
    Stopped,
}

pub use recordings::StepRecord;

/// Why recording ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum StopReason {
    /// The user pressed stop.
    User,
    /// The goal held for the configured number of consecutive steps.
    GoalHeld,
    /// The step limit was reached.
    MaxSteps,
    /// The hand source ended.
    SourceEnded,
}

/// What one tick did.
#[derive(Debug, Clone, PartialEq)]
pub enum TickEvent {
    /// Nothing to record.
    Idle,
    /// A step was recorded.
    Recorded(Box<StepRecord>),
    /// A step was recorded and recording stopped by itself.
    RecordedAndStopped(Box<StepRecord>, StopReason),
}

/// An episode command that does not fit the phase (or a reset the simulator refused).
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum PipelineError {
    /// Reset while recording.
    #[error("cannot reset while recording: stop first")]
    ResetWhileRecording,
    /// Reset with a stopped episode still unsaved.
    #[error("the stopped episode is not saved: save or discard it first")]
    Unsaved,
    /// Start while recording.
    #[error("already recording")]
    AlreadyRecording,
    /// Start without an armed initial state.
    #[error("reset first (choose an initial state), then start")]
    NotArmed,
    /// Stop while not recording.
    #[error("not recording")]
    NotRecording,
    /// The simulator refused the initial state.
    #[error(transparent)]
    Sim(#[from] sim::SimError),
}

/// Options of the pipeline.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PipelineConfig {
    /// Stop recording after this many consecutive goal steps (the seed used 100).
    pub auto_stop_goal_steps: Option<u64>,
    /// Stop recording after this many steps.
    pub max_steps: Option<u64>,
}

impl Default for PipelineConfig {
    fn default() -> Self {
        PipelineConfig { auto_stop_goal_steps: None, max_steps: Some(1000) }
    }
}

/// The episode summary so far.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Default)]
pub struct EpisodeProgress {
    /// Steps recorded.
    pub steps: u64,
    /// Steps with the goal achieved.
    pub goal_steps: u64,
    /// Current run of consecutive goal steps.
    pub consecutive_goal_steps: u64,
}

impl EpisodeProgress {
    /// More than 25 goal steps.
    pub fn success(&self) -> bool {
        self.goal_steps > SUCCESS_MIN_GOAL_STEPS as u64
    }

    /// Counts one recorded step.
    pub fn count_step(&mut self, goal_achieved: bool) {
        self.steps += 1;
        if goal_achieved {
            self.goal_steps += 1;
            self.consecutive_goal_steps += 1;
        } else {
            self.consecutive_goal_steps = 0;
        }
    }
}

/// The pipeline state.
///
/// Joint targets become actions through [`JointTracker`]: the arm actuators' force is
/// `500·ctrl − 200·q`, so a plain `ctrl = target` would settle the arm at 2.5× the target and
/// let gravity sag the vertical slide; the tracker adds the bias forces and a PD term so the arm
/// holds the pose the hand shows. Fingers keep the plain servo mapping.
pub struct Pipeline {
    env: RelocateEnv,
    tracker: JointTracker,
    teleop: Box<dyn Teleop>,
    config: PipelineConfig,
    phase: Phase,
    init: InitState,
    last: TeleopOutput,
    last_frame: Option<(u64, i64)>,
    progress: EpisodeProgress,
    last_reward: f64,
}

impl Pipeline {
    /// A pipeline in the `Free` phase at `init`.
    pub fn new(
        model: &AdroitModel,
        teleop: Box<dyn Teleop>,
        config: PipelineConfig,
        init: InitState,
    ) -> Result<Self, sim::SimError> {
        let mut env = RelocateEnv::new(model);
        env.reset(&init)?;
        Ok(Pipeline {
            env,
            tracker: JointTracker::new(model),
            teleop,
            config,
            phase: Phase::Free,
            init,
            last: TeleopOutput {
                targets: model.action_to_ctrl(&[0.0; ACT_DIM]),
                action: [0.0; ACT_DIM],
                tracked: false,
                status: TeleopStatus::WAITING,
            },
            last_frame: None,
            progress: EpisodeProgress::default(),
            last_reward: 0.0,
        })
    }

    /// Current phase.
    pub fn phase(&self) -> Phase {
        self.phase
    }

    /// The env (for snapshots).
    pub fn env(&self) -> &RelocateEnv {
        &self.env
    }

    /// A calibrator for the teleop's mapping (`None` if it takes no calibration).
    pub fn calibrator(&self) -> Option<retarget::Calibrator> {
        self.teleop.calibrator()
    }

    /// Hands the teleop a calibration (false if it takes none).
    pub fn set_calibration(&mut self, calibration: retarget::Calibration) -> bool {
        self.teleop.set_calibration(calibration)
    }

    /// The last teleop output.
    pub fn teleop_output(&self) -> &TeleopOutput {
        &self.last
    }

    /// The initial state of the current/last episode.
    pub fn init_state(&self) -> &InitState {
        &self.init
    }

    /// Progress of the current/last episode.
    pub fn progress(&self) -> EpisodeProgress {
        self.progress
    }

    /// Reward of the last step.
    pub fn last_reward(&self) -> f64 {
        self.last_reward
    }

    /// Resets to `init` and arms (allowed unless recording).
    pub fn arm(&mut self, init: InitState) -> Result<(), PipelineError> {
        match self.phase {
            Phase::Recording => return Err(PipelineError::ResetWhileRecording),
            Phase::Stopped => return Err(PipelineError::Unsaved),
            Phase::Free | Phase::Armed => {}
        }
        self.env.reset(&init)?;
        self.init = init;
        self.progress = EpisodeProgress::default();
        self.phase = Phase::Armed;
        Ok(())
    }

    /// Starts recording from the armed state (re-resetting to it, so the episode begins exactly at
    /// its initial state).
    pub fn start(&mut self) -> Result<(), PipelineError> {
        match self.phase {
            Phase::Armed => {}
            Phase::Recording => return Err(PipelineError::AlreadyRecording),
            Phase::Free | Phase::Stopped => return Err(PipelineError::NotArmed),
        }
        self.env.reset(&self.init)?;
        self.progress = EpisodeProgress::default();
        self.phase = Phase::Recording;
        Ok(())
    }

    /// Stops recording.
    pub fn stop(&mut self) -> Result<(), PipelineError> {
        if self.phase != Phase::Recording {
            return Err(PipelineError::NotRecording);
        }
        self.phase = Phase::Stopped;
        Ok(())
    }

    /// Leaves `Stopped` (after save or discard) or `Armed` for `Free`.
    pub fn release(&mut self) {
        if self.phase != Phase::Recording {
            self.phase = Phase::Free;
        }
    }

    /// The action that holds the current joint targets, given the current sim state.
    fn servo_action(&self) -> [f64; ACT_DIM] {
        let a = self.tracker.action(&self.env, &self.last.targets, &[0.0; ACT_DIM]).0;
        if a.iter().all(|v| v.is_finite()) { a } else { self.last.action }
    }

    /// One 10 ms tick. `new_frame` is the newest frame since the last tick, if any.
    pub fn tick(&mut self, new_frame: Option<&HandFrame>, host_time_us: i64, wall_time_us: i64) -> TickEvent {
        if let Some(frame) = new_frame {
            self.last = self.teleop.on_frame(frame);
            self.last_frame = Some((frame.frame_id, frame.device_time_us));
        }
        match self.phase {
            Phase::Armed | Phase::Stopped => TickEvent::Idle,
            Phase::Free => {
                let action = self.servo_action();
                self.env.step_unchecked(&Action(action));
                TickEvent::Idle
            }
            Phase::Recording => {
                let obs = self.env.observation();
                let state = self.env.env_state();
                let action = self.servo_action();
                let out = match self.env.step(&Action(action)) {
                    Ok(out) => out,
                    // The teleop never produces NaN; if it ever did, hold still rather than crash.
                    Err(_) => {
                        self.env.step_unchecked(&Action([0.0; ACT_DIM]));
                        self.env.outcome()
                    }
                };
                self.last_reward = out.reward;
                self.progress.count_step(out.goal_achieved);
                let p = &self.progress;
                let rec = Box::new(StepRecord {
                    step: (p.steps - 1) as u32,
                    obs: obs.0.to_vec(),
                    action: action.to_vec(),
                    reward: out.reward,
                    goal_achieved: out.goal_achieved,
                    state,
                    frame_id: self.last_frame.map(|f| f.0),
                    host_time_us,
                    wall_time_us,
                    device_time_us: self.last_frame.map(|f| f.1),
                });
                debug_assert_eq!(rec.obs.len(), OBS_DIM);
                let reason = if self.config.auto_stop_goal_steps.is_some_and(|n| p.consecutive_goal_steps >= n) {
                    Some(StopReason::GoalHeld)
                } else if self.config.max_steps.is_some_and(|n| p.steps >= n) {
                    Some(StopReason::MaxSteps)
                } else {
                    None
                };
                match reason {
                    Some(r) => {
                        self.phase = Phase::Stopped;
                        TickEvent::RecordedAndStopped(rec, r)
                    }
                    None => TickEvent::Recorded(rec),
                }
            }
        }
    }
}
