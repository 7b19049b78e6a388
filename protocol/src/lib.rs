//! The wire protocol of `dexrec serve`: every message the control page and scripts exchange with
//! the daemon over its websocket and REST API, as `Serialize`/`Deserialize` types, documented
//! for people in `docs/protocol.md` (a test parses every example there into these types and
//! serializes it back).
//!
//! This crate owns the shapes of the messages and the rules that belong to them (which modes a
//! reset takes, which tags the system writes and what they mean, which fields a command may
//! carry); it owns no transport, no store and no loop: `capture` fills these types in, the
//! `dexrec` binary sends and parses them. The training job object is `jobs`' own
//! ([`ServerMessage`] is generic over it, so this crate stays below `jobs`).
//!
//! # Layout
//!
//! - [`command`]: what a client sends — [`Request`] (the `v`/`id` envelope) around a
//!   [`ControlCommand`]; [`BadMessage`], a message that is not one; [`PROTOCOL_VERSION`].
//! - [`reply`]: [`CommandResult`], what a command answers when it succeeds.
//! - [`message`]: [`ServerMessage`], every message the websocket sends, tagged by `type`.
//! - [`status`]: [`Status`] (`GET /api/status`) and [`State`] (the `state` message: the status
//!   and the body poses), with [`Phase`], [`EpisodeProgress`], [`FrameTimes`], [`LoopStats`].
//! - [`mode`]: [`ResetMode`] (how a reset chooses the initial state) and [`DemoMode`] (how a
//!   stored demo's was chosen).
//! - [`tags`]: [`SystemTag`], the tags the daemon writes and reads (`excluded`, `queue:N`,
//!   `rerecord:D`, ...), and [`check_tags`] for the ones people give.
//! - [`demo`]: [`DemoRecord`], a stored demo as `GET /api/demos` lists it.
//! - [`queue`]: [`QueueEntry`] and [`QueueItem`], the corrective queue.
//! - [`calibration`]: [`CalibrationRecord`], the calibration in use.
//! - [`rest`]: the small REST bodies (`/api/health`, errors, uploads, the queue's policy).
#![deny(missing_docs)]

pub mod calibration;
pub mod command;
pub mod demo;
pub mod message;
pub mod mode;
pub mod queue;
pub mod reply;
pub mod rest;
pub mod status;
pub mod tags;

pub use calibration::{CalibrationRecord, CalibrationSource};
pub use command::{BadMessage, ControlCommand, PROTOCOL_VERSION, Request};
pub use demo::DemoRecord;
pub use message::Reply;
pub use message::ServerMessage;
pub use mode::{DemoMode, ModeError, ResetMode};
pub use queue::{QueueEntry, QueueItem};
pub use reply::{CommandResult, EpisodeResult};
pub use status::{EpisodeProgress, FrameTimes, LoopStats, Phase, State, Status};
pub use tags::{MAX_TAG_CHARS, MAX_TAGS, SystemTag, TagError, check_tags};
