//! Real `nats-server` processes for the NATS tests (Debian's `nats-server`, installed by
//! `scripts/nats.sh`): one JetStream server, or a three-node JetStream cluster whose nodes can be
//! killed with SIGKILL and restarted on the same ports and store. Every process listens on
//! 127.0.0.1 on free ports, keeps its store and log in a temporary directory owned by the
//! harness, and is killed on drop. `start` and `restart` return only once the servers are
//! ready (monitoring `/healthz`, and for a cluster a full route mesh and one agreed JetStream
//! meta leader); when a server does not come up the panic carries its log.

use std::fs::File;
use std::path::PathBuf;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use serde_json::Value;
use tempfile::TempDir;

/// How long a server (or a cluster) gets to become ready; a guard against hanging.
const READY_TIMEOUT: Duration = Duration::from_secs(20);
/// Attempts at a first start: a free port found by binding port 0 can be taken by another
/// process before `nats-server` binds it ("address already in use"); then fresh ports are tried.
const START_ATTEMPTS: usize = 3;
/// The cluster name every node of a [`NatsCluster`] uses.
pub const CLUSTER_NAME: &str = "dexrec-test";

/// The `nats-server` binary: on `PATH`, else Debian's `/usr/sbin/nats-server`.
pub fn nats_server_bin() -> PathBuf {
    let on_path = std::env::var_os("PATH")
        .into_iter()
        .flat_map(|p| std::env::split_paths(&p).collect::<Vec<_>>())
        .map(|dir| dir.join("nats-server"))
        .find(|p| p.is_file());
    let debian = PathBuf::from("/usr/sbin/nats-server");
    match on_path {
        Some(p) => p,
        None if debian.is_file() => debian,
        None => panic!("nats-server not found: run scripts/nats.sh (make test does) to install nats-server"),
    }
}

/// `n` distinct free ports on 127.0.0.1 (all bound at once, so none repeats, then released).
fn free_ports(n: usize) -> Vec<u16> {
    let listeners: Vec<_> =
        (0..n).map(|_| std::net::TcpListener::bind("127.0.0.1:0").expect("bind 127.0.0.1:0")).collect();
    listeners.iter().map(|l| l.local_addr().expect("local address").port()).collect()
}

/// An HTTP agent for the monitoring endpoints, with a timeout so a poll never hangs.
fn agent() -> ureq::Agent {
    ureq::AgentBuilder::new().timeout(Duration::from_secs(2)).build()
}

/// GET a monitoring endpoint: its status (or `None` when the server does not answer) and body.
fn monitor_get(agent: &ureq::Agent, url: &str) -> Option<(u16, String)> {
    match agent.get(url).call() {
        Ok(r) => Some((r.status(), r.into_string().unwrap_or_default())),
        Err(ureq::Error::Status(code, r)) => Some((code, r.into_string().unwrap_or_default())),
        Err(_) => None,
    }
}

/// One `nats-server` process: how to start it and, while it runs, its child.
struct Proc {
    args: Vec<String>,
    log: PathBuf,
    mport: u16,
    child: Option<Child>,
}

impl Proc {
    fn spawn(&mut self) {
        assert!(self.child.is_none(), "nats-server is already running");
        // The log collects every start of this process (stdout and stderr, which is where
        // nats-server logs, including errors it hits before its logger is set up).
        let log = File::options().create(true).append(true).open(&self.log).expect("open the nats-server log");
        let child = Command::new(nats_server_bin())
            .args(&self.args)
            .stdin(Stdio::null())
            .stdout(Stdio::from(log.try_clone().expect("clone the log file handle")))
            .stderr(Stdio::from(log))
            .spawn()
            .expect("start nats-server");
        self.child = Some(child);
    }

    fn kill(&mut self) {
        if let Some(mut child) = self.child.take() {
            let _ = child.kill();
            let _ = child.wait();
        }
    }

    fn log_text(&self) -> String {
        std::fs::read_to_string(&self.log).unwrap_or_default()
    }

