//! `dexrec worker`: claims training jobs from a daemon under a lease and runs them (the loop is
//! [`jobs::Worker`]; this module resolves flags and prints outcomes).

use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::AtomicBool;

use clap::Args;

use jobs::{Client, JobOutcome, Worker, WorkerConfig};

/// `dexrec worker`.
#[derive(Debug, Args)]
#[command(after_help = "\
Examples:
  # Train every job queued on a daemon, two threads, forever:
  dexrec worker --server http://192.168.1.20:8080 --token SECRET --threads 2

  # One job and exit (a cron job or a CI step); print its outcome as JSON:
  dexrec worker --server http://127.0.0.1:8080 --token SECRET --once --json

Queue jobs with POST /api/jobs (see web/PROTOCOL.md, \"Training jobs\"). A worker that dies keeps
its job until the lease expires (--lease-s); another worker then resumes it from its last
checkpoint. Logs go to stderr (RUST_LOG=debug for more).")]
pub struct WorkerArgs {
    /// Daemon base URL, e.g. http://127.0.0.1:8080.
    #[arg(long)]
    pub server: String,
    /// The daemon's access token.
    #[arg(long, env = "DEXREC_TOKEN")]
    pub token: String,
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
    /// Lower the training's CPU priority to this nice value (Linux; 0 = unchanged, 19 = lowest).
    #[arg(long, default_value_t = 0, value_parser = clap::value_parser!(i32).range(0..=19))]
    pub nice: i32,
    /// Print one JSON line per finished job on stdout.
    #[arg(long)]
    pub json: bool,
}

/// Runs the command.
pub fn run(args: &WorkerArgs) -> anyhow::Result<()> {
    let (lo, hi) = jobs::LEASE_RANGE_S;
    anyhow::ensure!(
        args.lease_s.is_finite() && (lo..=hi).contains(&args.lease_s),
        "--lease-s {}: give a lease between {lo} and {hi} seconds",
        args.lease_s
    );
    anyhow::ensure!(
        args.poll_s.is_finite() && args.poll_s > 0.0,
        "--poll-s {}: give a positive number of seconds",
        args.poll_s
    );
    anyhow::ensure!(
        args.server.starts_with("http://") || args.server.starts_with("https://"),
        "--server {}: give the daemon's URL, e.g. http://127.0.0.1:8080",
        args.server
    );
    let name = args.name.clone().unwrap_or_else(jobs::worker::default_name);
    let work_dir = args.work_dir.clone().unwrap_or_else(|| std::env::temp_dir().join(format!("dexrec-worker-{name}")));
    std::fs::create_dir_all(&work_dir)
        .map_err(|e| anyhow::anyhow!("--work-dir {}: cannot create it: {e}", work_dir.display()))?;
    let config = WorkerConfig {
        name,
        lease_s: args.lease_s,
        threads: sim::threads::from_flag(args.threads),
        poll_s: args.poll_s,
        once: args.once,
        work_dir,
        nice: (args.nice > 0).then_some(args.nice),
        progress_bars: true,
    };
    let worker = Worker::new(config, Client::new(&args.server, &args.token), Arc::new(AtomicBool::new(false)));
    let json = args.json;
    let outcomes = worker.run(|outcome| {
        if json {
            println!("{}", serde_json::to_string(outcome).unwrap_or_default());
        } else {
            match outcome {
                JobOutcome::Done { job } => println!("job {job}: done"),
                JobOutcome::Failed { job, error } => println!("job {job}: failed: {error}"),
                JobOutcome::Lost { job, reason } => println!("job {job}: dropped: {reason}"),
                JobOutcome::Released { job } => println!("job {job}: released"),
            }
        }
    })?;
    if args.once && outcomes.is_empty() && !json {
        println!("no job queued");
    }
    Ok(())
}
