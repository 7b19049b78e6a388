//! The jobs REST API (`docs/protocol.md`, "Training jobs"). Every route needs the daemon's token
//! (the router's auth layer); the worker routes also need the job's lease token, in the JSON
//! body (`"lease"`) or, for file uploads, as `?lease=`.
//!
//! - `POST /api/jobs`, `GET /api/jobs`, `GET /api/jobs/{id}`, `POST /api/jobs/{id}/cancel`.
//! - `POST /api/jobs/claim`, `POST /api/jobs/{id}/progress`, `PUT|GET /api/jobs/{id}/checkpoint`,
//!   `PUT /api/jobs/{id}/files/{name}`, `POST /api/jobs/{id}/complete|fail|release`.
//! - `GET /api/jobs/{id}/files/{name}`: a result of a done job (`policy.json`, … of a training
//!   job; `ranking.json` of a ranking job).

use axum::Json;
use axum::Router;
use axum::body::Bytes;
use axum::extract::{Path, Query, State};
use axum::http::{StatusCode, header};
use axum::response::{IntoResponse, Response};
use axum::routing::{get, post};
use serde::Deserialize;

use crate::daemon::response::{ApiError, blocking};
use crate::daemon::state::AppState;
use jobs::{
    ClaimRequest, FailRequest, Job, JobError, JobRequest, LeaseReply, LeaseRequest, ProgressReport, parse_body,
};

/// The jobs routes (merged into the daemon's protected router).
pub fn routes() -> Router<AppState> {
    Router::new()
        .route("/api/jobs", get(list).post(create))
        .route("/api/jobs/claim", post(claim))
        .route("/api/jobs/{id}", get(get_job))
        .route("/api/jobs/{id}/progress", post(progress))
        .route("/api/jobs/{id}/checkpoint", get(get_checkpoint).put(put_checkpoint))
        .route("/api/jobs/{id}/files/{name}", get(get_file).put(put_file))
        .route("/api/jobs/{id}/complete", post(complete))
        .route("/api/jobs/{id}/fail", post(fail))
        .route("/api/jobs/{id}/release", post(release))
        .route("/api/jobs/{id}/cancel", post(cancel))
}

type ApiResult<T> = Result<T, ApiError>;

/// `?lease=` of the upload routes.
#[derive(Debug, Deserialize)]
pub struct LeaseQuery {
    /// The lease token.
    #[serde(default)]
    lease: Option<String>,
}

impl LeaseQuery {
    fn token(self) -> Result<String, JobError> {
        self.lease.filter(|l| !l.is_empty()).ok_or_else(|| {
            JobError::BadRequest("missing ?lease=<token>: the lease POST /api/jobs/claim handed out".into())
        })
    }
}

/// `POST /api/jobs`: `{"demos": [ids], "config": {partial TrainConfig}, "name"?: "..."}`, or
/// `{"kind": "rank", "rank": {"policy_job", "eval", "worst"}, "name"?: "..."}` → 201.
pub async fn create(State(state): State<AppState>, body: Bytes) -> ApiResult<(StatusCode, Json<Job>)> {
    let jobs = state.jobs.clone();
    let job = blocking(move || {
        let req: JobRequest = parse_body(&body, "job request")?;
        jobs.create(req)
    })
    .await?;
    tracing::info!(job = job.id, kind = job.kind.as_str(), demos = job.demos.len(), "job queued: {}", job.name);
    Ok((StatusCode::CREATED, Json(job)))
}

/// `GET /api/jobs`: every job, newest first.
pub async fn list(State(state): State<AppState>) -> ApiResult<Json<Vec<Job>>> {
    let jobs = state.jobs.clone();
    blocking(move || jobs.list()).await.map(Json)
}

/// `GET /api/jobs/{id}`.
pub async fn get_job(State(state): State<AppState>, Path(id): Path<i64>) -> ApiResult<Json<Job>> {
    let jobs = state.jobs.clone();
    blocking(move || jobs.get(id)).await.map(Json)
}

/// `POST /api/jobs/claim`: `{"worker": name, "lease_s": s}` → 200 with a claim, or 204.
pub async fn claim(State(state): State<AppState>, body: Bytes) -> ApiResult<Response> {
    let jobs = state.jobs.clone();
    let claim = blocking(move || {
        let req: ClaimRequest = parse_body(&body, "claim request")?;
        jobs.claim(&req)
    })
    .await?;
    Ok(match claim {
        Some(c) => {
            tracing::info!(job = c.job.id, attempt = c.attempt, worker = ?c.job.worker, "job claimed");
            Json(c).into_response()
        }
        None => StatusCode::NO_CONTENT.into_response(),
    })
}

