//! [`DemoRecord`]: a stored demonstration's index entry, as the store keeps it and the REST API
//! lists it (`GET /api/demos`). The episode file itself is [`crate::episode`]'s.

use serde::{Deserialize, Serialize};

/// One stored demonstration, as listed by the API.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DemoRecord {
    /// Store id.
    pub id: i64,
    /// When it was recorded (or uploaded), µs since the Unix epoch.
    pub created_wall_us: i64,
    /// The capture station that stored it (`dexrec serve --station`; empty for demos stored
    /// before stations existed).
    #[serde(default)]
    pub station: String,
    /// Who recorded it.
    pub operator: String,
    /// How its initial state was chosen: original, restrictive, full, explicit, corrective, uploaded.
    pub mode: String,
    /// The initial state (JSON object with obj_pos, target_pos, ...).
    pub init_state: serde_json::Value,
    /// Env steps recorded.
    pub steps: i64,
    /// More than 25 goal steps.
    pub success: bool,
    /// Free tags (e.g. `simulated`, `incomplete`).
    pub tags: Vec<String>,
    /// File name under the demos directory.
    pub file: String,
    /// SHA-256 of the file, hex.
    pub sha256: String,
    /// File size.
    pub bytes: i64,
    /// False when the episode was cut off (recovered after a crash).
    pub complete: bool,
}
