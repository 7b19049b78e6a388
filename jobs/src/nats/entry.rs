//! A job's entry in the JetStream key-value bucket ([`Entry`]) and the pure changes each queue
//! call makes to it. [`super::NatsJobs`] reads an entry, applies one of these, and writes it
//! back with a compare-and-set on the entry's revision, retrying on a lost race; keeping the
//! changes free of I/O keeps that loop short and lets them be tested on their own.

use serde::{Deserialize, Serialize};
use train::trainer::{BcSummary, IterationRecord};

use crate::error::JobError;
use crate::model::{CurvePoint, Job, JobKind, JobProgress, JobState, MAX_LOST_LEASES, ProgressReport, RankingSummary};
use crate::rules;

/// Format tag of every entry, checked on read so a foreign value is refused by name.
pub(crate) const ENTRY_FORMAT: &str = "dexrec-nats-job-v1";

/// The key of job `id`'s entry.
pub(crate) fn key(id: i64) -> String {
    format!("job.{id}")
}

/// The id in a job key (`job.7` → 7); `None` for other keys.
pub(crate) fn id_of_key(key: &str) -> Option<i64> {
    key.strip_prefix("job.")?.parse().ok().filter(|id| *id > 0)
}

/// One job as kept in the bucket: the job as the API shows it, plus what only the queue sees.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct Entry {
    /// [`ENTRY_FORMAT`].
    pub format: String,
    /// The job.
    pub job: Job,
    /// The lease token of the running attempt: the reply subject of its queue message's
    /// delivery (`$JS.ACK.…`), to which the queue sends in-progress and final acks.
    pub lease: Option<String>,
    /// Stream sequence of the job's current queue message; `None` while a message is being
    /// published (a delivery of any message for the job is then adopted).
    pub queue_seq: Option<u64>,
    /// The object holding the newest checkpoint.
    pub checkpoint_object: Option<String>,
    /// The object-name prefix of the completed attempt's result files.
    pub result_prefix: Option<String>,
}

/// Why a value of the job bucket is not an [`Entry`].
#[derive(Debug, thiserror::Error)]
pub(crate) enum ForeignEntry {
    /// Not the JSON of an entry.
    #[error("not a dexrec job entry: {0}")]
    NotAnEntry(#[source] serde_json::Error),
    /// An entry of another format.
    #[error("field `format` is `{found}`; expected `{ENTRY_FORMAT}`")]
    Format {
        /// The format it names.
        found: String,
    },
}

/// A job's queue message: just its id (the entry holds the rest).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct QueueMessage {
    /// Job id.
    pub id: i64,
}

/// What a delivery of a queue message means for its job.
#[derive(Debug, Clone, PartialEq)]
pub(crate) enum Delivery {
    /// The worker takes the job: the entry to write and the claim's lease.
    Claim(Box<Entry>),
    /// The job's lease expired too often: the entry to write (failed); the message is ended.
    Fail(Box<Entry>),
    /// The message is not (or no longer) the job's: acknowledge it and look further.
    Skip(&'static str),
}

/// Where an attempt's uploads go.
pub(crate) fn attempt_prefix(id: i64, attempt: u32) -> String {
    format!("job/{id}/attempt-{attempt}/")
}

/// Where an attempt's checkpoint goes.
pub(crate) fn checkpoint_object(id: i64, attempt: u32) -> String {
    format!("job/{id}/checkpoint-{attempt}.json")
}

impl Entry {
    /// The entry of a job just queued.
    pub fn queued(job: Job) -> Entry {
        Entry {
            format: ENTRY_FORMAT.into(),
            job,
            lease: None,
            queue_seq: None,
            checkpoint_object: None,
            result_prefix: None,
        }
    }

    /// Parses a stored value; the error says what was wrong.
    pub fn parse(bytes: &[u8]) -> Result<Entry, ForeignEntry> {
        let entry: Entry = serde_json::from_slice(bytes).map_err(ForeignEntry::NotAnEntry)?;
        if entry.format != ENTRY_FORMAT {
            return Err(ForeignEntry::Format { found: entry.format });
        }
        Ok(entry)
    }

    /// The stored value.
    pub fn to_bytes(&self) -> bytes::Bytes {
        // An entry holds only strings, numbers and finite floats: it always serializes.
        serde_json::to_vec(self).unwrap_or_default().into()
    }