/// `POST /api/jobs/{id}/progress`: heartbeat + progress → the extended lease, or 409.
pub async fn progress(State(state): State<AppState>, Path(id): Path<i64>, body: Bytes) -> ApiResult<Json<LeaseReply>> {
    let jobs = state.jobs.clone();
    blocking(move || {
        let report: ProgressReport = parse_body(&body, "progress report")?;
        jobs.progress(id, report)
    })
    .await
    .map(Json)
}

/// `PUT /api/jobs/{id}/checkpoint?lease=T`: a `dexrec-job-checkpoint-v1` document.
pub async fn put_checkpoint(
    State(state): State<AppState>,
    Path(id): Path<i64>,
    Query(q): Query<LeaseQuery>,
    body: Bytes,
) -> ApiResult<Json<Job>> {
    let jobs = state.jobs.clone();
    blocking(move || jobs.put_checkpoint(id, &q.token()?, &body)).await.map(Json)
}

/// `GET /api/jobs/{id}/checkpoint`.
pub async fn get_checkpoint(State(state): State<AppState>, Path(id): Path<i64>) -> ApiResult<Response> {
    let jobs = state.jobs.clone();
    let bytes = blocking(move || jobs.checkpoint(id)).await?;
    Ok(([(header::CONTENT_TYPE, "application/json")], bytes).into_response())
}

/// `PUT /api/jobs/{id}/files/{name}?lease=T`: one result file of the current attempt → 204.
pub async fn put_file(
    State(state): State<AppState>,
    Path((id, name)): Path<(i64, String)>,
    Query(q): Query<LeaseQuery>,
    body: Bytes,
) -> ApiResult<StatusCode> {
    let jobs = state.jobs.clone();
    blocking(move || jobs.put_file(id, &q.token()?, &name, &body)).await?;
    Ok(StatusCode::NO_CONTENT)
}

/// `GET /api/jobs/{id}/files/{name}`: a result of a done job.
pub async fn get_file(State(state): State<AppState>, Path((id, name)): Path<(i64, String)>) -> ApiResult<Response> {
    let jobs = state.jobs.clone();
    let file = name.clone();
    let bytes = blocking(move || jobs.result_file(id, &file)).await?;
    let mime = match name.rsplit('.').next() {
        Some("json") => "application/json",
        Some("jsonl") => "application/x-ndjson",
        Some("csv") => "text/csv",
        Some("svg") => "image/svg+xml",
        _ => "application/octet-stream",
    };
    let disposition = if mime == "image/svg+xml" { "inline" } else { "attachment" };
    Ok((
        [
            (header::CONTENT_TYPE, mime.to_string()),
            (header::CONTENT_DISPOSITION, format!("{disposition}; filename=\"job-{id}-{name}\"")),
        ],
        bytes,
    )
        .into_response())
}

/// `POST /api/jobs/{id}/complete`: `{"lease": T}` → the done job; 409 for a stale lease.
pub async fn complete(State(state): State<AppState>, Path(id): Path<i64>, body: Bytes) -> ApiResult<Json<Job>> {
    let jobs = state.jobs.clone();
    let job = blocking(move || {
        let req: LeaseRequest = parse_body(&body, "complete request")?;
        jobs.complete(id, &req.lease)
    })
    .await?;
    tracing::info!(job = id, by = ?job.completed_by, "job done");
    Ok(Json(job))
}

/// `POST /api/jobs/{id}/fail`: `{"lease": T, "error": "..."}` → the failed job.
pub async fn fail(State(state): State<AppState>, Path(id): Path<i64>, body: Bytes) -> ApiResult<Json<Job>> {
    let jobs = state.jobs.clone();
    let job = blocking(move || {
        let req: FailRequest = parse_body(&body, "fail request")?;
        jobs.fail(id, &req)
    })
    .await?;
    tracing::warn!(job = id, "job failed: {}", job.error.as_deref().unwrap_or(""));
    Ok(Json(job))
}

/// `POST /api/jobs/{id}/release`: `{"lease": T}` → queued again.
pub async fn release(State(state): State<AppState>, Path(id): Path<i64>, body: Bytes) -> ApiResult<Json<Job>> {
    let jobs = state.jobs.clone();
    blocking(move || {
        let req: LeaseRequest = parse_body(&body, "release request")?;
        jobs.release(id, &req.lease)
    })
    .await
    .map(Json)
}

/// `POST /api/jobs/{id}/cancel` → the cancelled job; 409 if it already ended.
pub async fn cancel(State(state): State<AppState>, Path(id): Path<i64>) -> ApiResult<Json<Job>> {
    let jobs = state.jobs.clone();
    blocking(move || jobs.cancel(id)).await.map(Json)
}
