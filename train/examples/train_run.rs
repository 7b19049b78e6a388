//! A full training run into a directory, from expert demonstrations (what `dexrec train` does
//! with recorded demos): checkpoints, `log.jsonl`, `log.csv`, `success.svg`; `resume=1` continues
//! from the latest checkpoint.
//!
//! `cargo run --release -p train --example train_run -- out=runs/x space=full iterations=20 traj=200
//!  threads=2 bc_epochs=5 demos=25 demo_space=original eval=100 every=5 algorithm=dapg resume=0`

use std::collections::HashMap;

use sim::{AdroitModel, InitSpace};
use train::demos::collect_mean_action_demos;
use train::trainer::Progress;
use train::{Algorithm, EvalConfig, Observer, RunDir, TrainConfig};

struct Print;

impl Observer for Print {
    fn progress(&self, e: &Progress<'_>) {
        match e {
            Progress::BcDone(s) => println!("BC: {:?} eval {:?}", s.report, s.eval),
            Progress::Iteration(r) => println!(
                "iter {:3}: sampled {:5.1}% eval {:>6} return {:8.1} kl {:.4} | {:.1} s sampling, {:.2} s npg, {:.2} s vf",
                r.iteration,
                100.0 * r.sampled_success_rate,
                r.eval_success_rate.map(|e| format!("{:.1}%", 100.0 * e)).unwrap_or_default(),
                r.sampled_mean_return,
                r.kl,
                r.time_sampling_s,
                r.time_npg_s,
                r.time_vf_s
            ),
            _ => {}
        }
    }
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: HashMap<String, String> = std::env::args()
        .skip(1)
        .filter_map(|a| a.split_once('=').map(|(k, v)| (k.to_string(), v.to_string())))
        .collect();
    let get = |k: &str, d: &str| args.get(k).cloned().unwrap_or_else(|| d.to_string());
    let mut config = TrainConfig {
        algorithm: get("algorithm", "dapg").parse::<Algorithm>()?,
        space: get("space", "full").parse()?,
        iterations: get("iterations", "20").parse()?,
        traj_per_iter: get("traj", "200").parse()?,
        threads: get("threads", "2").parse()?,
        checkpoint_every: get("checkpoint_every", "5").parse()?,
        eval: EvalConfig {
            episodes: get("eval", "100").parse()?,
            every: get("every", "5").parse()?,
            space: None,
            seed: Some(1000),
        },
        ..TrainConfig::default()
    };
    config.bc.epochs = get("bc_epochs", "5").parse()?;
    let model = AdroitModel::load()?;
    let expert = sim::expert_policy();
    let demo_space: InitSpace = get("demo_space", "original").parse()?;
    let inits = demo_space.sample_n(get("demos", "25").parse()?, 0);
    let demos = collect_mean_action_demos(&model, &expert, &inits, 200, config.thread_count())?;
    let dir = RunDir::create(get("out", "runs/train_run"))?;
    let outcome = match (get("resume", "0").as_str(), dir.latest_checkpoint()?) {
        ("1", Some(ck)) => train::resume(&config, &demos, ck, &dir.observer(&Print))?,
        _ => train::train(&config, &demos, &dir.observer(&Print))?,
    };
    println!(
        "done: {} iterations, policy in {}",
        outcome.checkpoint.state.completed_iterations,
        dir.policy_path().display()
    );
    Ok(())
}
