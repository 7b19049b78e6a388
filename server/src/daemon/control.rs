//! Episode control commands, shared by the websocket and `POST /api/control`: parse, resolve the
//! initial state (sampling happens here, on the request side, never on the loop), forward to the
//! loop, and return its reply.

use serde::Deserialize;
use sim::{InitSpace, InitState};

use super::AppState;
use super::rt::LoopCommand;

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
    /// Liveness check.
    Ping,
}

/// Runs a command; Ok carries the JSON result.
pub async fn execute(state: &AppState, cmd: ControlCommand) -> Result<serde_json::Value, String> {
    match cmd {
        ControlCommand::Ping => Ok(serde_json::json!({ "pong": true })),
        ControlCommand::Reset { mode, init } => {
            let (init, queue_entry) = resolve_init(state, &mode, init).await?;
            state.rt.ask(|reply| LoopCommand::Reset { init, mode, queue_entry, reply }).await
        }
        ControlCommand::Start { operator } => {
            let operator = operator.unwrap_or_else(|| state.operator.clone());
            state.rt.ask(|reply| LoopCommand::Start { operator, reply }).await
        }
        ControlCommand::Stop => state.rt.ask(|reply| LoopCommand::Stop { reply }).await,
        // The recorder announces the new demo on `demos_changed` once it is stored.
        ControlCommand::Save { tags } => state.rt.ask(|reply| LoopCommand::Save { tags, reply }).await,
        ControlCommand::Discard => state.rt.ask(|reply| LoopCommand::Discard { reply }).await,
    }
}

async fn resolve_init(
    state: &AppState,
    mode: &str,
    init: Option<InitState>,
) -> Result<(InitState, Option<i64>), String> {
    match mode {
        "explicit" => {
            let init = init.ok_or("mode `explicit` needs an `init` object with obj_pos and target_pos")?;
            init.validate().map_err(|e| format!("init: {e}"))?;
            Ok((init, None))
        }
        "corrective" => {
            let store = state.store.clone();
            let next = tokio::task::spawn_blocking(move || store.queue_next())
                .await
                .map_err(|e| e.to_string())?
                .map_err(|e| e.to_string())?;
            let entry =
                next.ok_or("the corrective queue is empty: post failures to /api/queue (or serve --queue FILE)")?;
            let init: InitState =
                serde_json::from_value(entry.init_state).map_err(|e| format!("queue entry {}: {e}", entry.id))?;
            Ok((init, Some(entry.id)))
        }
        space => {
            let space: InitSpace = space
                .parse()
                .map_err(|e: String| format!("{e}; modes are original, restrictive, full, explicit, corrective"))?;
            let mut rng = state.rng.lock().unwrap_or_else(|p| p.into_inner());
            Ok((space.sample(&mut rng), None))
        }
    }
}
