//! Headless replay: the daemon's pipeline driven by a recording's frames on a simulated clock.
//!
//! Tick k happens at device time t0 + k·10 ms and sees the newest frame with a device time at or
//! before it — what the real-time loop sees when the source keeps pace. Host times in the episode
//! are those tick times; wall times are the given clock's reading at the start plus the same
//! simulated elapsed time. So the same recording with the same clock gives the same episode, and
//! the same MCAP file, byte for byte (a [`clock::FixedClock`] makes that repeatable).

use clock::Clock;
use recordings::{EndReason, Episode, EpisodeEnd, EpisodeMeta};
use retarget::{HandFrame, RetargetConfig};
use serde::Serialize;
use sim::{AdroitModel, InitState};

use crate::CaptureError;
use crate::pipeline::{Pipeline, PipelineConfig, TickEvent};
use crate::teleop::RetargetTeleop;

/// What a headless replay produced.
#[derive(Debug, Clone, Serialize)]
pub struct ReplaySummary {
    /// Frames in the recording.
    pub frames: usize,
    /// Env steps run.
    pub steps: usize,
    /// Steps with the goal achieved.
    pub goal_steps: usize,
    /// More than 25 goal steps.
    pub success: bool,
    /// Ball–target distance at the end, m.
    pub final_obj_target_m: f64,
    /// Ball height at the end, m.
    pub final_obj_z_m: f64,
    /// Sum of rewards.
    #[serde(rename = "return")]
    pub total_return: f64,
}

/// Runs the pipeline over `frames` from `init`; returns the episode (frames, steps, end). The
/// episode's wall times start at `clock`'s wall time.
pub fn replay(
    model: &AdroitModel,
    frames: &[HandFrame],
    init: &InitState,
    retarget: RetargetConfig,
    source: &str,
    clock: &dyn Clock,
) -> Result<(Episode, ReplaySummary), CaptureError> {
    if frames.is_empty() {
        return Err(CaptureError::NoFrames);
    }
    let mut frames = frames.to_vec();
    frames.sort_by_key(|f| f.device_time_us);
    let teleop = RetargetTeleop::new(model, retarget)?;
    let mut p = Pipeline::new(
        model,
        Box::new(teleop),
        PipelineConfig { auto_stop_goal_steps: None, max_steps: None },
        init.clone(),
    )?;
    p.arm(init.clone())?;
    p.start()?;
    let t0 = frames[0].device_time_us;
    let t_end = frames[frames.len() - 1].device_time_us;
    let wall0 = clock.wall_us();
    let wall = |t: i64| wall0 + (t - t0);
    let (mut steps, mut seen) = (Vec::new(), Vec::new());
    let mut next = 0;
    let mut k: i64 = 0;
    loop {
        let t = t0 + k * 10_000;
        if t > t_end {
            break;
        }
        let mut newest = None;
        while next < frames.len() && frames[next].device_time_us <= t {
            seen.push(frames[next].clone());
            newest = Some(next);
            next += 1;
        }
        match p.tick(newest.map(|i| &frames[i]), t, wall(t)) {
            TickEvent::Recorded(rec) | TickEvent::RecordedAndStopped(rec, _) => steps.push(*rec),
            TickEvent::Idle => {}
        }
        k += 1;
    }
    let final_state = p.env().env_state();
    let t_stop = t0 + k * 10_000;
    let end = EpisodeEnd::from_steps(
        &steps,
        EndReason::Stopped,
        wall(t_stop),
        t_stop,
        Some(recordings::StepState::Relocate(final_state.clone())),
    );
    let meta = EpisodeMeta {
        format_version: recordings::EPISODE_FORMAT_VERSION,
        episode_id: String::new(),
        operator: "replay".into(),
        mode: "explicit".into(),
        task: sim::Task::Relocate,
        task_space: None,
        init_state: sim::TaskState::Relocate(init.clone()),
        hand_source: source.to_string(),
        start_wall_time_us: wall0,
        start_host_time_us: t0,
        tags: vec!["replay".into()],
        software_version: format!("dexrec {}", env!("CARGO_PKG_VERSION")),
    };
    let summary = ReplaySummary {
        frames: frames.len(),
        steps: steps.len(),
        goal_steps: end.goal_steps as usize,
        success: end.success,
        final_obj_target_m: p.env().obj_target_m(),
        final_obj_z_m: final_state.obj_pos[2],
        total_return: steps.iter().map(|s| s.reward).sum(),
    };
    Ok((Episode { meta, steps, frames: seen, end: Some(end), truncation: None }, summary))
}
