//! [`BusError`]: what failed on the bus, and [`Cause`], the error it failed with, kept whole:
//! an `async-nats` error keeps its kind (and the kinds of its sources), so callers ask
//! [`BusError::kind`] and [`BusError::is_transient`] instead of reading the text.

use std::error::Error as StdError;
use std::fmt;

use crate::kinds;

/// What failed on the bus; the text says which server, stream or bucket, and what to check.
#[derive(Debug, thiserror::Error)]
pub enum BusError {
    /// The options themselves are unusable.
    #[error("NATS options: {0}")]
    Options(String),
    /// No server answered, or one did without JetStream.
    #[error(
        "cannot connect to NATS at {url}: {} (is nats-server running with JetStream (-js), and are the \
         URL and credentials right?)",
        .problem.describe(.source)
    )]
    Connect {
        /// The URLs tried.
        url: String,
        /// What went wrong, with its fix.
        problem: ConnectProblem,
        /// What the client said.
        source: Cause,
    },
    /// A stream, bucket or consumer could not be created or opened.
    #[error("NATS JetStream: cannot open {what}: {source}")]
    Setup {
        /// Which stream, bucket or consumer.
        what: String,
        /// What the server or client said.
        source: Cause,
    },
    /// A read or write failed.
    #[error("NATS JetStream: {what}: {source}")]
    Op {
        /// What was being done (`put object job/7/result/policy.json`).
        what: String,
        /// What the server or client said.
        source: Cause,
    },
}

/// Why [`BusError::Connect`] could not connect, which decides the advice its text gives.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ConnectProblem {
    /// No server answered, or the client refused it.
    NoServer,
    /// The server presented a TLS certificate the client cannot verify.
    UntrustedCertificate,
    /// A server answered, but JetStream did not.
    NoJetStream,
}

impl ConnectProblem {
    fn describe(self, cause: &Cause) -> String {
        match self {
            ConnectProblem::NoServer => cause.to_string(),
            ConnectProblem::UntrustedCertificate => format!(
                "{cause}; the server's TLS certificate is not trusted: give the CA that signed it (--nats-tls-ca FILE)"
            ),
            ConnectProblem::NoJetStream => format!("JetStream does not answer ({cause}); start nats-server with -js"),
        }
    }
}

impl BusError {
    /// A failed operation `what`.
    pub fn op(what: impl Into<String>, cause: impl Into<Cause>) -> BusError {
        BusError::Op { what: what.into(), source: cause.into() }
    }

    /// A stream, bucket or consumer `what` that could not be opened.
    pub fn setup(what: impl Into<String>, cause: impl Into<Cause>) -> BusError {
        BusError::Setup { what: what.into(), source: cause.into() }
    }

    /// Whether the failure is one a cluster recovers from by itself (no server or stream
    /// leader answering for a moment, a request timing out), not a refusal: decided by the
    /// `async-nats` error kinds the cause carries (see [`Cause::is_transient`]).
    pub fn is_transient(&self) -> bool {
        match self {
            BusError::Op { source, .. } | BusError::Setup { source, .. } => source.is_transient(),
            BusError::Connect { .. } => true,
            BusError::Options(_) => false,
        }
    }

    /// The kind of the first `async-nats` error of kind `K` in the cause's chain
    /// (`bus_error.kind::<kv::UpdateErrorKind>()`); `None` when it holds none.
    pub fn kind<K: Kind>(&self) -> Option<K> {
        match self {
            BusError::Op { source, .. } | BusError::Setup { source, .. } | BusError::Connect { source, .. } => {
                source.kind()
            }
            BusError::Options(_) => None,
        }
    }
}

/// What an `async-nats` error kind is (every `…ErrorKind` of the crate is one).
pub trait Kind: Clone + fmt::Debug + fmt::Display + PartialEq + Send + Sync + 'static {}

impl<K: Clone + fmt::Debug + fmt::Display + PartialEq + Send + Sync + 'static> Kind for K {}

/// The error a bus call failed with: an `async-nats` error (or another library's) kept whole,
/// or a refusal of this crate's own; its text is the error's own.
#[derive(Debug)]
pub struct Cause {
    error: Box<dyn StdError + Send + Sync + 'static>,
    transient: bool,
}

impl Cause {
    /// Keeps `error`; whether it is transient is decided from its kind and its sources' kinds.
    pub fn new(error: impl StdError + Send + Sync + 'static) -> Cause {
        Cause::boxed(Box::new(error))
    }

    fn boxed(error: Box<dyn StdError + Send + Sync + 'static>) -> Cause {
        let transient = kinds::is_transient(error.as_ref());
        Cause { error, transient }
    }

    /// A refusal described by `message` (a bad stored value, a race lost too often): never
    /// transient.
    pub fn refusal(message: impl Into<String>) -> Cause {
        Cause { error: message.into().into(), transient: false }
    }

    /// Whether a cluster recovers from it by itself: some error in its chain is of a kind that
    /// means a timeout, no responder (a stream without a leader), a lost connection, or the
    /// server answering that JetStream is temporarily unavailable.
    pub fn is_transient(&self) -> bool {
        self.transient
    }

    /// The kind of the first `async-nats` error of kind `K` in the chain.
    pub fn kind<K: Kind>(&self) -> Option<K> {
        kinds::chain(self.error.as_ref())
            .find_map(|e| e.downcast_ref::<async_nats::error::Error<K>>())
            .map(|e| e.kind())
    }

    /// The error kept.
    pub fn get_ref(&self) -> &(dyn StdError + Send + Sync + 'static) {
        self.error.as_ref()
    }
}

impl fmt::Display for Cause {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        self.error.fmt(f)
    }
}

impl StdError for Cause {
    fn source(&self) -> Option<&(dyn StdError + 'static)> {
        self.error.source()
    }
}

impl<K: Kind> From<async_nats::error::Error<K>> for Cause {
    fn from(error: async_nats::error::Error<K>) -> Cause {
        Cause::new(error)
    }
}

/// `async_nats::Error`, what a pull batch yields.
impl From<Box<dyn StdError + Send + Sync + 'static>> for Cause {
    fn from(error: Box<dyn StdError + Send + Sync + 'static>) -> Cause {
        Cause::boxed(error)
    }
}

impl From<async_nats::jetstream::Error> for Cause {
    fn from(error: async_nats::jetstream::Error) -> Cause {
        Cause::new(error)
    }
}

impl From<serde_json::Error> for Cause {
    fn from(error: serde_json::Error) -> Cause {
        Cause::new(error)
    }
}

impl From<String> for Cause {
    fn from(message: String) -> Cause {
        Cause::refusal(message)
    }
}

impl From<&str> for Cause {
    fn from(message: &str) -> Cause {
        Cause::refusal(message)
    }
}
