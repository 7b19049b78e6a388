//! The multi-machine transport: one connection to a NATS server or cluster with JetStream, and
//! the streams, key-value buckets and object buckets dexrec keeps there, opened idempotently.
//!
//! [`Bus`] owns its connection and a small tokio runtime of its own, so the blocking code that
//! uses it (the job queue behind `jobs::JobQueue`, the worker's loop, the command line) calls
//! [`Bus::block_on`] without caring whether a runtime exists; async code calls the same methods
//! from `spawn_blocking`, as it does for SQLite. Dropping a [`Bus`] closes the connection
//! without waiting, even from inside another runtime.
//!
//! The oldest server supported is 2.9 (Debian's `nats-server` package). Its account-info reply
//! does not parse in `async-nats` 0.53, which `create_key_value` needs, so [`Bus::key_value`]
//! creates a bucket's stream itself, with the configuration `create_key_value` would give it,
//! and opens it with `get_key_value` (which needs no account info).
//!
//! Connection options follow the NATS tools' names: a comma-separated server list
//! (`nats://a:4222,nats://b:4222`), `tls://` URLs for TLS, a `.creds` file for NKEY/JWT
//! credentials, and a CA file for a private certificate authority.
#![deny(missing_docs)]

use std::future::Future;
use std::path::PathBuf;
use std::time::Duration;

use async_nats::jetstream::{self, kv, object_store, stream};

/// Names the stream subject prefix and bucket names of one deployment (`dexrec` unless tests
/// run several deployments on one server).
pub const DEFAULT_PREFIX: &str = "dexrec";

/// Where and how to connect.
#[derive(Debug, Clone, PartialEq)]
pub struct NatsOptions {
    /// Server URLs, comma-separated (`nats://host:4222`, `tls://host:4222`).
    pub url: String,
    /// A `.creds` file (NKEY seed + user JWT), as `nats --creds` takes.
    pub creds: Option<PathBuf>,
    /// A PEM file of the certificate authority that signed the servers' certificates.
    pub tls_ca: Option<PathBuf>,
    /// The connection's name, shown in the server's monitoring (`/connz`).
    pub name: String,
    /// Replicas of every stream and bucket this deployment creates (1 for one server, 3 for a
    /// 3-node cluster). Existing streams keep theirs.
    pub replicas: usize,
    /// Prefix of every stream, subject and bucket name ([`DEFAULT_PREFIX`]).
    pub prefix: String,
}

impl NatsOptions {
    /// `url` with no credentials, one replica and the default prefix.
    pub fn new(url: impl Into<String>, name: impl Into<String>) -> Self {
        NatsOptions {
            url: url.into(),
            creds: None,
            tls_ca: None,
            name: name.into(),
            replicas: 1,
            prefix: DEFAULT_PREFIX.into(),
        }
    }
}

/// What failed on the bus; the text says which server, stream or bucket, and what to check.
#[derive(Debug, thiserror::Error)]
pub enum BusError {
    /// The options themselves are unusable.
    #[error("NATS options: {0}")]
    Options(String),
    /// No server answered.
    #[error(
        "cannot connect to NATS at {url}: {reason} (is nats-server running with JetStream (-js), and are the \
         URL and credentials right?)"
    )]
    Connect {
        /// The URLs tried.
        url: String,
        /// What the client said.
        reason: String,
    },
    /// A stream, bucket or consumer could not be created or opened.
    #[error("NATS JetStream: cannot open {what}: {reason}")]
    Setup {
        /// Which stream, bucket or consumer.
        what: String,
        /// What the server said.
        reason: String,
    },
    /// A read or write failed.
    #[error("NATS JetStream: {what}: {reason}")]
    Op {
        /// What was being done (`put object job/7/result/policy.json`).
        what: String,
        /// What the server or client said.
        reason: String,
    },
}

impl BusError {
    /// A failed operation `what`.
    pub fn op(what: impl Into<String>, reason: impl std::fmt::Display) -> BusError {
        BusError::Op { what: what.into(), reason: reason.to_string() }
    }

