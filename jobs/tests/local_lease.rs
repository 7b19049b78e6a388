//! [`jobs::LocalJobs`]' lease on a [`clock::ManualClock`]: jobs and leases are stamped with the
//! queue's clock, a heartbeat extends the lease from the clock's now, the job becomes claimable
//! again only once the clock is past the lease, and a job whose leases keep expiring fails —
//! all by moving the clock, with no sleeping.

use std::sync::Arc;
use std::time::Duration;

use clock::{Clock, ManualClock};
use jobs::{ClaimRequest, DemoCatalog, DemoProblem, JobQueue, JobRequest, JobState, LocalJobs, ProgressReport};

struct NoDemos;

impl DemoCatalog for NoDemos {
    fn check_trainable(&self, _id: i64) -> Result<(), DemoProblem> {
        Err(DemoProblem::Missing)
    }
}

fn npg() -> JobRequest {
    JobRequest {
        demos: vec![],
        config: serde_json::json!({"algorithm": "npg", "iterations": 1}),
        name: None,
        ..Default::default()
    }
}

fn claim(worker: &str) -> ClaimRequest {
    ClaimRequest { worker: worker.into(), lease_s: 10.0 }
}

fn beat(lease: &str) -> ProgressReport {
    ProgressReport { lease: lease.into(), ..Default::default() }
}

const LEASE_US: i64 = 10_000_000;

#[test]
fn the_lease_is_kept_by_heartbeats_and_expires_on_the_queue_clock() {
    let dir = tempfile::tempdir().unwrap();
    let clock = Arc::new(ManualClock::new());
    let q =
        LocalJobs::open(&dir.path().join("index.sqlite"), dir.path().join("jobs"), Arc::new(NoDemos), clock.clone())
            .unwrap();
    let job = q.create(npg()).unwrap();
    assert_eq!(job.created_wall_us, clock.wall_us(), "stamped with the queue's clock");

    let a = q.claim(&claim("a")).unwrap().expect("the queued job");
    assert_eq!(a.lease_expires_wall_us, clock.wall_us() + LEASE_US);
    assert_eq!(q.get(job.id).unwrap().started_wall_us, Some(clock.wall_us()));

    // Within the lease nothing is claimable; a heartbeat extends it from the clock's now.
    clock.advance(Duration::from_secs(9));
    assert!(q.claim(&claim("b")).unwrap().is_none(), "9 s into a 10 s lease");
    let reply = q.progress(job.id, beat(&a.lease)).unwrap();
    assert_eq!(reply.lease_expires_wall_us, clock.wall_us() + LEASE_US);
    clock.advance(Duration::from_secs(9));
    assert!(q.claim(&claim("b")).unwrap().is_none(), "the heartbeat kept the lease past its first expiry");

    // At its expiry the lease still holds; a microsecond later it is gone.
    clock.advance(Duration::from_secs(1));
    assert_eq!(q.get(job.id).unwrap().lease_expires_wall_us, Some(clock.wall_us()));
    assert!(q.claim(&claim("b")).unwrap().is_none(), "at its expiry the lease holds");
    clock.advance(Duration::from_micros(1));
    let b = q.claim(&claim("b")).unwrap().expect("claimable once the lease expired");
    assert_eq!((b.job.id, b.attempt, b.job.lost_leases), (job.id, 2, 1));
    assert_eq!(b.job.worker.as_deref(), Some("b"));
    let stale = q.progress(job.id, beat(&a.lease)).unwrap_err();
    assert_eq!(stale.status(), 409, "a's lease is stale: {stale}");

    // Workers that keep dying: each lease runs out on the clock; after more than
    // MAX_LOST_LEASES losses the next claim fails the job instead.
    let mut attempts = vec![b.attempt];
    loop {
        clock.advance(Duration::from_secs(11));
        match q.claim(&claim("c")).unwrap() {
            Some(c) => attempts.push(c.attempt),
            None => break,
        }
    }
    assert_eq!(attempts, [2, 3, 4]);
    let failed = q.get(job.id).unwrap();
    assert_eq!(failed.state, JobState::Failed);
    assert_eq!((failed.lost_leases, failed.attempts), (jobs::MAX_LOST_LEASES + 1, 4));
    assert_eq!(failed.finished_wall_us, Some(clock.wall_us()));
    assert!(failed.error.unwrap_or_default().contains("expired 4 times (last worker `c`)"));
}

#[test]
fn a_cancel_is_stamped_with_the_queue_clock() {
    let dir = tempfile::tempdir().unwrap();
    let clock = Arc::new(ManualClock::starting_at(0, 1_765_000_000_000_000));
    let q =
        LocalJobs::open(&dir.path().join("index.sqlite"), dir.path().join("jobs"), Arc::new(NoDemos), clock.clone())
            .unwrap();
    let job = q.create(npg()).unwrap();
    assert_eq!(job.created_wall_us, 1_765_000_000_000_000);
    clock.advance(Duration::from_secs(5));
    let cancelled = q.cancel(job.id).unwrap();
    assert_eq!((cancelled.state, cancelled.finished_wall_us), (JobState::Cancelled, Some(1_765_000_005_000_000)));
}
