//! [`NatsJobs`]: the job queue of many machines, on NATS JetStream.
//!
//! - A queued job is a message (`{"id": N}`) on the work-queue stream `<prefix>_jobs`
//!   (subject `<prefix>.jobs.queue`); every worker pulls from one durable consumer,
//!   `workers`, with explicit acks.
//! - The lease is the consumer's ack wait: a claim is a delivery, the lease token is the
//!   delivery's reply subject, a heartbeat sends an in-progress ack (`+WPI`) to it, and a
//!   worker that dies is redelivered after the ack wait. A redelivery counts a lost lease; the
//!   claim that finds more than [`MAX_LOST_LEASES`] fails the job, and `max_deliver`
//!   ([`MAX_LOST_LEASES`] + 2) stops JetStream redelivering a message that kills every worker
//!   before it gets that far.
//! - Job state and progress live in the key-value bucket `<prefix>_jobs` (key `job.<id>`, an
//!   [`entry::Entry`]); ids come from the counter key `next_id`, so they are unique across
//!   every daemon on the cluster. Every change is a compare-and-set on the entry's revision: a
//!   job completes exactly once even when two workers race, and a cancel never loses to a
//!   heartbeat.
//! - Checkpoints and results go to the object bucket `<prefix>_results`
//!   (`job/<id>/checkpoint-<attempt>.json`, `job/<id>/attempt-<n>/<file>`); completion records
//!   which attempt's files are the results, so nothing moves.
//! - Websocket `job` messages come from a watch of the bucket, so a page sees jobs changed by
//!   any daemon or worker.
//!
//! - A node lost from a cluster leaves the streams it led without a leader for a few seconds:
//!   queueing, creating and changing a job retry through that ([`natsbus::with_retry`]), a
//!   publish carrying one `Nats-Msg-Id` over its tries so a retry never queues a job twice.
//!
//! A message that is not a job's (malformed, for a job that does not exist, or superseded by a
//! later message for the same job) is acknowledged with a logged reason and the claim looks
//! further; it never reaches a worker.

pub(crate) mod entry;

use std::collections::HashMap;
use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::Duration;

use async_nats::jetstream::consumer::{AckPolicy, PullConsumer, pull};
use async_nats::jetstream::{AckKind, kv};
use clock::Clock;
use futures::StreamExt;
use natsbus::{Bus, BusError};
use tokio::sync::broadcast;

use self::entry::{Delivery, Entry, QueueMessage};
use crate::error::JobError;
use crate::model::{
    Claim, ClaimRequest, FailRequest, Job, JobRequest, JobState, LeaseReply, MAX_LOST_LEASES, ProgressReport,
};
use crate::queue::{DemoCatalog, JobQueue};
use crate::rules;

/// The counter key of job ids.
const NEXT_ID: &str = "next_id";

/// Compare-and-set attempts before a change gives up (each lost race means another writer
/// changed the same job in between; more than a few means something is hammering it).
const CAS_ATTEMPTS: usize = 32;

/// Queue messages one claim looks at before it answers "nothing to claim".
const SKIPS_PER_CLAIM: usize = 64;

/// How long a claim waits for a message when none is pending.
const CLAIM_WAIT: Duration = Duration::from_millis(500);

/// A queued job whose message was never published (its creator died in between) is queued
/// again by the next daemon that opens the queue this long after it was created.
const ORPHAN_AFTER_US: i64 = 60_000_000;

/// The jobs service of a NATS JetStream cluster.
pub struct NatsJobs {
    bus: Arc<Bus>,
    kv: kv::Store,
    results: natsbus::ObjectBucket,
    consumer: PullConsumer,
    queue_subject: String,
    lease_s: f64,
    demos: Arc<dyn DemoCatalog>,
    changed: broadcast::Sender<Arc<str>>,
    clock: Arc<dyn Clock>,
}

impl std::fmt::Debug for NatsJobs {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("NatsJobs")
            .field("bus", &self.bus)
            .field("queue", &self.queue_subject)
            .field("lease_s", &self.lease_s)
            .finish_non_exhaustive()
    }
}

fn bus_op(what: impl Into<String>, e: impl Into<natsbus::Cause>) -> JobError {
    JobError::Bus(BusError::op(what, e))
}