    fn setup(what: impl Into<String>, reason: impl std::fmt::Display) -> BusError {
        BusError::Setup { what: what.into(), reason: reason.to_string() }
    }
}

/// A connection to JetStream with a runtime to drive it from blocking code.
pub struct Bus {
    runtime: Option<tokio::runtime::Runtime>,
    client: async_nats::Client,
    js: jetstream::Context,
    options: NatsOptions,
}

impl std::fmt::Debug for Bus {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Bus").field("url", &self.options.url).field("name", &self.options.name).finish_non_exhaustive()
    }
}

impl Drop for Bus {
    fn drop(&mut self) {
        if let Some(rt) = self.runtime.take() {
            rt.shutdown_background();
        }
    }
}

impl Bus {
    /// Connects (waiting up to 10 s for a server) and checks that JetStream answers.
    pub fn connect(options: NatsOptions) -> Result<Bus, BusError> {
        if options.url.trim().is_empty() {
            return Err(BusError::Options("the server URL is empty; give e.g. nats://127.0.0.1:4222".into()));
        }
        if !(1..=5).contains(&options.replicas) {
            return Err(BusError::Options(format!("replicas: {} is not within 1..=5", options.replicas)));
        }
        let runtime = tokio::runtime::Builder::new_multi_thread()
            .worker_threads(2)
            .thread_name("nats")
            .enable_all()
            .build()
            .map_err(|e| BusError::Options(format!("cannot start the NATS runtime: {e}")))?;
        let url = options.url.clone();
        let connect_err = |reason: String| {
            let reason = if reason.contains("certificate") {
                format!(
                    "{reason}; the server's TLS certificate is not trusted: give the CA that signed it (--nats-tls-ca FILE)"
                )
            } else {
                reason
            };
            BusError::Connect { url: url.clone(), reason }
        };
        let client = runtime.block_on(async {
            let mut opts = async_nats::ConnectOptions::new()
                .name(&options.name)
                .connection_timeout(Duration::from_secs(10))
                .request_timeout(Some(Duration::from_secs(10)));
            if let Some(creds) = &options.creds {
                opts = opts
                    .credentials_file(creds)
                    .await
                    .map_err(|e| BusError::Options(format!("credentials file {}: {e}", creds.display())))?;
            }
            if let Some(ca) = &options.tls_ca {
                opts = opts.add_root_certificates(ca.clone()).require_tls(true);
            }
            let addrs: Vec<async_nats::ServerAddr> = options
                .url
                .split(',')
                .map(|u| u.trim().parse::<async_nats::ServerAddr>())
                .collect::<Result<_, _>>()
                .map_err(|e| BusError::Options(format!("server URL `{}`: {e}", options.url)))?;
            opts.connect(addrs).await.map_err(|e| connect_err(e.to_string()))
        })?;
        // The context spawns a task of its own: create it inside the runtime.
        let js = {
            let _inside = runtime.enter();
            jetstream::new(client.clone())
        };
        let bus = Bus { runtime: Some(runtime), client, js, options };
        bus.block_on(async {
            // Any JetStream API call proves JetStream is enabled for this account.
            let mut names = bus.js.stream_names();
            futures::StreamExt::next(&mut names)
                .await
                .transpose()
                .map(|_| ())
                .map_err(|e| connect_err(format!("JetStream does not answer ({e}); start nats-server with -js")))
        })?;
        Ok(bus)
    }

    /// Runs `f` to completion on the bus's runtime. Must not be called from async code (use
    /// `spawn_blocking`).
    pub fn block_on<F: Future>(&self, f: F) -> F::Output {
        match &self.runtime {
            Some(rt) => rt.block_on(f),
            // Only `drop` takes the runtime.
            None => unreachable!("the bus's runtime lives as long as the bus"),
        }
    }

