//! The reporter thread beside the training: the outbox the training thread fills ([`Shared`])
//! and [`report_loop`], which sends it — progress as it comes (at most every
//! [`MIN_REPORT_INTERVAL`]), a heartbeat when nothing else went out for a third of the lease,
//! then checkpoints — retrying network errors and marking the job lost on a 409. Its cadence is
//! the worker's clock's.

use std::sync::Mutex;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

use clock::{Clock, Wakeup};

use super::WorkerError;
use super::lock;
use super::retry::{FIRST_BACKOFF, MAX_BACKOFF};
use crate::client::ClientError;
use crate::model::ProgressReport;
use crate::source::JobSource;

/// Progress is sent at most this often (heartbeats aside).
pub(super) const MIN_REPORT_INTERVAL: Duration = Duration::from_millis(250);
/// How often, in real time, the reporter and a flush look at the stop flag while they wait.
const POLL: Duration = Duration::from_millis(200);

/// What the training thread hands the reporter thread.
#[derive(Default)]
pub(super) struct Shared {
    state: Mutex<Outbox>,
    /// Notified on every change of the outbox and of `lost`.
    wake: Wakeup,
    pub(super) lost: AtomicBool,
    lost_reason: Mutex<String>,
}

#[derive(Default)]
struct Outbox {
    report: ProgressReport,
    checkpoint: Option<Vec<u8>>,
    in_flight: bool,
    quit: bool,
}

impl Outbox {
    fn pending(&self) -> bool {
        self.report.has_news() || self.checkpoint.is_some() || self.in_flight
    }
}

impl Shared {
    pub(super) fn update(&self, news: ProgressReport) {
        lock(&self.state).report.absorb(news);
        self.wake.notify();
    }

    pub(super) fn set_checkpoint(&self, bytes: Vec<u8>) {
        lock(&self.state).checkpoint = Some(bytes);
        self.wake.notify();
    }

    fn mark_lost(&self, reason: String) {
        *lock(&self.lost_reason) = reason;
        self.lost.store(true, Ordering::Relaxed);
        self.wake.notify();
    }

    pub(super) fn lost_reason(&self) -> String {
        lock(&self.lost_reason).clone()
    }

    pub(super) fn quit(&self) {
        lock(&self.state).quit = true;
        self.wake.notify();
    }

    /// Waits until everything handed over has been sent.
    pub(super) fn flush(&self, stop: &AtomicBool) -> Result<(), WorkerError> {
        loop {
            let seen = self.wake.count();
            {
                let st = lock(&self.state);
                if self.lost.load(Ordering::Relaxed) {
                    return Err(WorkerError::Lost(self.lost_reason()));
                }
                if stop.load(Ordering::Relaxed) {
                    return Err(WorkerError::Stopped);
                }
                if !st.pending() {
                    return Ok(());
                }
            }
            self.wake.wait(seen, POLL);
        }
    }
}

/// The reporter thread: sends progress as it comes (at most every [`MIN_REPORT_INTERVAL`]) and a
/// heartbeat every `heartbeat`, then checkpoints; retries network errors; marks the job lost on
/// a 409. Intervals are `clock`'s.
pub(super) fn report_loop(
    client: &dyn JobSource,
    id: i64,
    lease: &str,
    heartbeat: Duration,
    shared: &Shared,
    stop: &AtomicBool,
    clock: &dyn Clock,
) {
    let mut next_beat = clock.now() + heartbeat;
    let mut next_allowed = clock.now();
    let mut delay = FIRST_BACKOFF;
    loop {
        let (report, checkpoint) = {
            let mut st = loop {
                // Read before looking, so news handed over after the look ends the wait.
                let seen = shared.wake.count();
                let st = lock(&shared.state);
                if stop.load(Ordering::Relaxed) || shared.lost.load(Ordering::Relaxed) {
                    return;
                }
                let news = st.report.has_news() || st.checkpoint.is_some();
                if st.quit && !news {
                    return;
                }
                let now = clock.now();
                if (news && now >= next_allowed) || now >= next_beat {
                    break st;
                }
                let until = if news { next_allowed.min(next_beat) } else { next_beat };
                drop(st);
                clock.wait(&shared.wake, seen, until, POLL);
            };
            st.in_flight = true;
            let mut report = std::mem::take(&mut st.report);
            report.lease = lease.to_string();
            (report, st.checkpoint.take())
        };
        let sent = client.progress(id, &report).and_then(|_| match &checkpoint {
            Some(bytes) => client.put_checkpoint(id, lease, bytes),
            None => Ok(()),
        });
        let now = clock.now();
        let mut st = lock(&shared.state);
        st.in_flight = false;
        match sent {
            Ok(()) => {
                delay = FIRST_BACKOFF;
                next_beat = now + heartbeat;
                next_allowed = now + MIN_REPORT_INTERVAL;
            }
            Err(ClientError::LeaseLost { message, .. }) => {
                drop(st);
                tracing::warn!(job = id, "lease lost: {message}");
                shared.mark_lost(message);
                return;
            }
            Err(e) if e.is_transient() => {
                tracing::warn!(job = id, "progress report: {e}; retrying in {:.1} s", delay.as_secs_f64());
                // Put it back in front of anything newer.
                let newer = std::mem::replace(&mut st.report, report);
                st.report.absorb(newer);
                if st.checkpoint.is_none() {
                    st.checkpoint = checkpoint;
                }
                next_allowed = now + delay;
                next_beat = now + delay;
                delay = (delay * 2).min(MAX_BACKOFF);
            }
            Err(e) => {
                tracing::error!(job = id, "progress report refused: {e}");
                next_beat = now + heartbeat;
                next_allowed = now + MIN_REPORT_INTERVAL;
            }
        }
        drop(st);
        shared.wake.notify();
    }
}
