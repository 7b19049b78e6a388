//! Real-time scheduling for the demonstrator's threads: the 100 Hz loop and the frame source
//! run under `SCHED_FIFO` with the process's memory locked when the process may (root, or the
//! capabilities `CAP_SYS_NICE` and `CAP_IPC_LOCK`); otherwise they stay at normal priority and
//! [`Promotion::warning`] says which capability is missing and the command that grants it.
//! [`sleep_until`] sleeps to an absolute deadline, so a late wake-up never shifts the next one.

use std::time::Instant;

use serde::Serialize;

/// `SCHED_FIFO` priority of the 100 Hz loop (1–99; above every kernel thread that matters for
/// us, below the kernel's own watchdogs at 99).
pub const LOOP_PRIORITY: i32 = 80;
/// `SCHED_FIFO` priority of the frame source: just under the loop it feeds.
pub const SOURCE_PRIORITY: i32 = 70;

/// How a thread ended up scheduled.
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct Promotion {
    /// The thread.
    pub thread: String,
    /// `SCHED_FIFO` priority, when granted.
    pub fifo_priority: Option<i32>,
    /// Whether the process's memory is locked (no page faults on the loop's path).
    pub memory_locked: bool,
    /// What was refused, the capability it needs and the command that grants it.
    pub warning: Option<String>,
}

impl Promotion {
    /// Whether the thread runs under `SCHED_FIFO`.
    pub fn is_realtime(&self) -> bool {
        self.fifo_priority.is_some()
    }
}

fn grant_command() -> String {
    let exe = std::env::current_exe().map(|p| p.display().to_string()).unwrap_or_else(|_| "dexrec".into());
    format!("sudo setcap cap_sys_nice,cap_ipc_lock=ep {exe}")
}

/// Locks every current and future page of the process into memory (once per process; later
/// calls report the first outcome).
pub fn lock_memory() -> Result<(), String> {
    static LOCKED: std::sync::OnceLock<Result<(), String>> = std::sync::OnceLock::new();
    LOCKED
        .get_or_init(|| {
            #[cfg(target_os = "linux")]
            {
                // SAFETY: mlockall takes flags only and touches no memory of ours.
                let rc = unsafe { libc::mlockall(libc::MCL_CURRENT | libc::MCL_FUTURE) };
                if rc == 0 { Ok(()) } else { Err(std::io::Error::last_os_error().to_string()) }
            }
            #[cfg(not(target_os = "linux"))]
            {
                Err("memory locking is implemented for Linux only".into())
            }
        })
        .clone()
}

/// Puts the calling thread under `SCHED_FIFO` at `priority` and locks the process's memory.
/// Refusals do not fail: the thread keeps running at normal priority and the returned
/// [`Promotion`] carries a warning (also logged).
pub fn promote_current_thread(thread: &str, priority: i32) -> Promotion {
    let locked = lock_memory();
    let fifo = set_fifo(priority);
    let mut refused = Vec::new();
    if let Err(e) = &fifo {
        refused.push(format!("SCHED_FIFO ({e}; needs root or CAP_SYS_NICE)"));
    }
    if let Err(e) = &locked {
        refused.push(format!("locking memory ({e}; needs root, CAP_IPC_LOCK or a large enough `ulimit -l`)"));
    }
    let warning = (!refused.is_empty()).then(|| {
        format!(
            "the {thread} thread is not real-time: refused {}. It runs at normal priority (the best available \
             without the capability), so other busy processes can delay it. Grant it with: {}",
            refused.join(" and "),
            grant_command()
        )
    });
    if let Some(w) = &warning {
        tracing::warn!("{w}");
    } else {
        tracing::info!(thread, priority, "SCHED_FIFO with memory locked");
    }
    Promotion {
        thread: thread.to_string(),
        fifo_priority: fifo.ok().map(|_| priority),
        memory_locked: locked.is_ok(),
        warning,
    }
}

#[cfg(target_os = "linux")]
fn set_fifo(priority: i32) -> Result<(), String> {
    let param = libc::sched_param { sched_priority: priority };
    // SAFETY: `param` lives across the call; pid 0 is the calling thread.
    let rc = unsafe { libc::sched_setscheduler(0, libc::SCHED_FIFO, &param) };
    if rc == 0 { Ok(()) } else { Err(std::io::Error::last_os_error().to_string()) }
}

#[cfg(not(target_os = "linux"))]
fn set_fifo(_priority: i32) -> Result<(), String> {
    Err("SCHED_FIFO is implemented for Linux only".into())
}

/// Sleeps until `deadline` (an absolute `CLOCK_MONOTONIC` sleep on Linux, which `Instant`
/// uses, so the wake-up does not drift by the time spent computing it); returns at once when
/// the deadline has passed.
pub fn sleep_until(deadline: Instant) {
    let now = Instant::now();
    if deadline <= now {
        return;
    }
    #[cfg(target_os = "linux")]
    {
        let mut ts = libc::timespec { tv_sec: 0, tv_nsec: 0 };
        // SAFETY: `ts` is a valid out-pointer.
        if unsafe { libc::clock_gettime(libc::CLOCK_MONOTONIC, &mut ts) } == 0 {
            let wait = deadline - now;
            #[allow(clippy::useless_conversion)] // c_long and time_t are i32 on 32-bit targets.
            let mut nanos = i64::from(ts.tv_nsec) + i64::from(wait.subsec_nanos());
            #[allow(clippy::useless_conversion)]
            let mut secs = i64::from(ts.tv_sec) + wait.as_secs() as i64 + nanos / 1_000_000_000;
            nanos %= 1_000_000_000;
            if nanos < 0 {
                secs -= 1;
                nanos += 1_000_000_000;
            }
            let target = libc::timespec { tv_sec: secs as libc::time_t, tv_nsec: nanos as libc::c_long };
            // An interrupted sleep (EINTR) goes back to sleep until the same deadline.
            loop {
                // SAFETY: `target` lives across the call; the remainder pointer may be null
                // for an absolute sleep.
                let rc = unsafe {
                    libc::clock_nanosleep(libc::CLOCK_MONOTONIC, libc::TIMER_ABSTIME, &target, std::ptr::null_mut())
                };
                if rc != libc::EINTR {
                    return;
                }
            }
        }
    }
    std::thread::sleep(deadline - now);
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::time::Duration;

    #[test]
    fn sleep_until_never_wakes_before_its_deadline() {
        for ms in [0u64, 1, 3, 7] {
            let deadline = Instant::now() + Duration::from_millis(ms);
            sleep_until(deadline);
            assert!(Instant::now() >= deadline, "woke before the {ms} ms deadline");
        }
        // A deadline in the past returns at once (no sleep of a negative duration).
        sleep_until(Instant::now() - Duration::from_millis(5));
    }

    #[test]
    fn a_refused_promotion_names_the_capability_and_the_command() {
        // Whatever this process may do, the report is consistent with what was granted.
        let p = std::thread::spawn(|| promote_current_thread("test", 10)).join().unwrap();
        match &p.warning {
            None => assert!(p.is_realtime() && p.memory_locked),
            Some(w) => {
                assert!(w.contains("setcap cap_sys_nice,cap_ipc_lock=ep"), "{w}");
                assert_eq!(w.contains("SCHED_FIFO"), !p.is_realtime(), "{w}");
            }
        }
    }
}
