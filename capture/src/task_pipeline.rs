//! [`TaskPipeline`]: the capture pipeline for door, hammer or pen (hand_dapg's other tasks) — the
//! newest hand frame through the retargeter for the task model's joints ([`retarget::ModelJoints`])
//! to a step of its [`sim::TaskEnv`]. Relocate keeps [`crate::pipeline::Pipeline`] (its joint
//! tracker, its episode records) unchanged; [`crate::loop_pipeline::LoopPipeline`] is either.
//!
//! The action is the retargeter's for the model's joints: the plain servo (ctrl = target) on
//! every actuator. Relocate's arm needs [`sim::JointTracker`]'s bias compensation because its
//! arm actuators are `500·ctrl − 200·q`; a tracker for the other models' arms is not built yet
//! (door's slide and rotations and hammer's two rotations follow the servo, pen has no arm).
//!
//! Phases as the relocate pipeline: `Free` steps the env under the hand, `Armed` holds it at the
//! reset state, `Recording` steps and counts goal steps and reward, `Stopped` holds. The steps of
//! a take are not yet handed to the recorder: per-task episode records (`recordings` with the
//! task in the episode and per-task states) are another part of the issue; until they land,
//! [`TaskPipeline::start`] refuses with that reason (the seam is marked `SEAM(t35-rec)`).

use std::sync::Arc;

use protocol::{EpisodeProgress, Phase};
use retarget::HandFrame;
use sim::task::MAX_OBS_DIM;
use sim::{InitSpace, InitState, Rng, Task, TaskEnv, TaskModel, TaskState};

use crate::pipeline::{PipelineConfig, PipelineError, Teleop, TeleopOutput, TeleopStatus};

/// The pipeline of one of door, hammer or pen.
pub struct TaskPipeline {
    task: Task,
    env: TaskEnv,
    teleop: Box<dyn Teleop>,
    config: PipelineConfig,
    phase: Phase,
    init: Arc<TaskState>,
    placeholder: Arc<InitState>,
    last: TeleopOutput,
    progress: EpisodeProgress,
    last_reward: f64,
    obs: [f64; MAX_OBS_DIM],
}

impl TaskPipeline {
    /// A pipeline in the `Free` phase at `init` (a state of `model`'s task).
    pub fn new(
        model: &TaskModel,
        teleop: Box<dyn Teleop>,
        config: PipelineConfig,
        init: TaskState,
    ) -> Result<Self, sim::SimError> {
        let mut env = TaskEnv::new(model);
        env.reset(&init)?;
        let n = model.spec().act_dim;
        Ok(TaskPipeline {
            task: model.task(),
            env,
            teleop,
            config,
            phase: Phase::Free,
            init: Arc::new(init),
            placeholder: Arc::new(Self::placeholder_state()),
            last: TeleopOutput {
                targets: [0.0; sim::ACT_DIM],
                action: [0.0; sim::ACT_DIM],
                model_action: retarget::ModelValues::zeros(n),
                tracked: false,
                status: TeleopStatus::WAITING,
            },
            progress: EpisodeProgress::default(),
            last_reward: 0.0,
            obs: [0.0; MAX_OBS_DIM],
        })
    }

    /// The task.
    pub fn task(&self) -> Task {
        self.task
    }

    /// Current phase.
    pub fn phase(&self) -> Phase {
        self.phase
    }

    /// The env.
    pub fn env(&self) -> &TaskEnv {
        &self.env
    }

    /// A calibrator for the teleop's mapping.
    pub fn calibrator(&self) -> Option<retarget::Calibrator> {
        self.teleop.calibrator()
    }

    /// Hands the teleop a calibration.
    pub fn set_calibration(&mut self, calibration: retarget::Calibration) -> bool {
        self.teleop.set_calibration(calibration)
    }

    /// The last teleop output.
    pub fn teleop_output(&self) -> &TeleopOutput {
        &self.last
    }

    /// The initial state of the current/last episode, shared.
    pub fn shared_init(&self) -> &Arc<TaskState> {
        &self.init
    }

    /// The relocate state the status's `init` shows while this task runs (the protocol's
    /// `init` is relocate's; the task's own is `task_init`): a fixed draw of the original space.
    pub fn placeholder(&self) -> &Arc<InitState> {
        &self.placeholder
    }

    /// That placeholder's value (the first draw of the original space from seed 0).
    pub fn placeholder_state() -> InitState {
        InitSpace::Original.sample(&mut Rng::seed_from(0))
    }

    /// Progress of the current/last episode.
    pub fn progress(&self) -> EpisodeProgress {
        self.progress
    }

    /// Reward of the last step.
    pub fn last_reward(&self) -> f64 {
        self.last_reward
    }

    /// Resets to `init` and arms (allowed unless recording or unsaved).
    pub fn arm(&mut self, init: Arc<TaskState>) -> Result<(), PipelineError> {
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

    /// Starts recording from the armed state.
    ///
    /// SEAM(t35-rec): refused until the recorder writes per-task episodes (the task in the
    /// episode, per-task states); then it re-resets to the armed state and records as relocate's.
    pub fn start(&mut self) -> Result<(), PipelineError> {
        match self.phase {
            Phase::Armed => Err(PipelineError::TaskNotRecordable { task: self.task }),
            Phase::Recording => Err(PipelineError::AlreadyRecording),
            Phase::Free | Phase::Stopped => Err(PipelineError::NotArmed),
        }
    }

    /// Stops recording.
    pub fn stop(&mut self) -> Result<(), PipelineError> {
        if self.phase != Phase::Recording {
            return Err(PipelineError::NotRecording);
        }
        self.phase = Phase::Stopped;
        Ok(())
    }

    /// Leaves `Stopped` or `Armed` for `Free`.
    pub fn release(&mut self) {
        if self.phase != Phase::Recording {
            self.phase = Phase::Free;
        }
    }

    /// One 10 ms tick (allocates nothing).
    pub fn tick(&mut self, new_frame: Option<&HandFrame>) {
        if let Some(frame) = new_frame {
            self.last = self.teleop.on_frame(frame);
        }
        match self.phase {
            Phase::Armed | Phase::Stopped => {}
            Phase::Free => self.env.step_unchecked(&self.last.model_action),
            Phase::Recording => {
                self.env.step_unchecked(&self.last.model_action);
                let (reward, goal, done) = self.env.reward_goal_done();
                self.env.observe_into(&mut self.obs);
                self.last_reward = reward;
                self.progress.count_step(goal);
                let p = &self.progress;
                if done
                    || self.config.auto_stop_goal_steps.is_some_and(|n| p.consecutive_goal_steps >= n)
                    || self.config.max_steps.is_some_and(|n| p.steps >= n)
                {
                    self.phase = Phase::Stopped;
                }
            }
        }
    }
}
