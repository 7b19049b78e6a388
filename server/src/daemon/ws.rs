//! The websocket: state at ≈30 Hz out, control commands in, every message one of
//! [`protocol::ServerMessage`] (documented in `docs/protocol.md`).
//!
//! Server → client: `hello` (once: protocol version, source), `state` (the loop snapshot),
//! `reply` (to a command: `id`, `ok`, `result` or `error`), `error` (a message that could not be
//! understood), `demos_changed`, `job` (a training job changed: the whole job, serialized once by
//! the queue for every viewer), `jobs_changed` (job messages were dropped for a slow viewer:
//! refetch the list). Client → server: a [`protocol::Request`]. A bad message gets an `error`
//! reply; the connection and the daemon carry on.

use std::sync::Arc;
use std::time::Duration;

use axum::extract::State;
use axum::extract::ws::{Message, WebSocket, WebSocketUpgrade};
use axum::response::Response;
use protocol::message::Reply;
use protocol::{BadMessage, Request, ServerMessage};
use serde_json::Value;

use super::control;
use super::state::AppState;

/// State messages per second sent to each viewer.
pub const STATE_HZ: u64 = 30;

/// `GET /ws`.
pub async fn upgrade(State(state): State<AppState>, ws: WebSocketUpgrade) -> Response {
    ws.max_message_size(64 * 1024).on_upgrade(move |socket| session(state, socket))
}

/// A message as text (a server message always serializes).
fn text(message: &ServerMessage) -> String {
    serde_json::to_string(message).unwrap_or_default()
}

async fn session(state: AppState, mut socket: WebSocket) {
    let hello = ServerMessage::hello(state.rt.snapshot.load().status.source.clone());
    if socket.send(Message::Text(text(&hello).into())).await.is_err() {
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
                let message = state_message(&state);
                if socket.send(Message::Text(message.1.as_str().into())).await.is_err() {
                    break;
                }
            }
            changed = demos_changed.recv() => {
                if changed.is_ok() && socket.send(Message::Text(text(&ServerMessage::DemosChanged).into())).await.is_err() {
                    break;
                }
            }
            job = jobs_changed.recv() => {
                let message: Arc<str> = match job {
                    Ok(message) => message,
                    Err(tokio::sync::broadcast::error::RecvError::Lagged(_)) => jobs::queue::job_changed_message(),
                    Err(tokio::sync::broadcast::error::RecvError::Closed) => break,
                };
                if socket.send(Message::Text(message.as_ref().into())).await.is_err() {
                    break;
                }
            }
            msg = socket.recv() => {
                let Some(Ok(msg)) = msg else { break };
                let reply = match msg {
                    Message::Text(t) => handle_text(&state, t.as_str()).await,
                    Message::Binary(_) => ServerMessage::Error { id: None, error: BadMessage::Binary.to_string() },
                    Message::Close(_) => break,
                    _ => continue,
                };
                if socket.send(Message::Text(text(&reply).into())).await.is_err() {
                    break;
                }
            }
        }
    }
}

/// The newest snapshot as a `state` message. The first viewer to see a new snapshot serializes
/// it; the others reuse the text (two racing viewers may both serialize: harmless).
fn state_message(state: &AppState) -> Arc<(i64, String)> {
    let snap = state.rt.snapshot.load_full();
    let cached = state.state_message.load_full();
    if cached.0 == snap.status.state_host_us {
        return cached;
    }
    let message = ServerMessage::State(Box::new((*snap).clone()));
    let fresh = Arc::new((snap.status.state_host_us, text(&message)));
    state.state_message.store(fresh.clone());
    fresh
}

/// Parses and runs one client message; always returns the message to send back.
async fn handle_text(state: &AppState, text: &str) -> ServerMessage {
    let request = match Request::parse(text) {
        Ok(r) => r,
        Err((id, e)) => return ServerMessage::Error { id: id.filter(|v| !v.is_null()), error: e.to_string() },
    };
    let id: Option<Value> = request.id;
    match control::execute(state, request.command).await {
        Ok(result) => ServerMessage::Reply(Box::new(Reply::ok(id, result))),
        Err(error) => ServerMessage::Reply(Box::new(Reply::refused(id, error))),
    }
}
