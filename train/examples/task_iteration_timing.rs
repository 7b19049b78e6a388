//! Wall time of DAPG iterations on any task at hand_dapg's settings (BC 5 epochs, 200
//! trajectories per iteration, 25 mean-action evaluation episodes), from 25 mean-action demos of
//! the task's bundled expert on its v0 reset draws — what a long run's iterations cost.
//!
//! `cargo run --release -p train --example task_iteration_timing -- [task=door] [traj=200] [iterations=2] [threads=2]`

use sim::{Task, TaskModel, expert_policy_for};
use train::demos::collect_task_demos;
use train::trainer::Progress;
use train::{Observer, TrainConfig};

struct Print;

impl Observer for Print {
    fn progress(&self, e: &Progress<'_>) {
        match e {
            Progress::BcDone(s) => {
                println!("BC: {:.2} s, eval {:?}", s.report.seconds, s.eval.as_ref().map(|e| e.success_rate))
            }
            Progress::Iteration(r) => println!(
                "iter {:3}: total {:6.2} s = sampling {:6.2} + advantages {:5.2} + npg {:5.2} + value fit {:5.2} + eval {:5.2} | \
                 {} samples | sampled success {:5.1}% | eval success {:?}",
                r.iteration,
                r.time_sampling_s + r.time_advantages_s + r.time_npg_s + r.time_vf_s + r.time_eval_s,
                r.time_sampling_s,
                r.time_advantages_s,
                r.time_npg_s,
                r.time_vf_s,
                r.time_eval_s,
                r.samples,
                100.0 * r.sampled_success_rate,
                r.eval_success_rate
            ),
            _ => {}
        }
    }
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let task: Task = args.first().map_or(Ok(Task::Door), |a| a.parse())?;
    let traj: usize = args.get(1).map_or(Ok(200), |a| a.parse())?;
    let iterations: usize = args.get(2).map_or(Ok(2), |a| a.parse())?;
    let threads: usize = args.get(3).map_or(Ok(2), |a| a.parse())?;
    let model = TaskModel::load(task)?;
    let horizon = task.spec().horizon;
    let inits = sim::task::sample_v0_n(task, 25, 0);
    let demos = collect_task_demos(&model, &expert_policy_for(task), &inits, horizon, threads)?;
    let config = TrainConfig { iterations, traj_per_iter: traj, threads, ..TrainConfig::for_task(task) };
    let t = std::time::Instant::now();
    let out = train::train_from(&config, &demos, &Print)?;
    println!("{task}: {} iterations in {:.1} s (with BC)", out.checkpoint.state.log.len(), t.elapsed().as_secs_f64());
    Ok(())
}
