//! Time, behind one trait, for every crate that reads it or waits on it.
//!
//! Code that stamps records, keeps leases or paces a replay takes a [`Clock`] (usually an
//! `Arc<dyn Clock>`) instead of calling `Instant::now`, `SystemTime::now` or `thread::sleep`,
//! so a test can hand it a clock it moves by hand and a replay one that always reads the same
//! instant. The daemon and the binaries pass [`SystemClock`].
//!
//! A clock gives two readings — monotonic µs ([`Clock::now_us`], or as a [`Moment`] from
//! [`Clock::now`]) and µs since the Unix epoch ([`Clock::wall_us`]) — and one way to wait:
//! [`Clock::wait`] blocks until a [`Wakeup`] is notified, the clock reaches a deadline, or a
//! bound of real time (the caller's *patience*) has passed, whichever comes first. A wait for
//! "news or a deadline" (a heartbeat that is due unless progress comes first) is a loop around
//! it; [`Clock::sleep`] is the wait with nothing to be woken by.
//!
//! This crate depends on nothing but `std`.
//!
//! # Layout
//!
//! - [`moment`]: [`Moment`], a monotonic reading with `Duration` arithmetic.
//! - [`wakeup`]: [`Wakeup`], what a waiting thread is woken by (a notification counter).
//! - [`system`]: [`SystemClock`], the machine's clocks.
//! - [`fixed`]: [`FixedClock`], an instant that never moves (reproducible replays).
//! - [`manual`]: [`ManualClock`], time that moves only when a test advances it, and what the
//!   test can see of the threads waiting on it.
//!
//! # Example
//!
//! ```
//! use std::sync::Arc;
//! use std::time::Duration;
//! use clock::{Clock, ManualClock, Wakeup};
//!
//! let clock = Arc::new(ManualClock::new());
//! let sleeper = {
//!     let clock: Arc<dyn Clock> = clock.clone();
//!     std::thread::spawn(move || {
//!         let start = clock.now();
//!         clock.sleep(Duration::from_secs(30));
//!         clock.now().saturating_duration_since(start)
//!     })
//! };
//! // The sleeper waits for virtual time: find it, then move the clock past its deadline.
//! let waiting = clock.wait_for_waiter(|_| true, Duration::from_secs(60)).expect("the thread sleeps");
//! clock.advance_to(waiting.until);
//! assert_eq!(sleeper.join().unwrap(), Duration::from_secs(30));
//! # let _ = Wakeup::new();
//! ```
#![deny(missing_docs)]

pub mod fixed;
pub mod manual;
pub mod moment;
pub mod system;
pub mod wakeup;

use std::time::Duration;

pub use fixed::FixedClock;
pub use manual::{ManualClock, Waiting};
pub use moment::Moment;
pub use system::SystemClock;
pub use wakeup::Wakeup;

/// Where time comes from: two readings and a wait.
pub trait Clock: Send + Sync {
    /// Monotonic µs (on [`SystemClock`], since the first reading in this process). Frames,
    /// steps and the loop's timings of one process compare these.
    fn now_us(&self) -> i64;

    /// µs since the Unix epoch: what records and job stamps carry.
    fn wall_us(&self) -> i64;

    /// The monotonic reading as a [`Moment`] (deadlines, leases, backoff).
    fn now(&self) -> Moment {
        Moment::from_us(self.now_us())
    }

    /// Blocks the calling thread until `wakeup` is notified after its count read `seen`, until
    /// this clock reads `deadline` or later, or until `patience` of real time has passed —
    /// whichever comes first. It may also return early; callers check again what they wait
    /// for and wait again. Reading `seen` before looking at what the notifiers change is what
    /// makes a notification between the look and the wait impossible to miss.
    fn wait(&self, wakeup: &Wakeup, seen: u64, deadline: Moment, patience: Duration);

    /// Blocks the calling thread for `d` of this clock's time.
    fn sleep(&self, d: Duration) {
        let until = self.now() + d;
        let nobody = Wakeup::new();
        while self.now() < until {
            self.wait(&nobody, nobody.count(), until, Duration::MAX);
        }
    }
}
