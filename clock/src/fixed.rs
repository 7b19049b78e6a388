//! [`FixedClock`]: a clock that always reads the same instant — what makes a replay
//! reproducible byte for byte (`headless` replay, the replay tests).

use std::time::Duration;

use crate::{Clock, Moment, Wakeup};

/// A clock that always reads the same instant. Time never reaches a later deadline: a
/// [`Clock::wait`] ends only when woken or out of patience, and [`Clock::sleep`] returns at
/// once (a sleep on a clock that never moves would never end).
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

    fn wait(&self, wakeup: &Wakeup, seen: u64, deadline: Moment, patience: Duration) {
        if deadline <= self.now() {
            return;
        }
        wakeup.wait(seen, patience);
    }

    fn sleep(&self, _d: Duration) {}
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn it_reads_what_it_was_given_and_never_blocks_a_sleep() {
        let c = FixedClock { now_us: 7, wall_us: 1_765_000_000_000_000 };
        c.sleep(Duration::from_secs(3600));
        assert_eq!((c.now_us(), c.wall_us(), c.now()), (7, 1_765_000_000_000_000, Moment::from_us(7)));
        // A past deadline returns at once; a future one only on a notification.
        let w = Wakeup::new();
        c.wait(&w, w.count(), Moment::from_us(7), Duration::from_secs(3600));
        let seen = w.count();
        w.notify();
        c.wait(&w, seen, Moment::MAX, Duration::from_secs(3600));
    }
}
