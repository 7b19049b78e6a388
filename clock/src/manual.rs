//! [`ManualClock`]: a clock for tests — time moves only when the test advances it, and the
//! test can see which threads wait on it and for what, so it can drive leases, heartbeats,
//! backoff and pacing step by step without sleeping.
//!
//! A thread that waits on it ([`Clock::wait`], [`Clock::sleep`]) blocks until the test advances
//! the clock to its deadline (or it is woken, or its patience in real time runs out). While it
//! blocks it is listed in [`ManualClock::waiting`] with the reading it started from and its
//! deadline; [`ManualClock::wait_for_waiter`] waits (in real time, with a hang guard) until a
//! thread has got that far. The usual step: wait until the thread under test waits for the
//! deadline you expect — proof that it looked at the current time and decided to wait — then
//! [`ManualClock::advance_to`] it and wait for the event that should follow.

use std::sync::{Condvar, Mutex, MutexGuard};
use std::time::{Duration, Instant};

use crate::{Clock, Moment, Wakeup};

/// Wall-clock reading of a [`ManualClock::new`] at monotonic 0: 2023-11-14 22:13:20 UTC.
pub const DEFAULT_WALL_START_US: i64 = 1_700_000_000_000_000;

/// A clock that moves only when told (see the [module](self)).
#[derive(Debug)]
pub struct ManualClock {
    state: Mutex<State>,
    /// Signalled when a thread starts waiting.
    waiters_changed: Condvar,
}

#[derive(Debug)]
struct State {
    now_us: i64,
    /// `wall_us - now_us`, fixed: both move together.
    wall_offset_us: i64,
    waiters: Vec<Entry>,
    next_id: u64,
}

#[derive(Debug)]
struct Entry {
    id: u64,
    waiting: Waiting,
    wakeup: Wakeup,
}

/// A thread blocked on a [`ManualClock`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Waiting {
    /// The clock's reading when this wait began.
    pub since: Moment,
    /// The deadline it waits for.
    pub until: Moment,
}

impl Default for ManualClock {
    fn default() -> Self {
        ManualClock::new()
    }
}

impl ManualClock {
    /// Monotonic 0, wall [`DEFAULT_WALL_START_US`].
    pub fn new() -> ManualClock {
        ManualClock::starting_at(0, DEFAULT_WALL_START_US)
    }

    /// A clock reading `now_us` (monotonic) and `wall_us` (since the Unix epoch).
    pub fn starting_at(now_us: i64, wall_us: i64) -> ManualClock {
        let state = State { now_us, wall_offset_us: wall_us - now_us, waiters: Vec::new(), next_id: 0 };
        ManualClock { state: Mutex::new(state), waiters_changed: Condvar::new() }
    }

    /// Moves both readings forward by `d`, waking the threads whose deadline that reaches.
    pub fn advance(&self, d: Duration) {
        let to = self.now() + d;
        self.advance_to(to);
    }

    /// Moves the clock to `t` (nothing when it reads `t` or later already), waking the threads
    /// whose deadline that reaches.
    pub fn advance_to(&self, t: Moment) {
        let woken: Vec<Wakeup> = {
            let mut st = self.lock();
            if t.as_us() <= st.now_us {
                return;
            }
            st.now_us = t.as_us();
            st.waiters.iter().filter(|e| e.waiting.until <= t).map(|e| e.wakeup.clone()).collect()
        };
        // Outside the state lock: a waiter reads the clock while holding its wakeup's lock.
        for w in woken {
            w.poke();
        }
    }

    /// The threads waiting on this clock now.
    pub fn waiting(&self) -> Vec<Waiting> {
        self.lock().waiters.iter().map(|e| e.waiting).collect()
    }

    /// The earliest deadline a thread waits for now.
    pub fn next_deadline(&self) -> Option<Moment> {
        self.lock().waiters.iter().map(|e| e.waiting.until).min()
    }

    /// Waits, up to `guard` of real time, until a thread waits on this clock in a way `which`
    /// accepts; returns that wait, or `None` when the guard ran out (a hang guard for tests:
    /// make it generous).
    pub fn wait_for_waiter(&self, mut which: impl FnMut(&Waiting) -> bool, guard: Duration) -> Option<Waiting> {
        let start = Instant::now();
        let mut st = self.lock();
        loop {
            if let Some(e) = st.waiters.iter().find(|e| which(&e.waiting)) {
                return Some(e.waiting);
            }
            let left = guard.saturating_sub(start.elapsed());
            if left.is_zero() {
                return None;
            }
            st = match self.waiters_changed.wait_timeout(st, left) {
                Ok((guard, _)) => guard,
                Err(poisoned) => poisoned.into_inner().0,
            };
        }
    }

