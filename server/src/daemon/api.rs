//! The REST API. Every route but `/api/health` needs the token (see [`super::auth`]).
//!
//! - `GET /api/health` — liveness, no auth.
//! - `GET /api/status` — the loop snapshot (phase, step, loop timing, hand tracking).
//! - `POST /api/control` — a control command (same JSON as the websocket's).
//! - `GET /api/demos`, `GET /api/demos/{id}`, `DELETE /api/demos/{id}` (409 while a job uses it).
//! - `GET /api/demos/{id}/file?format=mcap|dapg` — the episode MCAP or a DAPG pickle of it.
//! - `POST /api/demos` — upload an episode MCAP or a DAPG pickle (validated; size-limited;
//!   stored as episode MCAP either way).
//! - `PATCH /api/demos/{id}` — replace a demo's tags (`excluded` keeps it out of training).
//! - `GET /api/demos/{id}/playback` — every step's body poses, to watch the demo again.
//! - `GET /api/scene`, `GET /api/scene/meshes.bin` — what the page draws.

use axum::Json;
use axum::body::Bytes;
use axum::extract::{Path, Query, State};
use axum::http::{StatusCode, header};
use axum::response::{IntoResponse, Response};
use protocol::rest::{Health, TagsPatch, Uploaded};
use protocol::{CommandResult, DemoRecord, Request, Status};
use serde::Deserialize;

use super::control;
use super::response::{ApiError, blocking};
use super::state::AppState;
use capture::demo_file::{self, DemoFormat, UploadError};

fn internal(e: impl std::fmt::Display) -> ApiError {
    ApiError::internal(e)
}

fn bad(e: impl Into<String>) -> ApiError {
    ApiError::bad(e)
}

/// `GET /api/health`.
pub async fn health() -> Json<Health> {
    Json(Health { ok: true, version: env!("CARGO_PKG_VERSION").into() })
}

/// `GET /api/status`: the latest state without the body poses.
pub async fn status(State(state): State<AppState>) -> Json<Status> {
    Json(state.rt.snapshot.load().status.clone())
}

/// `POST /api/control`: the same JSON as a websocket command (`v` and `id` optional), run by the
/// same functions; a malformed command is 400, a refused one 409.
pub async fn control(State(state): State<AppState>, body: Bytes) -> Result<Json<CommandResult>, ApiError> {
    let text = std::str::from_utf8(&body).map_err(|_| bad("the command is not UTF-8 JSON"))?;
    let request = Request::parse(text).map_err(|(_, e)| ApiError::from(e))?;
    Ok(Json(control::execute(&state, request.command).await?))
}

/// `GET /api/demos`.
pub async fn list_demos(State(state): State<AppState>) -> Result<Json<Vec<DemoRecord>>, ApiError> {
    let store = state.demos.clone();
    blocking(move || store.list().map_err(internal)).await.map(Json)
}

/// `GET /api/demos/{id}`.
pub async fn get_demo(State(state): State<AppState>, Path(id): Path<i64>) -> Result<Json<DemoRecord>, ApiError> {
    let store = state.demos.clone();
    blocking(move || store.get(id).map_err(internal)?.ok_or_else(|| not_found(id))).await.map(Json)
}

fn not_found(id: i64) -> ApiError {
    ApiError::not_found(format!("no demo {id}"))
}

/// `DELETE /api/demos/{id}`: refused (409) while a queued or running job trains on the demo.
pub async fn delete_demo(State(state): State<AppState>, Path(id): Path<i64>) -> Result<StatusCode, ApiError> {
    let store = state.demos.clone();
    let jobs = state.jobs.clone();
    let deleted = blocking(move || {
        let active = jobs
            .list()
            .map_err(internal)?
            .into_iter()
            .find(|j| matches!(j.state, jobs::JobState::Queued | jobs::JobState::Running) && j.demos.contains(&id));
        if let Some(job) = active {
            return Err(ApiError::new(
                StatusCode::CONFLICT,
                format!(
                    "demo {id} is used by job {} ({}): cancel the job (POST /api/jobs/{}/cancel) or wait for it to end",
                    job.id,
                    job.state.as_str(),
                    job.id
                ),
            ));
        }
        store.delete(id).map_err(internal)
    })
    .await?;
    if deleted {
        state.notify_demos_changed();
        Ok(StatusCode::NO_CONTENT)
    } else {
        Err(not_found(id))
    }
}

/// `PATCH /api/demos/{id}` with `{"tags": [...]}`: replaces the demo's tags in the index (the
/// episode file keeps the ones it was saved with). 400 for a bad tag, 404 for no such demo.
pub async fn patch_demo(
    State(state): State<AppState>,
    Path(id): Path<i64>,
    body: Bytes,
) -> Result<Json<DemoRecord>, ApiError> {
    // The tags are checked as they are parsed (`protocol::Tags`).
    let patch: TagsPatch = serde_json::from_slice(&body)
        .map_err(|e| bad(format!("bad demo change: {e}; send {{\"tags\": [\"...\"]}}")))?;
    let tags = patch.tags.into_vec();
    let store = state.demos.clone();
    let rec = blocking(move || store.set_tags(id, &tags).map_err(internal)?.ok_or_else(|| not_found(id))).await?;
    state.notify_demos_changed();
    Ok(Json(rec))
}

