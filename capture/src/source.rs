//! Hand sources behind one interface: the LeapC device (cargo feature `leap`) and MCAP replay.
//!
//! A source is pulled by its own thread (see the daemon); `next_frame` may block up to the
//! timeout it is given. Every frame carries the device timestamp and the host monotonic time at
//! which it was received ([`crate::clock`]).

#[cfg(feature = "leap")]
pub mod leap;
pub mod replay;

use std::sync::mpsc::Sender;
use std::time::Duration;

use retarget::HandFrame;

use crate::shutdown::Shutdown;

/// What a source produced.
#[derive(Debug, Clone, PartialEq)]
pub enum SourceEvent {
    /// A tracking frame (possibly with no hands).
    Frame(HandFrame),
    /// Nothing within the timeout; the source is still alive.
    Idle,
    /// The source is exhausted (end of a recording).
    End,
}

/// Why a source failed.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum SourceError {
    /// The binary was built without LeapC support.
    #[error(
        "this dexrec was built without LeapMotion support: install the Ultraleap Gemini SDK (libLeapC.so, \
         e.g. /usr/share/doc/ultraleap-hand-tracking-service), then rebuild with \
         `LEAPSDK_LIB_PATH=<dir with libLeapC.so> cargo build --release --features leap`"
    )]
    LeapNotBuilt,
    /// The LeapC service reported an error.
    #[error("LeapMotion: {0} (is the Ultraleap tracking service running? `systemctl status ultraleap-hand-tracking`)")]
    Leap(String),
    /// A recording could not be read.
    #[error("{0}")]
    Recording(String),
}

/// A producer of hand frames.
pub trait HandSource: Send {
    /// The next event, waiting at most `timeout`.
    fn next_frame(&mut self, timeout: Duration) -> Result<SourceEvent, SourceError>;
    /// One line saying what this source is, for logs and the status page.
    fn describe(&self) -> String;
}

/// Opens the LeapMotion device (or says why it cannot).
pub fn open_leap() -> Result<Box<dyn HandSource>, SourceError> {
    #[cfg(feature = "leap")]
    {
        Ok(Box::new(leap::LeapSource::open()?))
    }
    #[cfg(not(feature = "leap"))]
    {
        Err(SourceError::LeapNotBuilt)
    }
}

/// The frame source thread's body: pulls `source` and forwards each frame to the loop until
/// `shutdown`, the loop's end, or the source's; the end (or a failure, logged) is announced
/// with `None`.
pub fn forward_frames(source: &mut dyn HandSource, to_loop: &Sender<Option<HandFrame>>, shutdown: &Shutdown) {
    while !shutdown.is_shutdown() {
        match source.next_frame(Duration::from_millis(100)) {
            Ok(SourceEvent::Frame(f)) => {
                if to_loop.send(Some(f)).is_err() {
                    return;
                }
            }
            Ok(SourceEvent::Idle) => {}
            Ok(SourceEvent::End) => {
                let _ = to_loop.send(None);
                return;
            }
            Err(e) => {
                tracing::error!("hand source failed: {e}");
                let _ = to_loop.send(None);
                return;
            }
        }
    }
}