    /// Refuses a call under `token` unless the job runs under exactly that lease.
    pub fn check_lease(&self, token: &str) -> Result<(), JobError> {
        let job = &self.job;
        rules::check_lease(
            job.id,
            job.state,
            job.attempts,
            job.worker.as_deref().unwrap_or_default(),
            self.lease.as_deref(),
            token,
        )
    }

    /// Delivery number `delivered` (1 for the first) of message `seq`, reply subject `reply`,
    /// reaches `worker`. A redelivery means the previous holder's lease expired.
    #[allow(clippy::too_many_arguments)]
    pub fn deliver(&self, seq: u64, delivered: i64, reply: &str, worker: &str, lease_s: f64, now_us: i64) -> Delivery {
        if self.queue_seq.is_some_and(|s| s != seq) {
            return Delivery::Skip("an older queue message of a job that was queued again");
        }
        if self.job.state.is_final() {
            return Delivery::Skip("the job has already ended");
        }
        let mut next = self.clone();
        next.queue_seq = Some(seq);
        let job = &mut next.job;
        let lost = job.lost_leases + u32::from(delivered > 1);
        if lost > MAX_LOST_LEASES {
            job.state = JobState::Failed;
            job.lost_leases = lost;
            job.error = Some(rules::lost_leases_error(lost, job.worker.as_deref().unwrap_or_default()));
            job.finished_wall_us = Some(now_us);
            job.lease_expires_wall_us = None;
            next.lease = None;
            return Delivery::Fail(Box::new(next));
        }
        let resume_from = job.checkpoint_iterations;
        let keep = resume_from.unwrap_or(0);
        job.curve.points.retain(|p| p.iteration < keep);
        if job.progress.last.as_ref().is_some_and(|r| r.iteration >= keep) {
            job.progress.last = None;
        }
        if resume_from.is_none() {
            job.bc = None;
            job.curve.bc_eval_success_rate = None;
        }
        job.state = JobState::Running;
        job.attempts += 1;
        job.lost_leases = lost;
        job.worker = Some(worker.to_string());
        job.lease_s = Some(lease_s);
        job.lease_expires_wall_us = Some(now_us + (lease_s * 1e6) as i64);
        job.started_wall_us = job.started_wall_us.or(Some(now_us));
        job.progress = match (job.kind, &job.rank) {
            (JobKind::Rank, Some(rank)) => JobProgress::of_rank(rank),
            _ => JobProgress {
                iteration: job.curve.points.len(),
                iterations: job.config.iterations,
                last: job.progress.last.take(),
                ..JobProgress::default()
            },
        };
        job.resumed_from = resume_from;
        next.lease = Some(reply.to_string());
        Delivery::Claim(Box::new(next))
    }

    /// A heartbeat under the lease: extends it and keeps what the report brings.
    pub fn report(&mut self, report: &ProgressReport, now_us: i64) -> Result<i64, JobError> {
        self.check_lease(&report.lease)?;
        let job = &mut self.job;
        let expires = now_us + (job.lease_s.unwrap_or(0.0) * 1e6) as i64;
        job.lease_expires_wall_us = Some(expires);
        let p = &mut job.progress;
        p.phase = report.phase.or(p.phase);
        p.bc_epoch = report.bc_epoch.or(p.bc_epoch);
        p.bc_epochs = report.bc_epochs.or(p.bc_epochs);
        p.episodes_done = report.episodes_done.or(p.episodes_done);
        if let Some(bc) = &report.bc {
            set_bc(job, bc);
        }
        for r in &report.records {
            add_record(job, r);
        }
        Ok(expires)
    }

    /// The attempt's checkpoint `object` (of `iterations` RL iterations) is the newest.
    pub fn set_checkpoint(&mut self, token: &str, object: &str, iterations: usize) -> Result<(), JobError> {
        self.check_lease(token)?;
        self.job.checkpoint_iterations = Some(iterations);
        self.checkpoint_object = Some(object.to_string());
        Ok(())
    }

    /// The attempt's uploads are the results (a ranking job's summarised in `ranking`): the job
    /// is done.
    pub fn complete(&mut self, token: &str, now_us: i64, ranking: Option<RankingSummary>) -> Result<(), JobError> {
        self.check_lease(token)?;
        let job = &mut self.job;
        job.state = JobState::Done;
        job.finished_wall_us = Some(now_us);
        job.completions += 1;
        job.completed_by = Some(format!("{} (attempt {})", job.worker.as_deref().unwrap_or_default(), job.attempts));
        job.files = job.kind.result_files().iter().map(|f| f.to_string()).collect();
        job.ranking = ranking;
        job.error = None;
        job.lease_expires_wall_us = None;
        clear_phase(&mut job.progress);
        self.result_prefix = Some(attempt_prefix(job.id, job.attempts));
        self.lease = None;
        Ok(())
    }

