//! [`with_retry`]: an operation tried again while a cluster recovers from a lost node, for up
//! to [`RECOVERY_WAIT`], on failures [`BusError::is_transient`] calls transient.

use std::future::Future;
use std::time::Duration;

use crate::error::BusError;

/// How long [`with_retry`] keeps retrying while the cluster recovers: a stream whose leader was
/// on a lost node elects a new one within a few seconds.
pub const RECOVERY_WAIT: Duration = Duration::from_secs(20);

/// Runs `op` until it succeeds, fails for good, or [`RECOVERY_WAIT`] has passed retrying
/// transient failures ([`BusError::is_transient`]). `op` must be safe to run again after a
/// failure whose effect is unknown (a put of the same object, a read).
pub async fn with_retry<T, F, Fut>(what: &str, mut op: F) -> Result<T, BusError>
where
    F: FnMut() -> Fut,
    Fut: Future<Output = Result<T, BusError>>,
{
    let start = std::time::Instant::now();
    let mut pause = Duration::from_millis(100);
    loop {
        match op().await {
            Err(e) if e.is_transient() && start.elapsed() < RECOVERY_WAIT => {
                tracing::debug!(error = %e, "{what}: retrying while the cluster recovers");
                tokio::time::sleep(pause).await;
                pause = (pause * 2).min(Duration::from_secs(1));
            }
            done => return done,
        }
    }
}
