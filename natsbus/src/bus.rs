//! [`Bus`]: one connection to a NATS server or cluster with JetStream, and the small tokio
//! runtime of its own that lets blocking code call it ([`Bus::block_on`]).

use std::future::Future;
use std::time::Duration;

use async_nats::jetstream;

use crate::error::{BusError, Cause, ConnectProblem};
use crate::kinds;
use crate::options::NatsOptions;

/// A connection to JetStream with a runtime to drive it from blocking code.
pub struct Bus {
    runtime: Option<tokio::runtime::Runtime>,
    client: async_nats::Client,
    js: jetstream::Context,
    options: NatsOptions,
}

impl std::fmt::Debug for Bus {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Bus").field("url", &self.options.url).field("name", &self.options.name).finish_non_exhaustive()
    }
}

impl Drop for Bus {
    fn drop(&mut self) {
        if let Some(rt) = self.runtime.take() {
            rt.shutdown_background();
        }
    }
}

/// What stopped a connection: a certificate the client cannot verify (somewhere in the
/// error's chain, as rustls reports it), or no server at all.
fn connect_problem(error: &async_nats::ConnectError) -> ConnectProblem {
    let untrusted = kinds::chain(error).any(|e| {
        matches!(e.downcast_ref::<async_nats::rustls::Error>(), Some(async_nats::rustls::Error::InvalidCertificate(_)))
    });
    if untrusted { ConnectProblem::UntrustedCertificate } else { ConnectProblem::NoServer }
}

impl Bus {
    /// Connects (waiting up to 10 s for a server) and checks that JetStream answers.
    pub fn connect(options: NatsOptions) -> Result<Bus, BusError> {
        if options.url.trim().is_empty() {
            return Err(BusError::Options("the server URL is empty; give e.g. nats://127.0.0.1:4222".into()));
        }
        if !(1..=5).contains(&options.replicas) {
            return Err(BusError::Options(format!("replicas: {} is not within 1..=5", options.replicas)));
        }
        let runtime = tokio::runtime::Builder::new_multi_thread()
            .worker_threads(2)
            .thread_name("nats")
            .enable_all()
            .build()
            .map_err(|e| BusError::Options(format!("cannot start the NATS runtime: {e}")))?;
        let url = options.url.clone();
        let client = runtime.block_on(async {
            let mut opts = async_nats::ConnectOptions::new()
                .name(&options.name)
                .connection_timeout(Duration::from_secs(10))
                .request_timeout(Some(Duration::from_secs(10)));
            if let Some(creds) = &options.creds {
                opts = opts
                    .credentials_file(creds)
                    .await
                    .map_err(|e| BusError::Options(format!("credentials file {}: {e}", creds.display())))?;
            }
            if let Some(ca) = &options.tls_ca {
                opts = opts.add_root_certificates(ca.clone()).require_tls(true);
            }
            let addrs: Vec<async_nats::ServerAddr> = options
                .url
                .split(',')
                .map(|u| u.trim().parse::<async_nats::ServerAddr>())
                .collect::<Result<_, _>>()
                .map_err(|e| BusError::Options(format!("server URL `{}`: {e}", options.url)))?;
            opts.connect(addrs).await.map_err(|e| BusError::Connect {
                url: url.clone(),
                problem: connect_problem(&e),
                source: Cause::from(e),
            })
        })?;
        // The context spawns a task of its own: create it inside the runtime.
        let js = {
            let _inside = runtime.enter();
            jetstream::new(client.clone())
        };
        let bus = Bus { runtime: Some(runtime), client, js, options };
        bus.block_on(async {
            // Any JetStream API call proves JetStream is enabled for this account.
            let mut names = bus.js.stream_names();
            futures::StreamExt::next(&mut names).await.transpose().map(|_| ()).map_err(|e| BusError::Connect {
                url: url.clone(),
                problem: ConnectProblem::NoJetStream,
                source: Cause::from(e),
            })
        })?;
        Ok(bus)
    }

    /// Runs `f` to completion on the bus's runtime. Must not be called from async code (use
    /// `spawn_blocking`).
    pub fn block_on<F: Future>(&self, f: F) -> F::Output {
        match &self.runtime {
            Some(rt) => rt.block_on(f),
            // Only `drop` takes the runtime.
            None => unreachable!("the bus's runtime lives as long as the bus"),
        }
    }

    /// Runs `f` in the background on the bus's runtime (watchers, advisories).
    pub fn spawn<F: Future<Output = ()> + Send + 'static>(&self, f: F) {
        if let Some(rt) = &self.runtime {
            rt.spawn(f);
        }
    }

    /// The core connection.
    pub fn client(&self) -> &async_nats::Client {
        &self.client
    }

    /// The JetStream context.
    pub fn jetstream(&self) -> &jetstream::Context {
        &self.js
    }

    /// The connection options.
    pub fn options(&self) -> &NatsOptions {
        &self.options
    }

    /// `<prefix>_<name>` (stream and bucket names) — `dexrec_jobs`.
    pub fn name(&self, name: &str) -> String {
        format!("{}_{name}", self.options.prefix)
    }

    /// `<prefix>.<subject>` — `dexrec.jobs.queue`.
    pub fn subject(&self, subject: &str) -> String {
        format!("{}.{subject}", self.options.prefix)
    }
}
