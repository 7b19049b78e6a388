//! [`NatsOptions`]: where and how to connect, in the NATS tools' terms, and the name prefix of
//! one deployment ([`DEFAULT_PREFIX`]).

use std::path::PathBuf;

/// Names the stream subject prefix and bucket names of one deployment (`dexrec` unless tests
/// run several deployments on one server).
pub const DEFAULT_PREFIX: &str = "dexrec";

/// Where and how to connect.
#[derive(Debug, Clone, PartialEq)]
pub struct NatsOptions {
    /// Server URLs, comma-separated (`nats://host:4222`, `tls://host:4222`).
    pub url: String,
    /// A `.creds` file (NKEY seed + user JWT), as `nats --creds` takes.
    pub creds: Option<PathBuf>,
    /// A PEM file of the certificate authority that signed the servers' certificates.
    pub tls_ca: Option<PathBuf>,
    /// The connection's name, shown in the server's monitoring (`/connz`).
    pub name: String,
    /// Replicas of every stream and bucket this deployment creates (1 for one server, 3 for a
    /// 3-node cluster). Existing streams keep theirs.
    pub replicas: usize,
    /// Prefix of every stream, subject and bucket name ([`DEFAULT_PREFIX`]).
    pub prefix: String,
}

impl NatsOptions {
    /// `url` with no credentials, one replica and the default prefix.
    pub fn new(url: impl Into<String>, name: impl Into<String>) -> Self {
        NatsOptions {
            url: url.into(),
            creds: None,
            tls_ca: None,
            name: name.into(),
            replicas: 1,
            prefix: DEFAULT_PREFIX.into(),
        }
    }
}
