//! [`jobs::Worker`] on a [`clock::ManualClock`], against a scripted [`jobs::JobSource`]: the
//! heartbeat goes out at a third of the granted lease and not before, a failed heartbeat is
//! retried after its backoff, a 409 on a heartbeat drops the job, and the claim loop waits its
//! poll interval between claims — each step driven by moving the clock, none by sleeping.
//!
//! The pattern: wait until the thread under test waits on the clock for the deadline the step
//! expects (so it has looked at the time and decided to wait), check that nothing else
//! happened, move the clock there, and wait for the call that should follow.

use std::collections::VecDeque;
use std::sync::atomic::AtomicBool;
use std::sync::mpsc::{Receiver, Sender, channel};
use std::sync::{Arc, Mutex};
use std::time::Duration;

use clock::{ManualClock, Moment};
use jobs::{
    Claim, ClientError, Job, JobOutcome, JobSource, JobState, LeaseReply, ProgressReport, Worker, WorkerConfig,
};

/// A hang guard for every real-time wait here (never reached when the code is right).
const GUARD: Duration = Duration::from_secs(60);

/// A call the worker made.
#[derive(Debug, Clone, PartialEq)]
enum Call {
    Claim,
    Progress(ProgressReport),
    Demo(i64),
    Fail(String),
    Release,
    Other(&'static str),
}

/// Hands out scripted claims and progress answers, reports every call, and holds each demo
/// download until the test answers it.
struct Scripted {
    claims: Mutex<VecDeque<Result<Option<Claim>, ClientError>>>,
    progress: Mutex<VecDeque<Result<(), ClientError>>>,
    calls: Mutex<Sender<Call>>,
    downloads: Mutex<Receiver<Result<Vec<u8>, ClientError>>>,
}

impl Scripted {
    fn call(&self, c: Call) {
        let _ = self.calls.lock().unwrap().send(c);
    }
}

impl JobSource for Scripted {
    fn claim(&self, _worker: &str, _lease_s: f64) -> Result<Option<Claim>, ClientError> {
        self.call(Call::Claim);
        self.claims.lock().unwrap().pop_front().unwrap_or(Ok(None))
    }
    fn progress(&self, _id: i64, report: &ProgressReport) -> Result<LeaseReply, ClientError> {
        self.call(Call::Progress(report.clone()));
        let answer = self.progress.lock().unwrap().pop_front().unwrap_or(Ok(()));
        answer.map(|()| LeaseReply { state: JobState::Running, lease_expires_wall_us: 0 })
    }
    fn put_checkpoint(&self, _id: i64, _lease: &str, _bytes: &[u8]) -> Result<(), ClientError> {
        self.call(Call::Other("put_checkpoint"));
        Ok(())
    }
    fn checkpoint(&self, _id: i64) -> Result<Vec<u8>, ClientError> {
        self.call(Call::Other("checkpoint"));
        Err(http(404))
    }
    fn job_file(&self, _id: i64, _name: &str) -> Result<Vec<u8>, ClientError> {
        self.call(Call::Other("job_file"));
        Err(http(404))
    }
    fn put_file(&self, _id: i64, _lease: &str, _name: &str, _bytes: &[u8]) -> Result<(), ClientError> {
        self.call(Call::Other("put_file"));
        Ok(())
    }
    fn complete(&self, _id: i64, _lease: &str) -> Result<Job, ClientError> {
        self.call(Call::Other("complete"));
        Err(http(500))
    }
    fn fail(&self, _id: i64, _lease: &str, error: &str) -> Result<Job, ClientError> {
        self.call(Call::Fail(error.to_string()));
        let job = Job::queued(JOB, "failed".into(), vec![1], train::TrainConfig::default(), 0);
        Ok(Job { state: JobState::Failed, error: Some(error.to_string()), ..job })
    }
    fn release(&self, _id: i64, _lease: &str) -> Result<Job, ClientError> {
        self.call(Call::Release);
        Err(http(500))
    }
    fn demo_file(&self, id: i64) -> Result<Vec<u8>, ClientError> {
        self.call(Call::Demo(id));
        self.downloads.lock().unwrap().recv().unwrap_or_else(|_| Err(http(404)))
    }
    fn origin(&self) -> String {
        "scripted".into()
    }
}

fn http(status: u16) -> ClientError {
    ClientError::Http { url: "scripted".into(), status, message: format!("status {status}") }
}

fn transport() -> ClientError {
    ClientError::Transport { url: "scripted".into(), message: "connection refused".into() }
}

const JOB: i64 = 7;
const LEASE: &str = "lease-of-attempt-1";

/// A claim of job 7 (one demo) whose granted lease is `granted_s`.
fn claim_of_job(granted_s: f64) -> Claim {
    let mut job = Job::queued(JOB, "scripted".into(), vec![1], train::TrainConfig::default(), 0);
    job.state = JobState::Running;
    job.attempts = 1;
    job.lease_s = Some(granted_s);
    Claim { job, lease: LEASE.into(), attempt: 1, lease_expires_wall_us: 0, resume_from: None }
}

struct Harness {
    source: Arc<Scripted>,
    clock: Arc<ManualClock>,
    calls: Receiver<Call>,
    downloads: Sender<Result<Vec<u8>, ClientError>>,
    stop: Arc<AtomicBool>,
    run: std::thread::JoinHandle<Result<Vec<JobOutcome>, jobs::WorkerError>>,
    _dir: tempfile::TempDir,
}

/// Starts a worker (asking a 90 s lease, polling every 2 s) on a manual clock, in a thread.
fn start(
    claims: Vec<Result<Option<Claim>, ClientError>>,
    progress: Vec<Result<(), ClientError>>,
    once: bool,
) -> Harness {
    let (calls_tx, calls) = channel();
    let (downloads, downloads_rx) = channel();
    let source = Arc::new(Scripted {
        claims: Mutex::new(claims.into()),
        progress: Mutex::new(progress.into()),
        calls: Mutex::new(calls_tx),
        downloads: Mutex::new(downloads_rx),
    });
    let dir = tempfile::tempdir().unwrap();
    let config = WorkerConfig {
        name: "w".into(),
        lease_s: 90.0,
        threads: 1,
        poll_s: 2.0,
        once,
        work_dir: dir.path().to_path_buf(),
        nice: None,
        progress_bars: false,
    };
    let clock = Arc::new(ManualClock::new());
    let stop = Arc::new(AtomicBool::new(false));
    let worker = Worker::new(config, source.clone(), stop.clone(), clock.clone());
    let run = std::thread::spawn(move || worker.run(|_| {}));
    Harness { source, clock, calls, downloads, stop, run, _dir: dir }
}

impl Harness {
    /// The next call the worker makes (failing after the hang guard).
    fn next_call(&self) -> Call {
        self.calls.recv_timeout(GUARD).expect("the worker made no further call")
    }

