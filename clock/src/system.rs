//! [`SystemClock`]: the machine's clocks — monotonic time since the first reading in this
//! process (`std::time::Instant`, `CLOCK_MONOTONIC` on Linux) and wall-clock time — and waits
//! in real time.

use std::sync::OnceLock;
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

use crate::{Clock, Moment, Wakeup};

/// The machine's clocks. Stateless: every `SystemClock` reads the same process-wide scale, so
/// a frame stamped by one and a tick read by another compare.
#[derive(Debug, Clone, Copy, Default)]
pub struct SystemClock;

/// The origin of this process's monotonic scale (the first reading).
fn epoch() -> Instant {
    static EPOCH: OnceLock<Instant> = OnceLock::new();
    *EPOCH.get_or_init(Instant::now)
}

impl Clock for SystemClock {
    fn now_us(&self) -> i64 {
        i64::try_from(epoch().elapsed().as_micros()).unwrap_or(i64::MAX)
    }

    fn wall_us(&self) -> i64 {
        SystemTime::now()
            .duration_since(UNIX_EPOCH)
            .map(|d| i64::try_from(d.as_micros()).unwrap_or(i64::MAX))
            .unwrap_or(0)
    }

    fn wait(&self, wakeup: &Wakeup, seen: u64, deadline: Moment, patience: Duration) {
        wakeup.block(seen, patience, || {
            let left = deadline.saturating_duration_since(self.now());
            // Moments are whole µs: round a sub-µs remainder up rather than spin on it.
            (!left.is_zero()).then(|| left.max(Duration::from_micros(1)))
        });
    }

    fn sleep(&self, d: Duration) {
        std::thread::sleep(d);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn readings_move_forward_and_wall_time_is_after_2020() {
        let c = SystemClock;
        let (a, b) = (c.now_us(), c.now_us());
        assert!(a >= 0 && b >= a);
        assert!(c.wall_us() > 1_577_836_800_000_000, "2020-01-01 in µs");
        assert!(c.now().as_us() >= b);
    }

    #[test]
    fn a_wait_ends_at_its_deadline_and_never_before() {
        let c = SystemClock;
        let w = Wakeup::new();
        let deadline = c.now() + Duration::from_millis(5);
        while c.now() < deadline {
            c.wait(&w, w.count(), deadline, Duration::from_secs(60));
        }
        assert!(c.now() >= deadline);
        // A deadline in the past returns at once; so does a notified wakeup.
        c.wait(&w, w.count(), deadline, Duration::from_secs(60));
        let seen = w.count();
        w.notify();
        c.wait(&w, seen, Moment::MAX, Duration::from_secs(60));
    }
}
