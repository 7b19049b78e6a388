//! The real-time loop: a dedicated thread that owns the simulation and ticks every 10 ms.
//!
//! It never blocks on I/O, the network or a lock a request handler can hold: commands arrive on a
//! channel it polls with `try_recv`, replies go back on `oneshot`s, hand frames arrive on a channel
//! from the source thread, step records leave on a channel to the recorder thread, and the state
//! snapshot is published through an [`ArcSwap`] (lock-free for readers and the writer).

use std::sync::Arc;
use std::sync::mpsc::{Receiver, Sender, TryRecvError};
use std::time::{Duration, Instant};

use arc_swap::ArcSwap;
use retarget::HandFrame;
use serde::Serialize;
use sim::InitState;
use tokio::sync::oneshot;

use crate::clock;
pub use crate::loop_stats::LoopStats;
use crate::loop_stats::{OVERRUN_MS, StatsSender, TickSample};
use crate::pipeline::{EpisodeProgress, Phase, Pipeline, PipelineError, ResetMode, StepRecord, StopReason, TickEvent};
use crate::shutdown::Shutdown;
use recordings::DemoRecord;

/// The loop period: 100 Hz, one env step (5 × 2 ms of MuJoCo) per tick.
pub const PERIOD: Duration = Duration::from_millis(10);
/// Publish a snapshot every this many ticks (≈ 33 Hz).
pub const PUBLISH_EVERY: u64 = 3;

/// A reply channel for a command.
pub type Reply = oneshot::Sender<Result<LoopReply, LoopError>>;

/// What the loop (or, for save and discard, the recorder) did with a command.
#[derive(Debug, Clone, PartialEq)]
pub enum LoopReply {
    /// Reset to `init` and armed.
    Armed {
        /// How `init` was chosen.
        mode: ResetMode,
        /// The initial state.
        init: InitState,
    },
    /// Recording started.
    Recording,
    /// Recording stopped.
    Stopped {
        /// Steps recorded.
        steps: u64,
        /// Whether the episode counts as a success.
        success: bool,
    },
    /// The stopped episode was stored.
    Saved(Box<DemoRecord>),
    /// The stopped episode was thrown away (`episode`), or only the armed state was released.
    Discarded {
        /// Whether there was an episode to throw away.
        episode: bool,
    },
}

impl LoopReply {
    /// The JSON result the control protocol sends (`web/PROTOCOL.md`).
    pub fn to_json(&self) -> serde_json::Value {
        use serde_json::json;
        match self {
            LoopReply::Armed { mode, init } => json!({ "phase": "armed", "mode": mode, "init": init }),
            LoopReply::Recording => json!({ "phase": "recording" }),
            LoopReply::Stopped { steps, success } => json!({ "phase": "stopped", "steps": steps, "success": success }),
            LoopReply::Saved(demo) => json!({ "phase": "free", "demo": demo }),
            LoopReply::Discarded { episode: true } => json!({ "phase": "free", "discarded": true }),
            LoopReply::Discarded { episode: false } => json!({ "phase": "free" }),
        }
    }
}

