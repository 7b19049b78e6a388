//! Sessions over HTTP (`docs/protocol.md`, "Sessions"); the work is [`super::session::Sessions`]'.
//!
//! - `POST /api/sessions` — `{"protocol": "corrective"|"random", ...}` → 201 and the view; 422
//!   naming the field of a bad request, 409 naming the running session.
//! - `GET /api/sessions` (newest first), `GET /api/sessions/{id}`.
//! - `POST /api/sessions/{id}/cancel`, `POST /api/sessions/{id}/retry` → the view; 409 when the
//!   session cannot be cancelled (it ended) or retried (it is not failed).

use axum::Json;
use axum::Router;
use axum::body::Bytes;
use axum::extract::{Path, State};
use axum::http::StatusCode;
use axum::routing::{get, post};
use protocol::SessionView;

use super::response::{ApiError, blocking};
use super::state::AppState;

/// The sessions routes (merged into the daemon's protected router).
pub fn routes() -> Router<AppState> {
    Router::new()
        .route("/api/sessions", get(list).post(create))
        .route("/api/sessions/{id}", get(get_session))
        .route("/api/sessions/{id}/cancel", post(cancel))
        .route("/api/sessions/{id}/retry", post(retry))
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
