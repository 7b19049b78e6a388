//! The process's file-descriptor limit (`RLIMIT_NOFILE`): read it, raise the soft limit to the
//! hard one, and split it between connections and the descriptors the daemon keeps for itself.

/// Descriptors never given to connections: stdio, the runtime's epoll and event descriptors,
/// SQLite's database, WAL and shared-memory files (a few connections' worth), the recorder's
/// episode file, a save's read of it and the store's temporary file and directory sync, the
/// NATS connection, the in-process workers' loopback clients and their checkpoints, the MuJoCo
/// model and the page's files. A daemon at rest holds about 20; 256 leaves the rest as slack
/// for the save that must not fail during a flood.
pub const RESERVE_FDS: u64 = 256;

/// The most connections served at once, whatever the descriptor limit: each costs a task and
/// hyper's read buffer (≈ 10 KB idle, up to the header limit while reading), so 4096 bound the
/// memory a flood can take to a few tens of MB, while a station needs a few dozen (its pages,
/// their websockets, the workers).
pub const MAX_CONNECTIONS: usize = 4096;

/// The fewest connections served, even when the descriptor limit is tiny (the cap is then
/// what the limit allows, and a warning says so).
const MIN_CONNECTIONS: usize = 16;

/// The descriptor limit after [`raise_to_hard`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct FdLimit {
    /// The soft limit now in force.
    pub soft: u64,
    /// The hard limit.
    pub hard: u64,
    /// The soft limit before it was raised, when it was.
    pub raised_from: Option<u64>,
}

impl FdLimit {
    /// How many connections to serve under this limit: each may hold a second descriptor (a
    /// file it is being sent), so half of what is left after [`RESERVE_FDS`], at most
    /// [`MAX_CONNECTIONS`].
    pub fn connection_cap(&self) -> usize {
        let per_connection = self.soft.saturating_sub(RESERVE_FDS) / 2;
        usize::try_from(per_connection).unwrap_or(usize::MAX).clamp(MIN_CONNECTIONS, MAX_CONNECTIONS)
    }
}

/// The kernel's ceiling for a soft limit when the hard one is unlimited (`fs.nr_open`).
fn nr_open() -> u64 {
    std::fs::read_to_string("/proc/sys/fs/nr_open").ok().and_then(|s| s.trim().parse().ok()).unwrap_or(1 << 20)
}

/// Raises the soft `RLIMIT_NOFILE` to the hard limit (or to `fs.nr_open` when the hard one is
/// unlimited) and returns the limit in force; when raising fails the limit stays as it was.
pub fn raise_to_hard() -> std::io::Result<FdLimit> {
    let mut lim = libc::rlimit { rlim_cur: 0, rlim_max: 0 };
    // SAFETY: getrlimit writes the struct it is given.
    if unsafe { libc::getrlimit(libc::RLIMIT_NOFILE, &mut lim) } != 0 {
        return Err(std::io::Error::last_os_error());
    }
    let (soft, hard) = (lim.rlim_cur, lim.rlim_max);
    let target = if lim.rlim_max == libc::RLIM_INFINITY { nr_open() } else { hard };
    if soft >= target {
        return Ok(FdLimit { soft, hard, raised_from: None });
    }
    let raised = libc::rlimit { rlim_cur: target, rlim_max: lim.rlim_max };
    // SAFETY: setrlimit reads the struct it is given.
    if unsafe { libc::setrlimit(libc::RLIMIT_NOFILE, &raised) } != 0 {
        tracing::warn!(
            "could not raise the file-descriptor limit from {soft} to {target}: {}",
            std::io::Error::last_os_error()
        );
        return Ok(FdLimit { soft, hard, raised_from: None });
    }
    Ok(FdLimit { soft: target, hard, raised_from: Some(soft) })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_cap_leaves_the_reserve_and_a_second_descriptor_per_connection() {
        let at = |soft| FdLimit { soft, hard: soft, raised_from: None }.connection_cap();
        assert_eq!(at(1024), 384);
        assert_eq!(at(20_000), MAX_CONNECTIONS);
        assert_eq!(at(8448), 4096);
        assert_eq!(at(100), MIN_CONNECTIONS);
        for soft in [300, 1024, 4096, 8000] {
            assert!(at(soft) as u64 * 2 + RESERVE_FDS <= soft, "{soft}");
        }
    }

    #[test]
    fn raising_keeps_the_soft_limit_at_or_under_the_hard_one() {
        let l = raise_to_hard().unwrap();
        assert!(l.soft <= l.hard || l.hard == libc::RLIM_INFINITY, "{l:?}");
        // A second call finds it raised already.
        assert_eq!(raise_to_hard().unwrap().raised_from, None);
    }
}
