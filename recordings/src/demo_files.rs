//! Demonstration files on disk, whichever of the two formats they are (an episode MCAP, a DAPG
//! pickle): reading one ([`read_demo_file`]), and a list of files and directories as training
//! trajectories ([`load_demos`]), every file checked before anything is returned.

use std::path::{Path, PathBuf};

use sim::rollout::Trajectory;

use crate::dapg::{DapgDemo, read_dapg_pickle};
use crate::episode_io::EpisodeReader;
use crate::error::DemoFileError;
use crate::mcap_read::ReadMode;
/// The demos of a demonstration file's bytes, whichever of the two formats it is: an episode
/// MCAP (read strictly: one demo) or a DAPG pickle (its list). `name` names the file in errors.
pub fn demos_from_bytes(bytes: &[u8], name: &str) -> Result<Vec<DapgDemo>, DemoFileError> {
    if bytes.starts_with(b"\x89MCAP") {
        let ep = EpisodeReader::from_bytes(bytes, name, ReadMode::Strict)?;
        let demo = DapgDemo::from_episode(&ep).map_err(|source| DemoFileError::Dapg { file: name.into(), source })?;
        Ok(vec![demo])
    } else if bytes.first() == Some(&0x80) {
        read_dapg_pickle(bytes).map_err(|source| DemoFileError::Dapg { file: name.into(), source })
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

/// Every demonstration named, as training trajectories: files, or directories whose `.mcap`,
/// `.pickle` and `.pkl` files are read in name order. All are read and checked before any is
/// returned; the first bad file is named in the error.
pub fn load_demos(paths: &[PathBuf]) -> Result<Vec<Trajectory>, DemoFileError> {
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
    let mut out = Vec::new();
    for f in &files {
        out.extend(read_demo_file(f)?.into_iter().map(trajectory));
    }
    Ok(out)
}

/// A demo as a training trajectory (its reset restores `init_state_dict`).
pub fn trajectory(d: DapgDemo) -> Trajectory {
    Trajectory {
        init: d.init_state.as_init_state(),
        observations: d.observations,
        actions: d.actions,
        rewards: d.rewards,
        goal_achieved: Vec::new(),
    }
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