    fn lock(&self) -> MutexGuard<'_, State> {
        self.state.lock().unwrap_or_else(|p| p.into_inner())
    }

    fn register(&self, wakeup: &Wakeup, until: Moment) -> u64 {
        let mut st = self.lock();
        let id = st.next_id;
        st.next_id += 1;
        let since = Moment::from_us(st.now_us);
        st.waiters.push(Entry { id, waiting: Waiting { since, until }, wakeup: wakeup.clone() });
        drop(st);
        self.waiters_changed.notify_all();
        id
    }

    fn deregister(&self, id: u64) {
        self.lock().waiters.retain(|e| e.id != id);
    }
}

impl Clock for ManualClock {
    fn now_us(&self) -> i64 {
        self.lock().now_us
    }

    fn wall_us(&self) -> i64 {
        let st = self.lock();
        st.now_us.saturating_add(st.wall_offset_us)
    }

    fn wait(&self, wakeup: &Wakeup, seen: u64, deadline: Moment, patience: Duration) {
        if deadline <= self.now() {
            return;
        }
        let id = self.register(wakeup, deadline);
        // Real time does not move this clock: block until advanced (poked), woken or out of
        // patience.
        wakeup.block(seen, patience, || (self.now() < deadline).then_some(Duration::MAX));
        self.deregister(id);
    }
}

#[cfg(test)]
mod tests {
    use std::sync::Arc;

    use super::*;

    /// A hang guard for the tests' real-time waits (never reached when the code is right).
    const GUARD: Duration = Duration::from_secs(60);

    #[test]
    fn readings_move_only_when_advanced_and_together() {
        let c = ManualClock::starting_at(10, 1_000_000);
        assert_eq!((c.now_us(), c.wall_us()), (10, 1_000_000));
        c.advance(Duration::from_millis(3));
        assert_eq!((c.now_us(), c.wall_us()), (3_010, 1_003_000));
        c.advance_to(Moment::from_us(5));
        assert_eq!(c.now_us(), 3_010, "advancing to the past changes nothing");
        assert_eq!(ManualClock::new().wall_us(), DEFAULT_WALL_START_US);
    }

    #[test]
    fn a_sleeper_wakes_exactly_when_the_clock_reaches_its_deadline() {
        let c = Arc::new(ManualClock::new());
        let sleeper = {
            let c = c.clone();
            std::thread::spawn(move || {
                c.sleep(Duration::from_secs(10));
                c.now()
            })
        };
        let w = c.wait_for_waiter(|_| true, GUARD).expect("the sleeper waits on the clock");
        assert_eq!(w, Waiting { since: Moment::from_us(0), until: Moment::from_us(10_000_000) });
        assert_eq!(c.next_deadline(), Some(w.until));
        // Short of the deadline it is not woken: still listed, still blocked.
        c.advance(Duration::from_secs(9));
        assert_eq!(c.waiting(), [w]);
        assert!(!sleeper.is_finished());
        // It returns the reading it woke to: 10 s, not the 9 s it was never woken at.
        c.advance(Duration::from_secs(1));
        assert_eq!(sleeper.join().unwrap(), Moment::from_us(10_000_000));
        assert!(c.waiting().is_empty(), "a finished wait is no longer listed");
    }

    #[test]
    fn a_notified_wakeup_ends_a_wait_the_clock_would_not() {
        let c = Arc::new(ManualClock::new());
        let wakeup = Wakeup::new();
        let waiter = {
            let (c, wakeup) = (c.clone(), wakeup.clone());
            std::thread::spawn(move || {
                let seen = wakeup.count();
                c.wait(&wakeup, seen, Moment::MAX, GUARD);
                c.now()
            })
        };
        c.wait_for_waiter(|w| w.until == Moment::MAX, GUARD).expect("the thread waits");
        wakeup.notify();
        assert_eq!(waiter.join().unwrap(), Moment::from_us(0), "woken with the clock unmoved");
        // Out of patience, a wait returns too (what lets a worker see its stop flag).
        c.wait(&wakeup, wakeup.count(), Moment::MAX, Duration::from_millis(1));
        // A deadline already reached returns at once, unlisted.
        c.wait(&wakeup, wakeup.count(), Moment::from_us(0), GUARD);
        assert!(c.waiting().is_empty());
    }

    #[test]
    fn waiting_for_a_waiter_gives_up_after_its_guard() {
        let c = ManualClock::new();
        assert_eq!(c.wait_for_waiter(|_| true, Duration::from_millis(1)), None);
    }
}