impl NatsJobs {
    /// Opens (creating when missing) the queue's stream, consumer and buckets on `bus`.
    ///
    /// `lease_s` is the consumer's ack wait when this call creates it; a consumer that exists
    /// keeps its own, and every claim reports the lease actually granted. `demos` answers
    /// whether a job's demos can be trained from. `clock`'s wall time stamps the jobs (the
    /// lease itself is kept by the server's clock: the ack wait).
    pub fn open(
        bus: Arc<Bus>,
        lease_s: f64,
        demos: Arc<dyn DemoCatalog>,
        clock: Arc<dyn Clock>,
    ) -> Result<Self, JobError> {
        let (lo, hi) = crate::LEASE_RANGE_S;
        if !(lease_s.is_finite() && (lo..=hi).contains(&lease_s)) {
            return Err(JobError::BadRequest(format!("lease: {lease_s} s is not within [{lo}, {hi}] seconds")));
        }
        let stream_name = bus.name("jobs");
        let queue_subject = bus.subject("jobs.queue");
        let (kv, results, consumer) = bus.block_on(async {
            let stream = bus.work_queue(&stream_name, vec![queue_subject.clone()]).await?;
            let config = pull::Config {
                durable_name: Some("workers".into()),
                description: Some("dexrec training workers".into()),
                ack_policy: AckPolicy::Explicit,
                ack_wait: Duration::from_secs_f64(lease_s),
                max_deliver: i64::from(MAX_LOST_LEASES) + 2,
                ..Default::default()
            };
            let consumer: PullConsumer = stream
                .get_or_create_consumer("workers", config)
                .await
                .map_err(|e| BusError::setup(format!("consumer workers of {stream_name}"), e))?;
            let kv = bus.key_value(&bus.name("jobs"), 1).await?;
            let results = bus.object_store(&bus.name("results")).await?;
            Ok::<_, BusError>((kv, results, consumer))
        })?;
        let granted_s = consumer.cached_info().config.ack_wait.as_secs_f64();
        if (granted_s - lease_s).abs() > 1e-3 {
            tracing::info!(
                asked_s = lease_s,
                granted_s,
                "the job queue's consumer exists with another lease; using it"
            );
        }
        let (changed, _) = broadcast::channel(64);
        let jobs = NatsJobs { bus, kv, results, consumer, queue_subject, lease_s: granted_s, demos, changed, clock };
        jobs.watch();
        jobs.requeue_orphans();
        Ok(jobs)
    }

    /// The lease every claim gets, seconds (the consumer's ack wait).
    pub fn lease_s(&self) -> f64 {
        self.lease_s
    }

    /// Feeds [`JobQueue::subscribe`] from the bucket's subjects (one per job, see
    /// [`natsbus::kv_changes`]); subscribes again if the subscription ends.
    fn watch(&self) {
        let client = self.bus.client().clone();
        let bucket = self.kv.name.clone();
        let changed = self.changed.clone();
        self.bus.spawn(async move {
            loop {
                match natsbus::kv_changes(&client, &bucket, "job.*").await {
                    Ok(feed) => {
                        let mut feed = std::pin::pin!(feed);
                        while let Some((key, value, is_put)) = feed.next().await {
                            if !is_put || changed.receiver_count() == 0 {
                                continue;
                            }
                            match Entry::parse(&value) {
                                Ok(entry) => {
                                    let _ = changed.send(crate::queue::job_message(&entry.job));
                                }
                                Err(reason) => tracing::warn!(%key, %reason, "ignoring a foreign job entry"),
                            }
                        }
                    }
                    Err(e) => tracing::warn!(error = %e, "cannot follow the job bucket; retrying"),
                }
                tokio::time::sleep(Duration::from_secs(1)).await;
            }
        });
    }

    /// Publishes the queue message of every queued job that has none (see [`ORPHAN_AFTER_US`]).
    fn requeue_orphans(&self) {
        let now_us = self.clock.wall_us();
        let orphans = self.bus.block_on(async {
            let mut found = Vec::new();
            for id in self.ids().await? {
                if let Ok((entry, _)) = self.load(id).await
                    && entry.job.state == JobState::Queued
                    && entry.queue_seq.is_none()
                    && now_us - entry.job.created_wall_us > ORPHAN_AFTER_US
                {
                    found.push(id);
                }
            }
            Ok::<_, JobError>(found)
        });
        for id in orphans.unwrap_or_default() {
            tracing::warn!(
                job = id,
                "queued job without a queue message (its daemon died while queueing it); queueing it"
            );
            if let Err(e) = self.bus.block_on(self.enqueue(id)) {
                tracing::warn!(job = id, error = %e, "cannot queue the job");
            }
        }
    }

