//! `dexrec eval`: mean-action (or sampled) rollouts of a policy on sampled or given states of a
//! task (relocate through its `Evaluator`, the others through `TaskEvaluator`).

use std::time::Instant;

use anyhow::Context;
use serde_json::json;
use sim::rollout::{ActionMode, EvalSummary};
use sim::task_env::sample_v0_complete;
use sim::{AdroitModel, Evaluator, InitSpace, PolicySource, Task, TaskEvaluator, TaskModel, load_init_states};

use crate::cli::EvalArgs;
use crate::cmd::spaces::space_for;
use train::progress;

/// Runs the command.
pub fn run(args: &EvalArgs) -> anyhow::Result<()> {
    let task = args.task;
    let space = space_for(task, args.space, Some(InitSpace::Original))?;
    let policy_source = PolicySource::file_or_expert(args.policy.clone());
    let policy = policy_source.load_for(task)?;
    let threads = sim::threads::from_flag(args.threads);
    let mode = if args.stochastic { ActionMode::Sampled { seed: args.seed } } else { ActionMode::Mean };
    let first_n = |len: usize, path: &std::path::Path| -> anyhow::Result<usize> {
        match args.episodes {
            Some(n) => {
                anyhow::ensure!(n <= len, "--episodes {n} but {} holds only {len} states", path.display());
                Ok(n)
            }
            None => Ok(len),
        }
    };
    let started = Instant::now();
    let (summary, source, per_episode, n) = match (task, space) {
        (Task::Relocate, Some(space)) => {
            let (inits, source) = match &args.init_states {
                Some(path) => {
                    let mut states = load_init_states(path)?;
                    states.truncate(first_n(states.len(), path)?);
                    (states, json!({ "init_states": path }))
                }
                None => {
                    let n = args.episodes.unwrap_or(100);
                    (space.sample_n(n, args.seed), json!({ "space": space.name(), "seed": args.seed }))
                }
            };
            anyhow::ensure!(!inits.is_empty(), "no episodes to run");
            let model = AdroitModel::load().context("loading the Adroit model")?;
            let bar = progress::bar(inits.len() as u64, "episodes");
            let results = Evaluator::new(model, threads).evaluate(&policy, &inits, mode, || bar.inc(1))?;
            bar.finish_and_clear();
            (EvalSummary::of(&results), source, serde_json::to_value(&results)?, inits.len())
        }
        _ => {
            let model = TaskModel::load(task).with_context(|| format!("loading the {task} model"))?;
            let (inits, source) = match &args.init_states {
                Some(path) => {
                    let mut states = sim::load_task_states(task, path)?;
                    states.truncate(first_n(states.len(), path)?);
                    (states, json!({ "init_states": path }))
                }
                None => {
                    let n = args.episodes.unwrap_or(100);
                    (
                        sample_v0_complete(&model, n, args.seed)?,
                        json!({ "reset": task.spec().env_id, "seed": args.seed }),
                    )
                }
            };
            anyhow::ensure!(!inits.is_empty(), "no episodes to run");
            let bar = progress::bar(inits.len() as u64, "episodes");
            let results = TaskEvaluator::new(model, threads).evaluate(&policy, &inits, mode, || bar.inc(1))?;
            bar.finish_and_clear();
            (EvalSummary::of_tasks(&results), source, serde_json::to_value(&results)?, inits.len())
        }
    };
    let seconds = started.elapsed().as_secs_f64();
    tracing::info!(episodes = summary.episodes, successes = summary.successes, seconds, "evaluation done");
    if args.json {
        let out = json!({
            "task": task,
            "policy": policy_source.label_for(task),
            "source": source,
            "actions": if args.stochastic { "sampled" } else { "mean" },
            "threads": threads,
            "seconds": seconds,
            "episodes": summary.episodes,
            "successes": summary.successes,
            "success_rate": summary.success_rate,
            "mean_return": summary.mean_return,
            "per_episode": per_episode,
        });
        println!("{}", serde_json::to_string(&out)?);
    } else {
        let what = match (&args.init_states, space) {
            (Some(p), Some(_)) => format!("states from {}", p.display()),
            (Some(p), None) => format!("{task} states from {}", p.display()),
            (None, Some(space)) => format!("{space} space (seed {})", args.seed),
            (None, None) => format!("{} reset (seed {})", task.spec().env_id, args.seed),
        };
        let who = match &policy_source {
            PolicySource::BundledExpert if task != Task::Relocate => {
                format!("the bundled DAPG expert (hand_dapg {})", task.spec().env_id)
            }
            other => other.to_string(),
        };
        println!(
            "{who}, {}: {}/{} successful ({:.1}%), mean return {:.1}  [{} threads, {:.1} s]",
            what,
            summary.successes,
            n,
            100.0 * summary.success_rate,
            summary.mean_return,
            threads,
            seconds
        );
    }
    Ok(())
}
