//! [`DemoRecord`]: a stored demonstration's index entry, as the store keeps it and the REST API
//! lists it (`GET /api/demos`). The episode file itself is [`crate::episode`]'s.

use serde::{Deserialize, Serialize};

/// The tag that keeps a demo out of training (the demonstrator marked it failed or unwanted):
/// jobs refuse it, the page does not select it.
pub const TAG_EXCLUDED: &str = "excluded";
/// Most tags a demo may carry.
pub const MAX_TAGS: usize = 32;
/// Longest tag, in characters.
pub const MAX_TAG_CHARS: usize = 64;

/// Checks a set of tags a person gave (trimmed, 1 to [`MAX_TAG_CHARS`] characters, no control
/// characters, at most [`MAX_TAGS`], no repeats); returns them trimmed, or what is wrong with
/// which one.
pub fn check_tags(tags: &[String]) -> Result<Vec<String>, String> {
    if tags.len() > MAX_TAGS {
        return Err(format!("tags: {} given, at most {MAX_TAGS}", tags.len()));
    }
    let mut out: Vec<String> = Vec::with_capacity(tags.len());
    for (i, t) in tags.iter().enumerate() {
        let t = t.trim();
        if t.is_empty() || t.chars().count() > MAX_TAG_CHARS {
            return Err(format!("tags[{i}]: give 1 to {MAX_TAG_CHARS} characters"));
        }
        if t.chars().any(char::is_control) {
            return Err(format!("tags[{i}]: control characters are not allowed"));
        }
        if out.iter().any(|o| o == t) {
            return Err(format!("tags[{i}]: `{t}` is listed twice"));
        }
        out.push(t.to_string());
    }
    Ok(out)
}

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

impl DemoRecord {
    /// Whether the demonstrator kept it out of training ([`TAG_EXCLUDED`]).
    pub fn excluded(&self) -> bool {
        self.tags.iter().any(|t| t == TAG_EXCLUDED)
    }
}