    async fn ids(&self) -> Result<Vec<i64>, JobError> {
        let keys =
            natsbus::with_retry("list job keys", || natsbus::kv_keys(self.bus.jetstream(), &self.kv.name, "job.*"))
                .await?;
        let mut ids: Vec<i64> = keys.iter().filter_map(|k| entry::id_of_key(k)).collect();
        ids.sort_unstable_by(|a, b| b.cmp(a));
        Ok(ids)
    }

    /// The entry of job `id` and its revision.
    async fn load(&self, id: i64) -> Result<(Entry, u64), JobError> {
        let key = entry::key(id);
        let what = format!("read {key}");
        let read = || async { self.kv.entry(key.as_str()).await.map_err(|e| BusError::op(&what, e)) };
        let found = natsbus::with_retry(&what, read).await?;
        let Some(e) = found.filter(|e| e.operation == kv::Operation::Put) else {
            return Err(JobError::no_job(id));
        };
        let entry =
            Entry::parse(&e.value).map_err(|reason| JobError::Internal(format!("job bucket key {key}: {reason}")))?;
        Ok((entry, e.revision))
    }

    /// Reads, changes and writes back job `id` under a compare-and-set, retrying lost races.
    ///
    /// A write that fails while the cluster recovers (the bucket's stream leader lost with a
    /// node) is tried again for up to [`natsbus::RECOVERY_WAIT`]; when the entry read back is
    /// the one that write carried, the write had landed and its reply was what got lost.
    async fn change<T>(
        &self,
        id: i64,
        mut f: impl FnMut(&mut Entry) -> Result<T, JobError>,
    ) -> Result<(Entry, T), JobError> {
        let key = entry::key(id);
        let start = std::time::Instant::now();
        let mut races = 0;
        let mut unsure: Option<(Entry, T)> = None;
        while races < CAS_ATTEMPTS {
            let (mut entry, revision) = self.load(id).await?;
            if let Some((written, out)) = unsure.take()
                && written == entry
            {
                return Ok((written, out));
            }
            let out = f(&mut entry)?;
            match self.kv.update(key.as_str(), entry.to_bytes(), revision).await {
                Ok(_) => return Ok((entry, out)),
                Err(e) if e.kind() == kv::UpdateErrorKind::WrongLastRevision => races += 1,
                Err(e) => {
                    let error = BusError::op(format!("write {key}"), e);
                    if !error.is_transient() || start.elapsed() > natsbus::RECOVERY_WAIT {
                        return Err(JobError::Bus(error));
                    }
                    tracing::debug!(%error, "retrying while the cluster recovers");
                    tokio::time::sleep(Duration::from_millis(250)).await;
                    unsure = Some((entry, out));
                }
            }
        }
        Err(JobError::Internal(format!("job {id} changed {CAS_ATTEMPTS} times while being updated; try again")))
    }

    /// A new id from the counter.
    async fn next_id(&self) -> Result<i64, JobError> {
        Ok(natsbus::counter_next(&self.kv, NEXT_ID).await?)
    }

    /// Publishes job `id`'s queue message and records it (unless a delivery already adopted
    /// another message).
    ///
    /// A stream whose leader was on a lost node answers no one until its replicas elect
    /// another, so the publish is retried while the cluster recovers
    /// ([`natsbus::with_retry`]). Every try carries this call's `Nats-Msg-Id`: a try whose ack
    /// timed out after the stream stored it is dropped by the stream's duplicate window
    /// instead of queueing the job twice.
    async fn enqueue(&self, id: i64) -> Result<(), JobError> {
        let body: bytes::Bytes = serde_json::to_vec(&QueueMessage { id }).unwrap_or_default().into();
        let what = format!("queue job {id} on {}", self.queue_subject);
        // Unique per call even on a clock that stands still (a test's).
        static PUBLISHES: AtomicU64 = AtomicU64::new(0);
        let n = PUBLISHES.fetch_add(1, Ordering::Relaxed);
        let msg_id = format!("job-{id}-{}-{}-{n}", std::process::id(), self.clock.wall_us());
        let publish = || async {
            let message =
                async_nats::jetstream::message::PublishMessage::build().payload(body.clone()).message_id(&msg_id);
            let ack = self
                .bus
                .jetstream()
                .send_publish(self.queue_subject.clone(), message)
                .await
                .map_err(|e| BusError::op(&what, e))?;
            ack.await.map_err(|e| BusError::op(&what, e))
        };
        let seq = natsbus::with_retry(&what, publish).await?.sequence;
        self.change(id, |e| {
            if e.queue_seq.is_none() && e.job.state == JobState::Queued {
                e.queue_seq = Some(seq);
            }
            Ok(())
        })
        .await?;
        Ok(())
    }

