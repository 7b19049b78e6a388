//! Loop timing, measured on the loop and summarised off it: each tick sends one [`TickSample`]
//! (a few numbers, no allocation) on a bounded channel to the `loop-stats` thread, which keeps
//! rolling windows, publishes [`LoopStats`] for the snapshot through an [`ArcSwap`], and can
//! keep every sample of a run for `dexrec bench --loop` ([`StatsRun`]).

use std::sync::Arc;
use std::sync::mpsc::{Receiver, SyncSender, TrySendError};

use arc_swap::ArcSwap;
use protocol::LoopStats;
use serde::Serialize;

/// Samples the channel holds before the loop drops them (the stats thread fell behind).
const CHANNEL_DEPTH: usize = 4096;
/// Ticks in a rolling window (10 s at 100 Hz).
const WINDOW: usize = 1000;
/// Recompute the published figures every this many ticks.
const PUBLISH_EVERY: u64 = 10;
/// A tick that starts this late (ms after its deadline) is an overrun.
pub const OVERRUN_MS: f64 = 2.0;

/// One tick, as the loop measured it.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct TickSample {
    /// Time since the previous tick started, ms (`None` for the first tick).
    pub period_ms: Option<f64>,
    /// Time from the newest frame's arrival to this tick's control, ms (`None` without a
    /// new frame).
    pub latency_ms: Option<f64>,
    /// Work of the tick (commands, retarget, step, record), µs.
    pub work_us: f64,
    /// The tick started more than [`OVERRUN_MS`] after its deadline (the one before overran, or
    /// the thread woke late).
    pub overrun: bool,
    /// Heap allocations the loop thread made during the tick's work (`None` without
    /// [`crate::alloc_count::CountingAlloc`]).
    pub allocs: Option<u32>,
}

/// The loop's side of the stats channel.
#[derive(Debug, Clone)]
pub struct StatsSender {
    tx: SyncSender<TickSample>,
    /// The newest figures (read by the loop for its snapshots: a lock-free load).
    pub published: Arc<ArcSwap<LoopStats>>,
    /// Whether the loop thread got `SCHED_FIFO` (set by the thread that runs the loop).
    pub realtime: bool,
}

impl StatsSender {
    /// The same sender, reporting `realtime`.
    pub fn with_realtime(mut self, realtime: bool) -> Self {
        self.realtime = realtime;
        self
    }

    /// Sends a tick's sample without blocking or allocating; dropped when the stats thread is
    /// behind or gone.
    pub fn send(&self, sample: TickSample) {
        match self.tx.try_send(sample) {
            Ok(()) | Err(TrySendError::Full(_)) | Err(TrySendError::Disconnected(_)) => {}
        }
    }
}

/// Every sample of a run, returned by the stats thread when the loop ends (with `keep_all`).
#[derive(Debug, Clone, Default)]
pub struct StatsRun {
    /// The samples in tick order.
    pub samples: Vec<TickSample>,
}

/// Quantiles of a run.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct RunSummary {
    /// Ticks measured.
    pub ticks: usize,
    /// Period median, 99th percentile and maximum, ms.
    pub period_p50_ms: f64,
    /// See above.
    pub period_p99_ms: f64,
    /// See above.
    pub period_max_ms: f64,
    /// Ticks that started more than [`OVERRUN_MS`] late.
    pub overruns: usize,
    /// Frame-to-control latency median and 99th percentile, ms.
    pub latency_p50_ms: f64,
    /// See above.
    pub latency_p99_ms: f64,
    /// Work per tick median and 99th percentile, µs.
    pub work_p50_us: f64,
    /// See above.
    pub work_p99_us: f64,
    /// Ticks that allocated on the heap, and the most allocations in one tick (`None` when
    /// allocations are not counted).
    pub allocating_ticks: Option<usize>,
    /// See above.
    pub allocs_max: Option<u32>,
}

impl StatsRun {
    /// The run's quantiles (zeros for an empty run).
    pub fn summary(&self) -> RunSummary {
        let periods: Vec<f64> = self.samples.iter().filter_map(|s| s.period_ms).collect();
        let latencies: Vec<f64> = self.samples.iter().filter_map(|s| s.latency_ms).collect();
        let work: Vec<f64> = self.samples.iter().map(|s| s.work_us).collect();
        let (p50, p99, pmax) = quantiles(&periods);
        let (l50, l99, _) = quantiles(&latencies);
        let (w50, w99, _) = quantiles(&work);
        RunSummary {
            ticks: self.samples.len(),
            period_p50_ms: p50,
            period_p99_ms: p99,
            period_max_ms: pmax,
            overruns: self.samples.iter().filter(|s| s.overrun).count(),
            latency_p50_ms: l50,
            latency_p99_ms: l99,
            work_p50_us: w50,
            work_p99_us: w99,
            allocating_ticks: counted(&self.samples)
                .then(|| self.samples.iter().filter(|s| s.allocs > Some(0)).count()),
            allocs_max: self.samples.iter().filter_map(|s| s.allocs).max(),
        }
    }
}

