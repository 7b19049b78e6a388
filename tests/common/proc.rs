//! A process's resident memory from `/proc` (Linux): its current resident set (`VmRSS`), its
//! peak (`VmHWM`), and resetting the peak to the current size (writing `5` to `clear_refs`), so
//! a test can measure the peak one request costs a daemon.

use std::path::PathBuf;

/// The resident memory of process `pid`.
#[derive(Debug, Clone, Copy)]
pub struct Resident {
    pub pid: u32,
}

impl Resident {
    pub fn of(pid: u32) -> Resident {
        Resident { pid }
    }

    fn path(&self, file: &str) -> PathBuf {
        PathBuf::from(format!("/proc/{}/{file}", self.pid))
    }

    /// A `Vm*:` line of `/proc/PID/status` in bytes.
    fn status_bytes(&self, key: &str) -> u64 {
        let text = std::fs::read_to_string(self.path("status")).expect("read /proc/PID/status");
        let line = text.lines().find(|l| l.starts_with(key)).unwrap_or_else(|| panic!("no {key} in status"));
        let kb: u64 = line[key.len()..].trim().trim_end_matches("kB").trim().parse().expect("a number of kB");
        kb * 1024
    }

    /// Resident bytes now (`VmRSS`).
    pub fn rss_bytes(&self) -> u64 {
        self.status_bytes("VmRSS:")
    }

    /// Peak resident bytes since start or the last [`Self::reset_peak`] (`VmHWM`).
    pub fn peak_bytes(&self) -> u64 {
        self.status_bytes("VmHWM:")
    }

    /// Resets the peak to the current resident size (`echo 5 > /proc/PID/clear_refs`).
    pub fn reset_peak(&self) {
        std::fs::write(self.path("clear_refs"), "5").expect("write /proc/PID/clear_refs");
    }

    /// Runs `f` and returns its result with the peak resident bytes above the resident size
    /// before it.
    pub fn peak_above<T>(&self, f: impl FnOnce() -> T) -> (T, u64) {
        let before = self.rss_bytes();
        self.reset_peak();
        let out = f();
        (out, self.peak_bytes().saturating_sub(before))
    }
}
