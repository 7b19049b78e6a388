//! The corrective queue over HTTP: the ranked failure states a corrective demo answers, and the
//! policy that failed there (π0), so the page can show each entry's rank and π0's return and play
//! π0's rollout before the demonstrator records from the same state.
//!
//! - `GET /api/queue` — every entry, with its `rank` among the entries queued with it.
//! - `POST /api/queue` — a JSON array of initial states (`dexrec failures -o`), or
//!   `{"states": [...], "policy": {...}}` to give π0 as well.
//! - `GET /api/queue/policy` — whether a policy is known, and where it came from.
//! - `GET /api/queue/{id}/rollout[?summary=true]` — π0 rolled out from the entry's state in its
//!   own environment, as a [`capture::playback::Playback`] (without the poses with `summary`).
//!
//! π0 is kept in the data dir (`corrective-policy.json`, written atomically) by
//! [`super::state::QueuePolicy`].

use axum::Json;
use axum::body::Bytes;
use axum::extract::{Path, Query, State};
use axum::http::StatusCode;
use protocol::rest::QueuePolicyInfo;
use protocol::{GivenInit, QueueItem, QueueRequest, QueueRequestError};
use serde::Deserialize;

use super::response::{ApiError, blocking};
use super::state::AppState;

/// `GET /api/queue`.
pub async fn get_queue(State(state): State<AppState>) -> Result<Json<Vec<QueueItem>>, ApiError> {
    let store = state.store.clone();
    blocking(move || store.queue_list().map(QueueItem::rank_all)).await.map(Json)
}

/// `POST /api/queue`: the states become the queue (pending entries are replaced, answered ones
/// kept); with `policy`, π0 is replaced too. Nothing changes if either is invalid. The body is
/// parsed in one pass ([`QueueRequest::parse`]): 400 naming the entry at fault, 413 beyond
/// [`protocol::MAX_QUEUE_ENTRIES`] states.
pub async fn post_queue(State(state): State<AppState>, body: Bytes) -> Result<Json<Vec<QueueItem>>, ApiError> {
    let store = state.store.clone();
    let holder = state.queue_policy.clone();
    let now_us = state.clock.wall_us();
    blocking(move || {
        let request = QueueRequest::parse(&body).map_err(|e| match e {
            QueueRequestError::TooMany => ApiError::new(StatusCode::PAYLOAD_TOO_LARGE, e.to_string()),
            e => ApiError::bad(format!("the queue: {e}")),
        })?;
        if let Some(p) = request.policy {
            holder.set(p).map_err(ApiError::internal)?;
        }
        let states: Vec<sim::InitState> = request.states.into_iter().map(GivenInit::into_state).collect();
        store.queue_replace(&states, now_us).map(QueueItem::rank_all).map_err(ApiError::from)
    })
    .await
    .map(Json)
}

/// `GET /api/queue/policy`.
pub async fn get_policy(State(state): State<AppState>) -> Json<QueuePolicyInfo> {
    let policy = state.queue_policy.get();
    Json(QueuePolicyInfo { loaded: policy.is_some(), source: policy.map(|p| p.source.clone()) })
}

/// `?summary=` of the rollout route.
#[derive(Debug, Deserialize)]
pub struct RolloutQuery {
    /// Leave out the poses (the return, goal steps and success only).
    #[serde(default)]
    pub summary: bool,
}

/// `GET /api/queue/{id}/rollout`: π0 from entry `id`'s state, `sim::HORIZON` steps, its mean
/// action (as failure ranking ran it). 404 for no such entry, 409 when no policy is known.
pub async fn rollout(
    State(state): State<AppState>,
    Path(id): Path<i64>,
    Query(q): Query<RolloutQuery>,
) -> Result<Json<capture::playback::Playback>, ApiError> {
    let policy = state.queue_policy.get().ok_or_else(|| {
        ApiError::new(
            StatusCode::CONFLICT,
            "the corrective queue has no policy: POST /api/queue {\"states\": [...], \"policy\": {...}} \
             (or serve --queue FILE --queue-policy POLICY)",
        )
    })?;
    let store = state.store.clone();
    let model = state.model.clone();
    blocking(move || {
        let entry =
            store.queue_get(id)?.ok_or_else(|| ApiError::not_found(format!("no corrective-queue entry {id}")))?;
        pi0_playback(&model, &policy, &entry.init_state, format!("π0 at queue entry {id}"), q.summary)
    })
    .await
    .map(Json)
}

/// π0's mean-action rollout from `init` for `sim::HORIZON` steps, as "Watch π0 here" plays it
/// (the station's queue and a session's); `summary` leaves out the poses.
pub fn pi0_playback(
    model: &sim::AdroitModel,
    policy: &sim::GaussianMlpPolicy,
    init: &sim::InitState,
    title: String,
    summary: bool,
) -> Result<capture::playback::Playback, ApiError> {
    let mut p =
        capture::playback::of_policy(model, policy, init, sim::HORIZON, title, !summary).map_err(ApiError::internal)?;
    if summary {
        p.steps.clear();
    }
    Ok(p)
}