/// Whether the samples carry allocation counts.
fn counted(samples: &[TickSample]) -> bool {
    samples.iter().any(|s| s.allocs.is_some())
}

/// (median, 99th percentile, maximum) of `values` (zeros when empty).
pub fn quantiles(values: &[f64]) -> (f64, f64, f64) {
    if values.is_empty() {
        return (0.0, 0.0, 0.0);
    }
    let mut v = values.to_vec();
    v.sort_by(f64::total_cmp);
    let q = |p: f64| v[((v.len() - 1) as f64 * p).round() as usize];
    (q(0.5), q(0.99), v[v.len() - 1])
}

/// Rolling window of durations for percentiles.
struct Window {
    values: Vec<f64>,
    next: usize,
}

impl Window {
    fn new(n: usize) -> Self {
        Window { values: Vec::with_capacity(n), next: 0 }
    }
    fn push(&mut self, v: f64) {
        if self.values.len() < self.values.capacity() {
            self.values.push(v);
        } else {
            self.values[self.next] = v;
            self.next = (self.next + 1) % self.values.len();
        }
    }
    fn quantiles(&self) -> (f64, f64, f64) {
        quantiles(&self.values)
    }
}

/// Starts the `loop-stats` thread. With `keep_all` it keeps every sample and returns them when
/// the loop's sender is dropped.
pub fn spawn(keep_all: bool) -> std::io::Result<(StatsSender, std::thread::JoinHandle<StatsRun>)> {
    let (tx, rx) = std::sync::mpsc::sync_channel(CHANNEL_DEPTH);
    let published = Arc::new(ArcSwap::from_pointee(LoopStats::default()));
    let out = published.clone();
    let handle = std::thread::Builder::new().name("loop-stats".into()).spawn(move || summarise(rx, out, keep_all))?;
    Ok((StatsSender { tx, published, realtime: false }, handle))
}

fn summarise(rx: Receiver<TickSample>, out: Arc<ArcSwap<LoopStats>>, keep_all: bool) -> StatsRun {
    let (mut periods, mut latencies, mut work) = (Window::new(WINDOW), Window::new(WINDOW), Window::new(WINDOW));
    let mut allocating = Window::new(WINDOW);
    let mut stats = LoopStats::default();
    let mut run = StatsRun::default();
    while let Ok(s) = rx.recv() {
        if let Some(p) = s.period_ms {
            periods.push(p);
        }
        if let Some(l) = s.latency_ms {
            latencies.push(l);
        }
        work.push(s.work_us);
        if let Some(a) = s.allocs {
            allocating.push(if a > 0 { 1.0 } else { 0.0 });
        }
        stats.ticks += 1;
        stats.overruns += u64::from(s.overrun);
        if keep_all {
            run.samples.push(s);
        }
        if stats.ticks.is_multiple_of(PUBLISH_EVERY) {
            (stats.period_p50_ms, stats.period_p99_ms, stats.period_max_ms) = periods.quantiles();
            (stats.latency_p50_ms, stats.latency_p99_ms, _) = latencies.quantiles();
            (stats.work_p50_us, stats.work_p99_us, _) = work.quantiles();
            stats.allocating_ticks =
                (!allocating.values.is_empty()).then(|| allocating.values.iter().filter(|&&v| v > 0.0).count() as u64);
            out.store(Arc::new(stats));
        }
    }
    out.store(Arc::new(stats));
    run
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tick(period_ms: f64, latency_ms: f64, overrun: bool) -> TickSample {
        TickSample {
            period_ms: Some(period_ms),
            latency_ms: Some(latency_ms),
            work_us: 200.0,
            overrun,
            allocs: Some(0),
        }
    }

    #[test]
    fn the_stats_thread_publishes_windows_and_returns_the_whole_run() {
        let (tx, handle) = spawn(true).unwrap();
        let published = tx.published.clone();
        for i in 0..200 {
            tx.send(tick(10.0 + if i == 150 { 5.0 } else { 0.0 }, 0.5, i == 150));
        }
        drop(tx);
        let run = handle.join().unwrap();
        let stats = **published.load();
        assert_eq!((stats.ticks, stats.overruns), (200, 1));
        assert_eq!((stats.period_p50_ms, stats.period_max_ms), (10.0, 15.0));
        let s = run.summary();
        assert_eq!((s.ticks, s.overruns, s.period_max_ms, s.latency_p50_ms), (200, 1, 15.0, 0.5));
        assert_eq!(s.period_p99_ms, 10.0, "one late tick in 200 is above the 99th percentile");
    }
}
