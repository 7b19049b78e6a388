//! [`CalibrationRecord`]: the calibration in use with when and how it was taken — what
//! `GET /api/calibration` answers, the `calibrate` command returns and `calibration.json` holds.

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
