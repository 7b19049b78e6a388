//! A training job's config carries its task, and a job refuses demonstrations of another task:
//! a door job given a relocate recording fails before any training, and the error stored in the
//! job's record names both tasks.

use std::sync::atomic::AtomicBool;
use std::sync::{Arc, Mutex};

use jobs::{
    Claim, ClientError, Job, JobOutcome, JobSource, JobState, LeaseReply, ProgressReport, Worker, WorkerConfig,
};
use sim::Task;

const JOB: i64 = 3;

/// A relocate recording (the scripted controller's take) in the repository.
const RELOCATE_MCAP: &[u8] = include_bytes!("../../recordings/fixtures/scripted-relocate.mcap");

/// Hands out one claim, serves the relocate recording as every demo, and keeps the error the
/// worker fails the job with.
struct OneJob {
    claim: Mutex<Option<Claim>>,
    failed: Mutex<Option<String>>,
}

impl JobSource for OneJob {
    fn claim(&self, _worker: &str, _lease_s: f64) -> Result<Option<Claim>, ClientError> {
        Ok(self.claim.lock().unwrap().take())
    }
    fn progress(&self, _id: i64, _report: &ProgressReport) -> Result<LeaseReply, ClientError> {
        Ok(LeaseReply { state: JobState::Running, lease_expires_wall_us: 0 })
    }
    fn put_checkpoint(&self, _id: i64, _lease: &str, _bytes: &[u8]) -> Result<(), ClientError> {
        Ok(())
    }
    fn checkpoint(&self, _id: i64) -> Result<Vec<u8>, ClientError> {
        Err(http(404))
    }
    fn job_file(&self, _id: i64, _name: &str) -> Result<Vec<u8>, ClientError> {
        Err(http(404))
    }
    fn put_file(&self, _id: i64, _lease: &str, _name: &str, _bytes: &[u8]) -> Result<(), ClientError> {
        Ok(())
    }
    fn complete(&self, _id: i64, _lease: &str) -> Result<Job, ClientError> {
        Err(http(500))
    }
    fn fail(&self, _id: i64, _lease: &str, error: &str) -> Result<Job, ClientError> {
        *self.failed.lock().unwrap() = Some(error.to_string());
        let job = Job::queued(JOB, "one".into(), vec![1], train::TrainConfig::for_task(Task::Door), 0);
        Ok(Job { state: JobState::Failed, error: Some(error.to_string()), ..job })
    }
    fn release(&self, _id: i64, _lease: &str) -> Result<Job, ClientError> {
        Err(http(500))
    }
    fn demo_file(&self, _id: i64) -> Result<Vec<u8>, ClientError> {
        Ok(RELOCATE_MCAP.to_vec())
    }
    fn origin(&self) -> String {
        "one".into()
    }
}

fn http(status: u16) -> ClientError {
    ClientError::Http { url: "one".into(), status, message: format!("status {status}") }
}

#[test]
fn a_door_job_with_relocate_demos_fails_naming_both_tasks() {
    let config: train::TrainConfig =
        jobs::parse_config(&serde_json::json!({"task": "door", "iterations": 1, "traj_per_iter": 2})).unwrap();
    assert_eq!((config.task, config.horizon), (Task::Door, 200), "the job's config carries the task");
    let mut job = Job::queued(JOB, "one".into(), vec![1], config, 0);
    job.state = JobState::Running;
    job.attempts = 1;
    job.lease_s = Some(90.0);
    let claim = Claim { job, lease: "l".into(), attempt: 1, lease_expires_wall_us: 0, resume_from: None };
    let source = Arc::new(OneJob { claim: Mutex::new(Some(claim)), failed: Mutex::new(None) });
    let dir = tempfile::tempdir().unwrap();
    let config = WorkerConfig {
        name: "w".into(),
        lease_s: 90.0,
        threads: 1,
        poll_s: 0.01,
        once: true,
        work_dir: dir.path().to_path_buf(),
        nice: None,
        progress_bars: false,
    };
    let worker = Worker::new(config, source.clone(), Arc::new(AtomicBool::new(false)), Arc::new(clock::SystemClock));
    let outcomes: Vec<JobOutcome> = worker.run(|_| {}).unwrap();
    assert_eq!(outcomes.len(), 1, "{outcomes:?}");
    let error = source.failed.lock().unwrap().clone().expect("the job failed");
    assert!(error.contains("door") && error.contains("relocate"), "{error}");
    assert!(error.contains("demo 0 is a relocate demonstration; this run trains door"), "{error}");
}
