//! What a killed process leaves behind, and when it may be cleaned up.
//!
//! Several processes share one data directory (the daemon, `collect`, `experiment`, workers), so
//! a temporary file or work directory carries its writer's pid in its name
//! (`<prefix><pid>[-…]`; [`crate::AtomicFile`]'s are `.tmp-<pid>-…`). It is stale once that
//! process is gone; a live writer's is never touched, since removing it would lose the save in
//! flight.

use std::path::{Path, PathBuf};

/// Whether the pid named in `name` after `prefix` belongs to a process that is gone (or `name`
/// names no pid). `None` when `name` does not start with `prefix`.
fn is_stale(name: &str, prefix: &str) -> Option<bool> {
    let rest = name.strip_prefix(prefix)?;
    let pid = rest.split('-').next().and_then(|p| p.parse::<u32>().ok());
    Some(pid.is_none_or(|pid| !process_alive(pid)))
}

/// The entries of `parent` named `<prefix><pid>…` whose process is gone, without touching them
/// (to read what a killed process left before [`remove_stale`] removes it).
pub fn find_stale(parent: &Path, prefix: &str) -> Vec<PathBuf> {
    let Ok(entries) = std::fs::read_dir(parent) else { return Vec::new() };
    entries
        .flatten()
        .filter(|e| e.file_name().to_str().and_then(|n| is_stale(n, prefix)) == Some(true))
        .map(|e| e.path())
        .collect()
}

/// Removes the entries of `parent` named `<prefix><pid>…` whose process is gone (files and
/// directories); returns the paths removed. Entries it cannot remove are logged and kept.
pub fn remove_stale(parent: &Path, prefix: &str) -> Vec<PathBuf> {
    let mut removed = Vec::new();
    for path in find_stale(parent, prefix) {
        let gone = if path.is_dir() { std::fs::remove_dir_all(&path) } else { std::fs::remove_file(&path) };
        match gone {
            Ok(()) => removed.push(path),
            Err(err) => tracing::warn!("could not remove {}, left by a process that is gone: {err}", path.display()),
        }
    }
    removed
}

/// Whether a process with this pid exists. Signal 0 checks without sending anything; EPERM means
/// it exists under another user. Our own pid is alive.
fn process_alive(pid: u32) -> bool {
    if pid == std::process::id() {
        return true;
    }
    let Ok(pid) = libc::pid_t::try_from(pid) else { return false };
    if pid <= 0 {
        return false;
    }
    // SAFETY: kill with signal 0 performs only the existence and permission checks.
    let rc = unsafe { libc::kill(pid, 0) };
    rc == 0 || std::io::Error::last_os_error().raw_os_error() == Some(libc::EPERM)
}

/// The pid of a process that has just exited and been reaped: a writer that is gone (Linux hands
/// pids out in increasing order, so it is not reused at once). For tests of cleanup code.
pub fn gone_pid() -> u32 {
    let mut child = std::process::Command::new("true").spawn().expect("running `true`");
    let pid = child.id();
    child.wait().expect("waiting for `true`");
    pid
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_of_gone_processes_are_stale_and_live_ones_not() {
        let gone = gone_pid();
        let me = std::process::id();
        assert_eq!(is_stale(&format!(".tmp-{gone}-0-ab"), ".tmp-"), Some(true));
        assert_eq!(is_stale(&format!("collect-{gone}"), "collect-"), Some(true));
        assert_eq!(is_stale(&format!(".tmp-{me}-3-ab"), ".tmp-"), Some(false));
        assert_eq!(is_stale("collect-1", "collect-"), Some(false), "pid 1 is alive");
        assert_eq!(is_stale(".tmp-x", ".tmp-"), Some(true), "no pid: nobody owns it");
        assert_eq!(is_stale("demo-000001-ab.mcap", ".tmp-"), None);
        assert!(!process_alive(0) && !process_alive(u32::MAX));
    }

    #[test]
    fn remove_stale_takes_files_and_directories_of_gone_processes_only() {
        let dir = tempfile::tempdir().unwrap();
        let gone = gone_pid();
        let dead_dir = dir.path().join(format!("run-{gone}-job-3"));
        std::fs::create_dir_all(dead_dir.join("demos")).unwrap();
        let dead_file = dir.path().join(format!("run-{gone}"));
        std::fs::write(&dead_file, b"x").unwrap();
        let live = dir.path().join(format!("run-{}-job-4", std::process::id()));
        std::fs::create_dir_all(&live).unwrap();
        let other = dir.path().join(format!("keep-{gone}"));
        std::fs::write(&other, b"x").unwrap();
        let mut found = find_stale(dir.path(), "run-");
        found.sort();
        assert_eq!(found, vec![dead_file.clone(), dead_dir.clone()]);
        assert!(dead_dir.exists(), "finding removes nothing");
        let mut removed = remove_stale(dir.path(), "run-");
        removed.sort();
        assert_eq!(removed, vec![dead_file.clone(), dead_dir.clone()]);
        assert!(!dead_dir.exists() && !dead_file.exists());
        assert!(live.exists() && other.exists());
        assert!(remove_stale(&dir.path().join("missing"), "run-").is_empty());
    }
}