    /// Runs `f` in the background on the bus's runtime (watchers, advisories).
    pub fn spawn<F: Future<Output = ()> + Send + 'static>(&self, f: F) {
        if let Some(rt) = &self.runtime {
            rt.spawn(f);
        }
    }

    /// The core connection.
    pub fn client(&self) -> &async_nats::Client {
        &self.client
    }

    /// The JetStream context.
    pub fn jetstream(&self) -> &jetstream::Context {
        &self.js
    }

    /// The connection options.
    pub fn options(&self) -> &NatsOptions {
        &self.options
    }

    /// `<prefix>_<name>` (stream and bucket names) — `dexrec_jobs`.
    pub fn name(&self, name: &str) -> String {
        format!("{}_{name}", self.options.prefix)
    }

    /// `<prefix>.<subject>` — `dexrec.jobs.queue`.
    pub fn subject(&self, subject: &str) -> String {
        format!("{}.{subject}", self.options.prefix)
    }

    /// The work-queue stream `name` on `subjects`, created when missing.
    pub async fn work_queue(&self, name: &str, subjects: Vec<String>) -> Result<stream::Stream, BusError> {
        let config = stream::Config {
            name: name.to_string(),
            subjects,
            retention: stream::RetentionPolicy::WorkQueue,
            num_replicas: self.options.replicas,
            storage: stream::StorageType::File,
            ..Default::default()
        };
        self.js.get_or_create_stream(config).await.map_err(|e| BusError::setup(format!("stream {name}"), e))
    }

    /// The key-value bucket `bucket` keeping `history` values per key, created when missing.
    pub async fn key_value(&self, bucket: &str, history: i64) -> Result<kv::Store, BusError> {
        let what = || format!("key-value bucket {bucket}");
        if let Ok(store) = self.js.get_key_value(bucket).await {
            return Ok(store);
        }
        // What `create_key_value` would create (see the module doc for why it is not called).
        let config = stream::Config {
            name: format!("KV_{bucket}"),
            subjects: vec![format!("$KV.{bucket}.>")],
            max_messages_per_subject: history.max(1),
            storage: stream::StorageType::File,
            num_replicas: self.options.replicas,
            allow_rollup: true,
            deny_delete: true,
            // Reads go to the stream leader: a direct get may be answered by a replica that has
            // not applied the last write yet, and a compare-and-set decided on a stale value
            // would refuse a valid lease.
            allow_direct: false,
            discard: stream::DiscardPolicy::New,
            ..Default::default()
        };
        self.js.get_or_create_stream(config).await.map_err(|e| BusError::setup(what(), e))?;
        self.js.get_key_value(bucket).await.map_err(|e| BusError::setup(what(), e))
    }

    /// The object bucket `bucket`, created when missing.
    pub async fn object_store(&self, bucket: &str) -> Result<ObjectBucket, BusError> {
        let what = || format!("object bucket {bucket}");
        let store = match self.js.get_object_store(bucket).await {
            Ok(store) => store,
            Err(_) => {
                let config = object_store::Config {
                    bucket: bucket.to_string(),
                    num_replicas: self.options.replicas,
                    storage: stream::StorageType::File,
                    ..Default::default()
                };
                match self.js.create_object_store(config).await {
                    Ok(store) => store,
                    // Another process created it in the meantime.
                    Err(create) => {
                        self.js.get_object_store(bucket).await.map_err(|_| BusError::setup(what(), create))?
                    }
                }
            }
        };
        let stream = self.js.get_stream(format!("OBJ_{bucket}")).await.map_err(|e| BusError::setup(what(), e))?;
        Ok(ObjectBucket { store, stream, name: bucket.to_string() })
    }
}

/// An object bucket, read without consumers.
///
/// `async-nats` reads an object through an ordered consumer, and nats-server 2.9 may place
/// that (R1) consumer on a peer that is down: after a node of a cluster is lost, about every
/// other read then times out, for as long as the node stays down. This type reads the meta
/// entry and the chunks with direct gets instead, which any live replica answers, and checks
/// the size and SHA-256 digest the meta entry records.
#[derive(Clone)]
pub struct ObjectBucket {
    store: object_store::ObjectStore,
    stream: stream::Stream,
    name: String,
}

impl std::fmt::Debug for ObjectBucket {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("ObjectBucket").field("name", &self.name).finish_non_exhaustive()
    }
}

