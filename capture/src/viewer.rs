//! The viewers' snapshot, built off the loop.
//!
//! Every [`PUBLISH_EVERY`] ticks the loop copies what viewers need into a fixed-size
//! [`LoopView`] (joint positions, phase, progress, the timestamps of the hand frame that drove
//! the state) and offers it on a bounded channel with `try_send`: no allocation, no lock, and a
//! viewer thread that has fallen behind just misses a view. The `viewer` thread computes the
//! body poses on its own copy of the model (forward kinematics, [`sim::RelocateEnv::show_pose`]),
//! formats the status text, attaches the newest loop timing and publishes the [`Snapshot`] the
//! websocket and `/api/status` read, through an [`ArcSwap`].

use std::sync::Arc;
use std::sync::mpsc::{Receiver, SyncSender, TrySendError};

use arc_swap::ArcSwap;
use serde::Serialize;
use sim::{AdroitModel, InitState, NQ, RelocateEnv};

use crate::loop_stats::LoopStats;
use crate::pipeline::{EpisodeProgress, Phase, ResetMode, TeleopStatus};

/// Offer a view every this many ticks (≈ 33 Hz).
pub const PUBLISH_EVERY: u64 = 3;
/// Views the channel holds before the loop drops them.
const CHANNEL_DEPTH: usize = 2;

/// The hand frame that drove a state: its id and its two clocks.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Default)]
pub struct FrameTimes {
    /// The device's frame id.
    pub frame_id: u64,
    /// When the frame reached the host (the daemon's monotonic clock, µs; see
    /// [`clock::Clock::now_us`]).
    pub host_time_us: i64,
    /// The device's own timestamp, µs (a replay's recorded device time).
    pub device_time_us: i64,
}

/// What the loop hands the viewer thread: copied, never allocated, on the loop.
#[derive(Debug, Clone)]
pub struct LoopView {
    /// Ticks so far.
    pub ticks: u64,
    /// When the tick that produced this state started (monotonic µs).
    pub tick_host_us: i64,
    /// Episode phase.
    pub phase: Phase,
    /// Mode of the current/last reset (`None` before any).
    pub mode: Option<ResetMode>,
    /// Initial state of the current/last episode (shared: the loop replaces it on reset).
    pub init: Arc<InitState>,
    /// The corrective-queue entry the armed or recorded episode answers.
    pub queue_entry: Option<i64>,
    /// The saved demo the armed or recorded episode records again.
    pub rerecord_of: Option<i64>,
    /// Episode progress.
    pub progress: EpisodeProgress,
    /// Reward of the last recorded step.
    pub reward: f64,
    /// Ball–target distance now, m.
    pub obj_target_m: f64,
    /// Whether a hand is tracked.
    pub hand_tracked: bool,
    /// The teleop's state.
    pub hand_status: TeleopStatus,
    /// Frames received since start.
    pub frames: u64,
    /// The source has ended.
    pub source_ended: bool,
    /// The newest hand frame applied, if any.
    pub frame: Option<FrameTimes>,
    /// All 36 joint positions.
    pub qpos: [f64; NQ],
    /// The ball's world position as the simulation reports it (the observation's), m.
    pub obj_pos: [f64; 3],
    /// Whether the loop thread runs under `SCHED_FIFO`.
    pub realtime: bool,
}

