//! SIGINT and SIGTERM, the two signals that ask a command to stop (Ctrl-C; `kill`, systemd,
//! Docker): both run the command's shutdown path, and the command exits 0 when it completes.

use std::future::Future;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

use anyhow::Context;
use tokio::signal::unix::{Signal as Stream, SignalKind, signal};

/// Which stop signal arrived.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum StopSignal {
    /// SIGINT (Ctrl-C).
    Interrupt,
    /// SIGTERM.
    Terminate,
}

impl StopSignal {
    /// The exit status a shell gives a process this signal killed (128 + its number).
    pub fn killed_status(self) -> i32 {
        128 + match self {
            StopSignal::Interrupt => libc::SIGINT,
            StopSignal::Terminate => libc::SIGTERM,
        }
    }
}

impl std::fmt::Display for StopSignal {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            StopSignal::Interrupt => "SIGINT",
            StopSignal::Terminate => "SIGTERM",
        })
    }
}

struct Streams {
    interrupt: Stream,
    terminate: Stream,
}

impl Streams {
    /// Installs the handlers (inside a tokio runtime): from here on neither signal kills us.
    fn install() -> anyhow::Result<Streams> {
        Ok(Streams {
            interrupt: signal(SignalKind::interrupt()).context("installing a SIGINT handler")?,
            terminate: signal(SignalKind::terminate()).context("installing a SIGTERM handler")?,
        })
    }

    async fn next(&mut self) -> StopSignal {
        tokio::select! {
            _ = self.interrupt.recv() => StopSignal::Interrupt,
            _ = self.terminate.recv() => StopSignal::Terminate,
        }
    }
}

/// Installs SIGINT and SIGTERM handlers now (call inside a tokio runtime) and returns a future
/// that resolves with the first of them to arrive.
pub fn terminated() -> anyhow::Result<impl Future<Output = StopSignal> + Send + 'static> {
    let mut streams = Streams::install()?;
    Ok(async move { streams.next().await })
}

/// For a command without a runtime (`dexrec worker`): a thread that sets `stop` at the first
/// SIGINT or SIGTERM (logging `stopping`) and ends the process at a second one, with the status
/// a shell would give that signal.
pub fn stop_flag(stop: Arc<AtomicBool>, stopping: &'static str) -> anyhow::Result<()> {
    let rt = tokio::runtime::Builder::new_current_thread().enable_all().build().context("a runtime for signals")?;
    let mut streams = {
        let _in = rt.enter();
        Streams::install()?
    };
    std::thread::Builder::new().name("signals".into()).spawn(move || {
        rt.block_on(async move {
            let first = streams.next().await;
            tracing::info!("{first}: {stopping} (send it again to stop at once)");
            stop.store(true, Ordering::Relaxed);
            let second = streams.next().await;
            tracing::warn!("{second} again: stopping at once");
            std::process::exit(second.killed_status());
        })
    })?;
    Ok(())
}
