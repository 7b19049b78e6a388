//! Where demos and jobs live: this machine (the SQLite store and job tables under `--data`,
//! the embedded default) or a NATS JetStream cluster (`--nats URL`), behind the same traits —
//! [`capture::demo_store::DemoStore`] and [`jobs::JobQueue`] — so the daemon, the worker and
//! the study never ask which.
//!
//! On NATS, the corrective queue still lives in each station's local store: it is what that
//! station's demonstrator works through, armed by that station's page.

use std::path::Path;
use std::sync::Arc;

use anyhow::Context;
use capture::demo_store::nats::NatsDemoStore;
use capture::demo_store::{DemoStore, SessionStore};
use capture::store::Store;
use clock::{Clock, SystemClock};
use jobs::{DemoCatalog, DemoFiles, DemoProblem, JobError, JobQueue, LocalJobs, NatsJobs};
use natsbus::{Bus, NatsOptions};

use crate::cli::nats::NatsArgs;

/// A job's lease on NATS when no flag sets it, seconds.
pub const DEFAULT_NATS_LEASE_S: f64 = 60.0;

/// The demo store as the job queue sees it: a demo can go into a job when it exists, is not
/// excluded, matches its checksum and loads as training input.
pub struct StoreCatalog(pub Arc<dyn DemoStore>);

impl DemoCatalog for StoreCatalog {
    fn check_trainable(&self, id: i64) -> Result<(), DemoProblem> {
        let unavailable = |e: capture::store::StoreError| DemoProblem::Unavailable(e.to_string());
        let rec = self.0.get(id).map_err(unavailable)?.ok_or(DemoProblem::Missing)?;
        if rec.excluded() {
            return Err(DemoProblem::Excluded);
        }
        let bytes =
            self.0.read_verified(&rec).map_err(unavailable)?.map_err(|e| DemoProblem::Damaged(e.to_string()))?;
        recordings::demo_files::demos_from_bytes(&bytes, &rec.file)
            .map_err(|e| DemoProblem::Untrainable(e.to_string()))?;
        Ok(())
    }
}

/// A demo store's failure as the job queue reports it: the cluster unreachable is 503 (retry),
/// anything else 500.
fn job_error(e: capture::store::StoreError) -> JobError {
    match e {
        capture::store::StoreError::Bus(b) => JobError::Bus(b),
        e => JobError::Internal(e.to_string()),
    }
}

/// The demo store as a worker reads it: a demo's file, checked, as the episode MCAP a job
/// trains from (rows stored as pickles by earlier versions are converted).
pub struct StoreFiles(pub Arc<dyn DemoStore>);

impl DemoFiles for StoreFiles {
    fn demo_file(&self, id: i64) -> Result<Vec<u8>, JobError> {
        let rec = self.0.get(id).map_err(job_error)?.ok_or_else(|| JobError::NotFound(format!("demo {id}")))?;
        let bytes = self.0.read_verified(&rec).map_err(job_error)?.map_err(|e| JobError::Internal(e.to_string()))?;
        Ok(bytes)
    }
}

/// A connected cluster: the bus and the names it was reached by.
pub struct Nats {
    /// The connection.
    pub bus: Arc<Bus>,
    /// The servers, as given.
    pub url: String,
    /// The job lease for a queue this process creates, seconds.
    pub lease_s: f64,
}

impl Nats {
    /// Connects when `--nats` was given; `name` names the connection (`dexrec serve a`).
    pub fn connect(args: &NatsArgs, name: &str, default_lease_s: f64) -> anyhow::Result<Option<Nats>> {
        let Some(options) = args.options(name) else { return Ok(None) };
        Ok(Some(Nats::connect_with(options, args.nats_lease_s.unwrap_or(default_lease_s))?))
    }

    /// Connects with explicit options.
    pub fn connect_with(options: NatsOptions, lease_s: f64) -> anyhow::Result<Nats> {
        let url = options.url.clone();
        let bus = Bus::connect(options).with_context(|| format!("--nats {url}"))?;
        tracing::info!(%url, "connected to NATS JetStream");
        Ok(Nats { bus: Arc::new(bus), url, lease_s })
    }

    /// The shared demo store, stamping `station` on what this process stores.
    pub fn demos(&self, station: &str) -> anyhow::Result<Arc<NatsDemoStore>> {
        let store = NatsDemoStore::open(self.bus.clone(), station).with_context(|| format!("--nats {}", self.url))?;
        Ok(Arc::new(store))
    }

