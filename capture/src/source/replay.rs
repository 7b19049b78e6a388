//! MCAP replay: the `/leap/frames` channel of a recording (raw-frame file or episode file),
//! paced in real time by device timestamps or as fast as the reader pulls, optionally looped.
//!
//! Each emitted frame gets the host receive time; looped passes shift device times and frame ids
//! by whole recording spans so both stay increasing.

use std::path::Path;
use std::time::{Duration, Instant};

use recordings::{FrameReader, ReadMode};
use retarget::HandFrame;

use super::{HandSource, SourceError, SourceEvent};
use crate::clock;

/// Replays recorded frames.
pub struct ReplaySource {
    frames: Vec<HandFrame>,
    next: usize,
    looping: bool,
    realtime: bool,
    passes: u64,
    started: Option<Instant>,
    span_us: i64,
    id_span: u64,
    name: String,
}

impl ReplaySource {
    /// Opens `path` (strict: a damaged file is refused with the reason).
    pub fn open(path: &Path, looping: bool, realtime: bool) -> Result<Self, SourceError> {
        let reader =
            FrameReader::open_with(path, ReadMode::Strict).map_err(|e| SourceError::Recording(e.to_string()))?;
        Self::from_frames(reader.into_frames(), looping, realtime, format!("replay of {}", path.display()))
    }

    /// Replays `frames` (sorted by device time here).
    pub fn from_frames(
        mut frames: Vec<HandFrame>,
        looping: bool,
        realtime: bool,
        name: String,
    ) -> Result<Self, SourceError> {
        if frames.is_empty() {
            return Err(SourceError::Recording(format!("{name}: the recording has no frames")));
        }
        frames.sort_by_key(|f| f.device_time_us);
        let first = frames[0].device_time_us;
        let last = frames[frames.len() - 1].device_time_us;
        // One nominal frame period after the last frame before the next pass starts.
        let span_us = (last - first) + ((last - first) / frames.len().max(2) as i64).max(1);
        let id_span = frames.iter().map(|f| f.frame_id).max().unwrap_or(0) + 1;
        Ok(ReplaySource { frames, next: 0, looping, realtime, passes: 0, started: None, span_us, id_span, name })
    }
}

impl HandSource for ReplaySource {
    fn next_frame(&mut self, timeout: Duration) -> Result<SourceEvent, SourceError> {
        if self.next >= self.frames.len() {
            if !self.looping {
                return Ok(SourceEvent::End);
            }
            self.next = 0;
            self.passes += 1;
        }
        let started = *self.started.get_or_insert_with(Instant::now);
        let f = &self.frames[self.next];
        let offset_us = (f.device_time_us - self.frames[0].device_time_us) + self.passes as i64 * self.span_us;
        if self.realtime {
            let due = started + Duration::from_micros(offset_us.max(0) as u64);
            let now = Instant::now();
            if due > now {
                let wait = due - now;
                std::thread::sleep(wait.min(timeout));
                if wait > timeout {
                    return Ok(SourceEvent::Idle);
                }
            }
        }
        let mut out = f.clone();
        out.device_time_us += self.passes as i64 * self.span_us;
        out.frame_id += self.passes * self.id_span;
        out.host_time_us = clock::now_us();
        self.next += 1;
        Ok(SourceEvent::Frame(out))
    }

    fn describe(&self) -> String {
        format!("{}{}", self.name, if self.looping { " (looping)" } else { "" })
    }
}
