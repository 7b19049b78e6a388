//! Retrying a failed call with backoff, and waiting on the worker's clock in a way a stop ends
//! early.

use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

use clock::{Clock, Wakeup};

use super::WorkerError;
use crate::client::ClientError;

/// The first wait before a failed request is tried again (doubling up to [`MAX_BACKOFF`]).
pub(super) const FIRST_BACKOFF: Duration = Duration::from_millis(250);
/// Longest wait between retries of a failed request.
pub(super) const MAX_BACKOFF: Duration = Duration::from_secs(10);
/// A 5xx answer is retried this many times before the call fails.
const SERVER_ERROR_RETRIES: u32 = 5;
/// How often, in real time, a wait looks at the stop flag.
pub(super) const STOP_POLL: Duration = Duration::from_millis(100);

/// Waits `d` on `clock`, waking early when `stop` is set.
pub(super) fn sleep_unless(clock: &dyn Clock, stop: &AtomicBool, d: Duration) {
    let until = clock.now() + d;
    // Nobody notifies it: the wait ends at the deadline, or at a look at `stop`.
    let nobody = Wakeup::new();
    while !stop.load(Ordering::Relaxed) && clock.now() < until {
        clock.wait(&nobody, nobody.count(), until, STOP_POLL);
    }
}

/// Runs `f` until it succeeds or fails for good: network errors are retried with backoff on
/// `clock` (forever, until `give_up`), 5xx answers a few times.
pub(super) fn with_retry<T>(
    what: &str,
    stop: &AtomicBool,
    give_up: &dyn Fn() -> bool,
    clock: &dyn Clock,
    mut f: impl FnMut() -> Result<T, ClientError>,
) -> Result<T, WorkerError> {
    let mut delay = FIRST_BACKOFF;
    let mut server_errors = 0;
    loop {
        match f() {
            Err(e) if e.is_transient() => {
                if matches!(e, ClientError::Http { .. }) {
                    server_errors += 1;
                    if server_errors > SERVER_ERROR_RETRIES {
                        return Err(e.into());
                    }
                }
                if stop.load(Ordering::Relaxed) || give_up() {
                    return Err(WorkerError::Stopped);
                }
                tracing::warn!("{what}: {e}; retrying in {:.1} s", delay.as_secs_f64());
                sleep_unless(clock, stop, delay);
                delay = (delay * 2).min(MAX_BACKOFF);
            }
            other => return other.map_err(WorkerError::from),
        }
    }
}
