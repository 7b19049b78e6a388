//! The multi-machine transport: one connection to a NATS server or cluster with JetStream, and
//! the streams, key-value buckets and object buckets dexrec keeps there, opened idempotently.
//!
//! [`Bus`] owns its connection and a small tokio runtime of its own, so the blocking code that
//! uses it (the job queue behind `jobs::JobQueue`, the worker's loop, the command line) calls
//! [`Bus::block_on`] without caring whether a runtime exists; async code calls the same methods
//! from `spawn_blocking`, as it does for SQLite. Dropping a [`Bus`] closes the connection
//! without waiting, even from inside another runtime.
//!
//! The oldest server supported is 2.9 (Debian's `nats-server` package): key-value buckets are
//! created without the account-info call `async-nats` 0.53 cannot parse from it
//! ([`Bus::key_value`]), and nothing reads through a consumer, which 2.9 may place on a lost
//! node ([`ObjectBucket`]).
//!
//! Connection options follow the NATS tools' names: a comma-separated server list
//! (`nats://a:4222,nats://b:4222`), `tls://` URLs for TLS, a `.creds` file for NKEY/JWT
//! credentials, and a CA file for a private certificate authority.
//!
//! A failure is a [`BusError`] whose [`Cause`] keeps the `async-nats` error it came from:
//! whether the cluster recovers from it by itself ([`BusError::is_transient`], what
//! [`with_retry`] retries) is decided by the error kinds, not by the text.
//!
//! # Layout
//!
//! - `options`: [`NatsOptions`], [`DEFAULT_PREFIX`].
//! - `bus`: [`Bus`], the connection and the runtime that drives it from blocking code.
//! - `stream`: the work-queue stream ([`Bus::work_queue`]), the subjects a stream holds
//!   messages on, and [`ack_delivery`].
//! - `kv`: key-value buckets ([`Bus::key_value`]), [`kv_keys`], [`kv_changes`], [`kv_create`]
//!   and [`Created`], [`counter_next`].
//! - `object`: object buckets ([`Bus::object_store`]), [`ObjectBucket`].
//! - `retry`: [`with_retry`], [`RECOVERY_WAIT`].
//! - `error`: [`BusError`], [`ConnectProblem`], [`Cause`] and its [`Kind`]s.
//! - `kinds`: which `async-nats` error kinds are transient, and the walk over an error's
//!   sources.
#![deny(missing_docs)]

mod bus;
mod error;
mod kinds;
mod kv;
mod object;
mod options;
mod retry;
mod stream;

pub use bus::Bus;
pub use error::{BusError, Cause, ConnectProblem, Kind};
pub use kv::{Created, counter_next, kv_changes, kv_create, kv_keys};
pub use object::ObjectBucket;
pub use options::{DEFAULT_PREFIX, NatsOptions};
pub use retry::{RECOVERY_WAIT, with_retry};
pub use stream::ack_delivery;
