//! Behaviour cloning from expert demonstrations at several epoch counts: success of the BC policy
//! (mean action) on original-space episodes.
//!
//! `SEEDS="123 7" cargo run --release -p train --example bc_epochs -- [demos=25] [eval=100] [threads=2] [epochs...]`

use std::time::Instant;

use sim::rollout::{ActionMode, EvalSummary};
use sim::{AdroitModel, Evaluator, InitSpace, Rng};
use train::bc::{BcConfig, behaviour_clone, prepare_from_demos};
use train::demos::{collect_mean_action_demos, to_batch};
use train::policy_net::{MIN_LOG_STD, PolicyNet};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<usize> = std::env::args().skip(1).map(|a| a.parse()).collect::<Result<_, _>>()?;
    let n_demos = args.first().copied().unwrap_or(25);
    let n_eval = args.get(1).copied().unwrap_or(100);
    let threads = args.get(2).copied().unwrap_or(2);
    let epochs: Vec<usize> = if args.len() > 3 { args[3..].to_vec() } else { vec![5, 10, 20, 30, 50] };
    let model = AdroitModel::load()?;
    let expert = sim::expert_policy();
    let demos = collect_mean_action_demos(&model, &expert, &InitSpace::Original.sample_n(n_demos, 0), 200, threads)?;
    let batch = to_batch(&demos);
    let eval_states = InitSpace::Original.sample_n(n_eval, 1000);
    let evaluator = Evaluator::new(model, threads);
    let expert_eval = EvalSummary::of(&evaluator.evaluate(&expert, &eval_states, ActionMode::Mean, || {})?);
    println!("expert: {}/{} successes", expert_eval.successes, expert_eval.episodes);
    let seeds: Vec<u64> = std::env::var("SEEDS")
        .unwrap_or_else(|_| "123 7".into())
        .split_whitespace()
        .map(|s| s.parse())
        .collect::<Result<_, _>>()?;
    for seed in seeds {
        for &e in &epochs {
            let mut p = PolicyNet::new_mjrl(&[32, 32], 0.0, MIN_LOG_STD, &mut Rng::seed_from(seed));
            prepare_from_demos(&mut p, &batch);
            let t = Instant::now();
            let cfg = BcConfig { epochs: e, ..BcConfig::default() };
            let rep = behaviour_clone(&mut p, &batch, &cfg, &mut Rng::seed_from(seed + 1), |_, _| {})?;
            let bc_s = t.elapsed().as_secs_f64();
            let s = EvalSummary::of(&evaluator.evaluate(&p.to_policy("bc"), &eval_states, ActionMode::Mean, || {})?);
            println!(
                "seed {seed} epochs {e:3}: loss {:.5} -> {:.5}, BC {bc_s:.2} s, success {}/{} (mean return {:.1})",
                rep.loss_before, rep.loss_after, s.successes, s.episodes, s.mean_return
            );
        }
    }
    Ok(())
}
