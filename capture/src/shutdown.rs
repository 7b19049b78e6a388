//! One shutdown signal for every thread and task of a daemon, and the completion channel that
//! says when they have all ended (the shape of tokio's mini-redis).
//!
//! [`ShutdownController::subscribe`] hands each thread or task a [`Shutdown`]: it reads the
//! signal (sync [`Shutdown::is_shutdown`] for threads, async [`Shutdown::recv`] for tasks) and,
//! by being held, keeps the completion channel open. [`ShutdownController::wait_complete`]
//! returns once every handle has been dropped, i.e. every holder has finished.

use std::time::Duration;

use tokio::sync::{mpsc, watch};

/// Owns the signal and waits for completion.
#[derive(Debug)]
pub struct ShutdownController {
    notify: watch::Sender<bool>,
    complete_tx: mpsc::Sender<()>,
    complete_rx: mpsc::Receiver<()>,
}

/// A holder's view of the signal; dropping it tells the controller the holder has finished.
#[derive(Debug, Clone)]
pub struct Shutdown {
    signal: watch::Receiver<bool>,
    _complete: mpsc::Sender<()>,
}

impl Default for ShutdownController {
    fn default() -> Self {
        Self::new()
    }
}

impl ShutdownController {
    /// A controller whose signal is not set.
    pub fn new() -> Self {
        let (notify, _) = watch::channel(false);
        let (complete_tx, complete_rx) = mpsc::channel(1);
        ShutdownController { notify, complete_tx, complete_rx }
    }

    /// A handle for one more thread or task.
    pub fn subscribe(&self) -> Shutdown {
        Shutdown { signal: self.notify.subscribe(), _complete: self.complete_tx.clone() }
    }

    /// Sets the signal: every holder sees it at its next check.
    pub fn trigger(&self) {
        self.notify.send_replace(true);
    }

    /// Waits until every [`Shutdown`] handed out has been dropped, at most `limit`; false when
    /// some holder was still running then.
    pub async fn wait_complete(self, limit: Duration) -> bool {
        let ShutdownController { notify, complete_tx, mut complete_rx } = self;
        notify.send_replace(true);
        drop(complete_tx);
        tokio::time::timeout(limit, complete_rx.recv()).await.is_ok()
    }
}

impl Shutdown {
    /// Whether the signal is set.
    pub fn is_shutdown(&self) -> bool {
        *self.signal.borrow()
    }

    /// Waits until the signal is set (returns at once if it is).
    pub async fn recv(&mut self) {
        // An error means the controller is gone, which is a shutdown too.
        let _ = self.signal.wait_for(|set| *set).await;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[tokio::test]
    async fn holders_see_the_signal_and_completion_waits_for_all_of_them() {
        let c = ShutdownController::new();
        let thread_handle = c.subscribe();
        let mut task_handle = c.subscribe();
        assert!(!thread_handle.is_shutdown());
        let worker = std::thread::spawn(move || {
            while !thread_handle.is_shutdown() {
                std::thread::sleep(Duration::from_millis(5));
            }
        });
        let task = tokio::spawn(async move {
            task_handle.recv().await;
            assert!(task_handle.is_shutdown());
        });
        c.trigger();
        task.await.unwrap();
        assert!(c.wait_complete(Duration::from_secs(10)).await, "both holders finished");
        worker.join().unwrap();

        // A holder that never finishes: the wait gives up and says so.
        let c = ShutdownController::new();
        let stuck = c.subscribe();
        assert!(!c.wait_complete(Duration::from_millis(50)).await);
        assert!(stuck.is_shutdown(), "the controller sets the signal before it waits");
    }
}
