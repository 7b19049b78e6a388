//! [`CalibrationRecord`]: the calibration in use with when and how it was taken — what
//! `GET /api/calibration` answers, the `calibrate` command returns and `calibration.json` holds;
//! [`CalibrationFrames`], how many frames a measurement averages, and [`CalibrationRequest`],
//! `POST /api/calibration`'s body, both checked as they are parsed.

use retarget::Calibration;
use serde::{Deserialize, Serialize};

/// How the calibration in use came about.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum CalibrationSource {
    /// None was ever taken: `Calibration::default()`.
    Default,
    /// Averaged from live frames on the daemon.
    Measured,
    /// Handed in whole (`POST /api/calibration`).
    Posted,
}

/// A calibration with when and how it was taken.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CalibrationRecord {
    /// The calibration.
    pub calibration: Calibration,
    /// How it came about.
    pub source: CalibrationSource,
    /// When it was taken (µs since the Unix epoch; 0 for the default).
    pub taken_wall_us: i64,
    /// Frames averaged (0 unless measured).
    pub frames: usize,
}

impl Default for CalibrationRecord {
    fn default() -> Self {
        CalibrationRecord {
            calibration: Calibration::default(),
            source: CalibrationSource::Default,
            taken_wall_us: 0,
            frames: 0,
        }
    }
}

/// Most frames a measurement may average (2.5 s at 100 Hz; it gives up after 3 s without them).
pub const MAX_CALIBRATION_FRAMES: usize = 250;

/// How many frames a measurement averages: 1 to [`MAX_CALIBRATION_FRAMES`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(try_from = "usize", into = "usize")]
pub struct CalibrationFrames(usize);

/// A frame count out of range.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("frames: {0}: give 1 to {MAX_CALIBRATION_FRAMES}")]
pub struct FramesError(pub usize);

impl CalibrationFrames {
    /// A second's worth (100).
    pub const DEFAULT: CalibrationFrames = CalibrationFrames(100);

    /// Checks a count.
    pub fn new(frames: usize) -> Result<CalibrationFrames, FramesError> {
        if (1..=MAX_CALIBRATION_FRAMES).contains(&frames) {
            Ok(CalibrationFrames(frames))
        } else {
            Err(FramesError(frames))
        }
    }

    /// The count.
    pub fn get(self) -> usize {
        self.0
    }
}

impl TryFrom<usize> for CalibrationFrames {
    type Error = FramesError;

    fn try_from(n: usize) -> Result<CalibrationFrames, FramesError> {
        CalibrationFrames::new(n)
    }
}

impl From<CalibrationFrames> for usize {
    fn from(f: CalibrationFrames) -> usize {
        f.0
    }
}

/// `POST /api/calibration`'s body as it arrives: one of the two forms.
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawRequest {
    #[serde(default)]
    measure: bool,
    #[serde(default)]
    frames: Option<CalibrationFrames>,
    #[serde(default)]
    calibration: Option<Calibration>,
}

/// `POST /api/calibration`: `{"measure": true, "frames"?: N}` (measure from live frames) or
/// `{"calibration": {...}}` (use this one; checked: `retarget::Calibration::validate`, the palm
/// within the sensor's range).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(try_from = "RawRequest", untagged)]
pub enum CalibrationRequest {
    /// Measure from the next frames.
    Measure {
        /// Always true.
        measure: bool,
        /// How many (default [`CalibrationFrames::DEFAULT`]).
        #[serde(default, skip_serializing_if = "Option::is_none")]
        frames: Option<CalibrationFrames>,
    },
    /// Use this calibration as it is.
    Use {
        /// The calibration.
        calibration: Box<Calibration>,
    },
}

/// A calibration request that is neither form, or a calibration that fails its checks.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum CalibrationRequestError {
    /// Both forms, or neither.
    #[error("send either {{\"measure\": true, \"frames\"?: N}} or {{\"calibration\": {{...}}}}, not both or neither")]
    Form,
    /// The calibration's values.
    #[error("calibration: {0}")]
    Calibration(#[from] retarget::CalibrationError),
}

impl TryFrom<RawRequest> for CalibrationRequest {
    type Error = CalibrationRequestError;

    fn try_from(r: RawRequest) -> Result<CalibrationRequest, CalibrationRequestError> {
        match (r.measure, r.calibration) {
            (true, None) => Ok(CalibrationRequest::Measure { measure: true, frames: r.frames }),
            (false, Some(calibration)) if r.frames.is_none() => {
                calibration.validate()?;
                Ok(CalibrationRequest::Use { calibration: Box::new(calibration) })
            }
            _ => Err(CalibrationRequestError::Form),
        }
    }
}

#[cfg(test)]
mod tests {
    use serde_json::json;

    use super::*;

    #[test]
    fn a_calibration_request_is_one_form_with_values_in_range() {
        let m: CalibrationRequest = serde_json::from_value(json!({"measure": true, "frames": 50})).unwrap();
        assert_eq!(m, CalibrationRequest::Measure { measure: true, frames: Some(CalibrationFrames(50)) });
        let cal = serde_json::to_value(Calibration::default()).unwrap();
        let u: CalibrationRequest = serde_json::from_value(json!({"calibration": cal})).unwrap();
        assert_eq!(serde_json::to_value(&u).unwrap(), json!({"calibration": cal}));
        let e = |v: serde_json::Value| serde_json::from_value::<CalibrationRequest>(v).unwrap_err().to_string();
        assert!(e(json!({"measure": true, "frames": 1000})).starts_with("frames: 1000: give 1 to 250"));
        assert!(e(json!({})).starts_with("send either"));
        assert!(e(json!({"measure": true, "calibration": cal})).starts_with("send either"));
        assert!(e(json!({"measure": true, "extra": 1})).contains("unknown field `extra`"));
        let mut far = cal.clone();
        far["neutral_palm_mm"] = json!([0.0, 1e308, 0.0]);
        let far = e(json!({"calibration": far}));
        assert!(far.starts_with("calibration: calibration field neutral_palm_mm"), "{far}");
        let mut typo = cal;
        typo["neutral_palm"] = json!([0.0, 200.0, 0.0]);
        assert!(e(json!({"calibration": typo})).contains("unknown field `neutral_palm`"));
    }
}
