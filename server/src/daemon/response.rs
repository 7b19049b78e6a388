//! How handlers answer: [`ApiError`], every refusal of the HTTP API as one type (a status and a
//! message, sent as `{"error": "..."}`), converted from each layer's own error with its status;
//! a control command understood but refused ([`ControlError`]; a message that is not one is a
//! [`protocol::BadMessage`]), which the websocket and REST answer each in its own way; and [`blocking`], the one way a handler runs store or
//! queue work off the async executor (a task that panics is a 500 that says so); and
//! [`json_errors`], the layer that turns every other refusal (axum's own path, query and body
//! rejections, 404 and 405, the body limit's 413) into the same `{"error": "..."}` body. A leaf:
//! it names no other module of the daemon.

use axum::Json;
use axum::extract::{MatchedPath, Request};
use axum::http::{StatusCode, header};
use axum::middleware::Next;
use axum::response::{IntoResponse, Response};
use jobs::JobError;

use capture::rt::LoopError;
use protocol::BadMessage;
use protocol::rest::ErrorBody;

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

/// An HTTP error answer.
#[derive(Debug)]
pub struct ApiError {
    status: StatusCode,
    message: String,
}

impl ApiError {
    /// An answer with `status`.
    pub fn new(status: StatusCode, message: impl Into<String>) -> Self {
        ApiError { status, message: message.into() }
    }

    /// 400: the request is malformed.
    pub fn bad(message: impl Into<String>) -> Self {
        Self::new(StatusCode::BAD_REQUEST, message)
    }

    /// 404.
    pub fn not_found(message: impl Into<String>) -> Self {
        Self::new(StatusCode::NOT_FOUND, message)
    }

    /// 500: the daemon failed, not the request.
    pub fn internal(e: impl std::fmt::Display) -> Self {
        Self::new(StatusCode::INTERNAL_SERVER_ERROR, e.to_string())
    }

    /// The status.
    pub fn status(&self) -> StatusCode {
        self.status
    }
}

impl std::fmt::Display for ApiError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{} ({})", self.message, self.status)
    }
}

impl IntoResponse for ApiError {
    fn into_response(self) -> Response {
        if self.status.is_server_error() {
            tracing::error!(status = self.status.as_u16(), "{}", self.message);
        }
        (self.status, Json(ErrorBody { error: self.message })).into_response()
    }
}

impl From<JobError> for ApiError {
    fn from(e: JobError) -> Self {
        Self::new(StatusCode::from_u16(e.status()).unwrap_or(StatusCode::INTERNAL_SERVER_ERROR), e.to_string())
    }
}

impl From<BadMessage> for ApiError {
    fn from(e: BadMessage) -> Self {
        Self::bad(e.to_string())
    }
}

impl From<ControlError> for ApiError {
    fn from(e: ControlError) -> Self {
        let status = match e {
            ControlError::Internal(_) => StatusCode::INTERNAL_SERVER_ERROR,
            ControlError::Invalid(_) => StatusCode::BAD_REQUEST,
            _ => StatusCode::CONFLICT,
        };
        Self::new(status, e.to_string())
    }
}

impl From<capture::store::StoreError> for ApiError {
    fn from(e: capture::store::StoreError) -> Self {
        match e {
            capture::store::StoreError::QueueTooLong { .. } => Self::new(StatusCode::PAYLOAD_TOO_LARGE, e.to_string()),
            e => Self::internal(e),
        }
    }
}

/// Runs blocking work (SQLite, files, MuJoCo) on tokio's blocking pool.
pub async fn blocking<T, E>(f: impl FnOnce() -> Result<T, E> + Send + 'static) -> Result<T, ApiError>
where
    T: Send + 'static,
    E: Into<ApiError> + Send + 'static,
{
    match tokio::task::spawn_blocking(f).await {
        Ok(r) => r.map_err(Into::into),
        Err(e) if e.is_panic() => Err(ApiError::internal(format!("the request's task panicked: {e}"))),
        Err(e) => Err(ApiError::internal(format!("the request's task was cancelled: {e}"))),
    }
}

/// Most of a non-JSON error body that is kept in the JSON one (axum's rejections are one line).
const MAX_REJECTION_BYTES: usize = 4096;

/// Layer over every route: a 4xx or 5xx answer that is not JSON already (axum's rejections of a
/// path segment, a query or a body are `text/plain`, 404 and 405 have no body) becomes
/// `{"error": "..."}` saying the method, the path, the route (whose `{name}` is the parameter at
/// fault) and what was wrong; headers (`Allow` of a 405) are kept.
pub async fn json_errors(request: Request, next: Next) -> Response {
    let method = request.method().clone();
    let path = request.uri().path().to_string();
    let route = request.extensions().get::<MatchedPath>().map(|m| m.as_str().to_string());
    let response = next.run(request).await;
    let status = response.status();
    let is_json = response
        .headers()
        .get(header::CONTENT_TYPE)
        .and_then(|v| v.to_str().ok())
        .is_some_and(|v| v.starts_with("application/json"));
    if !(status.is_client_error() || status.is_server_error()) || is_json {
        return response;
    }
    let (mut parts, body) = response.into_parts();
    let text = match axum::body::to_bytes(body, MAX_REJECTION_BYTES).await {
        Ok(bytes) => String::from_utf8_lossy(&bytes).trim().to_string(),
        Err(_) => String::new(),
    };
    let at = match &route {
        Some(r) if *r != path => format!("{method} {path} (route {r})"),
        _ => format!("{method} {path}"),
    };
    let message = match status {
        StatusCode::NOT_FOUND if route.is_none() && path.starts_with("/api/") => {
            format!("{at}: no such route (docs/protocol.md lists the API)")
        }
        StatusCode::NOT_FOUND if route.is_none() => format!("{at}: no such file"),
        StatusCode::METHOD_NOT_ALLOWED => match parts.headers.get(header::ALLOW).and_then(|v| v.to_str().ok()) {
            Some(allow) if !allow.is_empty() => format!("{at}: method not allowed; this route takes {allow}"),
            _ => format!("{at}: method not allowed on this route (docs/protocol.md lists its methods)"),
        },
        _ if text.is_empty() => format!("{at}: {}", status.canonical_reason().unwrap_or("refused")),
        _ => format!("{at}: {text}"),
    };
    parts.headers.remove(header::CONTENT_LENGTH);
    parts.headers.insert(header::CONTENT_TYPE, header::HeaderValue::from_static("application/json"));
    let body = serde_json::to_vec(&ErrorBody { error: message }).unwrap_or_default();
    Response::from_parts(parts, axum::body::Body::from(body))
}
