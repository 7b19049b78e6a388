//! Demonstration files on disk, whichever of the two formats they are (an episode MCAP, a DAPG
//! pickle): reading one ([`read_demo_file`]), and a list of files and directories as training
//! demonstrations of one task ([`load_demos`], which says the task and refuses a mix), every
//! file checked before anything is returned.
//!
//! Start states for training. A demo's reset is its `init_state_dict`, as hand_dapg's
//! `demo_playback` and DAPG's own code restore it: that is what [`LoadedDemos::demos`] holds
//! and what [`trajectory`] uses. For hand_dapg's door demos this state is not where the
//! recording starts (qpos and qvel all zero while `observations[0]` has the arm elsewhere); BC
//! and DAPG learn from the recorded observation / action pairs and never reset to it, so
//! training is unaffected, and the replay check on import reports the gap (see
//! [`crate::dapg_episode`]).

use std::path::{Path, PathBuf};

use sim::Task;
use sim::rollout::Trajectory;

use crate::dapg::{DapgDemo, read_dapg_pickle_as};
use crate::episode_io::EpisodeReader;
use crate::error::DemoFileError;
use crate::mcap_read::ReadMode;
use crate::step_state::StepStateExt;
/// The demos of a demonstration file's bytes, whichever of the two formats it is: an episode
/// MCAP (read strictly: one demo, its meta's task) or a DAPG pickle (its list, of the task its
/// keys say). `name` names the file in errors.
pub fn demos_from_bytes(bytes: &[u8], name: &str) -> Result<Vec<DapgDemo>, DemoFileError> {
    demos_from_bytes_as(bytes, name, None)
}

/// [`demos_from_bytes`], told the task: a file of another task is refused.
pub fn demos_from_bytes_as(bytes: &[u8], name: &str, task: Option<Task>) -> Result<Vec<DapgDemo>, DemoFileError> {
    if bytes.starts_with(b"\x89MCAP") {
        let ep = EpisodeReader::from_bytes(bytes, name, ReadMode::Strict)?;
        if let Some(t) = task
            && ep.meta.task != t
        {
            return Err(DemoFileError::Task { file: name.into(), expected: t, found: ep.meta.task });
        }
        let demo = DapgDemo::from_episode(&ep).map_err(|source| DemoFileError::Dapg { file: name.into(), source })?;
        Ok(vec![demo])
    } else if bytes.first() == Some(&0x80) {
        read_dapg_pickle_as(bytes, task).map_err(|source| DemoFileError::Dapg { file: name.into(), source })
    } else {
        Err(DemoFileError::UnknownType { file: name.into(), head: bytes[..bytes.len().min(4)].to_vec() })
    }
}

/// [`demos_from_bytes`] of a file.
pub fn read_demo_file(path: impl AsRef<Path>) -> Result<Vec<DapgDemo>, DemoFileError> {
    let path = path.as_ref();
    let name = path.display().to_string();
    let bytes = std::fs::read(path).map_err(|source| DemoFileError::Io { file: name.clone(), source })?;
    demos_from_bytes(&bytes, &name)
}

/// File extensions a directory's demonstrations have.
pub const DEMO_EXTENSIONS: [&str; 3] = ["mcap", "pickle", "pkl"];

/// Demonstrations of one task, as [`load_demos`] returns them.
#[derive(Debug, Clone, PartialEq)]
pub struct LoadedDemos {
    /// The task every demo is of.
    pub task: Task,
    /// The demos, in file (and in-file) order.
    pub demos: Vec<DapgDemo>,
}

impl LoadedDemos {
    /// The demos as training trajectories of relocate, the task `sim::rollout::Trajectory`
    /// holds; demos of another task are refused, naming it.
    pub fn relocate_trajectories(&self) -> Result<Vec<Trajectory>, DemoFileError> {
        self.demos.iter().map(trajectory).collect()
    }
}

