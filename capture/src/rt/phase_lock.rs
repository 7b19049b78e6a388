//! The phase lock: moves the loop's next deadline a little toward just after the frame
//! arrivals, so a source at the loop's rate drives each tick right after its frame.

use std::time::{Duration, Instant};

use super::PERIOD;

/// How long after a frame's arrival the tick that uses it should start, ms: enough for the
/// source thread to have handed it over.
pub const LOCK_LATENCY_MS: f64 = 0.25;
/// Most the phase lock moves a deadline per tick, ms (so a period never changes by more).
pub const LOCK_STEP_MS: f64 = 0.1;

/// Moves the next deadline a little toward [`LOCK_LATENCY_MS`] after the frame arrivals, so a
/// source at the loop's rate (a replay, a 100 Hz device) drives each tick a quarter of a
/// millisecond after its frame instead of anywhere up to a period later. The shortest way
/// round is taken (ticking later to catch the next frame rather than a period earlier); at most
/// [`LOCK_STEP_MS`] per tick, so the 10 ms grid stays within its jitter budget.
pub fn phase_lock(next: Instant, latency_ms: f64) -> Instant {
    let period_ms = PERIOD.as_secs_f64() * 1e3;
    if !(0.0..=4.0 * period_ms).contains(&latency_ms) {
        return next;
    }
    let mut shift = (LOCK_LATENCY_MS - latency_ms).rem_euclid(period_ms);
    if shift > period_ms / 2.0 {
        shift -= period_ms;
    }
    let step = (shift * 0.2).clamp(-LOCK_STEP_MS, LOCK_STEP_MS);
    if step >= 0.0 { next + Duration::from_secs_f64(step / 1e3) } else { next - Duration::from_secs_f64(-step / 1e3) }
}

#[cfg(test)]
mod phase_lock_tests {
    use super::*;

    /// Ticks on a 10 ms grid against frames every 10 ms arriving `offset_ms` into each period:
    /// the latency each tick sees, after `ticks` ticks of locking.
    fn locked_latency_ms(offset_ms: f64, ticks: usize) -> (f64, f64) {
        let origin = Instant::now();
        let mut next = origin + PERIOD;
        let mut biggest_step_ms: f64 = 0.0;
        let mut latency = 0.0;
        for _ in 0..ticks {
            let t_ms = next.duration_since(origin).as_secs_f64() * 1e3;
            // The newest frame at or before the tick.
            let arrival_ms = ((t_ms - offset_ms) / 10.0).floor() * 10.0 + offset_ms;
            latency = t_ms - arrival_ms;
            let moved = phase_lock(next, latency);
            let step_ms = if moved >= next {
                moved.duration_since(next).as_secs_f64()
            } else {
                -next.duration_since(moved).as_secs_f64()
            } * 1e3;
            biggest_step_ms = biggest_step_ms.max(step_ms.abs());
            next = moved + PERIOD;
        }
        (latency, biggest_step_ms)
    }

    #[test]
    fn ticks_lock_just_after_the_frames_whatever_the_starting_phase() {
        for offset in [0.1, 2.0, 4.9, 5.1, 7.5, 9.9] {
            let (latency, step) = locked_latency_ms(offset, 300);
            assert!(
                (latency - LOCK_LATENCY_MS).abs() < 0.02,
                "offset {offset} ms: latency {latency} ms after 300 ticks"
            );
            assert!(step <= LOCK_STEP_MS + 1e-9, "offset {offset} ms: a deadline moved {step} ms in one tick");
        }
    }

    #[test]
    fn a_stale_or_impossible_latency_leaves_the_deadline_alone() {
        let next = Instant::now() + PERIOD;
        assert_eq!(phase_lock(next, -1.0), next);
        assert_eq!(phase_lock(next, 1e6), next);
        assert_eq!(phase_lock(next, f64::NAN), next);
    }
}
