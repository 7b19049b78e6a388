//! Real-time scheduling for the demonstrator's threads: the 100 Hz loop and the frame source
//! run under `SCHED_FIFO` with the process's memory locked when the process may (root, or the
//! capabilities `CAP_SYS_NICE` and `CAP_IPC_LOCK`); otherwise they take the best the process
//! is allowed — `SCHED_FIFO` at the `RLIMIT_RTPRIO` ceiling (`ulimit -r`, e.g. the audio group's
//! `rtprio` in `/etc/security/limits.conf`), else the lowest nice value `RLIMIT_NICE` allows,
//! else normal priority — and [`Promotion::warning`] says what was refused, the capability it
//! needs and the command that grants it.
//! [`sleep_until`] sleeps to an absolute deadline, so a late wake-up never shifts the next one.

use std::path::PathBuf;
use std::sync::Arc;
use std::time::Instant;

use serde::Serialize;

/// What the kernel (or the platform) refused a real-time request with.
#[derive(Debug, Clone, thiserror::Error)]
#[non_exhaustive]
pub enum RealtimeError {
    /// A system call failed (`mlockall`, `sched_setscheduler`): the OS error it set.
    #[error("{}", std::io::Error::from_raw_os_error(*errno))]
    Os {
        /// The call.
        call: &'static str,
        /// Its `errno`.
        errno: i32,
    },
    /// The request has no implementation off Linux.
    #[error("{what} is implemented for Linux only")]
    NotLinux {
        /// What was asked (`memory locking`, `SCHED_FIFO`).
        what: &'static str,
    },
    /// A device that takes the request could not be opened or written.
    #[error("{}: {source}", path.display())]
    Device {
        /// The device file.
        path: PathBuf,
        /// The OS error.
        source: Arc<std::io::Error>,
    },
}

impl RealtimeError {
    /// The error `call` just set (`errno`).
    #[cfg(target_os = "linux")]
    fn last_os(call: &'static str) -> RealtimeError {
        let errno = std::io::Error::last_os_error().raw_os_error().unwrap_or(0);
        RealtimeError::Os { call, errno }
    }
}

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
    /// `SCHED_FIFO` priority, when granted (the one asked for, or the `RLIMIT_RTPRIO` ceiling).
    pub fifo_priority: Option<i32>,
    /// The nice value taken instead, when `SCHED_FIFO` was refused and `RLIMIT_NICE` allows
    /// going below 0.
    pub nice: Option<i32>,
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
pub fn lock_memory() -> Result<(), RealtimeError> {
    static LOCKED: std::sync::OnceLock<Result<(), RealtimeError>> = std::sync::OnceLock::new();
    LOCKED
        .get_or_init(|| {
            #[cfg(target_os = "linux")]
            {
                // SAFETY: mlockall takes flags only and touches no memory of ours.
                let rc = unsafe { libc::mlockall(libc::MCL_CURRENT | libc::MCL_FUTURE) };
                if rc == 0 { Ok(()) } else { Err(RealtimeError::last_os("mlockall")) }
            }
            #[cfg(not(target_os = "linux"))]
            {
                Err(RealtimeError::NotLinux { what: "memory locking" })
            }
        })
        .clone()
}

/// While held, asks the kernel to keep every CPU's wake-up latency at 0 µs (PM QoS through
/// `/dev/cpu_dma_latency`, as `cyclictest` does): idle CPUs poll instead of entering sleep
/// states, so the loop's timer wakes it at once and its caches stay warm. Measured here with
/// `dexrec bench --loop --busy 0` (a 2-vCPU VM, idle otherwise): period p99 10.28 → 10.02 ms,
/// work per tick p50 411 → 213 µs (60 s without, 30 s with). It costs idle power (a plugged-in capture station does not mind); dropped with the
/// guard. Needs root (the device is root's).
#[derive(Debug)]
pub struct LowLatency {
    _file: std::fs::File,
}

impl LowLatency {
    /// Holds the request, or says why it could not (no device, not permitted).
    pub fn hold() -> Result<LowLatency, RealtimeError> {
        use std::io::Write;
        let path = "/dev/cpu_dma_latency";
        let refused = |e| RealtimeError::Device { path: PathBuf::from(path), source: Arc::new(e) };
        let mut file = std::fs::OpenOptions::new().write(true).open(path).map_err(refused)?;
        file.write_all(&0i32.to_ne_bytes()).map_err(refused)?;
        Ok(LowLatency { _file: file })
    }

    /// [`hold`](Self::hold), logging the outcome (a refusal is a warning, not an error).
    pub fn hold_logged() -> Option<LowLatency> {
        match Self::hold() {
            Ok(l) => {
                tracing::info!("CPU wake-up latency held at 0 µs while the loop runs (/dev/cpu_dma_latency)");
                Some(l)
            }
            Err(e) => {
                tracing::warn!("CPU wake-up latency not held ({e}): on an idle machine the loop may wake late");
                None
            }
        }
    }
}

