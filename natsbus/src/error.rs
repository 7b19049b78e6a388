//! [`BusError`]: what failed on the bus, with the text of what the server or client said.

/// What failed on the bus; the text says which server, stream or bucket, and what to check.
#[derive(Debug, thiserror::Error)]
pub enum BusError {
    /// The options themselves are unusable.
    #[error("NATS options: {0}")]
    Options(String),
    /// No server answered.
    #[error(
        "cannot connect to NATS at {url}: {reason} (is nats-server running with JetStream (-js), and are the \
         URL and credentials right?)"
    )]
    Connect {
        /// The URLs tried.
        url: String,
        /// What the client said.
        reason: String,
    },
    /// A stream, bucket or consumer could not be created or opened.
    #[error("NATS JetStream: cannot open {what}: {reason}")]
    Setup {
        /// Which stream, bucket or consumer.
        what: String,
        /// What the server said.
        reason: String,
    },
    /// A read or write failed.
    #[error("NATS JetStream: {what}: {reason}")]
    Op {
        /// What was being done (`put object job/7/result/policy.json`).
        what: String,
        /// What the server or client said.
        reason: String,
    },
}

impl BusError {
    /// A failed operation `what`.
    pub fn op(what: impl Into<String>, reason: impl std::fmt::Display) -> BusError {
        BusError::Op { what: what.into(), reason: reason.to_string() }
    }

    pub(crate) fn setup(what: impl Into<String>, reason: impl std::fmt::Display) -> BusError {
        BusError::Setup { what: what.into(), reason: reason.to_string() }
    }
}

impl BusError {
    /// Whether the failure is one a cluster recovers from by itself (no server or stream
    /// leader answering for a moment, a request timing out), not a refusal.
    pub fn is_transient(&self) -> bool {
        let reason = match self {
            BusError::Op { reason, .. } | BusError::Setup { reason, .. } => reason.to_ascii_lowercase(),
            BusError::Connect { .. } => return true,
            BusError::Options(_) => return false,
        };
        [
            "no responders",
            "no stream found",
            "timed out",
            "timeout",
            "leader",
            "not ready",
            "disconnected",
            "broken pipe",
        ]
        .iter()
        .any(|t| reason.contains(t))
    }
}