impl ObjectBucket {
    /// The bucket's name.
    pub fn name(&self) -> &str {
        &self.name
    }

    /// An object's bytes, checked against its recorded size and digest; `None` when there is
    /// no such object.
    pub async fn get(&self, name: &str) -> Result<Option<Vec<u8>>, BusError> {
        use base64::Engine;
        let what = || format!("read object {name} of bucket {}", self.name);
        // The meta entry from the leader: a replica may not have the newest one yet.
        let meta_subject = format!("$O.{}.M.{}", self.name, base64::engine::general_purpose::URL_SAFE.encode(name));
        let meta = match self.stream.get_last_raw_message_by_subject(&meta_subject).await {
            Ok(m) => m,
            Err(e) if e.kind() == stream::LastRawMessageErrorKind::NoMessageFound => return Ok(None),
            Err(e) => return Err(BusError::op(what(), e)),
        };
        let info: object_store::ObjectInfo =
            serde_json::from_slice(&meta.payload).map_err(|e| BusError::op(what(), format!("its meta entry: {e}")))?;
        if info.deleted {
            return Ok(None);
        }
        let subject = format!("$O.{}.C.{}", self.name, info.nuid);
        let mut bytes = Vec::with_capacity(info.size);
        let mut next = 0u64;
        for _ in 0..info.chunks {
            let chunk = self.chunk(&subject, next).await.map_err(|e| BusError::op(what(), e))?;
            next = chunk.sequence + 1;
            bytes.extend_from_slice(&chunk.payload);
        }
        if bytes.len() != info.size {
            return Err(BusError::op(what(), format!("{} bytes read, the object has {}", bytes.len(), info.size)));
        }
        if let Some(recorded) = &info.digest {
            use base64::Engine;
            use sha2::Digest;
            let got =
                format!("SHA-256={}", base64::engine::general_purpose::URL_SAFE.encode(sha2::Sha256::digest(&bytes)));
            if &got != recorded {
                return Err(BusError::op(what(), format!("digest {got} differs from the recorded {recorded}")));
            }
        }
        Ok(Some(bytes))
    }

    /// The first chunk message on `subject` at or after `from`, by direct get (any replica
    /// answers); a replica still catching up on a chunk the leader's meta entry names is given
    /// a moment.
    async fn chunk(&self, subject: &str, from: u64) -> Result<async_nats::jetstream::message::StreamMessage, String> {
        let mut tries = 0;
        loop {
            match self.stream.direct_get_next_for_subject(subject, Some(from)).await {
                Ok(m) => return Ok(m),
                Err(e) if e.kind() == stream::DirectGetErrorKind::NotFound && tries < 20 => {
                    tries += 1;
                    tokio::time::sleep(Duration::from_millis(50)).await;
                }
                Err(e) => return Err(e.to_string()),
            }
        }
    }

    /// Stores `bytes` as object `name` (replacing it).
    pub async fn put(&self, name: &str, bytes: &[u8]) -> Result<(), BusError> {
        let mut reader = bytes;
        self.store.put(name, &mut reader).await.map_err(|e| BusError::op(format!("put object {name}"), e))?;
        Ok(())
    }

    /// Deletes object `name`; a missing object is not an error.
    pub async fn delete(&self, name: &str) -> Result<(), BusError> {
        match self.store.delete(name).await {
            Ok(()) => Ok(()),
            Err(e) if e.kind() == object_store::DeleteErrorKind::NotFound => Ok(()),
            Err(e) => Err(BusError::op(format!("delete object {name}"), e)),
        }
    }

