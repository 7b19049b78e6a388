//! Files of initial states of any task: JSON arrays with each task's `get_env_state` keys
//! (relocate's are [`crate::spaces`]' files, read and written as before).

use std::path::Path;

use crate::error::{InitStatesError, SimError};
use crate::spaces::parse_init_states;
use crate::task::{Task, TaskState, TaskStateError};

/// Parses a JSON array of initial states of `task` (or a single state object), each with the
/// task's `get_env_state` keys (relocate: [`parse_init_states`]'s), and validates each.
pub fn parse_task_states(task: Task, text: &str) -> Result<Vec<TaskState>, InitStatesError> {
    if task == Task::Relocate {
        return Ok(parse_init_states(text)?.into_iter().map(TaskState::Relocate).collect());
    }
    let value: serde_json::Value = serde_json::from_str(text).map_err(InitStatesError::Json)?;
    let items = match value {
        serde_json::Value::Array(items) => items,
        obj @ serde_json::Value::Object(_) => vec![obj],
        _ => return Err(InitStatesError::NotAList),
    };
    items
        .into_iter()
        .enumerate()
        .map(|(index, item)| match TaskState::from_json(task, item) {
            Ok(s) => Ok(s),
            Err(TaskStateError::Json(source)) => Err(InitStatesError::Entry { index, source }),
            Err(TaskStateError::Invalid(source)) => Err(InitStatesError::Invalid { index, source }),
        })
        .collect()
}

/// Reads a JSON array of initial states of `task` ([`parse_task_states`]); errors name the file
/// and the entry.
pub fn load_task_states(task: Task, path: &Path) -> Result<Vec<TaskState>, SimError> {
    let text = std::fs::read_to_string(path).map_err(|source| SimError::Io { path: path.into(), source })?;
    parse_task_states(task, &text).map_err(|source| SimError::InitStates { path: path.into(), source })
}

/// Writes initial states of any task as a pretty JSON array (their `get_env_state` keys).
pub fn save_task_states(path: &Path, states: &[TaskState]) -> Result<(), SimError> {
    let text = serde_json::to_string_pretty(states).map_err(|source| SimError::Format { path: path.into(), source })?;
    std::fs::write(path, text + "\n").map_err(|source| SimError::Io { path: path.into(), source })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::spaces::{InitSpace, save_init_states};

    #[test]
    fn task_state_files_round_trip_and_name_the_bad_entry() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("door.json");
        let states = crate::task::sample_v0_n(Task::Door, 3, 2);
        save_task_states(&path, &states).unwrap();
        assert_eq!(load_task_states(Task::Door, &path).unwrap(), states);
        let e = load_task_states(Task::Pen, &path).unwrap_err().to_string();
        assert!(e.contains("door.json") && e.contains("entry 0") && e.contains("door_body_pos"), "{e}");
        let relocate = InitSpace::Original.sample_n(2, 1);
        save_init_states(&path, &relocate).unwrap();
        let back = load_task_states(Task::Relocate, &path).unwrap();
        assert_eq!(back, relocate.into_iter().map(TaskState::Relocate).collect::<Vec<_>>());
        let one = serde_json::to_string(&states[1]).unwrap();
        assert_eq!(parse_task_states(Task::Door, &one).unwrap(), vec![states[1].clone()]);
    }
}