    /// Ends a delivery, logging (not failing) when the ack does not reach the server: an
    /// unacknowledged message is redelivered and then skipped.
    async fn ack(&self, reply: &str, kind: AckKind) {
        if let Err(e) = natsbus::ack_delivery(self.bus.client(), reply, kind).await {
            tracing::warn!(error = %e, "queue message not acknowledged; it will be redelivered and skipped");
        }
    }

    /// Claims from one delivery, or says why not.
    async fn take(
        &self,
        msg: async_nats::jetstream::Message,
        worker: &str,
        now_us: i64,
    ) -> Result<Option<Claim>, JobError> {
        let Some(reply) = msg.reply.as_ref().map(|r| r.to_string()) else {
            tracing::warn!("queue message without a reply subject; ignored");
            return Ok(None);
        };
        let Ok(info) = msg.info() else {
            tracing::warn!(%reply, "queue message with an unreadable reply subject; ended");
            self.ack(&reply, AckKind::Term).await;
            return Ok(None);
        };
        let (seq, delivered) = (info.stream_sequence, info.delivered);
        let id = match serde_json::from_slice::<QueueMessage>(&msg.payload) {
            Ok(m) => m.id,
            Err(e) => {
                let text = String::from_utf8_lossy(&msg.payload[..msg.payload.len().min(200)]).into_owned();
                tracing::warn!(seq, payload = %text, reason = %e, "refusing a malformed job message (expected {{\"id\": N}}); ended");
                self.ack(&reply, AckKind::Term).await;
                return Ok(None);
            }
        };
        let lease_s = self.lease_s;
        let result = self
            .change(id, |e| match e.deliver(seq, delivered, &reply, worker, lease_s, now_us) {
                Delivery::Claim(next) | Delivery::Fail(next) => {
                    let failed = next.job.state == JobState::Failed;
                    *e = *next;
                    Ok(Some(failed))
                }
                Delivery::Skip(why) => Err(JobError::Conflict(why.into())),
            })
            .await;
        match result {
            Ok((entry, Some(false))) => {
                let job = entry.job;
                Ok(Some(Claim {
                    lease: reply,
                    attempt: job.attempts,
                    lease_expires_wall_us: job.lease_expires_wall_us.unwrap_or(now_us),
                    resume_from: job.resumed_from,
                    job,
                }))
            }
            Ok(_) => {
                tracing::warn!(job = id, "job failed: its lease expired more than {MAX_LOST_LEASES} times");
                self.ack(&reply, AckKind::Term).await;
                Ok(None)
            }
            Err(JobError::Conflict(why)) => {
                tracing::debug!(job = id, seq, reason = %why, "queue message skipped");
                self.ack(&reply, AckKind::Ack).await;
                Ok(None)
            }
            Err(JobError::NotFound(_)) => {
                tracing::warn!(job = id, seq, "refusing a job message for a job that does not exist; ended");
                self.ack(&reply, AckKind::Term).await;
                Ok(None)
            }
            Err(JobError::Internal(reason)) => {
                tracing::warn!(job = id, seq, %reason, "refusing a job message whose entry is unreadable; ended");
                self.ack(&reply, AckKind::Term).await;
                Ok(None)
            }
            Err(e) => Err(e),
        }
    }

    async fn object(&self, name: &str) -> Result<Option<Vec<u8>>, JobError> {
        Ok(natsbus::with_retry("read a result", || self.results.get(name)).await?)
    }