    /// The worker gives up with `error`.
    pub fn fail(&mut self, token: &str, error: &str, now_us: i64) -> Result<(), JobError> {
        self.check_lease(token)?;
        let job = &mut self.job;
        job.state = JobState::Failed;
        job.error = Some(rules::fail_message(error));
        job.finished_wall_us = Some(now_us);
        job.lease_expires_wall_us = None;
        self.lease = None;
        Ok(())
    }

    /// The worker hands the job back: queued again, awaiting a new queue message.
    pub fn release(&mut self, token: &str) -> Result<(), JobError> {
        self.check_lease(token)?;
        let job = &mut self.job;
        job.state = JobState::Queued;
        job.lease_expires_wall_us = None;
        clear_phase(&mut job.progress);
        self.lease = None;
        self.queue_seq = None;
        Ok(())
    }

    /// A user cancels a queued or running job.
    pub fn cancel(&mut self, now_us: i64) -> Result<(), JobError> {
        rules::check_cancellable(self.job.id, self.job.state)?;
        let job = &mut self.job;
        job.state = JobState::Cancelled;
        job.finished_wall_us = Some(now_us);
        job.error = Some(rules::CANCELLED.into());
        job.lease_expires_wall_us = None;
        self.lease = None;
        Ok(())
    }
}

fn clear_phase(p: &mut JobProgress) {
    p.phase = None;
    p.bc_epoch = None;
    p.bc_epochs = None;
    p.episodes_done = None;
}

fn set_bc(job: &mut Job, bc: &BcSummary) {
    job.curve.bc_eval_success_rate = bc.eval.as_ref().map(|e| e.success_rate);
    job.bc = Some(bc.clone());
}

/// A record replaces the stored one of its iteration; the curve stays ordered.
fn add_record(job: &mut Job, r: &IterationRecord) {
    let point = CurvePoint {
        iteration: r.iteration,
        sampled_success_rate: r.sampled_success_rate,
        eval_success_rate: r.eval_success_rate,
    };
    let points = &mut job.curve.points;
    match points.binary_search_by_key(&r.iteration, |p| p.iteration) {
        Ok(i) => points[i] = point,
        Err(i) => points.insert(i, point),
    }
    let newest = job.progress.last.as_ref().is_none_or(|l| l.iteration <= r.iteration);
    if newest {
        job.progress.last = Some(r.clone());
    }
    job.progress.iteration = points.len();
}

#[cfg(test)]
mod tests {
    use super::*;

    fn job(id: i64) -> Job {
        let config = train::TrainConfig { iterations: 4, ..Default::default() };
        Job::queued(id, "j".into(), vec![1], config, 1)
    }

    fn record(iteration: usize, success: f64) -> IterationRecord {
        IterationRecord { iteration, sampled_success_rate: success, ..Default::default() }
    }

    fn claimed(entry: &Entry, seq: u64, delivered: i64, reply: &str, now_us: i64) -> Entry {
        match entry.deliver(seq, delivered, reply, "w1", 30.0, now_us) {
            Delivery::Claim(e) => *e,
            other => panic!("expected a claim, got {other:?}"),
        }
    }

