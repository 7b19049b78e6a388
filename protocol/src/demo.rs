//! [`DemoRecord`]: a stored demonstration's index entry, as the store keeps it and the REST API
//! lists it (`GET /api/demos`). The episode file itself is `recordings`'.

use serde::{Deserialize, Serialize};
use sim::{InitState, Task};

use crate::mode::DemoMode;
use crate::tags::SystemTag;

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
    /// How its initial state was chosen.
    pub mode: DemoMode,
    /// The initial state (ball, target, and the joints when the episode started elsewhere than
    /// at rest); for a demo of door, hammer or pen, a fixed relocate placeholder (the first
    /// draw of the original space from seed 0, as the state's `init` while they run) — its
    /// own initial state is [`task_init`](Self::task_init).
    pub init_state: InitState,
    /// The task demonstrated; absent for relocate (as every demo stored before tasks existed),
    /// so a relocate demo's JSON is as it was.
    #[serde(default, skip_serializing_if = "is_relocate")]
    pub task: Task,
    /// For door, hammer or pen: the initial state with the task's `get_env_state` keys (door
    /// `qpos, qvel, door_body_pos`; hammer `qpos, qvel, board_pos, target_pos`; pen `qpos,
    /// qvel, desired_orien`). Absent for relocate.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub task_init: Option<serde_json::Value>,
    /// Env steps recorded.
    pub steps: i64,
    /// More than 25 goal steps.
    pub success: bool,
    /// Its tags: people's own and [`SystemTag`]s.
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

fn is_relocate(task: &Task) -> bool {
    *task == Task::Relocate
}

impl DemoRecord {
    /// Whether the demonstrator kept it out of training ([`SystemTag::Excluded`]).
    pub fn excluded(&self) -> bool {
        SystemTag::Excluded.is_in(&self.tags)
    }

    /// Whether it carries `tag`.
    pub fn has(&self, tag: SystemTag) -> bool {
        tag.is_in(&self.tags)
    }
}
