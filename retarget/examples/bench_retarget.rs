//! Frames retargeted per second on one core: `Retargeter::update` (filter on) over synthetic
//! frames of random poses.
//!
//! Run: `cargo run --release -p retarget --example bench_retarget [FRAMES] [ROUNDS]`.

use std::time::Instant;

use retarget::synthetic::sample_frames;
use retarget::{AdroitLimits, Retargeter, TrackStatus};

fn main() {
    let mut args = std::env::args().skip(1);
    let frames: usize = args.next().and_then(|a| a.parse().ok()).unwrap_or(20_000);
    let rounds: usize = args.next().and_then(|a| a.parse().ok()).unwrap_or(5);
    let input = sample_frames(frames, 1);
    let mut r = Retargeter::new(AdroitLimits::DEFAULT);
    let mut best = f64::INFINITY;
    let mut checksum = 0.0;
    for round in 0..rounds {
        r.reset();
        let start = Instant::now();
        for f in &input {
            let out = r.update(f);
            debug_assert_eq!(out.status, TrackStatus::Tracked);
            checksum += out.action[9];
        }
        let s = start.elapsed().as_secs_f64();
        best = best.min(s);
        println!("round {round}: {frames} frames in {:.3} s = {:.0} frames/s", s, frames as f64 / s);
    }
    println!(
        "best: {:.0} frames/s ({:.2} µs/frame; checksum {checksum:.3})",
        frames as f64 / best,
        best * 1e6 / frames as f64
    );
}
