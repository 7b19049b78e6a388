//! `dexrec worker`'s flags.

use std::path::PathBuf;

use clap::Args;

/// `dexrec worker`.
#[derive(Debug, Args)]
#[command(after_help = "\
Examples:
  # Train every job queued on a daemon, two threads, forever:
  dexrec worker --server http://192.168.1.20:8080 --token SECRET --threads 2

  # One job and exit (a cron job or a CI step); print its outcome as JSON:
  dexrec worker --server http://127.0.0.1:8080 --token SECRET --once --json

  # Jobs of every station of a NATS JetStream cluster (no daemon needed):
  dexrec worker --nats nats://10.0.0.1:4222,nats://10.0.0.2:4222,nats://10.0.0.3:4222

Queue jobs with POST /api/jobs on any daemon (see docs/protocol.md, \"Training jobs\"). A worker
that dies keeps its job until the lease expires (--lease-s; on NATS the queue's, set when it was
created); another worker then resumes it from its last checkpoint. Logs go to stderr
(RUST_LOG=debug for more).")]
pub struct WorkerArgs {
    /// Daemon base URL, e.g. http://127.0.0.1:8080 (or --nats).
    #[arg(long, required_unless_present = "nats", conflicts_with = "nats")]
    pub server: Option<String>,
    /// The daemon's access token (with --server).
    #[arg(long, env = "DEXREC_TOKEN")]
    pub token: Option<String>,
    /// Jobs from a NATS JetStream cluster instead of a daemon.
    #[command(flatten)]
    pub nats: super::nats::NatsArgs,
    /// Name shown in the jobs this worker claims (default: host name and process id).
    #[arg(long)]
    pub name: Option<String>,
    /// Lease length in seconds: a job whose worker is silent this long goes to another worker.
    /// Heartbeats go out every third of it.
    #[arg(long, default_value_t = 60.0)]
    pub lease_s: f64,
    /// Training threads (default: every core). Results do not depend on it.
    #[arg(long)]
    pub threads: Option<usize>,
    /// Run one job (or none, if none is queued) and exit.
    #[arg(long)]
    pub once: bool,
    /// Seconds between claims while no job is queued.
    #[arg(long, default_value_t = 5.0)]
    pub poll_s: f64,
    /// Work directory for downloaded demos and runs in progress (default: a directory under
    /// the system's temporary directory). Each attempt's subdirectory is removed when it ends,
    /// or, if the worker was killed, when the next worker starts on the same directory.
    #[arg(long)]
    pub work_dir: Option<PathBuf>,
    /// `--nice`.
    #[command(flatten)]
    pub nice: super::priority::NiceArgs,
    /// Print one JSON line per finished job on stdout.
    #[arg(long)]
    pub json: bool,
}
