//! The real-time loop: a dedicated thread that owns the simulation and ticks every 10 ms.
//!
//! It never blocks on I/O, the network or a lock a request handler can hold: commands arrive on a
//! channel it polls with `try_recv`, replies go back on `oneshot`s, hand frames arrive on a channel
//! from the source thread, step records leave on a channel to the recorder thread, and a
//! fixed-size view of the state goes to the viewer thread every third tick
//! ([`crate::viewer`], which builds the snapshot off the loop). A tick in the `free` or `armed`
//! phase allocates nothing ([`crate::alloc_count`] counts it); recording allocates the step
//! record it hands the recorder.

use std::sync::Arc;
use std::sync::mpsc::{Receiver, Sender, TryRecvError};
use std::time::{Duration, Instant};

use arc_swap::ArcSwap;
use retarget::HandFrame;
use serde::Serialize;
use sim::InitState;
use tokio::sync::oneshot;

use crate::calibrate::{MeasureError, Measurement};
use crate::clock;
use crate::loop_stats::{OVERRUN_MS, StatsSender, TickSample};
use crate::pipeline::{Pipeline, PipelineError, StepRecord, StopReason, TickEvent};
use crate::shutdown::Shutdown;
pub use crate::viewer::PUBLISH_EVERY;
use crate::viewer::{LoopView, SnapshotBuilder, ViewSender};
use protocol::{
    CalibrationRecord, CommandResult, DemoRecord, EpisodeProgress, EpisodeResult, FrameTimes, LoopStats, Phase,
    ResetMode, State, SystemTag,
};

/// The loop period: 100 Hz, one env step (5 × 2 ms of MuJoCo) per tick.
pub const PERIOD: Duration = Duration::from_millis(10);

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
    /// A calibration is in use from now on.
    Calibrated(Box<CalibrationRecord>),
}