    /// The next progress report, skipping the claim and the demo request.
    fn next_report(&self) -> ProgressReport {
        loop {
            match self.next_call() {
                Call::Progress(r) => return r,
                Call::Claim | Call::Demo(_) => {}
                other => panic!("expected a progress report, got {other:?}"),
            }
        }
    }

    /// Waits until the reporter thread has ended: it holds the last handle on the source but the
    /// test's and the worker's.
    fn reporter_gone(&self) {
        let start = std::time::Instant::now();
        while Arc::strong_count(&self.source) > 2 {
            assert!(start.elapsed() < GUARD, "the reporter thread did not end");
            std::thread::sleep(Duration::from_millis(1));
        }
    }

    /// Waits until a thread waits on the clock for `until`, and checks the worker made no call
    /// (but the claim and the demo request) before deciding to wait.
    fn waits_until(&self, until: Moment) {
        let w = self.clock.wait_for_waiter(|w| w.until == until, GUARD);
        assert!(w.is_some(), "nothing waits for {until:?}; waiting: {:?}", self.clock.waiting());
        while let Ok(call) = self.calls.try_recv() {
            assert!(matches!(call, Call::Claim | Call::Demo(_)), "{call:?} before {until:?}");
        }
    }
}

fn s(secs: f64) -> Moment {
    Moment::from_us((secs * 1e6) as i64)
}

#[test]
fn heartbeats_go_out_at_a_third_of_the_granted_lease_and_a_failed_one_is_retried_after_its_backoff() {
    // The claim grants 30 s (asked 90): heartbeats every 10 s. The third heartbeat fails once.
    let h = start(vec![Ok(Some(claim_of_job(30.0)))], vec![Ok(()), Ok(()), Ok(()), Err(transport())], true);
    // The first report goes out at once: the job is downloading its demos.
    let first = h.next_report();
    assert_eq!((first.lease.as_str(), first.phase), (LEASE, Some(jobs::JobPhase::Demos)));

    // Nothing more until 10 s: a microsecond before, the reporter still waits.
    h.waits_until(s(10.0));
    h.clock.advance_to(s(10.0) - Duration::from_micros(1));
    assert_eq!(h.clock.waiting().iter().filter(|w| w.until == s(10.0)).count(), 1, "still waiting");
    h.clock.advance_to(s(10.0));
    let beat = h.next_report();
    assert_eq!(beat.lease, LEASE);
    assert!(!beat.has_news(), "a bare heartbeat: {beat:?}");

    h.waits_until(s(20.0));
    h.clock.advance_to(s(20.0));
    assert!(!h.next_report().has_news());

    // This one fails (the daemon unreachable): tried again after the first backoff, 250 ms.
    h.waits_until(s(30.0));
    h.clock.advance_to(s(30.0));
    assert!(!h.next_report().has_news());
    h.waits_until(s(30.25));
    h.clock.advance_to(s(30.25));
    assert_eq!(h.next_report().lease, LEASE);
    // ...and the cadence resumes from the retry that went through.
    h.waits_until(s(40.25));

    // The download is refused: the job fails, and the worker says so.
    h.downloads.send(Err(http(404))).unwrap();
    let fail = loop {
        match h.next_call() {
            Call::Fail(e) => break e,
            Call::Demo(_) => {}
            other => panic!("expected the failure report, got {other:?}"),
        }
    };
    assert!(fail.starts_with("demo 1 (demos[0]) could not be downloaded"), "{fail}");
    let outcomes = h.run.join().unwrap().unwrap();
    assert_eq!(outcomes, [JobOutcome::Failed { job: JOB, error: fail }]);
}

#[test]
fn a_409_on_a_heartbeat_drops_the_job_without_retrying_or_reporting_it() {
    let lost = ClientError::LeaseLost { job: JOB, message: "job 7 was claimed again (attempt 2, worker `x`)".into() };
    let h = start(vec![Ok(Some(claim_of_job(3.0)))], vec![Ok(()), Err(lost)], true);
    h.next_report();
    h.waits_until(s(1.0));
    h.clock.advance_to(s(1.0));
    assert!(!h.next_report().has_news(), "the heartbeat the queue refuses");
    // The reporter takes the 409 and ends; then the download fails in a way worth retrying:
    // with the lease gone, it is not retried (no backoff on the clock) and nothing is reported.
    h.reporter_gone();
    h.downloads.send(Err(transport())).unwrap();
    let outcomes = h.run.join().unwrap().unwrap();
    assert_eq!(
        outcomes,
        [JobOutcome::Lost { job: JOB, reason: "job 7 was claimed again (attempt 2, worker `x`)".into() }]
    );
    let rest: Vec<Call> = h.calls.try_iter().collect();
    assert!(rest.iter().all(|c| matches!(c, Call::Demo(_))), "no fail, release or report after the 409: {rest:?}");
}

#[test]
fn the_claim_loop_backs_off_on_errors_and_polls_on_its_clock_until_stopped() {
    let h = start(vec![Err(transport()), Ok(None), Ok(None)], vec![], false);
    assert_eq!(h.next_call(), Call::Claim);
    // Unreachable: the claim is tried again after 250 ms.
    h.waits_until(s(0.25));
    h.clock.advance_to(s(0.25));
    assert_eq!(h.next_call(), Call::Claim);
    // Nothing queued: the next claim comes after the poll interval, 2 s.
    h.waits_until(s(2.25));
    h.clock.advance_to(s(2.25));
    assert_eq!(h.next_call(), Call::Claim);
    h.waits_until(s(4.25));
    // Stopped mid-wait: the worker ends without waiting for the clock.
    h.stop.store(true, std::sync::atomic::Ordering::Relaxed);
    let outcomes = h.run.join().unwrap().unwrap();
    assert!(outcomes.is_empty());
    assert_eq!(h.calls.try_iter().count(), 0, "no claim after the stop");
}
