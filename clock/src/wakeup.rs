//! [`Wakeup`]: what a thread waiting on a [`crate::Clock`] is woken by before its deadline — a
//! notification counter behind a mutex and a condition variable, shared by cloning.
//!
//! A waiter reads [`Wakeup::count`] *before* it looks at the state the notifiers change, and
//! hands that count to [`crate::Clock::wait`]: a notification that lands in between changes the
//! count, so the wait returns at once instead of sleeping through it.

use std::sync::{Arc, Condvar, Mutex, MutexGuard};
use std::time::{Duration, Instant};

/// A notification counter to wait on (cheap to clone: clones share it).
#[derive(Debug, Clone, Default)]
pub struct Wakeup {
    shared: Arc<Shared>,
}

#[derive(Debug, Default)]
struct Shared {
    count: Mutex<u64>,
    changed: Condvar,
}

/// Longest single block on the condition variable (waits of "forever" are loops of these).
const LONGEST_BLOCK: Duration = Duration::from_secs(3600);

impl Wakeup {
    /// A counter nobody has notified yet.
    pub fn new() -> Wakeup {
        Wakeup::default()
    }

    /// Wakes every thread waiting on this counter (and every later wait that read an earlier
    /// count).
    pub fn notify(&self) {
        *self.lock() += 1;
        self.shared.changed.notify_all();
    }

    /// How many notifications there have been.
    pub fn count(&self) -> u64 {
        *self.lock()
    }

    /// Blocks until notified after `seen` or until `patience` of real time has passed (a wait
    /// with no deadline on any clock).
    pub fn wait(&self, seen: u64, patience: Duration) {
        self.block(seen, patience, || Some(Duration::MAX));
    }

    /// Wakes the threads blocked on this counter without counting a notification, so they look
    /// at their clock again (what [`crate::ManualClock::advance`] does).
    pub(crate) fn poke(&self) {
        let _held = self.lock();
        self.shared.changed.notify_all();
    }

    /// The clocks' wait: blocks until notified after `seen`, until `patience` of real time has
    /// passed, or until `left()` (asked under the counter's lock, after every wake-up) says the
    /// deadline is reached (`None`); otherwise `left()` bounds the block in real time.
    pub(crate) fn block(&self, seen: u64, patience: Duration, mut left: impl FnMut() -> Option<Duration>) {
        let start = Instant::now();
        let mut count = self.lock();
        loop {
            if *count != seen {
                return;
            }
            let Some(until_deadline) = left() else { return };
            let patience_left = patience.saturating_sub(start.elapsed());
            if patience_left.is_zero() {
                return;
            }
            let block = until_deadline.min(patience_left).min(LONGEST_BLOCK);
            count = match self.shared.changed.wait_timeout(count, block) {
                Ok((guard, _)) => guard,
                Err(poisoned) => poisoned.into_inner().0,
            };
        }
    }

    fn lock(&self) -> MutexGuard<'_, u64> {
        self.shared.count.lock().unwrap_or_else(|p| p.into_inner())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_notification_after_the_count_was_read_ends_the_wait_at_once() {
        let w = Wakeup::new();
        let seen = w.count();
        w.notify();
        // Would block an hour if the notification were missed.
        w.wait(seen, Duration::from_secs(3600));
        assert_eq!(w.count(), seen + 1);
    }

    #[test]
    fn a_notification_from_another_thread_wakes_the_waiter() {
        let w = Wakeup::new();
        let seen = w.count();
        let notifier = {
            let w = w.clone();
            std::thread::spawn(move || w.notify())
        };
        // A hang guard, not a timing: the notification ends the wait long before.
        w.wait(seen, Duration::from_secs(60));
        notifier.join().unwrap();
        assert!(w.count() > seen);
    }
}
