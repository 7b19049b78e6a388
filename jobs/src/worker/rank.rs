//! A ranking job from claim to its end: download the policy of its policy job, roll it out with
//! its mean action on the job's evaluation states (on the worker's threads, a chunk at a time,
//! so a cancel or a stop is seen within a chunk), rank the episodes
//! ([`train::correction_queue`]), upload `ranking.json`, complete. Progress is the episodes
//! done, sent by the same reporter thread (and under the same lease) as a training job's.
//! Ranking is relocate's (its evaluation states are relocate's spaces); a policy of another task
//! fails the job with both tasks' sizes.

use std::sync::Arc;
use std::sync::atomic::{AtomicUsize, Ordering};

use super::claim::{JobEnd, Worker};
use super::report::Shared;
use super::retry::with_retry;
use crate::client::ClientError;
use crate::model::{Claim, JobPhase, POLICY_FILE, ProgressReport, RANKING_FILE, Ranking};

/// Episodes per thread in one chunk: between chunks the worker looks at its stop flag and its
/// lease, so a cancelled job stops within a chunk (a few seconds) rather than after every state.
const EPISODES_PER_THREAD_PER_CHUNK: usize = 4;

impl Worker {
    /// Runs a claimed ranking job up to its completion.
    pub(super) fn rank_job(&self, claim: &Claim, shared: &Arc<Shared>) -> Result<(), JobEnd> {
        let id = claim.job.id;
        let lease = claim.lease.as_str();
        let Some(rank) = claim.job.rank else {
            return Err(JobEnd::Failed("the job is a ranking job without its rank configuration".into()));
        };
        let lost = || shared.lost.load(Ordering::Relaxed);
        let retry = |what: &str, f: &mut dyn FnMut() -> Result<(), ClientError>| -> Result<(), JobEnd> {
            with_retry(what, &self.stop, &lost, self.clock.as_ref(), f).map_err(|e| self.end(shared, e))
        };
        shared.update(ProgressReport { phase: Some(JobPhase::Rank), episodes_done: Some(0), ..Default::default() });

        let mut bytes = Vec::new();
        retry(&format!("downloading the policy of job {}", rank.policy_job), &mut || {
            bytes = self.client.job_file(rank.policy_job, POLICY_FILE)?;
            Ok(())
        })
        .map_err(|e| match e {
            JobEnd::Failed(m) => JobEnd::Failed(format!(
                "the policy of job {} (rank.policy_job) could not be downloaded: {m}",
                rank.policy_job
            )),
            other => other,
        })?;
        let policy = sim::GaussianMlpPolicy::from_json(&String::from_utf8_lossy(&bytes)).map_err(|e| {
            JobEnd::Failed(format!("{POLICY_FILE} of job {} (rank.policy_job) is unusable: {e}", rank.policy_job))
        })?;
        // The evaluation states are relocate's spaces: a policy of another task is refused, naming
        // its sizes and relocate's, rather than rolled out on the wrong env.
        policy.check_task(sim::Task::Relocate).map_err(|e| {
            JobEnd::Failed(format!(
                "{POLICY_FILE} of job {} (rank.policy_job): ranking jobs rank relocate policies: {e}",
                rank.policy_job
            ))
        })?;
        let model = sim::AdroitModel::load().map_err(|e| JobEnd::Failed(e.to_string()))?;
        let threads = self.config.threads.max(1);
        let evaluator = sim::Evaluator::new(model, threads);
        let states = rank.eval.states();
        tracing::info!(job = id, policy_job = rank.policy_job, states = states.len(), worst = rank.worst, "ranking");

        let bar = self.config.progress_bars.then(|| train::progress::bar(states.len() as u64, "episodes"));
        let done = AtomicUsize::new(0);
        let on_done = || {
            let n = done.fetch_add(1, Ordering::Relaxed) + 1;
            if let Some(bar) = &bar {
                bar.inc(1);
            }
            shared.update(ProgressReport { episodes_done: Some(n), ..Default::default() });
        };
        let should_stop = || lost() || self.stop.load(Ordering::Relaxed);
        let chunk = threads * EPISODES_PER_THREAD_PER_CHUNK;
        let results = train::evaluate_stoppable(&evaluator, &policy, &states, chunk, should_stop, on_done);
        if let Some(bar) = &bar {
            bar.finish_and_clear();
        }
        if lost() {
            return Err(JobEnd::Lost(shared.lost_reason()));
        }
        let Some(results) = results.map_err(|e| JobEnd::Failed(e.to_string()))? else {
            return Err(JobEnd::Stopped);
        };
        let ranking = Ranking::of(&train::correction_queue(&results, rank.worst));
        tracing::info!(
            job = id,
            successes = ranking.successes,
            episodes = ranking.episodes,
            ranked = ranking.entries.len(),
            filled_with_successes = ranking.filled_with_successes,
            "ranked"
        );

        shared.update(ProgressReport { phase: Some(JobPhase::Upload), ..Default::default() });
        shared.flush(&self.stop).map_err(|e| self.end(shared, e))?;
        let bytes = serde_json::to_vec_pretty(&ranking).map_err(|e| JobEnd::Failed(format!("{RANKING_FILE}: {e}")))?;
        retry(&format!("uploading {RANKING_FILE}"), &mut || self.client.put_file(id, lease, RANKING_FILE, &bytes))?;
        retry("completing", &mut || self.client.complete(id, lease).map(|_| ()))
    }
}
