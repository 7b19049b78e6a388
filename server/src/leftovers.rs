//! What a killed dexrec process leaves behind, and when it may be cleaned up.
//!
//! Several processes share one data directory (the daemon, `collect`, `experiment`), so a
//! temporary file or work directory carries its writer's pid in its name
//! (`<prefix><pid>[-…]`). It is stale once that process is gone; a live writer's is never
//! touched, since removing it would lose the save in flight.

/// Whether the pid named in `name` after `prefix` belongs to a process that is gone (or `name`
/// names no pid). `None` when `name` does not start with `prefix`.
pub fn is_stale(name: &str, prefix: &str) -> Option<bool> {
    let rest = name.strip_prefix(prefix)?;
    let pid = rest.split('-').next().and_then(|p| p.parse::<u32>().ok());
    Some(pid.is_none_or(|pid| !process_alive(pid)))
}

/// Whether a process with this pid exists. Signal 0 checks without sending anything; EPERM means
/// it exists under another user. Our own pid is alive.
pub fn process_alive(pid: u32) -> bool {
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_of_gone_processes_are_stale_and_live_ones_not() {
        let mut child = std::process::Command::new("true").spawn().unwrap();
        let gone = child.id();
        child.wait().unwrap();
        let me = std::process::id();
        assert_eq!(is_stale(&format!(".tmp-{gone}-0-ab"), ".tmp-"), Some(true));
        assert_eq!(is_stale(&format!("collect-{gone}"), "collect-"), Some(true));
        assert_eq!(is_stale(&format!(".tmp-{me}-3-ab"), ".tmp-"), Some(false));
        assert_eq!(is_stale("collect-1", "collect-"), Some(false), "pid 1 is alive");
        assert_eq!(is_stale(".tmp-x", ".tmp-"), Some(true), "no pid: nobody owns it");
        assert_eq!(is_stale("demo-000001-ab.mcap", ".tmp-"), None);
        assert!(!process_alive(0) && !process_alive(u32::MAX));
    }
}
