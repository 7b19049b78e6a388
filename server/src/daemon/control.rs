//! Episode control commands, shared by the websocket and `POST /api/control`: parse a message
//! ([`parse_message`]), resolve the initial state (sampling happens here, on the request side,
//! never on the loop), forward to the loop, and return its reply ([`execute`]). Both transports
//! call these two functions; they differ only in how they send the outcome back.

use capture::pipeline::{ResetMode, UnknownMode};
use capture::rt::{LoopCommand, LoopError, LoopReply};
use clock::{Clock, SystemClock};
use serde::Deserialize;
use serde_json::Value;
use sim::InitState;

use super::state::AppState;

/// Protocol version of the control messages (websocket and REST).
pub const PROTOCOL_VERSION: u32 = 1;

/// A control command from the page or a script.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(tag = "cmd", rename_all = "snake_case", deny_unknown_fields)]
pub enum ControlCommand {
    /// Choose the next initial state and arm.
    Reset {
        /// `original`, `restrictive`, `full` (random from that space), `explicit` (needs
        /// `init`) or `corrective` (the next corrective-queue entry).
        mode: String,
        /// The state for `explicit`.
        #[serde(default)]
        init: Option<InitState>,
        /// With `explicit` instead of `init`: record this saved demo's initial state again (the
        /// saved episode is tagged `rerecord:<id>`).
        #[serde(default)]
        demo: Option<i64>,
    },
    /// Start recording from the armed state.
    Start {
        /// Who is demonstrating (default: the daemon's operator).
        #[serde(default)]
        operator: Option<String>,
    },
    /// Stop recording.
    Stop,
    /// Save the stopped episode.
    Save {
        /// Tags to store with it.
        #[serde(default)]
        tags: Vec<String>,
    },
    /// Discard the stopped episode.
    Discard,
    /// Measure the calibration from the next frames (hold the hand neutral) and use it.
    Calibrate {
        /// Frames to average (default 100: a second).
        #[serde(default)]
        frames: Option<usize>,
    },
    /// Liveness check.
    Ping,
}

/// A message that is not a command of this protocol (websocket `error`, REST 400).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{0}")]
pub struct BadMessage(pub String);

