//! What the loop answers a command with: [`LoopReply`] (and the control protocol's
//! [`CommandResult`] of it) or [`LoopError`], why it refused.

use protocol::{CalibrationRecord, CommandResult, DemoRecord, EpisodeResult, Phase, ResetMode};
use sim::InitState;

use crate::calibrate::MeasureError;
use crate::pipeline::PipelineError;

/// What the loop (or, for save and discard, the recorder) did with a command.
#[derive(Debug, Clone, PartialEq)]
pub enum LoopReply {
    /// Reset to `init` and armed.
    Armed {
        /// How `init` was chosen.
        mode: ResetMode,
        /// The initial state.
        init: InitState,
    },
    /// Recording started.
    Recording,
    /// Recording stopped.
    Stopped {
        /// Steps recorded.
        steps: u64,
        /// Whether the episode counts as a success.
        success: bool,
    },
    /// The stopped episode was stored.
    Saved(Box<DemoRecord>),
    /// The stopped episode was thrown away (`episode`), or only the armed state was released.
    Discarded {
        /// Whether there was an episode to throw away.
        episode: bool,
    },
    /// A calibration is in use from now on.
    Calibrated(Box<CalibrationRecord>),
}

impl LoopReply {
    /// What the control protocol answers (`docs/protocol.md`).
    pub fn into_result(self) -> CommandResult {
        let episode = CommandResult::Episode;
        match self {
            LoopReply::Armed { mode, init } => episode(EpisodeResult::Armed { mode, init }),
            LoopReply::Recording => episode(EpisodeResult::Recording),
            LoopReply::Stopped { steps, success } => episode(EpisodeResult::Stopped { steps, success }),
            LoopReply::Saved(demo) => episode(EpisodeResult::Free { demo: Some(demo), discarded: false }),
            LoopReply::Discarded { episode: discarded } => episode(EpisodeResult::Free { demo: None, discarded }),
            LoopReply::Calibrated(record) => CommandResult::Calibrated { calibration: *record },
        }
    }
}

/// Why the loop (or the recorder) refused a command.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum LoopError {
    /// The command does not fit the episode's phase.
    #[error(transparent)]
    Pipeline(#[from] PipelineError),
    /// Save outside `Stopped`.
    #[error("nothing to save: the episode is {phase:?}, not stopped")]
    NothingToSave {
        /// The phase it is in.
        phase: Phase,
    },
    /// Discard outside `Stopped` and `Armed`.
    #[error("nothing to discard: the episode is {phase:?}")]
    NothingToDiscard {
        /// The phase it is in.
        phase: Phase,
    },
    /// The recorder holds no ended episode to save or discard.
    #[error("no finished episode to {0}")]
    NoEpisode(&'static str),
    /// Writing the episode failed while recording; nothing was stored.
    #[error("the recording failed and was not saved: {0}")]
    RecordingFailed(String),
    /// The episode file could not be read back or stored.
    #[error("{0}")]
    Store(String),
    /// Calibrating while recording would change the mapping mid-episode.
    #[error("cannot calibrate while recording: stop first")]
    CalibrateWhileRecording,
    /// A calibration is being measured already.
    #[error("a calibration is already being measured")]
    AlreadyCalibrating,
    /// The measurement or the calibration failed; the one in use is unchanged.
    #[error("calibration failed: {0}")]
    Calibration(#[from] MeasureError),
    /// The loop or recorder thread is gone (shutting down).
    #[error("the {0} has stopped")]
    Stopped(&'static str),
    /// The loop or recorder dropped the reply channel.
    #[error("the {0} dropped the request")]
    Dropped(&'static str),
}
