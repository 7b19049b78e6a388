//! `dexrec bench --nats URL`: what the multi-machine path costs. The demo store (save an
//! episode, list the store, read one back checked) and the job queue (queue, claim, hand back)
//! are timed on the NATS JetStream server or cluster and on the local SQLite store in the same
//! run, alternating round by round so load on a shared machine hits both alike; the report is
//! each operation's median on both and their ratio.
//!
//! The NATS side uses buckets and streams of its own (prefix `dexrecbench<pid>`), deleted at the
//! end; nothing of a deployment's is touched.

use std::sync::Arc;
use std::time::Instant;

use anyhow::Context;
use capture::demo_store::DemoStore;
use capture::store::{NewDemo, Store};
use clock::{Clock, SystemClock};
use jobs::{ClaimRequest, JobQueue, JobRequest, LocalJobs};
use serde::Serialize;

use crate::backend::{Nats, StoreCatalog};
use crate::cli::BenchArgs;

/// One operation on both backends.
#[derive(Debug, Serialize)]
pub struct OpTiming {
    /// What was timed.
    pub op: &'static str,
    /// Median on the local store, ms.
    pub local_ms: f64,
    /// Median on NATS, ms.
    pub nats_ms: f64,
    /// nats / local.
    pub ratio: f64,
}

/// The report.
#[derive(Debug, Serialize)]
pub struct StoresReport {
    /// The servers.
    pub nats: String,
    /// Rounds per operation.
    pub rounds: usize,
    /// Size of the episode saved, bytes (the bundled recording's first episode).
    pub demo_bytes: usize,
    /// Demos in each store at the last listing.
    pub listed: usize,
    /// Per operation.
    pub ops: Vec<OpTiming>,
}

