//! Time: the host clock (monotonic microseconds since the process started, and wall-clock time),
//! and [`Clock`], the same two readings behind a trait so that code recording timestamps can be
//! handed another clock: [`SystemClock`] in the daemon, [`FixedClock`] where the same input must
//! give the same bytes (headless replay, tests).

use std::sync::OnceLock;
use std::time::{Instant, SystemTime, UNIX_EPOCH};

fn epoch() -> Instant {
    static EPOCH: OnceLock<Instant> = OnceLock::new();
    *EPOCH.get_or_init(Instant::now)
}

/// Monotonic µs since the first call in this process.
pub fn now_us() -> i64 {
    i64::try_from(epoch().elapsed().as_micros()).unwrap_or(i64::MAX)
}

/// Wall-clock µs since the Unix epoch.
pub fn wall_us() -> i64 {
    SystemTime::now().duration_since(UNIX_EPOCH).map(|d| i64::try_from(d.as_micros()).unwrap_or(i64::MAX)).unwrap_or(0)
}

/// Where timestamps come from.
pub trait Clock: Send + Sync {
    /// Monotonic µs (host time).
    fn now_us(&self) -> i64;
    /// µs since the Unix epoch.
    fn wall_us(&self) -> i64;
}

/// The machine's clocks ([`now_us`], [`wall_us`]).
#[derive(Debug, Clone, Copy, Default)]
pub struct SystemClock;

impl Clock for SystemClock {
    fn now_us(&self) -> i64 {
        now_us()
    }

    fn wall_us(&self) -> i64 {
        wall_us()
    }
}

/// A clock that always reads the same instant: what makes a replay reproducible byte for byte.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct FixedClock {
    /// What [`Clock::now_us`] reads.
    pub now_us: i64,
    /// What [`Clock::wall_us`] reads.
    pub wall_us: i64,
}

impl Clock for FixedClock {
    fn now_us(&self) -> i64 {
        self.now_us
    }

    fn wall_us(&self) -> i64 {
        self.wall_us
    }
}