/// Every demonstration named: files, or directories whose `.mcap`, `.pickle` and `.pkl` files
/// are read in name order; all of one task (the first file's), a file of another task is
/// refused naming both. All are read and checked before any is returned; the first bad file
/// is named in the error.
pub fn load_demos(paths: &[PathBuf]) -> Result<LoadedDemos, DemoFileError> {
    let mut files = Vec::new();
    for p in paths {
        if p.is_dir() {
            let io = |source| DemoFileError::Io { file: p.display().to_string(), source };
            let mut inside = Vec::new();
            for entry in std::fs::read_dir(p).map_err(io)? {
                let path = entry.map_err(io)?.path();
                if path.extension().and_then(|e| e.to_str()).is_some_and(|e| DEMO_EXTENSIONS.contains(&e)) {
                    inside.push(path);
                }
            }
            if inside.is_empty() {
                return Err(DemoFileError::EmptyDir { dir: p.display().to_string() });
            }
            inside.sort();
            files.extend(inside);
        } else {
            files.push(p.clone());
        }
    }
    let mut out: Vec<DapgDemo> = Vec::new();
    let mut task: Option<(Task, String)> = None;
    for f in &files {
        let name = f.display().to_string();
        let bytes = std::fs::read(f).map_err(|source| DemoFileError::Io { file: name.clone(), source })?;
        let demos = match &task {
            None => demos_from_bytes(&bytes, &name)?,
            Some((t, first)) => demos_from_bytes_as(&bytes, &name, Some(*t)).map_err(|e| match e {
                DemoFileError::Task { file, expected, found } => {
                    DemoFileError::MixedTasks { file, found, first: first.clone(), task: expected }
                }
                DemoFileError::Dapg { file, source } => match read_dapg_pickle_as(&bytes, None) {
                    Ok(d) if d.first().is_some_and(|d| d.task() != *t) => {
                        DemoFileError::MixedTasks { file, found: d[0].task(), first: first.clone(), task: *t }
                    }
                    _ => DemoFileError::Dapg { file, source },
                },
                other => other,
            })?,
        };
        if task.is_none()
            && let Some(d) = demos.first()
        {
            task = Some((d.task(), name));
        }
        out.extend(demos);
    }
    Ok(LoadedDemos { task: task.map_or(Task::Relocate, |(t, _)| t), demos: out })
}

/// A relocate demo as a training trajectory (its reset restores `init_state_dict`); a demo of
/// another task is refused (`sim::rollout::Trajectory` holds relocate's dimensions).
pub fn trajectory(d: &DapgDemo) -> Result<Trajectory, DemoFileError> {
    let refuse = || DemoFileError::NotRelocate { task: d.task() };
    let init = d.init_state.relocate_init().ok_or_else(refuse)?;
    let observations: Result<Vec<[f64; sim::OBS_DIM]>, _> =
        d.observations.iter().map(|o| o.as_slice().try_into().map_err(|_| refuse())).collect();
    let actions: Result<Vec<[f64; sim::ACT_DIM]>, _> =
        d.actions.iter().map(|a| a.as_slice().try_into().map_err(|_| refuse())).collect();
    Ok(Trajectory {
        init,
        observations: observations?,
        actions: actions?,
        rewards: d.rewards.clone(),
        goal_achieved: Vec::new(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn directories_without_demos_and_foreign_files_are_named() {
        let dir = tempfile::tempdir().unwrap();
        let e = load_demos(&[dir.path().to_path_buf()]).unwrap_err().to_string();
        assert!(e.contains(&dir.path().display().to_string()) && e.contains("no .mcap"), "{e}");
        let f = dir.path().join("notes.pickle");
        std::fs::write(&f, b"hello").unwrap();
        let e = load_demos(&[dir.path().to_path_buf()]).unwrap_err().to_string();
        assert!(e.contains("notes.pickle") && e.contains("not a demonstration file"), "{e}");
    }
}