/// Puts the calling thread under `SCHED_FIFO` at `priority` and locks the process's memory.
/// Refusals do not fail: the thread keeps running at normal priority and the returned
/// [`Promotion`] carries a warning (also logged).
pub fn promote_current_thread(thread: &str, priority: i32) -> Promotion {
    let locked = lock_memory();
    let mut fifo_priority = None;
    let mut nice = None;
    let mut refused = Vec::new();
    match set_fifo(priority) {
        Ok(()) => fifo_priority = Some(priority),
        Err(e) => {
            refused.push(format!("SCHED_FIFO {priority} ({e}; needs root or CAP_SYS_NICE)"));
            let ceiling = rtprio_limit().min(priority);
            if ceiling >= 1 && set_fifo(ceiling).is_ok() {
                fifo_priority = Some(ceiling);
            } else {
                nice = lower_nice();
            }
        }
    }
    if let Err(e) = &locked {
        refused.push(format!("locking memory ({e}; needs root, CAP_IPC_LOCK or a large enough `ulimit -l`)"));
    }
    let instead = match (fifo_priority, nice) {
        (Some(p), _) if p < priority => format!("It runs under SCHED_FIFO {p}, the ceiling `ulimit -r` allows"),
        (Some(_), _) => "It runs under SCHED_FIFO".to_string(),
        (None, Some(n)) => {
            format!("It runs at nice {n} (the lowest `ulimit -e` allows), so busy processes can still delay it")
        }
        (None, None) => "It runs at normal priority (the best available without the capability), so other busy \
                         processes can delay it"
            .to_string(),
    };
    let warning = (!refused.is_empty()).then(|| {
        format!(
            "the {thread} thread is not fully real-time: refused {}. {instead}. Grant it with: {}",
            refused.join(" and "),
            grant_command()
        )
    });
    if let Some(w) = &warning {
        tracing::warn!("{w}");
    } else {
        tracing::info!(thread, priority, "SCHED_FIFO with memory locked");
    }
    Promotion { thread: thread.to_string(), fifo_priority, nice, memory_locked: locked.is_ok(), warning }
}

/// The highest `SCHED_FIFO` priority an unprivileged process may take (`RLIMIT_RTPRIO`).
#[cfg(target_os = "linux")]
fn rtprio_limit() -> i32 {
    let mut lim = libc::rlimit { rlim_cur: 0, rlim_max: 0 };
    // SAFETY: `lim` is a valid out-pointer.
    if unsafe { libc::getrlimit(libc::RLIMIT_RTPRIO, &mut lim) } != 0 {
        return 0;
    }
    i32::try_from(lim.rlim_cur.min(99)).unwrap_or(0)
}

#[cfg(not(target_os = "linux"))]
fn rtprio_limit() -> i32 {
    0
}

/// Lowers the calling thread's nice value as far as `RLIMIT_NICE` allows (its ceiling is
/// `20 − rlim_cur`); `Some(nice)` when that is below 0.
#[cfg(target_os = "linux")]
fn lower_nice() -> Option<i32> {
    let mut lim = libc::rlimit { rlim_cur: 0, rlim_max: 0 };
    // SAFETY: `lim` is a valid out-pointer.
    if unsafe { libc::getrlimit(libc::RLIMIT_NICE, &mut lim) } != 0 {
        return None;
    }
    let lowest = 20 - i32::try_from(lim.rlim_cur.min(40)).unwrap_or(0);
    if lowest >= 0 {
        return None;
    }
    // SAFETY: gettid takes no arguments.
    let tid = unsafe { libc::gettid() };
    // SAFETY: plain integer arguments; `tid` is this thread (Linux nice values are per thread).
    let rc = unsafe { libc::setpriority(libc::PRIO_PROCESS, tid as libc::id_t, lowest) };
    (rc == 0).then_some(lowest)
}

#[cfg(not(target_os = "linux"))]
fn lower_nice() -> Option<i32> {
    None
}

#[cfg(target_os = "linux")]
fn set_fifo(priority: i32) -> Result<(), RealtimeError> {
    let param = libc::sched_param { sched_priority: priority };
    // SAFETY: `param` lives across the call; pid 0 is the calling thread.
    let rc = unsafe { libc::sched_setscheduler(0, libc::SCHED_FIFO, &param) };
    if rc == 0 { Ok(()) } else { Err(RealtimeError::last_os("sched_setscheduler")) }
}

#[cfg(not(target_os = "linux"))]
fn set_fifo(_priority: i32) -> Result<(), RealtimeError> {
    Err(RealtimeError::NotLinux { what: "SCHED_FIFO" })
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
    fn refusals_read_as_the_os_error_they_carry() {
        let denied = std::io::Error::from_raw_os_error(libc::EACCES);
        let device = RealtimeError::Device { path: "/dev/cpu_dma_latency".into(), source: Arc::new(denied) };
        assert_eq!(
            device.to_string(),
            format!("/dev/cpu_dma_latency: {}", std::io::Error::from_raw_os_error(libc::EACCES))
        );
        let os = RealtimeError::Os { call: "mlockall", errno: libc::EPERM };
        assert_eq!(os.to_string(), std::io::Error::from_raw_os_error(libc::EPERM).to_string());
        assert_eq!(
            RealtimeError::NotLinux { what: "SCHED_FIFO" }.to_string(),
            "SCHED_FIFO is implemented for Linux only"
        );
    }

    #[test]
    fn a_refused_promotion_names_the_capability_and_the_command() {
        // Whatever this process may do, the report is consistent with what was granted.
        let p = std::thread::spawn(|| promote_current_thread("test", 10)).join().unwrap();
        match &p.warning {
            None => assert!(p.is_realtime() && p.memory_locked),
            Some(w) => {
                assert!(w.contains("setcap cap_sys_nice,cap_ipc_lock=ep"), "{w}");
                assert_eq!(w.contains("refused SCHED_FIFO 10 ("), p.fifo_priority != Some(10), "{w}");
                assert!(p.fifo_priority.is_none() || p.nice.is_none(), "one fallback, not both: {p:?}");
            }
        }
    }
}