    /// The names of the objects in the bucket (deleted ones left out).
    pub async fn names(&self) -> Result<Vec<String>, BusError> {
        let what = || format!("list objects of bucket {}", self.name);
        let prefix = format!("$O.{}.M.", self.name);
        let subjects = subjects(&self.stream, &format!("{prefix}>")).await.map_err(|e| BusError::op(what(), e))?;
        let mut names = Vec::new();
        for subject in subjects {
            use base64::Engine;
            let encoded = subject.trim_start_matches(&prefix);
            let Ok(raw) = base64::engine::general_purpose::URL_SAFE.decode(encoded) else { continue };
            let Ok(name) = String::from_utf8(raw) else { continue };
            match self.store.info(&name).await {
                Ok(info) if !info.deleted => names.push(name),
                Ok(_) => {}
                Err(e) if e.kind() == object_store::InfoErrorKind::NotFound => {}
                Err(e) => return Err(BusError::op(what(), e)),
            }
        }
        Ok(names)
    }
}

/// The subjects holding messages in `stream` that match `filter` (a stream-info request: no
/// consumer).
async fn subjects(stream: &stream::Stream, filter: &str) -> Result<Vec<String>, String> {
    let mut found = stream.info_with_subjects(filter).await.map_err(|e| e.to_string())?;
    let mut out = Vec::new();
    while let Some(item) = futures::StreamExt::next(&mut found).await {
        out.push(item.map_err(|e| e.to_string())?.0);
    }
    Ok(out)
}

/// The keys of key-value bucket `bucket` matching `filter` (`job.*`), without a consumer (see
/// [`ObjectBucket`] for why). A key whose last value is a delete or purge marker is listed
/// too: reading it finds no value.
pub async fn kv_keys(js: &jetstream::Context, bucket: &str, filter: &str) -> Result<Vec<String>, BusError> {
    let what = || format!("list keys {filter} of bucket {bucket}");
    let stream = js.get_stream(format!("KV_{bucket}")).await.map_err(|e| BusError::op(what(), e))?;
    let prefix = format!("$KV.{bucket}.");
    let subjects = subjects(&stream, &format!("{prefix}{filter}")).await.map_err(|e| BusError::op(what(), e))?;
    Ok(subjects.into_iter().map(|s| s.trim_start_matches(&prefix).to_string()).collect())
}

/// Every write to keys `filter` of key-value bucket `bucket` as it happens: a core NATS
/// subscription to the bucket's subjects (one per key), which a lost node does not break (the
/// client resubscribes on the node it reconnects to). Items are (key, value, is a put).
pub async fn kv_changes(
    client: &async_nats::Client,
    bucket: &str,
    filter: &str,
) -> Result<impl futures::Stream<Item = (String, bytes::Bytes, bool)> + use<>, BusError> {
    let prefix = format!("$KV.{bucket}.");
    let sub = client
        .subscribe(format!("{prefix}{filter}"))
        .await
        .map_err(|e| BusError::op(format!("subscribe to {prefix}{filter}"), e))?;
    Ok(futures::StreamExt::map(sub, move |m| {
        let is_put = m
            .headers
            .as_ref()
            .and_then(|h| h.get("KV-Operation"))
            .is_none_or(|op| op.as_str() != "DEL" && op.as_str() != "PURGE");
        (m.subject.as_str().trim_start_matches(&prefix).to_string(), m.payload, is_put)
    }))
}

/// How long [`with_retry`] keeps retrying while the cluster recovers: a stream whose leader was
/// on a lost node elects a new one within a few seconds.
pub const RECOVERY_WAIT: Duration = Duration::from_secs(20);

impl BusError {
    /// Whether the failure is one a cluster recovers from by itself (no server or stream
    /// leader answering for a moment, a request timing out), not a refusal.
    pub fn is_transient(&self) -> bool {
        let reason = match self {
            BusError::Op { reason, .. } | BusError::Setup { reason, .. } => reason.to_ascii_lowercase(),
            BusError::Connect { .. } => return true,
            BusError::Options(_) => return false,
        };
        [
            "no responders",
            "no stream found",
            "timed out",
            "timeout",
            "leader",
            "not ready",
            "disconnected",
            "broken pipe",
        ]
        .iter()
        .any(|t| reason.contains(t))
    }
}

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

/// What [`kv_create`] found at the key.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Created {
    /// The key holds this call's value: it stored it, or a try of its own whose reply was lost
    /// did.
    Stored,
    /// The key holds another writer's value (or held it and was deleted since).
    Taken,
}

