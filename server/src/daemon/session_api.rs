//! Sessions over HTTP (`docs/protocol.md`, "Sessions"); the work is [`super::session::Sessions`]'.
//!
//! - `POST /api/sessions` — `{"protocol": "corrective"|"random", ...}` → 201 and the view; 422
//!   naming the field of a bad request, 409 naming the running session.
//! - `GET /api/sessions` (newest first), `GET /api/sessions/{id}`.
//! - `POST /api/sessions/{id}/cancel`, `POST /api/sessions/{id}/retry` → the view; 409 when the
//!   session cannot be cancelled (it ended) or retried (it is not failed).
//! - `GET /api/sessions/{id}/queue/{rank}/rollout[?summary=true]` — π0 rolled out from a
//!   corrective session's queue entry ("Watch π0 here"), as `GET /api/queue/{id}/rollout` does
//!   for the station's queue.

use axum::Json;
use axum::Router;
use axum::body::Bytes;
use axum::extract::{Path, Query, State};
use axum::http::StatusCode;
use axum::routing::{get, post};
use protocol::SessionView;

use super::queue_api::pi0_playback;
use super::response::{ApiError, blocking};
use super::state::AppState;

/// The sessions routes (merged into the daemon's protected router).
pub fn routes() -> Router<AppState> {
    Router::new()
        .route("/api/sessions", get(list).post(create))
        .route("/api/sessions/{id}", get(get_session))
        .route("/api/sessions/{id}/cancel", post(cancel))
        .route("/api/sessions/{id}/retry", post(retry))
        .route("/api/sessions/{id}/queue/{rank}/rollout", get(rollout))
}

/// `POST /api/sessions`.
pub async fn create(State(state): State<AppState>, body: Bytes) -> Result<(StatusCode, Json<SessionView>), ApiError> {
    let sessions = state.sessions.clone();
    let view = blocking(move || sessions.create(&body)).await?;
    Ok((StatusCode::CREATED, Json(view)))
}

/// `GET /api/sessions`.
pub async fn list(State(state): State<AppState>) -> Result<Json<Vec<SessionView>>, ApiError> {
    let sessions = state.sessions.clone();
    blocking(move || sessions.list()).await.map(Json)
}

/// `GET /api/sessions/{id}`.
pub async fn get_session(State(state): State<AppState>, Path(id): Path<i64>) -> Result<Json<SessionView>, ApiError> {
    let sessions = state.sessions.clone();
    blocking(move || sessions.get(id)).await.map(Json)
}

/// `POST /api/sessions/{id}/cancel`.
pub async fn cancel(State(state): State<AppState>, Path(id): Path<i64>) -> Result<Json<SessionView>, ApiError> {
    let sessions = state.sessions.clone();
    blocking(move || sessions.cancel(id)).await.map(Json)
}

/// `POST /api/sessions/{id}/retry`.
pub async fn retry(State(state): State<AppState>, Path(id): Path<i64>) -> Result<Json<SessionView>, ApiError> {
    let sessions = state.sessions.clone();
    blocking(move || sessions.retry(id)).await.map(Json)
}

/// `GET /api/sessions/{id}/queue/{rank}/rollout`: π0 (the session's `pi0` job's policy) from the
/// entry's state, `sim::HORIZON` steps, its mean action (as the ranking ran it).
pub async fn rollout(
    State(state): State<AppState>,
    Path((id, rank)): Path<(i64, usize)>,
    Query(q): Query<super::queue_api::RolloutQuery>,
) -> Result<Json<capture::playback::Playback>, ApiError> {
    let sessions = state.sessions.clone();
    let model = state.model.clone();
    blocking(move || {
        let (policy, init) = sessions.pi0_at(id, rank)?;
        pi0_playback(&model, &policy, &init, format!("π0 at session {id}'s queue entry {rank}"), q.summary)
    })
    .await
    .map(Json)
}