/// A command understood but refused (websocket `reply` with `ok: false`, REST 409 — or 500 when
/// the daemon itself failed).
#[derive(Debug, thiserror::Error)]
pub enum ControlError {
    /// The loop or the recorder refused (wrong phase, nothing to save, ...).
    #[error(transparent)]
    Loop(#[from] LoopError),
    /// The reset's mode or initial state is unusable, or the corrective queue is empty.
    #[error("{0}")]
    Reset(String),
    /// A field of the command is out of range (REST 400).
    #[error("{0}")]
    Invalid(String),
    /// The store failed while the command was resolved (the daemon's fault).
    #[error("{0}")]
    Internal(String),
}

impl ControlError {
    /// Whether the daemon (not the command) is at fault.
    pub fn is_internal(&self) -> bool {
        matches!(self, ControlError::Internal(_))
    }
}

/// Parses one message: its `id` (echoed in the reply; `null` when absent) and the command.
/// `v`, when present, must be [`PROTOCOL_VERSION`].
pub fn parse_message(text: &str) -> (Value, Result<ControlCommand, BadMessage>) {
    let value: Value = match serde_json::from_str(text) {
        Ok(v) => v,
        Err(e) => return (Value::Null, Err(BadMessage(format!("not valid JSON: {e}")))),
    };
    let id = value.get("id").cloned().unwrap_or(Value::Null);
    let mut body = value;
    if let Value::Object(m) = &mut body {
        m.remove("id");
        if let Some(v) = m.remove("v")
            && v != serde_json::json!(PROTOCOL_VERSION)
        {
            let e = format!("protocol version {v} is not supported; this daemon speaks {PROTOCOL_VERSION}");
            return (id, Err(BadMessage(e)));
        }
    }
    let cmd = serde_json::from_value(body).map_err(|e| {
        BadMessage(format!(
            "bad command: {e}; expected {{\"cmd\": \"reset\"|\"start\"|\"stop\"|\"save\"|\"discard\"|\"calibrate\"|\"ping\", ...}}"
        ))
    });
    (id, cmd)
}

/// Runs a command; Ok carries the JSON result of the protocol's `reply`.
pub async fn execute(state: &AppState, cmd: ControlCommand) -> Result<Value, ControlError> {
    let reply: LoopReply = match cmd {
        ControlCommand::Ping => return Ok(serde_json::json!({ "pong": true, "host_us": SystemClock.now_us() })),
        ControlCommand::Reset { mode, init, demo } => {
            let mode: ResetMode = mode.parse().map_err(|e: UnknownMode| ControlError::Reset(e.to_string()))?;
            let (init, queue_entry, rerecord_of) = match (mode, init, demo) {
                (ResetMode::Explicit, None, Some(id)) => (demo_init(state, id).await?, None, Some(id)),
                (_, _, Some(_)) => {
                    return Err(ControlError::Reset(
                        "`demo` goes with mode `explicit` and no `init`: {\"cmd\": \"reset\", \"mode\": \"explicit\", \"demo\": ID}"
                            .into(),
                    ));
                }
                (mode, init, None) => {
                    let (init, queue_entry) = resolve_init(state, mode, init).await?;
                    (init, queue_entry, None)
                }
            };
            state.rt.ask(|reply| LoopCommand::Reset { init, mode, queue_entry, rerecord_of, reply }).await?
        }
        ControlCommand::Start { operator } => {
            let operator = operator.unwrap_or_else(|| state.operator.clone());
            state.rt.ask(|reply| LoopCommand::Start { operator, reply }).await?
        }
        ControlCommand::Stop => state.rt.ask(|reply| LoopCommand::Stop { reply }).await?,
        // The recorder announces the new demo on `demos_changed` once it is stored.
        ControlCommand::Save { tags } => state.rt.ask(|reply| LoopCommand::Save { tags, reply }).await?,
        ControlCommand::Discard => state.rt.ask(|reply| LoopCommand::Discard { reply }).await?,
        ControlCommand::Calibrate { frames } => {
            let record = super::calibration_api::measure(state, frames).await?;
            return Ok(serde_json::json!({ "calibration": record }));
        }
    };
    Ok(reply.to_json())
}

/// The initial state of saved demo `id` (all of it: ball, target, joints and velocities).
async fn demo_init(state: &AppState, id: i64) -> Result<InitState, ControlError> {
    let demos = state.demos.clone();
    let rec = tokio::task::spawn_blocking(move || demos.get(id))
        .await
        .map_err(|e| ControlError::Internal(format!("the demo lookup failed: {e}")))?
        .map_err(|e| ControlError::Internal(e.to_string()))?
        .ok_or_else(|| ControlError::Reset(format!("there is no demo {id} to record again")))?;
    let init: InitState = serde_json::from_value(rec.init_state)
        .map_err(|e| ControlError::Reset(format!("demo {id}'s initial state cannot be used: {e}")))?;
    init.validate().map_err(|e| ControlError::Reset(format!("demo {id}'s initial state: {e}")))?;
    Ok(init)
}

async fn resolve_init(
    state: &AppState,
    mode: ResetMode,
    init: Option<InitState>,
) -> Result<(InitState, Option<i64>), ControlError> {
    if let Some(space) = mode.space() {
        let mut rng = state.rng.lock().unwrap_or_else(|p| p.into_inner());
        return Ok((space.sample(&mut rng), None));
    }
    if mode == ResetMode::Explicit {
        let init = init.ok_or_else(|| {
            ControlError::Reset("mode `explicit` needs an `init` object with obj_pos and target_pos".into())
        })?;
        init.validate().map_err(|e| ControlError::Reset(format!("init: {e}")))?;
        return Ok((init, None));
    }
    let store = state.store.clone();
    let next = tokio::task::spawn_blocking(move || store.queue_next())
        .await
        .map_err(|e| ControlError::Internal(format!("the corrective-queue lookup failed: {e}")))?
        .map_err(|e| ControlError::Internal(e.to_string()))?;
    let entry = next.ok_or_else(|| {
        ControlError::Reset("the corrective queue is empty: post failures to /api/queue (or serve --queue FILE)".into())
    })?;
    let init: InitState = serde_json::from_value(entry.init_state)
        .map_err(|e| ControlError::Internal(format!("queue entry {}: {e}", entry.id)))?;
    Ok((init, Some(entry.id)))
}
