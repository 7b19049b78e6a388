//! Why the loop (or the recorder) refused a command: [`LoopError`]. What it does answer is the
//! control protocol's own [`protocol::CommandResult`], sent on as it is.

use protocol::Phase;

use crate::calibrate::MeasureError;
use crate::pipeline::PipelineError;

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
    /// Switching the task while a take is recording would end it unsaved.
    #[error("cannot switch the task while recording: stop and save or discard the take first")]
    SwitchWhileRecording,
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
