//! `dexrec worker`: claims training jobs from a daemon under a lease and runs them (the loop is
//! [`jobs::Worker`]; this module resolves flags and prints outcomes).

use std::sync::Arc;
use std::sync::atomic::AtomicBool;

use crate::backend::{Nats, StoreFiles};
use crate::cli::worker::WorkerArgs;
use clock::SystemClock;
use jobs::{Client, JobOutcome, JobSource, QueueSource, Worker, WorkerConfig};

/// The daemon (`--server`) or the cluster (`--nats`) the jobs come from.
fn source(args: &WorkerArgs, name: &str) -> anyhow::Result<Arc<dyn JobSource>> {
    if let Some(nats) = Nats::connect(&args.nats, &format!("dexrec worker {name}"), args.lease_s)? {
        let demos = nats.demos(name)?;
        let queue = nats.jobs(demos.clone(), Arc::new(SystemClock))?;
        tracing::info!(lease_s = queue.lease_s(), "job lease (the queue's ack wait)");
        return Ok(Arc::new(QueueSource::new(queue, Arc::new(StoreFiles(demos)), nats.url.clone())));
    }
    let Some(server) = &args.server else { anyhow::bail!("give --server URL (a daemon) or --nats URL (a cluster)") };
    anyhow::ensure!(
        server.starts_with("http://") || server.starts_with("https://"),
        "--server {server}: give the daemon's URL, e.g. http://127.0.0.1:8080"
    );
    let Some(token) = &args.token else { anyhow::bail!("--server needs --token T (or DEXREC_TOKEN)") };
    Ok(Arc::new(Client::new(server, token)))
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
    let name = args.name.clone().unwrap_or_else(jobs::worker::default_name);
    let source = source(args, &name)?;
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
        nice: args.nice.lowered(),
        progress_bars: true,
    };
    // The worker lowers its own training thread; the session's group is this command's to lower.
    super::priority::lower_session(args.nice, "worker");
    // SIGINT and SIGTERM stop it between iterations; the job it holds is handed back.
    let stop = Arc::new(AtomicBool::new(false));
    super::signals::stop_flag(stop.clone(), "stopping after this iteration and handing the job back")?;
    let worker = Worker::new(config, source, stop, Arc::new(SystemClock));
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
