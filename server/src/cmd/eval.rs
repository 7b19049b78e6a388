//! `dexrec eval`: mean-action (or sampled) rollouts of a policy on sampled or given states.

use std::time::Instant;

use anyhow::Context;
use serde_json::json;
use sim::rollout::{ActionMode, EvalSummary};
use sim::{AdroitModel, Evaluator, PolicySource, load_init_states};

use crate::cli::EvalArgs;
use train::progress;

/// Runs the command.
pub fn run(args: &EvalArgs) -> anyhow::Result<()> {
    let policy_source = PolicySource::file_or_expert(args.policy.clone());
    let policy = policy_source.load()?;
    let (inits, source) = match &args.init_states {
        Some(path) => {
            let mut states = load_init_states(path)?;
            if let Some(n) = args.episodes {
                anyhow::ensure!(
                    n <= states.len(),
                    "--episodes {n} but {} holds only {} states",
                    path.display(),
                    states.len()
                );
                states.truncate(n);
            }
            (states, json!({ "init_states": path }))
        }
        None => {
            let n = args.episodes.unwrap_or(100);
            (args.space.sample_n(n, args.seed), json!({ "space": args.space.name(), "seed": args.seed }))
        }
    };
    anyhow::ensure!(!inits.is_empty(), "no episodes to run");
    let threads = sim::threads::from_flag(args.threads);
    let model = AdroitModel::load().context("loading the Adroit model")?;
    let mode = if args.stochastic { ActionMode::Sampled { seed: args.seed } } else { ActionMode::Mean };
    let bar = progress::bar(inits.len() as u64, "episodes");
    let started = Instant::now();
    let results = Evaluator::new(model, threads).evaluate(&policy, &inits, mode, || bar.inc(1))?;
    bar.finish_and_clear();
    let seconds = started.elapsed().as_secs_f64();
    let summary = EvalSummary::of(&results);
    tracing::info!(episodes = summary.episodes, successes = summary.successes, seconds, "evaluation done");
    if args.json {
        let out = json!({
            "policy": policy_source.label(),
            "source": source,
            "actions": if args.stochastic { "sampled" } else { "mean" },
            "threads": threads,
            "seconds": seconds,
            "episodes": summary.episodes,
            "successes": summary.successes,
            "success_rate": summary.success_rate,
            "mean_return": summary.mean_return,
            "per_episode": results,
        });
        println!("{}", serde_json::to_string(&out)?);
    } else {
        let what = match &args.init_states {
            Some(p) => format!("states from {}", p.display()),
            None => format!("{} space (seed {})", args.space, args.seed),
        };
        println!(
            "{policy_source}, {}: {}/{} successful ({:.1}%), mean return {:.1}  [{} threads, {:.1} s]",
            what,
            summary.successes,
            summary.episodes,
            100.0 * summary.success_rate,
            summary.mean_return,
            threads,
            seconds
        );
    }
    Ok(())
}
