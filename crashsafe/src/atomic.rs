//! [`AtomicFile`]: a file written under a temporary name in its destination's directory and
//! renamed into place only when complete, so a failed or interrupted write never leaves a partial
//! file at the destination, and a committed one survives a power loss (the data and the
//! directory entry are synced).
//!
//! Temporary names are `.tmp-<pid>-<n>-<hint>`: [`crate::leftovers::remove_stale`] with
//! [`TEMP_PREFIX`] removes those of writers that are gone and keeps a live writer's.

use std::fs::File;
use std::io::{self, Write};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};

/// The prefix of every temporary file name (followed by the writer's pid).
pub const TEMP_PREFIX: &str = ".tmp-";

static SEQ: AtomicU64 = AtomicU64::new(0);

/// A file that appears at its destination only when [`commit_to`](Self::commit_to)ted.
/// Dropping it uncommitted removes the temporary file.
#[derive(Debug)]
pub struct AtomicFile {
    dir: PathBuf,
    tmp: PathBuf,
    file: File,
    committed: bool,
}

fn dir_of(path: &Path) -> PathBuf {
    match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d.to_path_buf(),
        _ => PathBuf::from("."),
    }
}

impl AtomicFile {
    /// Starts a file in `dir`; `hint` (e.g. the destination's name) ends the temporary name.
    pub fn in_dir(dir: &Path, hint: &str) -> io::Result<Self> {
        let n = SEQ.fetch_add(1, Ordering::Relaxed);
        let hint: String = hint.chars().filter(|c| !matches!(c, '/' | '\\')).take(40).collect();
        let tmp = dir.join(format!("{TEMP_PREFIX}{}-{n}-{hint}", std::process::id()));
        let file = File::options().write(true).create_new(true).open(&tmp)?;
        Ok(AtomicFile { dir: dir.to_path_buf(), tmp, file, committed: false })
    }

    /// Starts a file that will replace `path` (temporary file in `path`'s directory).
    pub fn for_path(path: &Path) -> io::Result<Self> {
        let hint = path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
        Self::in_dir(&dir_of(path), &hint)
    }

    /// The temporary file to write into.
    pub fn file(&mut self) -> &mut File {
        &mut self.file
    }

    /// The temporary file's path.
    pub fn temp_path(&self) -> &Path {
        &self.tmp
    }

    /// Syncs the data, renames the temporary file onto `path` (which must be in the same
    /// directory), and syncs the directory so the new name survives a power loss.
    pub fn commit_to(mut self, path: &Path) -> io::Result<()> {
        self.file.sync_all()?;
        std::fs::rename(&self.tmp, path)?;
        // The rename is done: nothing for Drop to remove.
        self.committed = true;
        sync_dir(&self.dir)
    }
}

impl Drop for AtomicFile {
    fn drop(&mut self) {
        if !self.committed {
            let _ = std::fs::remove_file(&self.tmp);
        }
    }
}

/// Syncs a directory's entries (Unix; elsewhere a no-op).
fn sync_dir(dir: &Path) -> io::Result<()> {
    #[cfg(unix)]
    File::open(dir)?.sync_all()?;
    #[cfg(not(unix))]
    let _ = dir;
    Ok(())
}

/// Writes `bytes` to `path` atomically: afterwards `path` holds either its old contents or all of
/// `bytes`, whatever happens meanwhile.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> io::Result<()> {
    let mut f = AtomicFile::for_path(path)?;
    f.file().write_all(bytes)?;
    f.commit_to(path)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn names(dir: &Path) -> Vec<String> {
        let mut v: Vec<String> =
            std::fs::read_dir(dir).unwrap().map(|e| e.unwrap().file_name().to_string_lossy().into_owned()).collect();
        v.sort();
        v
    }

    #[test]
    fn a_write_replaces_the_file_whole_and_leaves_no_temporary() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("a.json");
        write_atomic(&p, b"old").unwrap();
        write_atomic(&p, b"new contents").unwrap();
        assert_eq!(std::fs::read(&p).unwrap(), b"new contents");
        assert_eq!(names(dir.path()), vec!["a.json"]);
    }

    #[test]
    fn an_uncommitted_file_disappears_and_the_old_one_stays() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("a.json");
        write_atomic(&p, b"old").unwrap();
        let mut f = AtomicFile::for_path(&p).unwrap();
        f.file().write_all(b"half").unwrap();
        let tmp = f.temp_path().to_path_buf();
        let name = tmp.file_name().unwrap().to_string_lossy().into_owned();
        assert!(name.starts_with(&format!("{TEMP_PREFIX}{}-", std::process::id())), "{name}");
        assert!(name.ends_with("-a.json"), "{name}");
        assert!(tmp.exists());
        drop(f);
        assert!(!tmp.exists());
        assert_eq!(std::fs::read(&p).unwrap(), b"old");
    }

    #[test]
    fn a_missing_directory_is_an_error_naming_nothing_written() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("no/such/dir/a.json");
        assert!(write_atomic(&p, b"x").is_err());
        assert_eq!(names(dir.path()), Vec::<String>::new());
    }
}
