//! A killed worker's jobs, handed back at once: each attempt's directory holds the attempt's
//! lease ([`write_lease`]), and the next worker started on the same work directory releases those
//! jobs ([`release_orphans`]) before it removes the directories, so they are claimed again now
//! instead of when the dead worker's lease runs out (a restarted daemon's in-process workers, a
//! `dexrec worker` restarted after a crash). A lease another worker has taken over in the
//! meantime is refused by the queue and left alone.

use std::io::Write;
use std::os::unix::fs::OpenOptionsExt;
use std::path::Path;
use std::sync::atomic::AtomicBool;

use clock::Clock;
use serde::{Deserialize, Serialize};

use super::WorkerError;
use super::retry::with_retry;
use crate::client::ClientError;
use crate::source::JobSource;

/// The lease file in an attempt's directory.
pub(super) const LEASE_FILE: &str = "lease.json";

/// What [`LEASE_FILE`] holds.
#[derive(Debug, Serialize, Deserialize)]
struct HeldLease {
    job: i64,
    lease: String,
}

/// Creates the attempt's directory `dir` and writes the lease of job `job` into it, readable by
/// this user only (the token acts for the attempt).
pub(super) fn write_lease(dir: &Path, job: i64, lease: &str) -> std::io::Result<()> {
    std::fs::create_dir_all(dir)?;
    let bytes = serde_json::to_vec(&HeldLease { job, lease: lease.to_string() }).map_err(std::io::Error::other)?;
    let mut f =
        std::fs::OpenOptions::new().write(true).create(true).truncate(true).mode(0o600).open(dir.join(LEASE_FILE))?;
    f.write_all(&bytes)
}

/// Releases the job of every attempt directory under `work_dir` whose worker process is gone;
/// returns the jobs handed back. The directories themselves are left for the caller to remove.
pub(super) fn release_orphans(
    work_dir: &Path,
    client: &dyn JobSource,
    stop: &AtomicBool,
    clock: &dyn Clock,
) -> Vec<i64> {
    let mut released = Vec::new();
    for dir in crashsafe::leftovers::find_stale(work_dir, "run-") {
        let path = dir.join(LEASE_FILE);
        let Ok(bytes) = std::fs::read(&path) else { continue };
        let held: HeldLease = match serde_json::from_slice(&bytes) {
            Ok(h) => h,
            Err(e) => {
                tracing::warn!(file = %path.display(), "not a lease file ({e}); its job is handed out again when its lease expires");
                continue;
            }
        };
        match with_retry("handing back a killed worker's job", stop, &|| false, clock, || {
            client.release(held.job, &held.lease)
        }) {
            Ok(_) => {
                tracing::info!(job = held.job, "handed back the job a killed worker held: it is queued again now");
                released.push(held.job);
            }
            // Claimed again, finished or cancelled since: nothing to hand back.
            Err(WorkerError::Client(ClientError::LeaseLost { .. })) => {}
            Err(e) => tracing::warn!(
                job = held.job,
                "could not hand back a killed worker's job ({e}); it is handed out again when its lease expires"
            ),
        }
    }
    released
}