/// `GET /api/demos/{id}/playback`: every step's body poses, time, reward and goal count, for
/// watching the demo again on the page (see [`capture::playback`]).
pub async fn demo_playback(
    State(state): State<AppState>,
    Path(id): Path<i64>,
) -> Result<Json<capture::playback::Playback>, ApiError> {
    let store = state.demos.clone();
    let model = state.model.clone();
    blocking(move || {
        let rec = store.get(id).map_err(internal)?.ok_or_else(|| not_found(id))?;
        let stored = store.read_verified(&rec).map_err(internal)?.map_err(internal)?;
        let (bytes, name) = demo_file::served(&model, &rec, stored, DemoFormat::Mcap).map_err(internal)?;
        let ep = recordings::EpisodeReader::from_bytes(&bytes, &name, recordings::ReadMode::Recover)
            .map_err(|e| ApiError::new(StatusCode::UNPROCESSABLE_ENTITY, e.to_string()))?;
        capture::playback::of_episode(&model, &ep, format!("demo {id}"))
            .map_err(|e| ApiError::new(StatusCode::UNPROCESSABLE_ENTITY, e.to_string()))
    })
    .await
    .map(Json)
}

/// `?format=` of the file route.
#[derive(Debug, Deserialize)]
pub struct FileQuery {
    /// `mcap` (default) or `dapg`.
    #[serde(default)]
    format: Option<String>,
}

/// `GET /api/demos/{id}/file`: the demo as its episode MCAP or as a hand_dapg pickle; every
/// stored demo serves both (see [`capture::demo_file`]).
pub async fn demo_file(
    State(state): State<AppState>,
    Path(id): Path<i64>,
    Query(q): Query<FileQuery>,
) -> Result<Response, ApiError> {
    let format = DemoFormat::parse(q.format.as_deref()).map_err(|e| bad(e.to_string()))?;
    let store = state.demos.clone();
    let model = state.model.clone();
    let (bytes, name) = blocking(move || {
        let rec = store.get(id).map_err(internal)?.ok_or_else(|| not_found(id))?;
        let stored = store.read_verified(&rec).map_err(internal)?.map_err(internal)?;
        demo_file::served(&model, &rec, stored, format).map_err(internal)
    })
    .await?;
    Ok(attachment(bytes, format.mime(), &name))
}

fn attachment(bytes: Vec<u8>, mime: &str, name: &str) -> Response {
    (
        [
            (header::CONTENT_TYPE, mime.to_string()),
            (header::CONTENT_DISPOSITION, format!("attachment; filename=\"{name}\"")),
        ],
        bytes,
    )
        .into_response()
}

/// `POST /api/demos`: the body is an episode MCAP or a DAPG pickle (one demo or a list).
/// Everything is validated (and a pickle's demos replayed) before anything is stored; a pickle
/// with several demos stores each as its own episode MCAP.
pub async fn upload_demo(State(state): State<AppState>, body: Bytes) -> Result<(StatusCode, Json<Uploaded>), ApiError> {
    if body.is_empty() {
        return Err(bad("empty upload: send an episode .mcap or a DAPG .pickle as the request body"));
    }
    let store = state.demos.clone();
    let operator = state.operator.clone();
    let model = state.model.clone();
    let now_us = state.clock.wall_us();
    let records = blocking(move || {
        let demos = demo_file::canonical_uploads(&model, &body, &operator, now_us).map_err(|e| {
            let status = match &e {
                UploadError::UnknownType(_) => StatusCode::UNSUPPORTED_MEDIA_TYPE,
                e if e.is_client_error() => StatusCode::UNPROCESSABLE_ENTITY,
                _ => StatusCode::INTERNAL_SERVER_ERROR,
            };
            ApiError::new(status, e.to_string())
        })?;
        let mut out = Vec::with_capacity(demos.len());
        for d in demos {
            if let Some(check) = &d.replay
                && !check.reproduced()
            {
                tracing::warn!(demo = out.len(), "uploaded DAPG demo: {}", check.describe());
            }
            out.push(store.insert(d.demo, &d.mcap, "mcap").map_err(internal)?);
        }
        Ok::<_, ApiError>(out)
    })
    .await?;
    state.notify_demos_changed();
    Ok((StatusCode::CREATED, Json(Uploaded { demos: records })))
}

/// `GET /api/scene`.
pub async fn scene(State(state): State<AppState>) -> Json<serde_json::Value> {
    let (task, scene) = state.tasks.scene();
    let mut doc = scene.and_then(|s| serde_json::to_value(&*s).ok()).unwrap_or_default();
    if let Some(m) = doc.as_object_mut() {
        m.insert("task".into(), serde_json::json!(task));
    }
    Json(doc)
}

/// `GET /api/scene/meshes.bin`.
pub async fn scene_meshes(State(state): State<AppState>) -> Response {
    let blob = state.tasks.scene().1.map(|s| s.blob.clone()).unwrap_or_default();
    ([(header::CONTENT_TYPE, "application/octet-stream")], blob).into_response()
}