impl LoopReply {
    /// What the control protocol answers (`docs/protocol.md`).
    pub fn into_result(self) -> CommandResult {
        let episode = |e| CommandResult::Episode(e);
        match self {
            LoopReply::Armed { mode, init } => episode(EpisodeResult::Armed { mode, init }),
            LoopReply::Recording => episode(EpisodeResult::Recording),
            LoopReply::Stopped { steps, success } => episode(EpisodeResult::Stopped { steps, success }),
            LoopReply::Saved(demo) => episode(EpisodeResult::Free { demo: Some(demo), discarded: false }),
            LoopReply::Discarded { episode: discarded } => episode(EpisodeResult::Free { demo: None, discarded }),
            LoopReply::Calibrated(record) => CommandResult::Calibrated { calibration: *record },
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
    /// Calibrating while recording would change the mapping mid-episode.
    #[error("cannot calibrate while recording: stop first")]
    CalibrateWhileRecording,
    /// A calibration is being measured already.
    #[error("a calibration is already being measured")]
    AlreadyCalibrating,
    /// The measurement or the calibration failed; the one in use is unchanged.
    #[error("calibration failed: {0}")]
    Calibration(#[from] MeasureError),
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
        /// The saved demo this episode records again (same initial state), if any.
        rerecord_of: Option<i64>,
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
    /// Measure a calibration from the next `frames` frames (the hand held neutral) and use it.
    Calibrate {
        /// Frames to average.
        frames: usize,
        /// Reply (once measured, up to [`crate::calibrate::GIVE_UP_TICKS`] ticks later).
        reply: Reply,
    },
    /// Use a calibration handed in.
    SetCalibration {
        /// The calibration, validated by the caller.
        record: Box<CalibrationRecord>,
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
    /// The demo this episode records again, if any.
    pub rerecord_of: Option<i64>,
    /// Wall time at start, µs.
    pub wall_time_us: i64,
    /// Where the frames come from.
    pub source: String,
}

impl EpisodeStart {
    /// The tags that say where the episode came from: [`SystemTag::Queue`] (answers
    /// corrective-queue entry N), [`SystemTag::Rerecord`] (records demo D's initial state again).
    pub fn origin_tags(&self) -> Vec<String> {
        let queue = self.queue_entry.map(SystemTag::Queue);
        let again = self.rerecord_of.map(SystemTag::Rerecord);
        queue.into_iter().chain(again).map(String::from).collect()
    }
}

/// Handles the web side holds.
#[derive(Clone)]
pub struct LoopHandle {
    /// Command channel.
    pub commands: Sender<LoopCommand>,
    /// Latest snapshot.
    pub snapshot: Arc<ArcSwap<State>>,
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
/// the recorder's and the viewer's channels close with it. Each tick's timing goes to `stats`
/// (summarised off the loop, see [`crate::loop_stats`]); every [`PUBLISH_EVERY`] ticks a view
/// goes to `viewer`.
#[allow(clippy::too_many_arguments)]
pub fn run_loop(
    mut pipeline: Pipeline,
    commands: Receiver<LoopCommand>,
    frames: Receiver<Option<HandFrame>>,
    recorder: Sender<RecorderMsg>,
    viewer: ViewSender,
    source: String,
    shutdown: Shutdown,
    stats: StatsSender,
) {
    let mut mode: Option<ResetMode> = None;
    let mut queue_entry = None;
    let mut rerecord_of = None;
    let mut init = Arc::new(pipeline.init_state().clone());
    let mut frames_seen = 0u64;
    let mut last_frame: Option<FrameTimes> = None;
    let mut source_ended = false;
    let mut ticks = 0u64;
    // When the current tick was due; ticks run on a 10 ms grid from the first.
    let mut deadline = Instant::now();
    let mut last_tick: Option<Instant> = None;
    let mut measuring: Option<(Measurement, Reply)> = None;
    loop {
        let tick_start = Instant::now();
        let allocs_before = crate::alloc_count::thread_allocs();
        let period_ms = last_tick.map(|t| tick_start.duration_since(t).as_secs_f64() * 1e3);
        last_tick = Some(tick_start);
        // A tick that starts late (the previous one overran, or the thread woke late) is an
        // overrun; the deadlines it missed are skipped, keeping the grid and its phase against
        // the frame source.
        let late = tick_start > deadline + Duration::from_secs_f64(OVERRUN_MS / 1e3);
        let mut next = deadline + PERIOD;
        while next <= tick_start {
            next += PERIOD;
        }
        if shutdown.is_shutdown() {
            return;
        }
        // Commands.
        loop {
            match commands.try_recv() {
                Err(TryRecvError::Disconnected) => return,
                Ok(LoopCommand::Calibrate { frames, reply }) => {
                    if measuring.is_some() {
                        let _ = reply.send(Err(LoopError::AlreadyCalibrating));
                    } else if pipeline.phase() == Phase::Recording {
                        let _ = reply.send(Err(LoopError::CalibrateWhileRecording));
                    } else if let Some(c) = pipeline.calibrator() {
                        measuring = Some((Measurement::new(c, frames), reply));
                    } else {
                        let _ = reply.send(Err(MeasureError::NotCalibratable.into()));
                    }
                }
                Ok(cmd) => {
                    handle(cmd, &mut pipeline, &recorder, &mut mode, (&mut queue_entry, &mut rerecord_of), &source);
                    if *init != *pipeline.init_state() {
                        init = Arc::new(pipeline.init_state().clone());
                    }
                }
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
        if let Some(l) = latency_ms {
            next = phase_lock(next, l);
        }
        if let Some(f) = &newest {
            last_frame = Some(FrameTimes {
                frame_id: f.frame_id,
                host_time_us: f.host_time_us,
                device_time_us: f.device_time_us,
            });
        }
        if let Some((m, _)) = &mut measuring
            && let Some(outcome) = m.tick(newest.as_ref(), clock::wall_us())
            && let Some((_, reply)) = measuring.take()
        {
            let _ = reply.send(match outcome {
                Err(e) => Err(e.into()),
                // Recording started while the hand was held still: the mapping stays as it was.
                Ok(_) if pipeline.phase() == Phase::Recording => Err(LoopError::CalibrateWhileRecording),
                Ok(record) => {
                    pipeline.set_calibration(record.calibration.clone());
                    Ok(LoopReply::Calibrated(Box::new(record)))
                }
            });
        }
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
            viewer.offer(view_of(
                &pipeline,
                ticks,
                now_us,
                mode,
                (queue_entry, rerecord_of),
                &init,
                frames_seen,
                source_ended,
                last_frame,
                stats.realtime,
            ));
        }
        // The frame is dropped here, inside the counted work (a free, not an allocation).
        drop(newest);
        let allocs = match (allocs_before, crate::alloc_count::thread_allocs()) {
            (Some(a), Some(b)) => Some(u32::try_from(b.saturating_sub(a)).unwrap_or(u32::MAX)),
            _ => None,
        };
        stats.send(TickSample {
            period_ms,
            latency_ms,
            work_us: tick_start.elapsed().as_secs_f64() * 1e6,
            overrun: late,
            allocs,
        });
        crate::realtime::sleep_until(next);
        deadline = next;
    }
}

/// The view of the pipeline the viewer thread turns into a snapshot (copies only: the initial
/// state is shared).
#[allow(clippy::too_many_arguments)]
fn view_of(
    p: &Pipeline,
    ticks: u64,
    tick_host_us: i64,
    mode: Option<ResetMode>,
    (queue_entry, rerecord_of): (Option<i64>, Option<i64>),
    init: &Arc<InitState>,
    frames: u64,
    source_ended: bool,
    frame: Option<FrameTimes>,
    realtime: bool,
) -> LoopView {
    let env = p.env();
    let mut qpos = [0.0; sim::NQ];
    qpos.copy_from_slice(env.qpos());
    LoopView {
        ticks,
        tick_host_us,
        phase: p.phase(),
        mode,
        init: init.clone(),
        queue_entry,
        rerecord_of,
        progress: p.progress(),
        reward: p.last_reward(),
        obj_target_m: env.obj_target_m(),
        hand_tracked: p.teleop_output().tracked,
        hand_status: p.teleop_output().status.clone(),
        frames,
        source_ended,
        frame,
        qpos,
        obj_pos: env.obj_pos_m(),
        realtime,
    }
}

/// The snapshot viewers see before the loop's first view: the pipeline as it starts.
pub fn initial_snapshot(p: &Pipeline, model: &sim::AdroitModel, source: &str) -> State {
    let init = Arc::new(p.init_state().clone());
    let view = view_of(p, 0, clock::now_us(), None, (None, None), &init, 0, false, None, false);
    SnapshotBuilder::new(model, source.to_string()).build(&view, LoopStats::default())
}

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

fn handle(
    cmd: LoopCommand,
    p: &mut Pipeline,
    recorder: &Sender<RecorderMsg>,
    mode: &mut Option<ResetMode>,
    (queue_entry, rerecord_of): (&mut Option<i64>, &mut Option<i64>),
    source: &str,
) {
    match cmd {
        LoopCommand::Reset { init, mode: m, queue_entry: q, rerecord_of: again, reply } => {
            let r = p.arm(init.clone()).map(|_| {
                *mode = Some(m);
                *queue_entry = q;
                *rerecord_of = again;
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
                        rerecord_of: *rerecord_of,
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
        LoopCommand::SetCalibration { record, reply } => {
            let r = if p.phase() == Phase::Recording {
                Err(LoopError::CalibrateWhileRecording)
            } else if p.set_calibration(record.calibration.clone()) {
                Ok(LoopReply::Calibrated(record))
            } else {
                Err(MeasureError::NotCalibratable.into())
            };
            let _ = reply.send(r);
        }
        // `run_loop` takes these itself (a measurement spans ticks); none reaches here.
        LoopCommand::Calibrate { reply, .. } => {
            let _ = reply.send(Err(LoopError::AlreadyCalibrating));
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