    /// The shared job queue, checking jobs' demos against `demos`, stamping jobs with `clock`.
    pub fn jobs(&self, demos: Arc<dyn DemoStore>, clock: Arc<dyn Clock>) -> anyhow::Result<Arc<NatsJobs>> {
        let queue = NatsJobs::open(self.bus.clone(), self.lease_s, Arc::new(StoreCatalog(demos)), clock)
            .with_context(|| format!("--nats {}", self.url))?;
        Ok(Arc::new(queue))
    }
}

/// A daemon's stores.
pub struct Backend {
    /// The station's local store (the corrective queue; the demos too on one machine).
    pub local: Arc<Store>,
    /// The demos.
    pub demos: Arc<dyn DemoStore>,
    /// The jobs.
    pub jobs: Arc<dyn JobQueue>,
    /// The sessions, kept with the demos.
    pub sessions: Arc<dyn SessionStore>,
    /// Where demos and jobs live, for logs.
    pub describe: String,
}

impl Backend {
    /// Opens the stores of a daemon whose local data is in `data_dir`: the cluster's when
    /// `nats` is given, else the local ones; the job queue keeps time by `clock`.
    pub fn open(data_dir: &Path, station: &str, nats: Option<&Nats>, clock: Arc<dyn Clock>) -> anyhow::Result<Backend> {
        let local = Arc::new(Store::open(data_dir)?.with_station(station));
        Ok(match nats {
            None => {
                let demos: Arc<dyn DemoStore> = local.clone();
                let sessions: Arc<dyn SessionStore> = local.clone();
                let catalog = Arc::new(StoreCatalog(demos.clone()));
                let jobs = Arc::new(LocalJobs::open(&local.db_path(), data_dir.join("jobs"), catalog, clock)?);
                Backend { local, demos, jobs, sessions, describe: format!("local store in {}", data_dir.display()) }
            }
            Some(n) => {
                let shared = n.demos(station)?;
                let sessions: Arc<dyn SessionStore> = shared.clone();
                let demos: Arc<dyn DemoStore> = shared;
                let jobs = n.jobs(demos.clone(), clock)?;
                Backend { local, demos, jobs, sessions, describe: format!("NATS JetStream at {}", n.url) }
            }
        })
    }
}

/// The study's worker pool on a cluster: demos go straight into the shared store, jobs onto the
/// shared queue, and any `dexrec worker --nats` (or daemon) trains them.
pub struct StorePool {
    /// Where the study's demos go.
    pub demos: Arc<dyn DemoStore>,
    /// Where its jobs go.
    pub jobs: Arc<dyn JobQueue>,
    /// The model an uploaded pickle's demos are replayed on.
    pub model: sim::AdroitModel,
    /// Who the demos are stored as.
    pub operator: String,
    /// Where they live, for logs.
    pub origin: String,
}

impl StorePool {
    fn err(&self, what: &str, job: Option<i64>) -> impl FnOnce(JobError) -> jobs::ClientError + '_ {
        let what = what.to_string();
        move |e| jobs::source::as_client_error(&self.origin, &what, job, e)
    }
}

impl study::pool::PoolApi for StorePool {
    fn upload_demos(&self, pickle: &[u8]) -> Result<Vec<i64>, jobs::ClientError> {
        let refused = |e: String| jobs::ClientError::Http {
            url: format!("{} (store demos)", self.origin),
            status: 422,
            message: e,
        };
        let demos = capture::demo_file::canonical_uploads(&self.model, pickle, &self.operator, SystemClock.wall_us())
            .map_err(|e| refused(e.to_string()))?;
        let mut ids = Vec::with_capacity(demos.len());
        for d in demos {
            let rec =
                self.demos.insert(d.demo, &d.mcap, "mcap").map_err(|e| self.err("store demos", None)(job_error(e)))?;
            ids.push(rec.id);
        }
        Ok(ids)
    }
    fn create_job(&self, req: &jobs::JobRequest) -> Result<jobs::Job, jobs::ClientError> {
        self.jobs.create(req.clone()).map_err(self.err("queue a job", None))
    }
    fn job(&self, id: i64) -> Result<jobs::Job, jobs::ClientError> {
        self.jobs.get(id).map_err(self.err("read a job", None))
    }
    fn result_file(&self, id: i64, name: &str) -> Result<Vec<u8>, jobs::ClientError> {
        self.jobs.result_file(id, name).map_err(self.err("download a result", None))
    }
    fn describe(&self) -> String {
        format!("pool on {}", self.origin)
    }
}