    /// Deletes objects under `prefix` except those under `keep` (best effort).
    async fn delete_objects(&self, prefix: &str, keep: &str) {
        let Ok(names) = self.results.names().await else { return };
        let doomed: Vec<String> = names.into_iter().filter(|n| n.starts_with(prefix) && !n.starts_with(keep)).collect();
        for name in doomed {
            if let Err(e) = self.results.delete(&name).await {
                tracing::debug!(object = %name, error = %e, "stale upload not deleted");
            }
        }
    }
}

impl JobQueue for NatsJobs {
    fn subscribe(&self) -> broadcast::Receiver<Arc<str>> {
        self.changed.subscribe()
    }

    fn create(&self, req: JobRequest) -> Result<Job, JobError> {
        let now_us = self.clock.wall_us();
        let checked = rules::check_request(req, self.demos.as_ref(), &|id| self.get(id))?;
        self.bus.block_on(async {
            let id = self.next_id().await?;
            let job = checked.into_job(id, now_us);
            let key = entry::key(id);
            let value = Entry::queued(job).to_bytes();
            let what = format!("create {key}");
            // Nobody changes the entry before it is queued, so ours is byte for byte what we wrote.
            let stored = natsbus::kv_create(&self.kv, &key, value.clone(), &what, |held| held == value).await?;
            if stored != natsbus::Created::Stored {
                return Err(BusError::op(
                    what,
                    "the id is taken by another job (is another deployment using this prefix?)",
                )
                .into());
            }
            if let Err(e) = self.enqueue(id).await {
                let error = format!("could not be queued: {e}");
                let _ = self
                    .change(id, |en| {
                        en.job.state = JobState::Failed;
                        en.job.error = Some(error.clone());
                        Ok(())
                    })
                    .await;
                return Err(e);
            }
            Ok(self.load(id).await?.0.job)
        })
    }

    fn list(&self) -> Result<Vec<Job>, JobError> {
        self.bus.block_on(async {
            let mut jobs = Vec::new();
            for id in self.ids().await? {
                match self.load(id).await {
                    Ok((e, _)) => jobs.push(e.job),
                    Err(JobError::NotFound(_)) => {}
                    Err(JobError::Internal(reason)) => tracing::warn!(job = id, %reason, "job not listed"),
                    Err(e) => return Err(e),
                }
            }
            Ok(jobs)
        })
    }

    fn get(&self, id: i64) -> Result<Job, JobError> {
        self.bus.block_on(async { Ok(self.load(id).await?.0.job) })
    }

    fn claim(&self, req: &ClaimRequest) -> Result<Option<Claim>, JobError> {
        let now_us = self.clock.wall_us();
        let worker = rules::check_claim(req)?;
        self.bus.block_on(async {
            for _ in 0..SKIPS_PER_CLAIM {
                let what = "pull a job message";
                let mut batch = self
                    .consumer
                    .fetch()
                    .max_messages(1)
                    .expires(CLAIM_WAIT)
                    .messages()
                    .await
                    .map_err(|e| bus_op(what, e))?;
                let Some(msg) = batch.next().await else { return Ok(None) };
                let msg = msg.map_err(|e| bus_op(what, e))?;
                if let Some(claim) = self.take(msg, worker, now_us).await? {
                    return Ok(Some(claim));
                }
            }
            Ok(None)
        })
    }

    fn progress(&self, id: i64, report: ProgressReport) -> Result<LeaseReply, JobError> {
        let now_us = self.clock.wall_us();
        self.bus.block_on(async {
            self.load(id).await?.0.check_lease(&report.lease)?;
            natsbus::ack_delivery(self.bus.client(), &report.lease, AckKind::Progress).await?;
            let (_, expires) = self.change(id, |e| e.report(&report, now_us)).await?;
            Ok(LeaseReply { state: JobState::Running, lease_expires_wall_us: expires })
        })
    }

    fn put_checkpoint(&self, id: i64, lease: &str, bytes: &[u8]) -> Result<Job, JobError> {
        self.bus.block_on(async {
            let (entry, _) = self.load(id).await?;
            let iterations = rules::check_checkpoint(&entry.job, bytes)?;
            entry.check_lease(lease)?;
            let object = entry::checkpoint_object(id, entry.job.attempts);
            natsbus::with_retry("store a checkpoint", || self.results.put(&object, bytes)).await?;
            let previous = entry.checkpoint_object.clone();
            let (entry, ()) = self.change(id, |e| e.set_checkpoint(lease, &object, iterations)).await?;
            if let Some(old) = previous.filter(|o| *o != object) {
                let _ = self.results.delete(&old).await;
            }
            Ok(entry.job)
        })
    }