/// Why the loop (or the recorder) refused a command.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum LoopError {
    /// The command does not fit the episode's phase.
    #[error(transparent)]
    Pipeline(#[from] PipelineError),
    /// Save outside `Stopped`.
    #[error("nothing to save: the episode is {phase:?}, not stopped")]
    NothingToSave {
        /// The phase it is in.
        phase: Phase,
    },
    /// Discard outside `Stopped` and `Armed`.
    #[error("nothing to discard: the episode is {phase:?}")]
    NothingToDiscard {
        /// The phase it is in.
        phase: Phase,
    },
    /// The recorder holds no ended episode to save or discard.
    #[error("no finished episode to {0}")]
    NoEpisode(&'static str),
    /// Writing the episode failed while recording; nothing was stored.
    #[error("the recording failed and was not saved: {0}")]
    RecordingFailed(String),
    /// The episode file could not be read back or stored.
    #[error("{0}")]
    Store(String),
    /// The loop or recorder thread is gone (shutting down).
    #[error("the {0} has stopped")]
    Stopped(&'static str),
    /// The loop or recorder dropped the reply channel.
    #[error("the {0} dropped the request")]
    Dropped(&'static str),
}

/// Commands from the web side.
#[derive(Debug)]
pub enum LoopCommand {
    /// Reset to an initial state and arm.
    Reset {
        /// Where to start.
        init: InitState,
        /// How it was chosen.
        mode: ResetMode,
        /// Corrective-queue entry this episode answers, if any.
        queue_entry: Option<i64>,
        /// Reply.
        reply: Reply,
    },
    /// Start recording.
    Start {
        /// Who records.
        operator: String,
        /// Reply.
        reply: Reply,
    },
    /// Stop recording.
    Stop {
        /// Reply.
        reply: Reply,
    },
    /// Save the stopped episode.
    Save {
        /// Extra tags.
        tags: Vec<String>,
        /// Reply (carries the demo record once stored).
        reply: Reply,
    },
    /// Discard the stopped episode.
    Discard {
        /// Reply.
        reply: Reply,
    },
}

/// Messages to the recorder thread.
#[derive(Debug)]
pub enum RecorderMsg {
    /// An episode begins.
    Begin {
        /// Episode metadata.
        meta: EpisodeStart,
    },
    /// A raw hand frame seen while recording.
    Frame(Box<HandFrame>),
    /// A recorded step.
    Step(Box<StepRecord>),
    /// Recording ended.
    End {
        /// Why.
        reason: StopReason,
        /// Final figures.
        progress: EpisodeProgress,
    },
    /// Store the ended episode.
    Save {
        /// Extra tags.
        tags: Vec<String>,
        /// Reply.
        reply: Reply,
    },
    /// Drop the ended episode.
    Discard {
        /// Reply.
        reply: Reply,
    },
}

/// What is known when recording starts.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct EpisodeStart {
    /// Who records.
    pub operator: String,
    /// How the initial state was chosen.
    pub mode: ResetMode,
    /// The initial state.
    pub init: InitState,
    /// Corrective-queue entry, if any.
    pub queue_entry: Option<i64>,
    /// Wall time at start, µs.
    pub wall_time_us: i64,
    /// Where the frames come from.
    pub source: String,
}

/// What the page and `/api/status` show, published by the loop.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Snapshot {
    /// Episode phase.
    pub phase: Phase,
    /// Mode of the current/last reset.
    pub mode: String,
    /// Initial state of the current/last episode.
    pub init: InitState,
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
    /// Timing.
    pub stats: LoopStats,
    /// Body poses, model body order: x, y, z, qw, qx, qy, qz (rounded to 1e-5: 10 µm).
    pub bodies: Vec<[f64; 7]>,
}

/// Handles the web side holds.
#[derive(Clone)]
pub struct LoopHandle {
    /// Command channel.
    pub commands: Sender<LoopCommand>,
    /// Latest snapshot.
    pub snapshot: Arc<ArcSwap<Snapshot>>,
}

impl LoopHandle {
    /// Sends a command built around a fresh reply channel and awaits the reply.
    pub async fn ask(&self, make: impl FnOnce(Reply) -> LoopCommand) -> Result<LoopReply, LoopError> {
        let (tx, rx) = oneshot::channel();
        self.commands.send(make(tx)).map_err(|_| LoopError::Stopped("real-time loop"))?;
        rx.await.map_err(|_| LoopError::Dropped("real-time loop"))?
    }
}

/// Runs the loop on the current thread until the shutdown signal or the command channel closes;
/// the recorder's channel closes with it. Each tick's timing goes to `stats` (summarised off
/// the loop, see [`crate::loop_stats`]); the snapshot carries the newest figures.
#[allow(clippy::too_many_arguments)]
pub fn run_loop(
    mut pipeline: Pipeline,
    commands: Receiver<LoopCommand>,
    frames: Receiver<Option<HandFrame>>,
    recorder: Sender<RecorderMsg>,
    snapshot: Arc<ArcSwap<Snapshot>>,
    source: String,
    shutdown: Shutdown,
    stats: StatsSender,
) {
    let mut mode: Option<ResetMode> = None;
    let mut queue_entry = None;
    let mut frames_seen = 0u64;
    let mut source_ended = false;
    let mut ticks = 0u64;
    let mut next = Instant::now() + PERIOD;
    let mut last_tick: Option<Instant> = None;
    let mut late = false;
    loop {
        let tick_start = Instant::now();
        let period_ms = last_tick.map(|t| tick_start.duration_since(t).as_secs_f64() * 1e3);
        last_tick = Some(tick_start);
        if shutdown.is_shutdown() {
            return;
        }
        // Commands.
        loop {
            match commands.try_recv() {
                Err(TryRecvError::Disconnected) => return,
                Ok(cmd) => handle(cmd, &mut pipeline, &recorder, &mut mode, &mut queue_entry, &source),
                Err(TryRecvError::Empty) => break,
            }
        }
        // Newest frame since the last tick; every frame goes to the recorder while recording.
        let mut newest = None;
        loop {
            match frames.try_recv() {
                Ok(Some(f)) => {
                    frames_seen += 1;
                    if pipeline.phase() == Phase::Recording {
                        let _ = recorder.send(RecorderMsg::Frame(Box::new(f.clone())));
                    }
                    newest = Some(f);
                }
                Ok(None) => source_ended = true,
                Err(_) => break,
            }
        }
        let now_us = clock::now_us();
        let latency_ms = newest.as_ref().filter(|f| f.host_time_us > 0).map(|f| (now_us - f.host_time_us) as f64 / 1e3);
        let event = pipeline.tick(newest.as_ref(), now_us, clock::wall_us());
        match event {
            TickEvent::Idle => {}
            TickEvent::Recorded(rec) => {
                let _ = recorder.send(RecorderMsg::Step(rec));
            }
            TickEvent::RecordedAndStopped(rec, reason) => {
                let _ = recorder.send(RecorderMsg::Step(rec));
                let _ = recorder.send(RecorderMsg::End { reason, progress: pipeline.progress() });
            }
        }
        if source_ended && pipeline.phase() == Phase::Recording && pipeline.stop().is_ok() {
            let _ = recorder.send(RecorderMsg::End { reason: StopReason::SourceEnded, progress: pipeline.progress() });
        }
        ticks += 1;
        if ticks.is_multiple_of(PUBLISH_EVERY) {
            let figures = LoopStats { realtime: stats.realtime, ..**stats.published.load() };
            snapshot.store(Arc::new(make_snapshot(&pipeline, mode, &source, frames_seen, source_ended, figures)));
        }
        stats.send(TickSample {
            period_ms,
            latency_ms,
            work_us: tick_start.elapsed().as_secs_f64() * 1e6,
            overrun: late,
        });
        // Sleep to the next deadline; a late tick counts as an overrun and re-anchors the clock.
        let now = Instant::now();
        late = now > next + Duration::from_secs_f64(OVERRUN_MS / 1e3);
        if late {
            next = now + PERIOD;
        } else {
            crate::realtime::sleep_until(next);
            next += PERIOD;
        }
    }
}

fn handle(
    cmd: LoopCommand,
    p: &mut Pipeline,
    recorder: &Sender<RecorderMsg>,
    mode: &mut Option<ResetMode>,
    queue_entry: &mut Option<i64>,
    source: &str,
) {
    match cmd {
        LoopCommand::Reset { init, mode: m, queue_entry: q, reply } => {
            let r = p.arm(init.clone()).map(|_| {
                *mode = Some(m);
                *queue_entry = q;
                LoopReply::Armed { mode: m, init }
            });
            let _ = reply.send(r.map_err(LoopError::from));
        }
        LoopCommand::Start { operator, reply } => {
            let r = match (p.start(), *mode) {
                (Err(e), _) => Err(e.into()),
                // Armed implies a reset, which set the mode.
                (Ok(()), None) => Err(LoopError::Pipeline(PipelineError::NotArmed)),
                (Ok(()), Some(mode)) => {
                    let meta = EpisodeStart {
                        operator,
                        mode,
                        init: p.init_state().clone(),
                        queue_entry: *queue_entry,
                        wall_time_us: clock::wall_us(),
                        source: source.to_string(),
                    };
                    let _ = recorder.send(RecorderMsg::Begin { meta });
                    Ok(LoopReply::Recording)
                }
            };
            let _ = reply.send(r);
        }
        LoopCommand::Stop { reply } => {
            let r = p.stop().map(|_| {
                let _ = recorder.send(RecorderMsg::End { reason: StopReason::User, progress: p.progress() });
                LoopReply::Stopped { steps: p.progress().steps, success: p.progress().success() }
            });
            let _ = reply.send(r.map_err(LoopError::from));
        }
        LoopCommand::Save { tags, reply } => {
            if p.phase() == Phase::Stopped {
                p.release();
                // The recorder stores the file and answers with the demo record.
                let _ = recorder.send(RecorderMsg::Save { tags, reply });
            } else {
                let _ = reply.send(Err(LoopError::NothingToSave { phase: p.phase() }));
            }
        }
        LoopCommand::Discard { reply } => {
            if p.phase() == Phase::Stopped {
                p.release();
                let _ = recorder.send(RecorderMsg::Discard { reply });
            } else if p.phase() == Phase::Armed {
                p.release();
                let _ = reply.send(Ok(LoopReply::Discarded { episode: false }));
            } else {
                let _ = reply.send(Err(LoopError::NothingToDiscard { phase: p.phase() }));
            }
        }
    }
}

/// Builds a snapshot of the pipeline.
pub fn make_snapshot(
    p: &Pipeline,
    mode: Option<ResetMode>,
    source: &str,
    frames: u64,
    source_ended: bool,
    stats: LoopStats,
) -> Snapshot {
    let env = p.env();
    let bodies = env
        .body_xpos()
        .iter()
        .zip(env.body_xquat())
        .map(|(x, q)| [x[0], x[1], x[2], q[0], q[1], q[2], q[3]].map(|v| (v * 1e5).round() / 1e5))
        .collect();
    Snapshot {
        phase: p.phase(),
        mode: mode.map_or("free", ResetMode::as_str).to_string(),
        init: p.init_state().clone(),
        progress: p.progress(),
        success: p.progress().success(),
        reward: p.last_reward(),
        obj_target_m: env.obj_target_m(),
        hand_tracked: p.teleop_output().tracked,
        hand_status: p.teleop_output().status.clone(),
        source: source.to_string(),
        frames,
        source_ended,
        stats,
        bodies,
    }
}
