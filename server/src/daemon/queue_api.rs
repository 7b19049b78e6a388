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
//! π0 is kept in the data dir (`corrective-policy.json`, written atomically).

use std::path::{Path as FsPath, PathBuf};
use std::sync::Arc;

use arc_swap::ArcSwapOption;
use axum::Json;
use axum::body::Bytes;
use axum::extract::{Path, Query, State};
use axum::http::StatusCode;
use capture::store::QueueEntry;
use serde::{Deserialize, Serialize};
use serde_json::{Value, json};
use sim::{GaussianMlpPolicy, InitState};

use super::response::{ApiError, blocking};
use super::state::AppState;

/// The policy file in the data dir.
pub const POLICY_FILE: &str = "corrective-policy.json";

/// π0, the policy whose failures the queue holds: loaded at start, replaced by a `POST`.
#[derive(Debug)]
pub struct QueuePolicy {
    path: PathBuf,
    current: ArcSwapOption<GaussianMlpPolicy>,
}

impl QueuePolicy {
    /// The policy kept in `data_dir`, if any (a damaged file is named in a warning and left
    /// alone).
    pub fn open(data_dir: &FsPath) -> Self {
        let path = data_dir.join(POLICY_FILE);
        let current = match GaussianMlpPolicy::load(&path) {
            Ok(p) => Some(Arc::new(p)),
            Err(sim::SimError::Io { source, .. }) if source.kind() == std::io::ErrorKind::NotFound => None,
            Err(e) => {
                tracing::warn!("{e}; the corrective queue has no policy to show until one is posted");
                None
            }
        };
        QueuePolicy { path, current: ArcSwapOption::new(current) }
    }

    /// The policy, if one is known.
    pub fn get(&self) -> Option<Arc<GaussianMlpPolicy>> {
        self.current.load_full()
    }

    /// Keeps `policy` (atomically) and uses it from now on.
    pub fn set(&self, policy: GaussianMlpPolicy) -> Result<(), ApiError> {
        let text = serde_json::to_vec(&policy.to_file()).map_err(ApiError::internal)?;
        crashsafe::atomic::write_atomic(&self.path, &text)
            .map_err(|e| ApiError::internal(format!("{}: {e}", self.path.display())))?;
        self.current.store(Some(Arc::new(policy)));
        Ok(())
    }
}

/// A queue entry as the API lists it.
#[derive(Debug, Serialize)]
pub struct QueueItem {
    /// The entry.
    #[serde(flatten)]
    pub entry: QueueEntry,
    /// Its rank among the entries queued with it (1 = π0's worst failure).
    pub rank: usize,
    /// How many were queued with it.
    pub of: usize,
}

fn ranked(entries: Vec<QueueEntry>) -> Vec<QueueItem> {
    let batch = |e: &QueueEntry| e.created_wall_us;
    let all: Vec<(i64, i64)> = entries.iter().map(|e| (batch(e), e.id)).collect();
    entries
        .into_iter()
        .map(|entry| {
            let same: Vec<i64> = all.iter().filter(|(b, _)| *b == entry.created_wall_us).map(|(_, id)| *id).collect();
            let rank = same.iter().filter(|id| **id < entry.id).count() + 1;
            QueueItem { rank, of: same.len(), entry }
        })
        .collect()
}

/// `GET /api/queue`.
pub async fn get_queue(State(state): State<AppState>) -> Result<Json<Vec<QueueItem>>, ApiError> {
    let store = state.store.clone();
    blocking(move || store.queue_list().map(ranked)).await.map(Json)
}

/// `POST /api/queue`: the states become the queue (pending entries are replaced, answered ones
/// kept); with `policy`, π0 is replaced too. Nothing changes if either is invalid.
pub async fn post_queue(State(state): State<AppState>, body: Bytes) -> Result<Json<Vec<QueueItem>>, ApiError> {
    let text = std::str::from_utf8(&body).map_err(|_| ApiError::bad("the queue is not UTF-8 JSON"))?;
    let value: Value =
        serde_json::from_str(text).map_err(|e| ApiError::bad(format!("the queue is not valid JSON: {e}")))?;
    let (states_text, policy) = match value {
        Value::Object(mut m) if m.contains_key("states") => {
            let states = m.remove("states").unwrap_or(Value::Null);
            let policy = match m.remove("policy") {
                None | Some(Value::Null) => None,
                Some(p) => Some(
                    GaussianMlpPolicy::from_json(&p.to_string()).map_err(|e| ApiError::bad(format!("policy: {e}")))?,
                ),
            };
            if let Some(k) = m.keys().next() {
                return Err(ApiError::bad(format!(
                    "unknown field `{k}`: a queue is {{\"states\": [...], \"policy\"?: {{...}}}}"
                )));
            }
            (states.to_string(), policy)
        }
        _ => (text.to_string(), None),
    };
    let states = sim::spaces::parse_init_states(&states_text).map_err(|e| ApiError::bad(e.to_string()))?;
    let values: Vec<Value> = states.iter().map(|s| serde_json::to_value(s).unwrap_or_default()).collect();
    if let Some(p) = policy {
        let holder = state.queue_policy.clone();
        blocking(move || holder.set(p)).await?;
    }
    let store = state.store.clone();
    blocking(move || store.queue_replace(&values, capture::clock::wall_us()).map(ranked)).await.map(Json)
}

/// `GET /api/queue/policy`.
pub async fn get_policy(State(state): State<AppState>) -> Json<Value> {
    Json(match state.queue_policy.get() {
        Some(p) => json!({ "loaded": true, "source": p.source }),
        None => json!({ "loaded": false }),
    })
}

/// `?summary=` of the rollout route.
#[derive(Debug, Deserialize)]
pub struct RolloutQuery {
    /// Leave out the poses (the return, goal steps and success only).
    #[serde(default)]
    summary: bool,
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
        let entry = store
            .queue_list()?
            .into_iter()
            .find(|e| e.id == id)
            .ok_or_else(|| ApiError::not_found(format!("no corrective-queue entry {id}")))?;
        let init: InitState = serde_json::from_value(entry.init_state)
            .map_err(|e| ApiError::internal(format!("queue entry {id}: {e}")))?;
        let mut p = capture::playback::of_policy(
            &model,
            &policy,
            &init,
            sim::HORIZON,
            format!("π0 at queue entry {id}"),
            !q.summary,
        )
        .map_err(ApiError::internal)?;
        if q.summary {
            p.steps.clear();
        }
        Ok::<_, ApiError>(p)
    })
    .await
    .map(Json)
}
