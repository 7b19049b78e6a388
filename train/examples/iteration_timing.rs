//! Per-iteration time split of DAPG (sampling / advantages / NPG / value fit), plus env steps/s
//! against raw `mj_step`/s, for a thread count.
//!
//! `cargo run --release -p train --example iteration_timing -- [traj=200] [iterations=3] [threads=1] [space=full]`

use std::time::Instant;

use sim::{AdroitModel, InitSpace, RelocateEnv};
use train::demos::collect_mean_action_demos;
use train::trainer::Progress;
use train::{EvalConfig, Observer, TrainConfig, Trainer};

struct Print;

impl Observer for Print {
    fn progress(&self, e: &Progress<'_>) {
        if let Progress::Iteration(r) = e {
            println!(
                "iter {:3}: sampling {:6.2} s | advantages {:5.2} s | npg {:5.2} s | value fit {:5.2} s | \
                 success {:5.1}% | return {:8.1} | kl {:.4} | alpha {:.4} | vf err {:.3} -> {:.3}",
                r.iteration,
                r.time_sampling_s,
                r.time_advantages_s,
                r.time_npg_s,
                r.time_vf_s,
                100.0 * r.sampled_success_rate,
                r.sampled_mean_return,
                r.kl,
                r.alpha,
                r.vf_error_before,
                r.vf_error_after
            );
        }
    }
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let traj: usize = args.first().map_or(Ok(200), |a| a.parse())?;
    let iterations: usize = args.get(1).map_or(Ok(3), |a| a.parse())?;
    let threads: usize = args.get(2).map_or(Ok(1), |a| a.parse())?;
    let space: InitSpace = args.get(3).map_or(Ok(InitSpace::Full), |a| a.parse())?;

    let model = AdroitModel::load()?;
    let mut env = RelocateEnv::new(&model);
    env.reset(&InitSpace::Original.sample_n(1, 0)[0])?;
    let n_raw = 20_000;
    let t = Instant::now();
    for _ in 0..n_raw {
        env.raw_mj_step();
    }
    let raw = n_raw as f64 / t.elapsed().as_secs_f64();
    println!("raw mj_step: {raw:.0}/s on one thread (one env step = {} mj_steps)", sim::FRAME_SKIP);

    let expert = sim::expert_policy();
    let demos = collect_mean_action_demos(&model, &expert, &InitSpace::Original.sample_n(25, 0), 200, threads)?;
    let config = TrainConfig {
        space,
        iterations,
        traj_per_iter: traj,
        threads,
        eval: EvalConfig { episodes: 0, ..EvalConfig::default() },
        ..TrainConfig::default()
    };
    let t = Instant::now();
    let mut trainer = Trainer::new(&config, &demos, &Print)?;
    println!("BC ({} epochs): {:.2} s, threads {threads}", config.bc.epochs, t.elapsed().as_secs_f64());
    for _ in 0..iterations {
        let r = trainer.step(&Print)?;
        let steps = (r.samples) as f64;
        println!(
            "          env steps/s while sampling: {:.0} ({:.0} mj_step/s)",
            steps / r.time_sampling_s,
            5.0 * steps / r.time_sampling_s
        );
    }
    Ok(())
}
