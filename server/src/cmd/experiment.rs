//! `dexrec experiment`: studies run end to end.

use std::sync::Arc;
use std::time::Duration;

use crate::backend::{DEFAULT_NATS_LEASE_S, Nats, StorePool};
use capture::demo_store::DemoStore;

use crate::cli::experiment::{ExperimentCommand, PaperArgs};
use serde_json::json;
use study::estimate::{human_duration, logged_remainder};
use study::plan::{DemonstratorKind, Overrides, Plan};
use study::pool::Pool;
use study::run::{Executor, InProcess};
use study::study::StudyOptions;

/// Resolves the flags into a checked plan (no work done yet).
pub fn plan(args: &PaperArgs) -> anyhow::Result<Plan> {
    // A bad policy file is refused before any work starts.
    if let (Some(p), DemonstratorKind::Expert) = (&args.policy, args.demonstrator.into()) {
        sim::GaussianMlpPolicy::load(p).map_err(|e| {
            anyhow::anyhow!("--policy: {e} (the expert demonstrator needs a dapg-gaussian-mlp-v1 file)")
        })?;
    }
    let h1 = if args.no_h1 {
        None
    } else {
        args.noise.parse::<demonstrators::LeapNoise>().map_err(|e| anyhow::anyhow!("--noise {}: {e}", args.noise))?;
        Some(args.noise.clone())
    };
    let overrides = Overrides {
        iterations: args.iterations,
        pi0_iterations: args.pi0_iterations,
        traj_per_iter: args.traj_per_iter,
        bc_epochs: args.bc_epochs,
        eval_states: args.eval_states,
        eval_every: args.eval_every,
        checkpoints: args.checkpoints.clone(),
        demo_steps: args.demo_steps,
    };
    let threads = sim::threads::from_flag(args.threads);
    Ok(Plan::new(
        args.scale.into(),
        &overrides,
        args.seeds,
        args.seed,
        args.demo_seed,
        threads,
        args.demonstrator.into(),
        args.policy.clone(),
        h1,
    )?)
}

/// Runs the command.
pub fn run(command: ExperimentCommand) -> anyhow::Result<()> {
    match command {
        ExperimentCommand::Paper(args) => paper(&args),
    }
}

fn paper(args: &PaperArgs) -> anyhow::Result<()> {
    super::priority::lower_process(args.nice, "experiment paper");
    let plan = plan(args)?;
    let poll = Duration::from_secs_f64(args.poll_s.max(0.05));
    let station = capture::store::default_station();
    let nats = Nats::connect(&args.nats, &format!("dexrec experiment {station}"), DEFAULT_NATS_LEASE_S)?;
    let exec: Box<dyn Executor> = match (nats, &args.server, &args.token) {
        (Some(nats), _, _) => {
            anyhow::ensure!(
                !args.resume,
                "--resume continues in-process runs; with --nats the workers resume their own jobs"
            );
            let demos: Arc<dyn DemoStore> = nats.demos(&station)?;
            let jobs = nats.jobs(demos.clone(), Arc::new(clock::SystemClock))?;
            let api = StorePool {
                demos,
                jobs,
                model: sim::AdroitModel::load()?,
                operator: "experiment".into(),
                origin: nats.url,
            };
            Box::new(Pool::over(Box::new(api), poll))
        }
        (None, Some(url), Some(token)) => {
            anyhow::ensure!(
                !args.resume,
                "--resume continues in-process runs; with --server the daemon's workers resume their own jobs"
            );
            Box::new(Pool::new(url, token, poll))
        }
        (None, Some(_), None) => anyhow::bail!("--server needs --token T (or DEXREC_TOKEN)"),
        (None, None, _) => Box::new(InProcess::new(args.resume)),
    };
    let opts = StudyOptions {
        out: args.out.clone(),
        resume: args.resume,
        dry_run: args.dry_run,
        command: std::env::args().collect(),
    };
    let m = study::study::run(&plan, &opts, exec.as_ref())?;
    if args.json {
        let out = json!({
            "out": args.out,
            "scale": plan.scale,
            "dry_run": args.dry_run,
            "estimate": m.estimate,
            "failures": m.failures.iter().map(|f| json!({
                "pi0": f.pi0, "episodes": f.episodes, "failures": f.failures,
                "corrective_eval_indices": f.corrective.iter().map(|c| c.eval_index).collect::<Vec<_>>(),
            })).collect::<Vec<_>>(),
            "results": m.results,
            "comparisons": m.comparisons,
            "timings": m.timings,
        });
        println!("{}", serde_json::to_string(&out)?);
    } else if args.dry_run {
        let left = if m.estimate.done_iterations > 0 {
            format!(
                "; its checkpoints hold {} of {} iterations, about {} remain{}",
                m.estimate.done_iterations,
                m.estimate.iterations,
                human_duration(m.estimate.remaining_s),
                logged_remainder(&m.estimate)
            )
        } else {
            String::new()
        };
        println!(
            "{}: dry run (relocate, the study's only task); {} runs would take about {}{left}",
            args.out.display(),
            m.estimate.runs,
            human_duration(m.estimate.expected_s)
        );
    } else {
        print!("{}", std::fs::read_to_string(args.out.join("table.md"))?);
        println!(
            "\n{}: table.md, table.csv, curves.svg, manifest.json, runs/ ({} runs in {})",
            args.out.display(),
            m.runs.len() + m.pi0_runs.len(),
            human_duration(m.timings.get("total_s").copied().unwrap_or(0.0))
        );
    }
    Ok(())
}
