//! Training jobs: a selection of stored demos plus a [`train::TrainConfig`], queued, claimed by
//! workers under a lease, trained, and completed exactly once — and ranking jobs, which roll a
//! done training job's policy out on fixed evaluation states and rank its failures by return
//! ([`JobKind::Rank`], [`RankConfig`], the result a [`Ranking`]), under the same leases.
//!
//! This crate owns the job model and its wire types, the queue behind a trait ([`JobQueue`];
//! [`LocalJobs`] keeps it in the SQLite index file and local files), the worker that trains jobs
//! ([`worker`]), and the one typed client of a daemon's jobs and demos API ([`Client`]) that the
//! worker, the study and the tests use. It owns no HTTP server (the `dexrec` binary maps
//! [`JobError`]s to statuses) and no demo store: a queue asks a [`DemoCatalog`] whether a demo
//! can be trained from.
//!
//! # Layout
//!
//! - [`model`]: [`Job`], [`JobKind`], [`JobState`], the request and answer bodies, a ranking
//!   job's [`RankConfig`] / [`EvalStates`] and result [`Ranking`], [`JobCheckpoint`] (and
//!   [`CheckpointError`]), [`parse_body`] / [`parse_config`].
//! - [`error`]: [`JobError`] (with its HTTP status) and [`DbError`].
//! - [`queue`]: the [`JobQueue`] and [`DemoCatalog`] traits.
//! - [`local`]: [`LocalJobs`], the queue of one machine; [`db`]: its SQL ([`db::JobDb`]).
//! - [`nats`]: [`NatsJobs`], the queue of many machines on NATS JetStream.
//! - [`bounds`]: what a job's configuration may ask of a worker (iterations, samples, network
//!   sizes, rates; a ranking's states), checked with the request.
//! - `rules`: the checks every queue makes of a request (a ranking job's policy job among them),
//!   a claim, a checkpoint and the results of either kind, whatever keeps its jobs.
//! - [`source`]: [`JobSource`], what a worker needs of whatever hands out jobs ([`Client`] over
//!   HTTP, [`QueueSource`] over a queue directly).
//! - [`client`]: [`Client`] and [`ClientError`].
//! - [`priority`]: a thread's nice and the session's autogroup, for background training.
//! - [`worker`]: [`Worker`] (the claim loop, the reporter thread, the training observer, the
//!   ranking of a rank job),
//!   [`WorkerConfig`], [`JobOutcome`], in-process workers ([`spawn_in_process`], [`WorkerPool`]).
//!
//! Time comes from a [`clock::Clock`] handed in: a queue stamps jobs and keeps (local) leases
//! by the clock it was opened with, a worker paces heartbeats, backoff and polls on its own.
#![deny(missing_docs)]

pub mod bounds;
pub mod client;
pub mod db;
pub mod error;
pub mod local;
pub mod model;
pub mod nats;
pub mod priority;
pub mod queue;
mod rules;
pub mod source;
pub mod worker;

pub use client::{Client, ClientError};
pub use error::{DbError, JobError};
pub use local::LocalJobs;
pub use model::{
    CHECKPOINT_FORMAT, CheckpointError, Claim, ClaimRequest, Curve, CurvePoint, EvalStates, FailRequest, Job,
    JobCheckpoint, JobKind, JobPhase, JobProgress, JobRequest, JobState, LEASE_RANGE_S, LeaseReply, LeaseRequest,
    MAX_LOST_LEASES, POLICY_FILE, ProgressReport, RANK_RESULT_FILES, RANKING_FILE, RESULT_FILES, RankConfig,
    RankedState, Ranking, RankingSummary, parse_body, parse_config,
};
pub use nats::NatsJobs;
pub use queue::{DemoCatalog, DemoProblem, JobQueue};
pub use source::{DemoFiles, JobSource, QueueSource};
pub use worker::{InProcessWorkers, JobOutcome, Worker, WorkerConfig, WorkerError, WorkerPool, spawn_in_process};