    fn checkpoint(&self, id: i64) -> Result<Vec<u8>, JobError> {
        self.bus.block_on(async {
            let (entry, _) = self.load(id).await?;
            let (Some(_), Some(object)) = (entry.job.checkpoint_iterations, entry.checkpoint_object) else {
                return Err(JobError::NotFound(format!("job {id} has no checkpoint yet")));
            };
            self.object(&object)
                .await?
                .ok_or_else(|| JobError::Internal(format!("job {id}: its checkpoint object {object} is missing")))
        })
    }

    fn put_file(&self, id: i64, lease: &str, name: &str, bytes: &[u8]) -> Result<(), JobError> {
        self.bus.block_on(async {
            let (entry, _) = self.load(id).await?;
            rules::check_result_name(entry.job.kind, name)?;
            entry.check_lease(lease)?;
            let object = format!("{}{name}", entry::attempt_prefix(id, entry.job.attempts));
            Ok(natsbus::with_retry("store a result", || self.results.put(&object, bytes)).await?)
        })
    }

    fn complete(&self, id: i64, lease: &str) -> Result<Job, JobError> {
        let now_us = self.clock.wall_us();
        self.bus.block_on(async {
            let (entry, _) = self.load(id).await?;
            entry.check_lease(lease)?;
            let prefix = entry::attempt_prefix(id, entry.job.attempts);
            let mut files = HashMap::new();
            for name in entry.job.kind.result_files() {
                if let Some(bytes) = self.object(&format!("{prefix}{name}")).await? {
                    files.insert(*name, bytes);
                }
            }
            let ranking = rules::check_results(&entry.job, |name| Ok(files.get(name).cloned()))?;
            // The lease names one delivery, hence one attempt: if it still holds, the files read
            // above are that attempt's, and the compare-and-set lets one completion through.
            let (entry, ()) = self.change(id, |e| e.complete(lease, now_us, ranking)).await?;
            self.ack(lease, AckKind::Ack).await;
            self.delete_objects(&format!("job/{id}/attempt-"), &prefix).await;
            Ok(entry.job)
        })
    }

    fn fail(&self, id: i64, req: &FailRequest) -> Result<Job, JobError> {
        let now_us = self.clock.wall_us();
        self.bus.block_on(async {
            let (entry, ()) = self.change(id, |e| e.fail(&req.lease, &req.error, now_us)).await?;
            self.ack(&req.lease, AckKind::Term).await;
            Ok(entry.job)
        })
    }

    fn release(&self, id: i64, lease: &str) -> Result<Job, JobError> {
        self.bus.block_on(async {
            self.change(id, |e| e.release(lease)).await?;
            // Queued again with no message: a crash here leaves the old delivery unacknowledged,
            // so it is redelivered after the lease and adopted.
            self.enqueue(id).await?;
            self.ack(lease, AckKind::Ack).await;
            Ok(self.load(id).await?.0.job)
        })
    }

    fn cancel(&self, id: i64) -> Result<Job, JobError> {
        let now_us = self.clock.wall_us();
        self.bus.block_on(async {
            let (entry, lease) = self
                .change(id, |e| {
                    let lease = e.lease.clone();
                    e.cancel(now_us)?;
                    Ok(lease)
                })
                .await?;
            if let Some(lease) = lease {
                self.ack(&lease, AckKind::Term).await;
            }
            Ok(entry.job)
        })
    }

    fn result_file(&self, id: i64, name: &str) -> Result<Vec<u8>, JobError> {
        self.bus.block_on(async {
            let (entry, _) = self.load(id).await?;
            rules::check_result_available(&entry.job, name)?;
            let Some(prefix) = entry.result_prefix else {
                return Err(JobError::Internal(format!("job {id} is done but its entry names no results")));
            };
            let object = format!("{prefix}{name}");
            self.object(&object)
                .await?
                .ok_or_else(|| JobError::Internal(format!("job {id}: result object {object} is missing")))
        })
    }
}
