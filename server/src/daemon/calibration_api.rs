//! The demonstrator's calibration over HTTP and the control protocol: `GET /api/calibration`
//! (the one in use, when and how it was taken), `POST /api/calibration` (measure one from live
//! frames, or hand one in), and the `calibrate` command the page's button sends. Each new
//! calibration is applied by the loop at once and then kept in the data dir
//! ([`capture::calibrate::CalibrationFile`]), so the next start uses it.

use axum::Json;
use axum::body::Bytes;
use axum::extract::State;
use capture::calibrate::DEFAULT_FRAMES;
use capture::rt::LoopCommand;
use protocol::{CalibrationFrames, CalibrationRecord, CalibrationRequest, CalibrationSource, CommandResult};

use super::response::{ApiError, ControlError};
use super::state::AppState;

/// `GET /api/calibration`.
pub async fn get(State(state): State<AppState>) -> Json<CalibrationRecord> {
    Json((**state.calibration.load()).clone())
}

/// `POST /api/calibration`: `{"measure": true, "frames"?: N}` or `{"calibration": {...}}`
/// ([`CalibrationRequest`], checked as it is parsed). Answers with the record now in use; 400 for
/// a bad body or calibration, 409 when the loop refuses (recording, no usable hand).
pub async fn post(State(state): State<AppState>, body: Bytes) -> Result<Json<CalibrationRecord>, ApiError> {
    let request: CalibrationRequest = serde_json::from_slice(&body).map_err(|e| {
        ApiError::bad(format!(
            "bad calibration request: {e}; send {{\"measure\": true}} (hold the hand neutral) or {{\"calibration\": {{...}}}}"
        ))
    })?;
    match request {
        CalibrationRequest::Measure { frames, .. } => Ok(Json(measure(&state, frames).await?)),
        CalibrationRequest::Use { calibration } => {
            let record = CalibrationRecord {
                calibration: *calibration,
                source: CalibrationSource::Posted,
                taken_wall_us: state.clock.wall_us(),
                frames: 0,
            };
            Ok(Json(apply(&state, LoopCommandKind::Set(Box::new(record))).await?))
        }
    }
}

/// Measures a calibration from the next `frames` frames (default a second's worth) and keeps it.
pub async fn measure(state: &AppState, frames: Option<CalibrationFrames>) -> Result<CalibrationRecord, ControlError> {
    let frames = frames.map_or(DEFAULT_FRAMES, CalibrationFrames::get);
    apply(state, LoopCommandKind::Measure(frames)).await
}

enum LoopCommandKind {
    Measure(usize),
    Set(Box<CalibrationRecord>),
}

async fn apply(state: &AppState, kind: LoopCommandKind) -> Result<CalibrationRecord, ControlError> {
    let reply = state
        .rt
        .ask(|reply| match kind {
            LoopCommandKind::Measure(frames) => LoopCommand::Calibrate { frames, reply },
            LoopCommandKind::Set(record) => LoopCommand::SetCalibration { record, reply },
        })
        .await?;
    let CommandResult::Calibrated { calibration: record } = reply else {
        return Err(ControlError::Internal(format!("the loop answered a calibration with {reply:?}")));
    };
    state.calibration.store(std::sync::Arc::new(record.clone()));
    // In use already; keeping it is the file's business (a failure is the daemon's, said so).
    let (file, keep) = (state.calibration_file.clone(), record.clone());
    match tokio::task::spawn_blocking(move || file.save(&keep)).await {
        Ok(Ok(())) => Ok(record),
        Ok(Err(e)) => Err(ControlError::Internal(format!("the calibration is in use but was not stored: {e}"))),
        Err(e) => Err(ControlError::Internal(format!("storing the calibration failed: {e}"))),
    }
}
