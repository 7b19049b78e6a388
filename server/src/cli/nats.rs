//! The flags that put a command on NATS JetStream instead of this machine's store and queue
//! (`serve`, `worker`, `experiment paper`).

use std::path::PathBuf;

use clap::Args;

/// `--nats URL` and the options of the connection.
#[derive(Debug, Clone, Args)]
pub struct NatsArgs {
    /// Keep demos and jobs on this NATS JetStream server or cluster instead of the local store:
    /// `nats://host:4222`, several comma-separated (`nats://a:4222,nats://b:4222`), or `tls://`
    /// for TLS. Every station and worker given the same cluster shares one demo store and one
    /// job queue.
    #[arg(long, env = "DEXREC_NATS", value_name = "URL")]
    pub nats: Option<String>,
    /// NATS credentials (a `.creds` file with the user JWT and NKEY seed, as `nats --creds`
    /// takes).
    #[arg(long, value_name = "FILE", requires = "nats")]
    pub nats_creds: Option<PathBuf>,
    /// PEM file of the certificate authority that signed the NATS servers' certificates (for a
    /// private CA; implies TLS).
    #[arg(long, value_name = "FILE", requires = "nats")]
    pub nats_tls_ca: Option<PathBuf>,
    /// JetStream replicas of the streams and buckets this process creates (1 for one server, 3
    /// for a 3-node cluster). Existing ones keep theirs.
    #[arg(long, value_name = "N", default_value_t = 1, requires = "nats")]
    pub nats_replicas: usize,
    /// Lease of a job on NATS, seconds: how long a silent worker keeps a job before it is
    /// redelivered (the work queue's ack wait). The first process to create the queue sets it;
    /// default 60 (a worker: its --lease-s).
    #[arg(long, value_name = "S", requires = "nats")]
    pub nats_lease_s: Option<f64>,
    /// Stream, subject and bucket name prefix, so several deployments can share one cluster.
    #[arg(long, value_name = "NAME", default_value = natsbus::DEFAULT_PREFIX, requires = "nats")]
    pub nats_prefix: String,
}

impl NatsArgs {
    /// The connection options, when `--nats` was given; `name` names the connection in the
    /// server's monitoring.
    pub fn options(&self, name: &str) -> Option<natsbus::NatsOptions> {
        let url = self.nats.as_ref()?;
        let mut o = natsbus::NatsOptions::new(url.clone(), name);
        o.creds = self.nats_creds.clone();
        o.tls_ca = self.nats_tls_ca.clone();
        o.replicas = self.nats_replicas;
        o.prefix = self.nats_prefix.clone();
        Some(o)
    }
}
