//! The websocket: state at ≈30 Hz out, control commands in.
//!
//! Protocol version 1 (documented in `web/PROTOCOL.md`). Server → client messages are JSON
//! objects with a `type`: `hello` (once: protocol version, source), `state` (the loop snapshot),
//! `reply` (to a command: `id`, `ok`, `result` or `error`), `error` (a message that could not be
//! understood), `demos_changed` (the demo list changed), `job` (a training job changed: the whole
//! job), `jobs_changed` (job messages were dropped for a slow viewer: refetch the list). Client →
//! server: `{"id": any, "cmd": "reset"|"start"|"stop"|"save"|"discard"|"ping", ...}`. A bad
//! message gets an `error` reply; the connection and the daemon carry on.

use std::time::Duration;

use axum::extract::State;
use axum::extract::ws::{Message, WebSocket, WebSocketUpgrade};
use axum::response::Response;
use serde_json::{Value, json};

use super::control::{self, PROTOCOL_VERSION};
use super::state::AppState;

/// State messages per second sent to each viewer.
pub const STATE_HZ: u64 = 30;

/// `GET /ws`.
pub async fn upgrade(State(state): State<AppState>, ws: WebSocketUpgrade) -> Response {
    ws.max_message_size(64 * 1024).on_upgrade(move |socket| session(state, socket))
}

async fn session(state: AppState, mut socket: WebSocket) {
    let hello = json!({ "type": "hello", "v": PROTOCOL_VERSION, "source": state.rt.snapshot.load().source });
    if socket.send(Message::Text(hello.to_string().into())).await.is_err() {
        return;
    }
    let mut ticker = tokio::time::interval(Duration::from_millis(1000 / STATE_HZ));
    ticker.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Skip);
    let mut demos_changed = state.demos_changed.subscribe();
    let mut jobs_changed = state.jobs.subscribe();
    let mut shutdown = state.shutdown.clone();
    loop {
        tokio::select! {
            _ = shutdown.recv() => {
                let _ = socket.send(Message::Close(None)).await;
                break;
            }
            _ = ticker.tick() => {
                let text = state_message(&state);
                if socket.send(Message::Text(text.1.as_str().into())).await.is_err() {
                    break;
                }
            }
            changed = demos_changed.recv() => {
                if changed.is_ok() && socket.send(Message::Text(json!({"type": "demos_changed"}).to_string().into())).await.is_err() {
                    break;
                }
            }
            job = jobs_changed.recv() => {
                let text: std::sync::Arc<str> = match job {
                    Ok(text) => text,
                    Err(tokio::sync::broadcast::error::RecvError::Lagged(_)) => r#"{"type":"jobs_changed"}"#.into(),
                    Err(tokio::sync::broadcast::error::RecvError::Closed) => break,
                };
                if socket.send(Message::Text(text.as_ref().into())).await.is_err() {
                    break;
                }
            }
            msg = socket.recv() => {
                let Some(Ok(msg)) = msg else { break };
                let reply = match msg {
                    Message::Text(text) => handle_text(&state, text.as_str()).await,
                    Message::Binary(_) => json!({"type": "error", "error": "binary messages are not part of the protocol; send JSON text"}),
                    Message::Close(_) => break,
                    _ => continue,
                };
                if socket.send(Message::Text(reply.to_string().into())).await.is_err() {
                    break;
                }
            }
        }
    }
}

/// The newest snapshot as a `state` message. The first viewer to see a new snapshot serializes
/// it; the others reuse the text (two racing viewers may both serialize: harmless).
fn state_message(state: &AppState) -> std::sync::Arc<(i64, String)> {
    let snap = state.rt.snapshot.load_full();
    let cached = state.state_message.load_full();
    if cached.0 == snap.state_host_us {
        return cached;
    }
    let mut v = serde_json::to_value(&*snap).unwrap_or(Value::Null);
    if let Value::Object(m) = &mut v {
        m.insert("type".into(), "state".into());
    }
    let fresh = std::sync::Arc::new((snap.state_host_us, v.to_string()));
    state.state_message.store(fresh.clone());
    fresh
}

/// Parses and runs one client message; always returns the message to send back.
async fn handle_text(state: &AppState, text: &str) -> Value {
    let (id, cmd) = control::parse_message(text);
    let cmd = match cmd {
        Ok(c) => c,
        Err(e) if id.is_null() => return json!({"type": "error", "error": e.to_string()}),
        Err(e) => return json!({"type": "error", "id": id, "error": e.to_string()}),
    };
    match control::execute(state, cmd).await {
        Ok(result) => json!({"type": "reply", "id": id, "ok": true, "result": result}),
        Err(error) => json!({"type": "reply", "id": id, "ok": false, "error": error.to_string()}),
    }
}
