//! What the loop tells the recorder thread: [`RecorderMsg`]s, and [`EpisodeStart`], what is
//! known of an episode when recording starts.

use retarget::HandFrame;
use serde::Serialize;
use sim::InitState;

use super::command::Reply;
use crate::pipeline::{StepRecord, StopReason};
use protocol::{EpisodeProgress, ResetMode, SystemTag};

/// Messages to the recorder thread.
#[derive(Debug)]
pub enum RecorderMsg {
    /// An episode begins.
    Begin {
        /// Episode metadata.
        meta: EpisodeStart,
    },
    /// A raw hand frame seen while recording.
    Frame(Box<HandFrame>),
    /// A recorded step.
    Step(Box<StepRecord>),
    /// Recording ended.
    End {
        /// Why.
        reason: StopReason,
        /// Final figures.
        progress: EpisodeProgress,
    },
    /// Store the ended episode.
    Save {
        /// Extra tags.
        tags: Vec<String>,
        /// Reply.
        reply: Reply,
    },
    /// Drop the ended episode.
    Discard {
        /// Reply.
        reply: Reply,
    },
}

/// What is known when recording starts.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct EpisodeStart {
    /// Who records.
    pub operator: String,
    /// How the initial state was chosen.
    pub mode: ResetMode,
    /// The initial state.
    pub init: InitState,
    /// Corrective-queue entry, if any.
    pub queue_entry: Option<i64>,
    /// The demo this episode records again, if any.
    pub rerecord_of: Option<i64>,
    /// Wall time at start, µs.
    pub wall_time_us: i64,
    /// Where the frames come from.
    pub source: String,
}

impl EpisodeStart {
    /// The tags that say where the episode came from: [`SystemTag::Queue`] (answers
    /// corrective-queue entry N), [`SystemTag::Rerecord`] (records demo D's initial state again).
    pub fn origin_tags(&self) -> Vec<String> {
        let queue = self.queue_entry.map(SystemTag::Queue);
        let again = self.rerecord_of.map(SystemTag::Rerecord);
        queue.into_iter().chain(again).map(String::from).collect()
    }
}