/// What the page and `/api/status` show.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Snapshot {
    /// Episode phase.
    pub phase: Phase,
    /// Mode of the current/last reset.
    pub mode: String,
    /// Initial state of the current/last episode.
    pub init: InitState,
    /// The corrective-queue entry the current/last episode answers.
    pub queue_entry: Option<i64>,
    /// The saved demo the current/last episode records again.
    pub rerecord_of: Option<i64>,
    /// Episode progress.
    pub progress: EpisodeProgress,
    /// More than 25 goal steps so far.
    pub success: bool,
    /// Reward of the last recorded step.
    pub reward: f64,
    /// Distance ball–target now, m.
    pub obj_target_m: f64,
    /// Whether a hand is tracked.
    pub hand_tracked: bool,
    /// Teleop status text.
    pub hand_status: String,
    /// Where frames come from.
    pub source: String,
    /// Frames received since start.
    pub frames: u64,
    /// The source has ended (replay without --loop).
    pub source_ended: bool,
    /// When the tick that produced this state started (monotonic µs, the clock `ping` answers
    /// with).
    pub state_host_us: i64,
    /// The hand frame that drove this state (`null` before the first).
    pub frame: Option<FrameTimes>,
    /// Timing.
    pub stats: LoopStats,
    /// Body poses, model body order: x, y, z, qw, qx, qy, qz (rounded to 1e-5: 10 µm).
    pub bodies: Vec<[f64; 7]>,
}

/// The loop's end of the viewer channel.
#[derive(Debug, Clone)]
pub struct ViewSender {
    tx: SyncSender<LoopView>,
}

impl ViewSender {
    /// Offers a view; dropped (never waited for) when the viewer is behind or gone.
    pub fn offer(&self, view: LoopView) {
        match self.tx.try_send(view) {
            Ok(()) | Err(TrySendError::Full(_)) | Err(TrySendError::Disconnected(_)) => {}
        }
    }
}

/// Builds snapshots from views (the viewer thread's state; usable directly in tests).
pub struct SnapshotBuilder {
    env: RelocateEnv,
    source: String,
}

impl SnapshotBuilder {
    /// A builder with its own copy of `model`, for frames from `source`.
    pub fn new(model: &AdroitModel, source: String) -> Self {
        SnapshotBuilder { env: RelocateEnv::new(model), source }
    }

    /// The snapshot of `view` with loop timing `stats`. A view whose pose the simulator refuses
    /// (non-finite joints) keeps the bodies empty rather than failing.
    pub fn build(&mut self, view: &LoopView, stats: LoopStats) -> Snapshot {
        let bodies = match self.env.show_pose(view.init.obj_pos, view.init.target_pos, &view.qpos) {
            Ok(()) => self.env.body_poses_with_ball(view.obj_pos),
            Err(_) => Vec::new(),
        };
        Snapshot {
            phase: view.phase,
            mode: view.mode.map_or("free", ResetMode::as_str).to_string(),
            init: (*view.init).clone(),
            queue_entry: view.queue_entry,
            rerecord_of: view.rerecord_of,
            progress: view.progress,
            success: view.progress.success(),
            reward: view.reward,
            obj_target_m: view.obj_target_m,
            hand_tracked: view.hand_tracked,
            hand_status: view.hand_status.to_string(),
            source: self.source.clone(),
            frames: view.frames,
            source_ended: view.source_ended,
            state_host_us: view.tick_host_us,
            frame: view.frame,
            stats: LoopStats { realtime: view.realtime, ..stats },
            bodies,
        }
    }
}

/// Starts the `viewer` thread: it publishes a snapshot of every view the loop offers into
/// `snapshot`, with the newest figures from `stats`. It ends when the loop drops its sender.
pub fn spawn(
    model: &AdroitModel,
    source: String,
    snapshot: Arc<ArcSwap<Snapshot>>,
    stats: Arc<ArcSwap<LoopStats>>,
) -> std::io::Result<(ViewSender, std::thread::JoinHandle<()>)> {
    let (tx, rx) = std::sync::mpsc::sync_channel(CHANNEL_DEPTH);
    let mut builder = SnapshotBuilder::new(model, source);
    let handle = std::thread::Builder::new()
        .name("viewer".into())
        .spawn(move || publish(rx, &mut builder, &snapshot, &stats))?;
    Ok((ViewSender { tx }, handle))
}

fn publish(rx: Receiver<LoopView>, builder: &mut SnapshotBuilder, out: &ArcSwap<Snapshot>, stats: &ArcSwap<LoopStats>) {
    while let Ok(view) = rx.recv() {
        out.store(Arc::new(builder.build(&view, **stats.load())));
    }
}
