//! [`Pool`]: an [`Executor`] that trains the study's runs on a worker pool, reached through a
//! [`PoolApi`]: a daemon's jobs API (`docs/protocol.md`, "Training jobs", [`jobs::Client`]) or a
//! NATS JetStream cluster's demo store and job queue (`dexrec experiment paper --nats`).
//! Submitting a run uploads its demonstrations that are not in the store yet (one DAPG pickle
//! per batch) and queues a job with the run's full `TrainConfig`; waiting polls the job,
//! forwards each new iteration record to the observer, and on `done` downloads the results into
//! the run's directory. A job's numbers equal an in-process run's: training depends only on the
//! config and the demos' observations and actions, never on the worker or its thread count.

use std::collections::HashMap;
use std::path::Path;
use std::sync::Mutex;
use std::time::{Duration, Instant};

use jobs::{Client, ClientError, Job, JobRequest, JobState, RESULT_FILES};
use sim::GaussianMlpPolicy;
use sim::rollout::Trajectory;
use train::IterationRecord;
use train::trainer::EvalFigures;

use crate::error::{Result, StudyError};
use crate::run::{Executor, RunJob, RunRecord, StudyBar, evals_of, mean_iteration_s};

/// What a [`Pool`] needs of wherever its jobs run.
pub trait PoolApi: Send + Sync {
    /// Stores the demos of a DAPG pickle; their ids, in order.
    fn upload_demos(&self, pickle: &[u8]) -> std::result::Result<Vec<i64>, ClientError>;
    /// Queues a job.
    fn create_job(&self, req: &JobRequest) -> std::result::Result<Job, ClientError>;
    /// A job as it is now.
    fn job(&self, id: i64) -> std::result::Result<Job, ClientError>;
    /// One result file of a finished job.
    fn result_file(&self, id: i64, name: &str) -> std::result::Result<Vec<u8>, ClientError>;
    /// Where the jobs run, for logs (`pool at http://…`).
    fn describe(&self) -> String;
}

impl PoolApi for Client {
    fn upload_demos(&self, pickle: &[u8]) -> std::result::Result<Vec<i64>, ClientError> {
        Ok(Client::upload_demos(self, pickle)?.iter().map(|d| d.id).collect())
    }
    fn create_job(&self, req: &JobRequest) -> std::result::Result<Job, ClientError> {
        Client::create_job(self, req)
    }
    fn job(&self, id: i64) -> std::result::Result<Job, ClientError> {
        Client::job(self, id)
    }
    fn result_file(&self, id: i64, name: &str) -> std::result::Result<Vec<u8>, ClientError> {
        Client::result_file(self, id, name)
    }
    fn describe(&self) -> String {
        format!("pool at {}", self.base())
    }
}

/// A worker pool.
pub struct Pool {
    client: Box<dyn PoolApi>,
    poll: Duration,
    uploaded: Mutex<HashMap<u64, i64>>,
    jobs: Mutex<Vec<Submitted>>,
}

struct Submitted {
    id: i64,
    name: String,
    seed: u64,
    dir: std::path::PathBuf,
    episodes: usize,
    submitted: Instant,
}

/// FNV-1a over a demo's observations and actions (what training reads).
fn digest(t: &Trajectory) -> u64 {
    sim::hash::fnv1a_f64(t.observations.iter().flatten().chain(t.actions.iter().flatten()))
}

impl Pool {
    /// A pool behind `base` (e.g. `http://127.0.0.1:8080`) with the daemon's token; jobs are
    /// polled every `poll`.
    pub fn new(base: &str, token: &str, poll: Duration) -> Self {
        Pool::over(Box::new(Client::new(base, token)), poll)
    }

    /// A pool reached through `api`; jobs are polled every `poll`.
    pub fn over(api: Box<dyn PoolApi>, poll: Duration) -> Self {
        Pool { client: api, poll, uploaded: Mutex::new(HashMap::new()), jobs: Mutex::new(Vec::new()) }
    }

    /// Store ids of the job's demos, uploading those the daemon does not hold yet.
    fn demo_ids(&self, job: &RunJob) -> Result<Vec<i64>> {
        if job.reset_states.len() != job.demos.len() {
            return Err(StudyError::Inconsistent(format!(
                "{}: {} demos but {} reset states",
                job.name,
                job.demos.len(),
                job.reset_states.len()
            )));
        }
        let mut known = self.uploaded.lock().unwrap_or_else(|p| p.into_inner());
        let digests: Vec<u64> = job.demos.iter().map(digest).collect();
        let mut fresh: Vec<recordings::DapgDemo> = Vec::new();
        let mut fresh_digests = Vec::new();
        for (i, (d, t)) in digests.iter().zip(&job.demos).enumerate() {
            if !known.contains_key(d) && !fresh_digests.contains(d) {
                fresh.push(recordings::DapgDemo {
                    observations: t.observations.iter().map(|o| o.to_vec()).collect(),
                    actions: t.actions.iter().map(|a| a.to_vec()).collect(),
                    rewards: t.rewards.clone(),
                    init_state: recordings::StepState::Relocate(job.reset_states[i].clone()),
                });
                fresh_digests.push(*d);
            }
        }
        if !fresh.is_empty() {
            let pickle = recordings::dapg_pickle_bytes(&fresh)
                .map_err(|e| StudyError::Inconsistent(format!("{}: the demonstrations: {e}", job.name)))?;
            let ids = self.client.upload_demos(&pickle).map_err(StudyError::pool("uploading the demonstrations"))?;
            if ids.len() != fresh.len() {
                return Err(StudyError::Inconsistent(format!(
                    "the pool stored {} of {} demos",
                    ids.len(),
                    fresh.len()
                )));
            }
            tracing::info!(run = %job.name, uploaded = ids.len(), "demonstrations uploaded");
            for (d, id) in fresh_digests.into_iter().zip(ids) {
                known.insert(d, id);
            }
        }
        Ok(digests.iter().map(|d| known[d]).collect())
    }