    #[test]
    fn a_redelivery_counts_a_lost_lease_and_resumes_from_the_checkpoint() {
        let mut e = claimed(&Entry::queued(job(7)), 11, 1, "$JS.ACK.a", 1_000_000);
        assert_eq!((e.job.state, e.job.attempts, e.job.lost_leases), (JobState::Running, 1, 0));
        assert_eq!(e.job.lease_expires_wall_us, Some(31_000_000));
        let report = |lease: &str, records: Vec<IterationRecord>| ProgressReport {
            lease: lease.into(),
            records,
            ..Default::default()
        };
        e.report(&report("$JS.ACK.a", vec![record(0, 0.1), record(2, 0.3), record(1, 0.2)]), 2_000_000).unwrap();
        let its: Vec<_> = e.job.curve.points.iter().map(|p| p.iteration).collect();
        assert_eq!(its, [0, 1, 2]);
        assert_eq!(e.job.progress.last.as_ref().map(|r| r.iteration), Some(2));
        e.set_checkpoint("$JS.ACK.a", &checkpoint_object(7, 1), 2).unwrap();

        let again = claimed(&e, 11, 2, "$JS.ACK.b", 40_000_000);
        assert_eq!((again.job.attempts, again.job.lost_leases, again.job.resumed_from), (2, 1, Some(2)));
        assert_eq!(again.job.curve.points.len(), 2, "records past the checkpoint are dropped");
        assert_eq!(again.job.progress.last, None, "the newest record was past the checkpoint");
        let mut now = again.clone();
        let err = now.report(&report("$JS.ACK.a", vec![]), 41_000_000).unwrap_err();
        assert_eq!(err.status(), 409);
        assert!(err.to_string().contains("attempt 2, worker `w1`"), "{err}");
        assert_eq!(
            again.deliver(12, 1, "$JS.ACK.c", "w2", 30.0, 0),
            Delivery::Skip("an older queue message of a job that was queued again")
        );
    }

    #[test]
    fn the_lease_expiring_too_often_fails_the_job() {
        let mut e = Entry::queued(job(3));
        for delivered in 1..=(MAX_LOST_LEASES as i64 + 1) {
            e = claimed(&e, 5, delivered, &format!("r{delivered}"), 0);
        }
        assert_eq!(e.job.lost_leases, MAX_LOST_LEASES);
        match e.deliver(5, MAX_LOST_LEASES as i64 + 2, "last", "w9", 30.0, 99) {
            Delivery::Fail(f) => {
                assert_eq!((f.job.state, f.job.lost_leases, f.lease.clone()), (JobState::Failed, 4, None));
                assert!(f.job.error.as_deref().unwrap_or_default().contains("expired 4 times (last worker `w1`)"));
                assert_eq!(f.deliver(5, 6, "x", "w", 30.0, 100), Delivery::Skip("the job has already ended"));
            }
            other => panic!("expected the job to fail, got {other:?}"),
        }
    }

    #[test]
    fn release_complete_and_cancel_follow_the_lease() {
        let mut e = claimed(&Entry::queued(job(4)), 1, 1, "L1", 0);
        e.release("L1").unwrap();
        assert_eq!((e.job.state, e.queue_seq, e.lease.clone()), (JobState::Queued, None, None));
        assert_eq!(e.release("L1").unwrap_err().status(), 409);
        // Released, any message for the job is adopted; the lease count is untouched.
        let mut e = claimed(&e, 9, 1, "L2", 0);
        assert_eq!((e.job.attempts, e.job.lost_leases, e.queue_seq), (2, 0, Some(9)));
        let mut twin = e.clone();
        e.complete("L2", 5, None).unwrap();
        assert_eq!((e.job.state, e.job.completions), (JobState::Done, 1));
        assert_eq!(e.job.completed_by.as_deref(), Some("w1 (attempt 2)"));
        assert_eq!(e.result_prefix.as_deref(), Some("job/4/attempt-2/"));
        assert_eq!(e.complete("L2", 6, None).unwrap_err().status(), 409, "a job completes once");
        assert_eq!(e.cancel(7).unwrap_err().status(), 409);
        twin.cancel(7).unwrap();
        assert_eq!(twin.job.error.as_deref(), Some(rules::CANCELLED));
        assert!(twin.fail("L2", "boom", 8).unwrap_err().to_string().contains("is cancelled"));
    }

    #[test]
    fn entries_and_keys_round_trip_and_foreign_values_are_named() {
        let e = Entry::queued(job(12));
        assert_eq!(Entry::parse(&e.to_bytes()).unwrap(), e);
        let err = Entry::parse(b"{\"id\": 3}").unwrap_err();
        assert!(matches!(err, ForeignEntry::NotAnEntry(_)), "{err:?}");
        assert!(err.to_string().starts_with("not a dexrec job entry"), "{err}");
        let mut foreign = serde_json::to_value(&e).unwrap();
        foreign["format"] = "v0".into();
        let err = Entry::parse(foreign.to_string().as_bytes()).unwrap_err();
        assert!(matches!(&err, ForeignEntry::Format { found } if found == "v0"), "{err:?}");
        assert!(err.to_string().contains("`v0`"), "{err}");
        assert_eq!((id_of_key(&key(12)), id_of_key("next_id"), id_of_key("job.x")), (Some(12), None, None));
    }
}