/// Creates `key` of `bucket` holding `value`, retrying transient failures ([`with_retry`]).
/// A key that exists already is read back and judged by `is_ours`: a try whose reply was lost
/// leaves the key holding this call's own value, which must count as stored, not as a clash.
/// Keys named by an id from [`counter_next`] are never handed out twice, so a clash means another
/// deployment writes under the same prefix.
pub async fn kv_create(
    bucket: &kv::Store,
    key: &str,
    value: bytes::Bytes,
    what: &str,
    is_ours: impl Fn(&[u8]) -> bool,
) -> Result<Created, BusError> {
    let created = with_retry(what, || async {
        match bucket.create(key, value.clone()).await {
            Ok(_) => Ok(true),
            Err(e) if e.kind() == kv::CreateErrorKind::AlreadyExists => Ok(false),
            Err(e) => Err(BusError::op(what, e)),
        }
    })
    .await?;
    if created {
        return Ok(Created::Stored);
    }
    let held = with_retry(what, || async { bucket.get(key).await.map_err(|e| BusError::op(what, e)) }).await?;
    Ok(if held.is_some_and(|held| is_ours(&held)) { Created::Stored } else { Created::Taken })
}

/// Compare-and-set attempts a counter makes before it gives up (each lost race means another
/// process took an id in between).
const COUNTER_ATTEMPTS: usize = 32;

/// The next value of the counter at `key` of `bucket` (1 for a counter that does not exist yet):
/// a compare-and-set on the key's revision, so every caller on the cluster gets its own value.
pub async fn counter_next(bucket: &kv::Store, key: &str) -> Result<i64, BusError> {
    // A lost reply may have advanced the counter already: that id is skipped, never reused.
    with_retry("advance a counter", || counter_step(bucket, key)).await
}

async fn counter_step(bucket: &kv::Store, key: &str) -> Result<i64, BusError> {
    let what = || format!("counter {key} of bucket {}", bucket.name);
    for _ in 0..COUNTER_ATTEMPTS {
        let current = bucket.entry(key).await.map_err(|e| BusError::op(format!("read {}", what()), e))?;
        let written = match current.filter(|e| e.operation == kv::Operation::Put) {
            None => bucket
                .create(key, "2".into())
                .await
                .map(|_| 1)
                .map_err(|e| (e.kind() == kv::CreateErrorKind::AlreadyExists, e.to_string())),
            Some(e) => {
                let id: i64 = std::str::from_utf8(&e.value)
                    .ok()
                    .and_then(|t| t.trim().parse().ok())
                    .filter(|n| *n > 0)
                    .ok_or_else(|| BusError::op(format!("read {}", what()), "not a positive integer"))?;
                bucket
                    .update(key, (id + 1).to_string().into(), e.revision)
                    .await
                    .map(|_| id)
                    .map_err(|e| (e.kind() == kv::UpdateErrorKind::WrongLastRevision, e.to_string()))
            }
        };
        match written {
            Ok(id) => return Ok(id),
            Err((true, _)) => continue,
            Err((false, e)) => return Err(BusError::op(format!("write {}", what()), e)),
        }
    }
    Err(BusError::op(format!("advance {}", what()), "it kept changing under us; try again"))
}

/// Sends an acknowledgement (`+ACK`, `+TERM`, `+WPI`, …) for a JetStream delivery to its reply
/// subject, from any connection, and waits for the server's confirmation (a progress ack has
/// none: it is flushed).
pub async fn ack_delivery(client: &async_nats::Client, reply: &str, kind: jetstream::AckKind) -> Result<(), BusError> {
    let what = || format!("acknowledge {reply}");
    let payload: bytes::Bytes = kind.into();
    if matches!(kind, jetstream::AckKind::Progress) {
        client.publish(reply.to_string(), payload).await.map_err(|e| BusError::op(what(), e))?;
        return client.flush().await.map_err(|e| BusError::op(what(), e));
    }
    client.request(reply.to_string(), payload).await.map(|_| ()).map_err(|e| BusError::op(what(), e))
}
