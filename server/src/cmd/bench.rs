//! `dexrec bench`: cost of one env step against five raw `mj_step`s, and thread scaling of
//! parallel rollouts, each pair measured in the same run (ratios, not absolute promises).

use std::time::Instant;

use serde::Serialize;
use sim::rollout::{parallel_map, run_episode};
use sim::{Action, AdroitModel, HORIZON, InitSpace, RelocateEnv};

use crate::cli::BenchArgs;

/// What the benchmark measured.
#[derive(Debug, Serialize)]
pub struct BenchReport {
    /// Median µs of one raw `mj_step`.
    pub mj_step_us: f64,
    /// Median µs of one env step (ctrl, 5 × mj_step, observation, reward).
    pub env_step_us: f64,
    /// Raw `mj_step` calls per second.
    pub mj_steps_per_s: f64,
    /// Env steps per second.
    pub env_steps_per_s: f64,
    /// env_step / (5 × mj_step): 1.0 means no overhead.
    pub env_overhead_ratio: f64,
    /// Episodes per second on one thread.
    pub episodes_per_s_1_thread: f64,
    /// Threads compared with one.
    pub threads: usize,
    /// Episodes per second on `threads` threads.
    pub episodes_per_s_n_threads: f64,
    /// Speed-up of `threads` threads over one.
    pub thread_speedup: f64,
    /// Hand frames retargeted per second on one thread (filter on).
    pub retarget_frames_per_s: f64,
    /// Frame validation + retargeting cost per frame, µs.
    pub retarget_us_per_frame: f64,
}

/// Runs the benchmark.
pub fn run(args: &BenchArgs) -> anyhow::Result<()> {
    let report = measure(args)?;
    if args.json {
        println!("{}", serde_json::to_string_pretty(&report)?);
    } else {
        println!("raw mj_step        {:>9.2} µs   ({:>9.0} /s)", report.mj_step_us, report.mj_steps_per_s);
        println!("env step (5 steps) {:>9.2} µs   ({:>9.0} /s)", report.env_step_us, report.env_steps_per_s);
        println!(
            "env overhead       {:>9.4} × five raw mj_steps ({:+.2}%)",
            report.env_overhead_ratio,
            100.0 * (report.env_overhead_ratio - 1.0)
        );
        println!(
            "rollouts           {:>9.2} episodes/s on 1 thread, {:.2} on {} ({:.2}× speed-up)",
            report.episodes_per_s_1_thread, report.episodes_per_s_n_threads, report.threads, report.thread_speedup
        );
        println!(
            "retargeting        {:>9.0} frames/s on 1 thread ({:.2} µs per frame)",
            report.retarget_frames_per_s, report.retarget_us_per_frame
        );
    }
    Ok(())
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

/// Measures, alternating raw and env rounds on identical physics (same start, same action).
pub fn measure(args: &BenchArgs) -> anyhow::Result<BenchReport> {
    anyhow::ensure!(
        args.steps > 0 && args.rounds > 0 && args.episodes > 0,
        "--steps, --rounds and --episodes must be > 0"
    );
    let model = AdroitModel::load()?;
    let init = InitSpace::Original.sample_n(1, 0).remove(0);
    let action = Action([0.1; sim::ACT_DIM]);
    // Two environments walk through identical physics (same start, same controls) in lockstep
    // blocks, alternating which is timed, so load changes on a shared machine hit both alike.
    let mut raw_env = RelocateEnv::new(&model);
    let mut step_env = RelocateEnv::new(&model);
    let block = 20usize;
    let (mut raw, mut stepped) = (Vec::new(), Vec::new());
    for _ in 0..args.rounds {
        raw_env.reset(&init)?;
        raw_env.set_action(&action);
        step_env.reset(&init)?;
        let (mut raw_s, mut step_s) = (0.0, 0.0);
        for _ in 0..args.steps.div_ceil(block) {
            let t = Instant::now();
            for _ in 0..block * sim::FRAME_SKIP {
                raw_env.raw_mj_step();
            }
            raw_s += t.elapsed().as_secs_f64();
            let t = Instant::now();
            for _ in 0..block {
                std::hint::black_box(step_env.step(&action)?);
            }
            step_s += t.elapsed().as_secs_f64();
        }
        let n = args.steps.div_ceil(block) * block;
        raw.push(raw_s / (n * sim::FRAME_SKIP) as f64);
        stepped.push(step_s / n as f64);
    }
    let mj = median(raw.clone());
    let st = median(stepped.clone());
    let ratio = median(stepped.iter().zip(&raw).map(|(s, r)| s / (sim::FRAME_SKIP as f64 * r)).collect());

    let threads = sim::threads::from_flag(args.threads);
    let inits = InitSpace::Full.sample_n(args.episodes, 1);
    let rollouts = |n_threads: usize| -> f64 {
        let t = Instant::now();
        let done = parallel_map(
            &model,
            inits.len(),
            n_threads,
            |env, i| run_episode(env, &inits[i], HORIZON, |t, _| [((t as f64) * 0.05).sin(); sim::ACT_DIM]).is_ok(),
            || {},
        );
        debug_assert!(done.iter().all(|ok| *ok));
        inits.len() as f64 / t.elapsed().as_secs_f64()
    };
    let one = rollouts(1);
    let many = rollouts(threads);

    let frames = retarget::synthetic::sample_frames(2000, 7);
    let mut r = retarget::Retargeter::new(sim::limits_from_model(&model)?);
    let mut per_frame = Vec::new();
    for _ in 0..args.rounds {
        let t = Instant::now();
        for f in &frames {
            std::hint::black_box(r.update(f));
        }
        per_frame.push(t.elapsed().as_secs_f64() / frames.len() as f64);
    }
    let rt = median(per_frame);
    Ok(BenchReport {
        mj_step_us: mj * 1e6,
        env_step_us: st * 1e6,
        mj_steps_per_s: 1.0 / mj,
        env_steps_per_s: 1.0 / st,
        env_overhead_ratio: ratio,
        episodes_per_s_1_thread: one,
        threads,
        episodes_per_s_n_threads: many,
        thread_speedup: many / one,
        retarget_frames_per_s: 1.0 / rt,
        retarget_us_per_frame: rt * 1e6,
    })
}