    fn download(&self, id: i64, dir: &Path) -> Result<()> {
        std::fs::create_dir_all(dir).map_err(StudyError::io(dir))?;
        for name in RESULT_FILES {
            let bytes = self.client.result_file(id, name).map_err(StudyError::pool(format!("job {id}: {name}")))?;
            let path = dir.join(name);
            std::fs::write(&path, bytes).map_err(StudyError::io(&path))?;
        }
        Ok(())
    }
}

impl Executor for Pool {
    fn submit(&self, job: RunJob) -> Result<usize> {
        let ids = self.demo_ids(&job)?;
        let config = serde_json::to_value(&job.config)
            .map_err(|source| StudyError::Json { what: format!("{}: its config", job.name), source })?;
        let name = format!("experiment · {} · seed {}", job.name, job.seed);
        let id = self
            .client
            .create_job(&JobRequest { demos: ids, config, name: Some(name), ..Default::default() })
            .map_err(StudyError::pool(format!("queueing {} (seed {})", job.name, job.seed)))?
            .id;
        tracing::info!(run = %job.name, seed = job.seed, job = id, "queued on the pool");
        let mut jobs = self.jobs.lock().unwrap_or_else(|p| p.into_inner());
        jobs.push(Submitted {
            id,
            name: job.name,
            seed: job.seed,
            dir: job.dir,
            episodes: job.config.eval.episodes,
            submitted: Instant::now(),
        });
        Ok(jobs.len() - 1)
    }

    fn wait(&self, ticket: usize, bar: &StudyBar) -> Result<(RunRecord, GaussianMlpPolicy)> {
        let (id, name, seed, dir, episodes, submitted) = {
            let jobs = self.jobs.lock().unwrap_or_else(|p| p.into_inner());
            let s = jobs
                .get(ticket)
                .ok_or_else(|| StudyError::Inconsistent(format!("no submitted run with ticket {ticket}")))?;
            (s.id, s.name.clone(), s.seed, s.dir.clone(), s.episodes, s.submitted)
        };
        let mut seen = 0usize;
        let job = loop {
            let job = self.client.job(id).map_err(StudyError::pool(format!("run {name} (seed {seed})")))?;
            let done = job.progress.iteration;
            if done > seen {
                bar.advance(done - seen);
                if let Some(rate) = job.progress.last.as_ref().and_then(|r| r.eval_success_rate) {
                    let eval_success_pct = 100.0 * rate;
                    tracing::info!(run = %name, seed, job = id, iteration = done, eval_success_pct, "evaluated");
                }
                seen = done;
            }
            match job.state {
                JobState::Done => break job,
                JobState::Failed | JobState::Cancelled => {
                    return Err(StudyError::Inconsistent(format!(
                        "run {name} (seed {seed}): job {id} {} on the pool: {}",
                        job.state.as_str(),
                        job.error.as_deref().unwrap_or("no error given")
                    )));
                }
                JobState::Queued | JobState::Running => std::thread::sleep(self.poll),
            }
        };
        self.download(id, &dir)?;
        let log_path = dir.join("log.jsonl");
        let log: Vec<IterationRecord> = std::fs::read_to_string(&log_path)
            .map_err(StudyError::io(&log_path))?
            .lines()
            .map(serde_json::from_str)
            .collect::<std::result::Result<_, _>>()
            .map_err(|source| StudyError::Json { what: format!("job {id}: log.jsonl"), source })?;
        let bc: Option<EvalFigures> = job.bc.and_then(|b| b.eval);
        let policy = GaussianMlpPolicy::load(&dir.join("policy.json"))
            .map_err(StudyError::sim(format!("job {id}: policy.json")))?;
        let record = RunRecord {
            name,
            seed,
            dir,
            iterations: log.len(),
            evals: evals_of(bc.as_ref(), &log, episodes),
            seconds: submitted.elapsed().as_secs_f64(),
            mean_iteration_s: mean_iteration_s(&log),
        };
        Ok((record, policy))
    }

    fn describe(&self) -> String {
        self.client.describe()
    }
}
