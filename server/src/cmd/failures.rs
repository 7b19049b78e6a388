//! `dexrec failures`: a policy's failed episodes on an evaluation set, worst return first.

use sim::{AdroitModel, Evaluator, GaussianMlpPolicy, InitState, load_init_states, save_init_states};

use crate::cli::FailuresArgs;
use train::progress;

/// Runs the command.
pub fn run(args: &FailuresArgs) -> anyhow::Result<()> {
    let policy = GaussianMlpPolicy::load(&args.policy)?;
    let inits = load_init_states(&args.init_states)?;
    anyhow::ensure!(!inits.is_empty(), "{}: no initial states", args.init_states.display());
    let threads = sim::threads::from_flag(args.threads);
    let model = AdroitModel::load()?;
    let bar = progress::bar(inits.len() as u64, "episodes");
    let report = train::rank_failures(&Evaluator::new(model, threads), &policy, &inits, args.worst, || bar.inc(1))?;
    bar.finish_and_clear();
    let queue: Vec<InitState> = report.ranked.iter().map(|r| r.init.clone()).collect();
    save_init_states(&args.output, &queue)?;
    if args.json {
        println!("{}", serde_json::to_string(&report)?);
    } else {
        println!(
            "{} of {} episodes failed ({:.1}%); the {} worst (lowest return first) are in {}",
            report.failures,
            report.episodes,
            100.0 * report.failure_rate,
            queue.len(),
            args.output.display()
        );
    }
    Ok(())
}
