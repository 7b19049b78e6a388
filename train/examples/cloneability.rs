//! How well each demonstrator's demos clone: behaviour cloning with hand_dapg's defaults (5
//! epochs, batch 32, lr 1e-3) from 25 restrictive-space demos, evaluated with the mean action on
//! 100 restrictive-space states (seed 5) — the README's protocol, over several demo sets and BC
//! seeds at once. Demo set `d` is what `dexrec collect --space restrictive --n 25 --seed d
//! [--horizon H]` records; BC seed `s` is `dexrec train --iterations 0 --bc-epochs E --seed s`.
//!
//! ```text
//! WHO="human scripted" DEMO_SEEDS="1 2 3" BC_SEEDS="0 1 2 3 4" EPOCHS=5 HORIZON=200 \
//!   cargo run --release -p train --example cloneability
//! ```
//!
//! Prints, per demonstrator and demo set, the successes of each BC seed and their mean, then the
//! mean over all sets.

use demonstrators::{DemoOptions, Demonstrator, HumanModel, demonstrate};
use sim::rollout::{ActionMode, EvalSummary, Trajectory};
use sim::{AdroitModel, Evaluator, InitSpace, Rng};
use train::bc::{BcConfig, behaviour_clone, prepare_from_demos};
use train::demos::to_batch;
use train::policy_net::{MIN_LOG_STD, PolicyNet};
use train::rng_streams::{BC_MINIBATCH, POLICY_INIT};

type Error = Box<dyn std::error::Error>;

/// A whitespace-separated list from environment variable `name`, or `default`.
fn list<T: std::str::FromStr>(name: &str, default: &str) -> Result<Vec<T>, Error>
where
    T::Err: std::fmt::Display,
{
    let raw = std::env::var(name).unwrap_or_else(|_| default.to_string());
    raw.split_whitespace()
        .map(|s| s.parse::<T>().map_err(|e| format!("{name}: {s:?} is not a valid value: {e}").into()))
        .collect()
}

fn one<T: std::str::FromStr>(name: &str, default: &str) -> Result<T, Error>
where
    T::Err: std::fmt::Display,
{
    list::<T>(name, default)?.into_iter().next().ok_or_else(|| format!("{name} is empty").into())
}

fn main() -> Result<(), Error> {
    let who: Vec<String> = list("WHO", "human scripted")?;
    let demo_seeds: Vec<u64> = list("DEMO_SEEDS", "1")?;
    let bc_seeds: Vec<u64> = list("BC_SEEDS", "0 1 2 3 4")?;
    let epochs: usize = one("EPOCHS", "5")?;
    let horizon: usize = one("HORIZON", "200")?;
    let threads = sim::threads::from_flag(None);
    let model = AdroitModel::load()?;
    let eval_states = InitSpace::Restrictive.sample_n(100, 5);
    let evaluator = Evaluator::new(model.clone(), threads);
    println!("BC {epochs} epochs from 25 restrictive demos of {horizon} steps; successes of 100 restrictive states");
    for name in &who {
        let demonstrator = match name.as_str() {
            "human" => Demonstrator::Human(HumanModel::default()),
            "scripted" => Demonstrator::Scripted,
            "expert" => Demonstrator::Expert(sim::expert_policy()),
            other => return Err(format!("WHO: {other:?} is not human, scripted or expert").into()),
        };
        let mut set_means = Vec::new();
        for &d in &demo_seeds {
            let opts = DemoOptions { seed: d, horizon, ..DemoOptions::default() };
            let demos = demonstrate(&model, &demonstrator, &InitSpace::Restrictive.sample_n(25, d), &opts, threads)?;
            let trajectories: Vec<Trajectory> = demos.into_iter().map(|x| x.trajectory).collect();
            let batch = to_batch(&trajectories);
            let mut successes = Vec::new();
            for &s in &bc_seeds {
                let mut policy =
                    PolicyNet::new_mjrl(&[32, 32], 0.0, MIN_LOG_STD, &mut Rng::substream(s ^ POLICY_INIT, 0));
                prepare_from_demos(&mut policy, &batch);
                let cfg = BcConfig { epochs, ..BcConfig::default() };
                behaviour_clone(&mut policy, &batch, &cfg, &mut Rng::substream(s ^ BC_MINIBATCH, 0), |_, _| {})?;
                let results = evaluator.evaluate(&policy.to_policy("bc"), &eval_states, ActionMode::Mean, || {})?;
                successes.push(EvalSummary::of(&results).successes);
            }
            let mean = successes.iter().sum::<usize>() as f64 / successes.len().max(1) as f64;
            set_means.push(mean);
            println!("{name:8} demo set {d}: {successes:?}  mean {mean:.1}");
        }
        let overall = set_means.iter().sum::<f64>() / set_means.len().max(1) as f64;
        println!("{name:8} mean over {} demo sets: {overall:.1}", set_means.len());
    }
    Ok(())
}
