//! Where the simulated person fails through the LeapMotion-like sensor: its episodes on the first
//! N states of the fixed full-space set (`InitSpace::Full.sample_n(N, 0)`, sensor seed 0 — what
//! `dexrec collect --demonstrator human --space full --n N --seed 0 --noise L` runs), each failure
//! sorted by what the ball did.
//!
//! ```text
//! NOISE=medium N=100 cargo run --release -p train --example leap_failures   # VERBOSE=1: one line per failure
//! ```
//!
//! Classes, from the ball's height z (resting: 0.035 m) and its distance to the target:
//! - never lifted: z stayed under 6 cm;
//! - dropped: lifted, but back under 5 cm at the end;
//! - too short at the goal: within 0.1 m of the target, but for 25 steps or fewer (late, or
//!   carried through it; the count of those that end more than 5 cm above it is printed too);
//! - held off target: in hand at the end, never within 0.1 m.

use demonstrators::{DemoOptions, Demonstrator, HumanModel, LeapNoise, demonstrate};
use sim::{AdroitModel, InitSpace};

type Error = Box<dyn std::error::Error>;

fn main() -> Result<(), Error> {
    let n: usize = std::env::var("N").unwrap_or_else(|_| "100".into()).parse().map_err(|e| format!("N: {e}"))?;
    let level = std::env::var("NOISE").unwrap_or_else(|_| "medium".into());
    let noise: LeapNoise = level.parse().map_err(|e| format!("NOISE: {e}"))?;
    let verbose = std::env::var("VERBOSE").is_ok();
    let model = AdroitModel::load()?;
    let person = Demonstrator::Human(HumanModel::default());
    let opts = DemoOptions { seed: 0, through_retarget: true, noise: Some(noise), ..DemoOptions::default() };
    let inits = InitSpace::Full.sample_n(n, 0);
    let demos = demonstrate(&model, &person, &inits, &opts, sim::threads::from_flag(None))?;
    let mut counts = [0usize; 5];
    let mut short_above = 0;
    const NAMES: [&str; 5] = ["succeeded", "never lifted", "dropped", "too short at the goal", "held off target"];
    for (i, d) in demos.iter().enumerate() {
        let z: Vec<f64> = d.states.iter().map(|s| s.obj_pos[2]).collect();
        let z_max = z.iter().copied().fold(f64::MIN, f64::max);
        let z_end = z.last().copied().unwrap_or(0.0);
        let goal_steps = d.trajectory.goal_achieved.iter().filter(|g| **g).count();
        let closest_m = d
            .states
            .iter()
            .map(|s| (0..3).map(|k| (s.obj_pos[k] - s.target_pos[k]).powi(2)).sum::<f64>().sqrt())
            .fold(f64::MAX, f64::min);
        let class = if d.success() {
            0
        } else if z_max < 0.06 {
            1
        } else if z_end < 0.05 {
            2
        } else if goal_steps > 0 {
            3
        } else {
            4
        };
        counts[class] += 1;
        let target_z = d.states.last().map_or(0.0, |s| s.target_pos[2]);
        if class == 3 && z_end > target_z + 0.05 {
            short_above += 1;
        }
        if verbose && class != 0 {
            let untracked = d.tracked.iter().filter(|t| !**t).count();
            println!(
                "state {i:4}: {:22} ball z max {z_max:.3} end {z_end:.3} m, {goal_steps:3} goal steps, closest {closest_m:.3} m, {untracked} untracked frames",
                NAMES[class]
            );
        }
    }
    let summary: Vec<String> = NAMES.iter().zip(counts).map(|(name, c)| format!("{name} {c}")).collect();
    println!(
        "{n} states, {level} noise: {} ({short_above} of those too short at the goal ended over 5 cm above the target)",
        summary.join(", ")
    );
    Ok(())
}
