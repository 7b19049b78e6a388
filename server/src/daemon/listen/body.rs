//! A request body that fails when its client stops sending: [`TimedBody`] errors after an idle
//! stretch with no bytes, and raises a flag the connection's service answers 408 from.

use std::future::Future;
use std::pin::Pin;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::task::{Context, Poll};
use std::time::Duration;

use axum::body::Bytes;
use http_body::{Body, Frame, SizeHint};
use hyper::body::Incoming;

/// Why a [`TimedBody`] failed.
#[derive(Debug, thiserror::Error)]
pub enum BodyError {
    /// The client sent nothing for the idle limit.
    #[error("the request body stalled: no bytes for {0:?}")]
    Stalled(Duration),
    /// The connection failed while the body was read.
    #[error(transparent)]
    Read(#[from] hyper::Error),
}

/// `Incoming` with an idle limit between the bytes that arrive.
pub struct TimedBody {
    inner: Incoming,
    idle: Duration,
    deadline: Option<Pin<Box<tokio::time::Sleep>>>,
    stalled: Arc<AtomicBool>,
}

impl TimedBody {
    /// Wraps `inner`; `stalled` is set when `idle` passes without a byte.
    pub fn new(inner: Incoming, idle: Duration, stalled: Arc<AtomicBool>) -> TimedBody {
        TimedBody { inner, idle, deadline: None, stalled }
    }
}

impl Body for TimedBody {
    type Data = Bytes;
    type Error = BodyError;

    fn poll_frame(self: Pin<&mut Self>, cx: &mut Context<'_>) -> Poll<Option<Result<Frame<Bytes>, BodyError>>> {
        let this = self.get_mut();
        match Pin::new(&mut this.inner).poll_frame(cx) {
            Poll::Ready(frame) => {
                // Bytes came: the idle stretch starts again at the next wait.
                this.deadline = None;
                Poll::Ready(frame.map(|r| r.map_err(BodyError::from)))
            }
            Poll::Pending => {
                let idle = this.idle;
                let deadline = this.deadline.get_or_insert_with(|| Box::pin(tokio::time::sleep(idle)));
                if deadline.as_mut().poll(cx).is_ready() {
                    this.stalled.store(true, Ordering::Release);
                    return Poll::Ready(Some(Err(BodyError::Stalled(idle))));
                }
                Poll::Pending
            }
        }
    }

    fn is_end_stream(&self) -> bool {
        self.inner.is_end_stream()
    }

    fn size_hint(&self) -> SizeHint {
        self.inner.size_hint()
    }
}
