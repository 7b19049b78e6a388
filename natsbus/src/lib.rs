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
use tokio::io::AsyncReadExt;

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
        let connect_err = |reason: String| BusError::Connect { url: url.clone(), reason };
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
            allow_direct: true,
            discard: stream::DiscardPolicy::New,
            ..Default::default()
        };
        self.js.get_or_create_stream(config).await.map_err(|e| BusError::setup(what(), e))?;
        self.js.get_key_value(bucket).await.map_err(|e| BusError::setup(what(), e))
    }

    /// The object bucket `bucket`, created when missing.
    pub async fn object_store(&self, bucket: &str) -> Result<object_store::ObjectStore, BusError> {
        if let Ok(store) = self.js.get_object_store(bucket).await {
            return Ok(store);
        }
        let config = object_store::Config {
            bucket: bucket.to_string(),
            num_replicas: self.options.replicas,
            storage: stream::StorageType::File,
            ..Default::default()
        };
        match self.js.create_object_store(config).await {
            Ok(store) => Ok(store),
            // Another process created it in the meantime.
            Err(create) => self
                .js
                .get_object_store(bucket)
                .await
                .map_err(|_| BusError::setup(format!("object bucket {bucket}"), create)),
        }
    }
}

/// An object's bytes; `None` when there is no such object.
pub async fn get_object(store: &object_store::ObjectStore, name: &str) -> Result<Option<Vec<u8>>, BusError> {
    let mut object = match store.get(name).await {
        Ok(o) => o,
        Err(e) if e.kind() == object_store::GetErrorKind::NotFound => return Ok(None),
        Err(e) => return Err(BusError::op(format!("get object {name}"), e)),
    };
    let mut bytes = Vec::new();
    // The object store checks each object's SHA-256 digest as it reads the last chunk.
    object.read_to_end(&mut bytes).await.map_err(|e| BusError::op(format!("read object {name}"), e))?;
    Ok(Some(bytes))
}

/// Stores `bytes` as object `name` (replacing it).
pub async fn put_object(store: &object_store::ObjectStore, name: &str, bytes: &[u8]) -> Result<(), BusError> {
    let mut reader = bytes;
    store.put(name, &mut reader).await.map_err(|e| BusError::op(format!("put object {name}"), e))?;
    Ok(())
}

/// Deletes object `name`; a missing object is not an error.
pub async fn delete_object(store: &object_store::ObjectStore, name: &str) -> Result<(), BusError> {
    match store.delete(name).await {
        Ok(()) => Ok(()),
        Err(e) if e.kind() == object_store::DeleteErrorKind::NotFound => Ok(()),
        Err(e) => Err(BusError::op(format!("delete object {name}"), e)),
    }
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
