//! [`AtomicFile`]: write to a temporary file beside the destination, rename on success, so a
//! failed or interrupted write never leaves a partial output behind.

use std::fs::File;
use std::io;
use std::path::{Path, PathBuf};

/// A file that appears at its path only when [`commit`](Self::commit)ted. Dropping it
/// uncommitted removes the temporary file.
#[derive(Debug)]
pub struct AtomicFile {
    tmp: tempfile::NamedTempFile,
    path: PathBuf,
}

impl AtomicFile {
    /// Starts writing `path` (through a hidden temporary file in the same directory).
    pub fn create(path: impl AsRef<Path>) -> io::Result<Self> {
        let path = path.as_ref().to_path_buf();
        let dir = match path.parent() {
            Some(d) if !d.as_os_str().is_empty() => d.to_path_buf(),
            _ => PathBuf::from("."),
        };
        let stem = path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
        let tmp = tempfile::Builder::new().prefix(&format!(".{stem}.")).suffix(".partial").tempfile_in(dir)?;
        Ok(AtomicFile { tmp, path })
    }

    /// The temporary file to write into.
    pub fn file(&mut self) -> &mut File {
        self.tmp.as_file_mut()
    }

    /// The destination path.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Syncs the data to disk and renames the temporary file onto the destination.
    pub fn commit(self) -> io::Result<()> {
        self.tmp.as_file().sync_all()?;
        self.tmp.persist(&self.path).map_err(|e| e.error)?;
        Ok(())
    }
}