    /// `Err` (saying how) when the process is not running or has exited; a process that has
    /// exited is forgotten, as if killed.
    fn check_alive(&mut self) -> Result<(), String> {
        let Some(child) = self.child.as_mut() else {
            return Err("nats-server is not running".into());
        };
        match child.try_wait() {
            Ok(None) => Ok(()),
            Ok(Some(status)) => {
                self.child = None;
                Err(format!("nats-server exited ({status})"))
            }
            Err(e) => Err(format!("nats-server: wait: {e}")),
        }
    }

    fn monitor_url(&self, path: &str) -> String {
        format!("http://127.0.0.1:{}{path}", self.mport)
    }

    fn healthy(&self, agent: &ureq::Agent) -> bool {
        matches!(monitor_get(agent, &self.monitor_url("/healthz?js-enabled-only=true")), Some((200, _)))
    }

    fn json(&self, agent: &ureq::Agent, path: &str) -> Option<Value> {
        match monitor_get(agent, &self.monitor_url(path)) {
            Some((200, body)) => serde_json::from_str(&body).ok(),
            _ => None,
        }
    }
}

impl Drop for Proc {
    fn drop(&mut self) {
        self.kill();
    }
}

/// Whether a failed start is worth retrying on fresh ports.
fn port_taken(log: &str) -> bool {
    log.contains("address already in use")
}

/// A single `nats-server` with JetStream, on free ports of 127.0.0.1; killed on drop.
pub struct NatsServer {
    proc: Proc,
    port: u16,
    // Last, so the store outlives the process (fields drop in order).
    _dir: TempDir,
}

impl NatsServer {
    /// Starts `nats-server -js` with its own store directory and waits until its monitoring
    /// endpoint reports it healthy with JetStream.
    pub fn start() -> NatsServer {
        NatsServer::start_with(&[])
    }

    /// [`NatsServer::start`] with more `nats-server` flags (e.g. `--tls --tlscert F --tlskey F`).
    pub fn start_with(extra: &[&str]) -> NatsServer {
        let mut last = String::new();
        for _ in 0..START_ATTEMPTS {
            let dir = tempfile::tempdir().expect("a temp dir for nats-server");
            let ports = free_ports(2);
            let (port, mport) = (ports[0], ports[1]);
            let args: Vec<String> = vec![
                "-js".to_string(),
                "-sd".into(),
                dir.path().join("store").display().to_string(),
                "-a".into(),
                "127.0.0.1".into(),
                "-p".into(),
                port.to_string(),
                "-m".into(),
                mport.to_string(),
            ]
            .into_iter()
            .chain(extra.iter().map(|a| a.to_string()))
            .collect();
            let mut proc = Proc { args, log: dir.path().join("nats-server.log"), mport, child: None };
            proc.spawn();
            let agent = agent();
            let t = Instant::now();
            let outcome = loop {
                if let Err(e) = proc.check_alive() {
                    break Err(e);
                }
                if proc.healthy(&agent) {
                    break Ok(());
                }
                if t.elapsed() > READY_TIMEOUT {
                    break Err(format!("nats-server not healthy after {READY_TIMEOUT:?}"));
                }
                std::thread::sleep(Duration::from_millis(50));
            };
            match outcome {
                Ok(()) => return NatsServer { proc, port, _dir: dir },
                Err(e) => {
                    proc.kill();
                    let log = proc.log_text();
                    last = format!("{e}; args {:?}; its log:\n{log}", proc.args);
                    if !port_taken(&log) {
                        break;
                    }
                }
            }
        }
        panic!("nats-server did not start: {last}");
    }

    /// The client URL, `nats://127.0.0.1:<port>`.
    pub fn url(&self) -> String {
        format!("nats://127.0.0.1:{}", self.port)
    }

    /// The client port.
    pub fn port(&self) -> u16 {
        self.port
    }

    /// The URL of a monitoring endpoint, e.g. `monitor_url("/jsz")`.
    pub fn monitor_url(&self, path: &str) -> String {
        self.proc.monitor_url(path)
    }

    /// What the server has logged so far.
    pub fn log(&self) -> String {
        self.proc.log_text()
    }

    /// SIGKILLs the server and waits for it to exit.
    pub fn kill(&mut self) {
        self.proc.kill();
    }
}

