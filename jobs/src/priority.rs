//! CPU priority for background work: a thread's nice value, and the session's scheduling group
//! under the kernel's autogroup scheduling. Used by the training worker (its training thread) and
//! by the `dexrec` commands that train for a long time beside a capture daemon (`worker`, `train`,
//! `experiment paper`, each with `--nice`).

/// Lowers the calling thread's CPU priority to `nice` (threads it spawns afterwards inherit it).
/// Linux only; elsewhere nothing happens.
pub fn lower_thread_priority(nice: i32) -> std::io::Result<()> {
    #[cfg(target_os = "linux")]
    {
        // SAFETY: gettid has no preconditions; setpriority only reads its integer arguments.
        let rc = unsafe { libc::setpriority(libc::PRIO_PROCESS, libc::gettid() as libc::id_t, nice) };
        if rc != 0 {
            return Err(std::io::Error::last_os_error());
        }
    }
    #[cfg(not(target_os = "linux"))]
    let _ = nice;
    Ok(())
}

/// Whether the kernel shares the CPU between session groups first
/// (`/proc/sys/kernel/sched_autogroup_enabled` is 1); false where it cannot be read.
pub fn autogroup_scheduling() -> bool {
    std::fs::read_to_string("/proc/sys/kernel/sched_autogroup_enabled").is_ok_and(|t| t.trim() == "1")
}

/// What [`lower_own_autogroup`] did.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Autogroup {
    /// The kernel schedules without session groups (or is not Linux): nice alone ranks threads.
    Off,
    /// This process leads its session, whose group now runs at the nice value.
    Lowered,
    /// The session is shared (an interactive shell leads it): its group was left alone.
    Shared,
}

/// With the kernel's autogroup scheduling on (`/proc/sys/kernel/sched_autogroup_enabled`, the
/// default of most distributions), CPU time is shared evenly between sessions first and a
/// thread's nice only ranks it within its own session: a worker at nice 19 started in one
/// terminal or service still gets as much CPU as a daemon started in another. When this process
/// leads its session (started by `setsid` or a service manager), this lowers the session's group
/// to `nice` as well (`/proc/self/autogroup`, which any process may lower). In a shared session
/// it changes nothing, since that would slow the shell and everything else started from it.
pub fn lower_own_autogroup(nice: i32) -> std::io::Result<Autogroup> {
    #[cfg(target_os = "linux")]
    {
        if !autogroup_scheduling() {
            return Ok(Autogroup::Off);
        }
        // SAFETY: getsid(0) and getpid have no preconditions.
        let (sid, pid) = unsafe { (libc::getsid(0), libc::getpid()) };
        if sid != pid {
            return Ok(Autogroup::Shared);
        }
        std::fs::write("/proc/self/autogroup", nice.to_string())?;
        Ok(Autogroup::Lowered)
    }
    #[cfg(not(target_os = "linux"))]
    {
        let _ = nice;
        Ok(Autogroup::Off)
    }
}