/// Both backends of one kind.
struct Pair<T> {
    local: T,
    nats: T,
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn time_ms<T>(f: impl FnOnce() -> anyhow::Result<T>) -> anyhow::Result<(f64, T)> {
    let t = Instant::now();
    let out = f()?;
    Ok((t.elapsed().as_secs_f64() * 1e3, out))
}

/// Runs the benchmark.
pub fn run(args: &BenchArgs) -> anyhow::Result<()> {
    let report = measure(args)?;
    if args.json {
        println!("{}", serde_json::to_string_pretty(&report)?);
        return Ok(());
    }
    println!(
        "NATS JetStream at {} against the local store, median of {} rounds ({} KiB episode; the stores grow to {} demos):",
        report.nats,
        report.rounds,
        report.demo_bytes / 1024,
        report.listed
    );
    println!("{:<28} {:>10} {:>10} {:>8}", "operation", "local ms", "NATS ms", "ratio");
    for op in &report.ops {
        println!("{:<28} {:>10.3} {:>10.3} {:>7.1}×", op.op, op.local_ms, op.nats_ms, op.ratio);
    }
    Ok(())
}

/// Measures.
pub fn measure(args: &BenchArgs) -> anyhow::Result<StoresReport> {
    anyhow::ensure!(args.rounds > 0, "--rounds must be > 0");
    let rounds = args.rounds;
    let mut nats_args = args.nats.clone();
    nats_args.nats_prefix = format!("dexrecbench{}", std::process::id());
    let Some(nats) = Nats::connect(&nats_args, "dexrec bench", 30.0)? else {
        anyhow::bail!("dexrec bench of the stores needs --nats URL");
    };
    let dir = tempfile::tempdir().context("a temporary directory for the local store")?;
    let local = Arc::new(Store::open(dir.path())?.with_station("bench"));
    let demos: Pair<Arc<dyn DemoStore>> = Pair { local: local.clone(), nats: nats.demos("bench")? };
    let clock: Arc<dyn Clock> = Arc::new(SystemClock);
    let catalog = Arc::new(StoreCatalog(demos.local.clone()));
    let local_jobs = LocalJobs::open(&local.db_path(), dir.path().join("jobs"), catalog, clock.clone())?;
    let queues: Pair<Arc<dyn JobQueue>> =
        Pair { local: Arc::new(local_jobs), nats: nats.jobs(demos.nats.clone(), clock)? };

    let measured = run_rounds(rounds, &demos, &queues);
    cleanup(&nats, &nats_args.nats_prefix);
    let (bytes, listed, ops) = measured?;
    Ok(StoresReport { nats: nats.url.clone(), rounds, demo_bytes: bytes, listed, ops })
}

fn run_rounds(
    rounds: usize,
    demos: &Pair<Arc<dyn DemoStore>>,
    queues: &Pair<Arc<dyn JobQueue>>,
) -> anyhow::Result<(usize, usize, Vec<OpTiming>)> {
    let episode = crate::cmd::serve::BUNDLED_FIXTURE.to_vec();
    let new_demo = || NewDemo {
        created_wall_us: SystemClock.wall_us(),
        operator: "bench".into(),
        mode: protocol::DemoMode::Full,
        init_state: sim::InitState::new([0.0, 0.0], [0.0, 0.0, 0.2]),
        task: sim::Task::Relocate,
        task_init: None,
        steps: 0,
        success: false,
        tags: vec!["bench".into()],
        complete: true,
    };
    let npg = || JobRequest {
        demos: vec![],
        config: serde_json::json!({"algorithm": "npg", "iterations": 1}),
        name: Some("bench".into()),
        ..Default::default()
    };
    let claim = ClaimRequest { worker: "bench".into(), lease_s: 30.0 };
    let mut samples: [Pair<Vec<f64>>; 5] = std::array::from_fn(|_| Pair { local: vec![], nats: vec![] });
    for _ in 0..rounds {
        for (side, store, queue) in [(0, &demos.local, &queues.local), (1, &demos.nats, &queues.nats)] {
            let push = |s: &mut Pair<Vec<f64>>, ms: f64| if side == 0 { s.local.push(ms) } else { s.nats.push(ms) };
            let (ms, rec) = time_ms(|| Ok(store.insert(new_demo(), &episode, "mcap")?))?;
            push(&mut samples[0], ms);
            let (ms, _) = time_ms(|| Ok(store.list()?))?;
            push(&mut samples[1], ms);
            let (ms, read) = time_ms(|| Ok(store.read_verified(&rec)?))?;
            anyhow::ensure!(read.as_deref().ok() == Some(&episode[..]), "demo {} did not read back whole", rec.id);
            push(&mut samples[2], ms);
            let (ms, job) = time_ms(|| Ok(queue.create(npg())?))?;
            push(&mut samples[3], ms);
            let (ms, claimed) = time_ms(|| {
                let c = queue.claim(&claim)?.context("the job just queued")?;
                queue.release(c.job.id, &c.lease)?;
                Ok(c)
            })?;
            anyhow::ensure!(claimed.job.id == job.id, "claimed job {} instead of {}", claimed.job.id, job.id);
            push(&mut samples[4], ms);
            // The next round's claim must find its own job: take this one off the queue.
            queue.cancel(job.id)?;
        }
    }
    let names =
        ["save a demo", "list the demos", "read a demo back (checked)", "queue a job", "claim + hand back a job"];
    let ops = names
        .iter()
        .zip(samples)
        .map(|(op, s)| {
            let (local_ms, nats_ms) = (median(s.local), median(s.nats));
            OpTiming { op, local_ms, nats_ms, ratio: nats_ms / local_ms }
        })
        .collect();
    Ok((episode.len(), rounds, ops))
}

/// Deletes the benchmark's streams (best effort: a failure is logged).
fn cleanup(nats: &Nats, prefix: &str) {
    let names = [
        format!("KV_{prefix}_demos"),
        format!("OBJ_{prefix}_demos"),
        format!("KV_{prefix}_jobs"),
        format!("OBJ_{prefix}_results"),
        format!("{prefix}_jobs"),
    ];
    nats.bus.block_on(async {
        for name in names {
            if let Err(e) = nats.bus.jetstream().delete_stream(&name).await {
                tracing::warn!(stream = %name, error = %e, "benchmark stream not deleted");
            }
        }
    });
}