/// One node of a [`NatsCluster`].
struct Node {
    proc: Proc,
    port: u16,
}

/// Three `nats-server` processes forming one JetStream cluster ([`CLUSTER_NAME`], nodes named
/// `n0`, `n1`, `n2`), each with its own store, config and log; all killed on drop.
pub struct NatsCluster {
    nodes: Vec<Node>,
    // Last, so the stores outlive the processes (fields drop in order).
    dir: TempDir,
}

impl NatsCluster {
    /// The number of nodes.
    pub const SIZE: usize = 3;

    /// Starts the three nodes and waits until every one is healthy, routed to the other two,
    /// and agrees with the others on an elected JetStream meta leader.
    pub fn start() -> NatsCluster {
        let mut last = String::new();
        for _ in 0..START_ATTEMPTS {
            let mut cluster = NatsCluster::configure();
            for node in &mut cluster.nodes {
                node.proc.spawn();
            }
            match cluster.wait_ready() {
                Ok(()) => return cluster,
                Err(e) => {
                    last = e;
                    let taken = cluster.nodes.iter().any(|n| port_taken(&n.proc.log_text()));
                    if !taken {
                        break;
                    }
                }
            }
        }
        panic!("the NATS cluster did not form: {last}");
    }

    /// A temp dir with one config file per node, on fresh free ports; nothing started.
    fn configure() -> NatsCluster {
        let dir = tempfile::tempdir().expect("a temp dir for the NATS cluster");
        let ports = free_ports(3 * Self::SIZE);
        let (client, rest) = ports.split_at(Self::SIZE);
        let (cluster, monitor) = rest.split_at(Self::SIZE);
        let nodes = (0..Self::SIZE)
            .map(|i| {
                let routes: Vec<String> = (0..Self::SIZE)
                    .filter(|j| *j != i)
                    .map(|j| format!("\"nats://127.0.0.1:{}\"", cluster[j]))
                    .collect();
                let store = dir.path().join(format!("n{i}-store"));
                let conf = format!(
                    "server_name: n{i}\n\
                     listen: \"127.0.0.1:{client}\"\n\
                     http: \"127.0.0.1:{monitor}\"\n\
                     jetstream {{\n  store_dir: \"{store}\"\n}}\n\
                     cluster {{\n  name: {CLUSTER_NAME}\n  listen: \"127.0.0.1:{cport}\"\n  routes: [{routes}]\n}}\n",
                    client = client[i],
                    monitor = monitor[i],
                    store = store.display(),
                    cport = cluster[i],
                    routes = routes.join(", "),
                );
                let conf_path = dir.path().join(format!("n{i}.conf"));
                std::fs::write(&conf_path, conf).expect("write a nats-server config");
                let proc = Proc {
                    args: vec!["-c".into(), conf_path.display().to_string()],
                    log: dir.path().join(format!("n{i}.log")),
                    mport: monitor[i],
                    child: None,
                };
                Node { proc, port: client[i] }
            })
            .collect();
        NatsCluster { nodes, dir }
    }

    /// Waits until every live node is healthy, has a route to every other live node, and all
    /// live nodes report the same non-empty JetStream meta leader.
    fn wait_ready(&mut self) -> Result<(), String> {
        let agent = agent();
        let t = Instant::now();
        loop {
            for (i, node) in self.nodes.iter_mut().enumerate() {
                if node.proc.child.is_some()
                    && let Err(e) = node.proc.check_alive()
                {
                    return Err(format!("node n{i}: {e}; {}", self.logs()));
                }
            }
            let state = match self.readiness(&agent) {
                Ok(()) => return Ok(()),
                Err(missing) => missing,
            };
            if t.elapsed() > READY_TIMEOUT {
                return Err(format!("not ready after {READY_TIMEOUT:?}: {state}; {}", self.logs()));
            }
            std::thread::sleep(Duration::from_millis(100));
        }
    }

    /// `Ok` when the live nodes form a ready cluster, else what is still missing.
    fn readiness(&self, agent: &ureq::Agent) -> Result<(), String> {
        let live = self.live();
        let mut leaders = Vec::new();
        for &i in &live {
            let proc = &self.nodes[i].proc;
            if !proc.healthy(agent) {
                return Err(format!("n{i} is not healthy"));
            }
            let routes = proc.json(agent, "/routez").and_then(|v| v["num_routes"].as_u64()).unwrap_or(0);
            if routes as usize != live.len() - 1 {
                return Err(format!("n{i} has {routes} routes"));
            }
            match self.meta_leader_seen_by(i) {
                Some(l) => leaders.push(l),
                None => return Err(format!("n{i} knows no meta leader")),
            }
        }
        if leaders.windows(2).any(|w| w[0] != w[1]) {
            return Err(format!("the nodes disagree on the meta leader: {leaders:?}"));
        }
        Ok(())
    }

    /// Every node's config and log, for a panic message.
    fn logs(&self) -> String {
        let mut out = String::new();
        for (i, node) in self.nodes.iter().enumerate() {
            let conf = std::fs::read_to_string(self.dir.path().join(format!("n{i}.conf"))).unwrap_or_default();
            out.push_str(&format!("\n--- n{i} config:\n{conf}--- n{i} log:\n{}", node.proc.log_text()));
        }
        out
    }

    /// The indices of the nodes that are running (not killed).
    pub fn live(&self) -> Vec<usize> {
        (0..self.nodes.len()).filter(|&i| self.nodes[i].proc.child.is_some()).collect()
    }

    /// The client URLs of all live nodes, for `async_nats::connect` (which takes a list of
    /// URLs, not one comma-separated string).
    pub fn urls(&self) -> Vec<String> {
        self.live().into_iter().map(|i| self.url(i)).collect()
    }

    /// Node `i`'s client URL, `nats://127.0.0.1:<port>` (whether or not it runs).
    pub fn url(&self, i: usize) -> String {
        format!("nats://127.0.0.1:{}", self.nodes[i].port)
    }

    /// Node `i`'s server name, `n<i>` (what `/jsz` reports as `meta_cluster.leader`).
    pub fn name(&self, i: usize) -> String {
        format!("n{i}")
    }

    /// The URL of one of node `i`'s monitoring endpoints, e.g. `monitor_url(0, "/jsz")`.
    pub fn monitor_url(&self, i: usize, path: &str) -> String {
        self.nodes[i].proc.monitor_url(path)
    }

    /// What node `i` has logged so far (over all its starts).
    pub fn log(&self, i: usize) -> String {
        self.nodes[i].proc.log_text()
    }

    /// The JetStream meta leader's name as node `i` sees it (`/jsz` `meta_cluster.leader`);
    /// `None` while it knows none or does not answer.
    pub fn meta_leader_seen_by(&self, i: usize) -> Option<String> {
        let jsz = self.nodes[i].proc.json(&agent(), "/jsz")?;
        let leader = jsz["meta_cluster"]["leader"].as_str()?;
        (!leader.is_empty()).then(|| leader.to_string())
    }

    /// The index of the meta leader all live nodes agree on, if they do.
    pub fn meta_leader(&self) -> Option<usize> {
        let mut seen = self.live().into_iter().map(|i| self.meta_leader_seen_by(i));
        let first = seen.next()??;
        if seen.all(|l| l.as_deref() == Some(first.as_str())) {
            (0..self.nodes.len()).find(|&i| self.name(i) == first)
        } else {
            None
        }
    }

    /// SIGKILLs node `i` and waits for it to exit (its store stays for [`Self::restart`]).
    pub fn kill(&mut self, i: usize) {
        self.nodes[i].proc.kill();
    }

    /// Starts killed node `i` again on the same ports, config and store, and waits until it has
    /// rejoined: the live nodes are again a ready cluster (full mesh, one agreed meta leader).
    pub fn restart(&mut self, i: usize) {
        self.nodes[i].proc.spawn();
        if let Err(e) = self.wait_ready() {
            panic!("node n{i} did not rejoin the NATS cluster: {e}");
        }
    }
}

impl Drop for NatsCluster {
    fn drop(&mut self) {
        for node in &mut self.nodes {
            node.proc.kill();
        }
    }
}
