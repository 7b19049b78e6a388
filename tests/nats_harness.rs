//! The NATS test harness (`common::nats`) against real `nats-server` processes, checked from
//! outside through the servers' own monitoring endpoints and client ports: a single server
//! runs JetStream on the URL it claims and is gone after `kill`; a three-node cluster is fully
//! routed with one agreed JetStream meta leader, elects a different leader after the leader is
//! SIGKILLed, and takes the killed node back on `restart`.

mod common;

use std::io::{BufRead, BufReader};
use std::net::TcpStream;
use std::time::{Duration, Instant};

use common::nats::{CLUSTER_NAME, NatsCluster, NatsServer};
use serde_json::Value;

fn get_json(url: &str) -> Value {
    let resp = ureq::get(url).timeout(Duration::from_secs(5)).call().unwrap_or_else(|e| panic!("GET {url}: {e}"));
    resp.into_json().unwrap_or_else(|e| panic!("GET {url}: not JSON: {e}"))
}

/// The first line a NATS server sends a client connecting to `url` (`nats://host:port`).
fn banner(url: &str) -> String {
    let addr = url.strip_prefix("nats://").unwrap_or_else(|| panic!("not a nats:// URL: {url}"));
    let stream = TcpStream::connect(addr).unwrap_or_else(|e| panic!("connect {addr}: {e}"));
    stream.set_read_timeout(Some(Duration::from_secs(5))).unwrap();
    let mut line = String::new();
    BufReader::new(stream).read_line(&mut line).unwrap();
    line
}

/// The JSON of the `INFO` line a server sends on connect.
fn info(url: &str) -> Value {
    let line = banner(url);
    let json = line.strip_prefix("INFO ").unwrap_or_else(|| panic!("{url} sent no INFO line: {line:?}"));
    serde_json::from_str(json.trim()).unwrap()
}

fn leader_seen_by(cluster: &NatsCluster, i: usize) -> Option<String> {
    let jsz = get_json(&cluster.monitor_url(i, "/jsz"));
    jsz["meta_cluster"]["leader"].as_str().filter(|l| !l.is_empty()).map(str::to_string)
}

#[test]
fn single_server_runs_jetstream_on_its_url_until_killed() {
    let mut server = NatsServer::start();
    let url = server.url();
    assert!(url.starts_with("nats://127.0.0.1:"), "{url}");

    let health = get_json(&server.monitor_url("/healthz?js-enabled-only=true"));
    assert_eq!(health["status"], "ok", "{health}");
    let jsz = get_json(&server.monitor_url("/jsz"));
    assert_ne!(jsz["disabled"], true, "JetStream is disabled: {jsz}");
    assert!(jsz["config"]["max_memory"].as_u64().unwrap_or(0) > 0, "{jsz}");
    assert!(jsz["config"]["max_storage"].as_u64().unwrap_or(0) > 0, "{jsz}");
    let store = jsz["config"]["store_dir"].as_str().unwrap_or_default();
    assert!(store.ends_with("/store/jetstream"), "JetStream does not use the harness's store: {jsz}");

    // The client port is the one `url` names, and it speaks NATS with JetStream.
    let info = info(&url);
    assert_eq!(info["jetstream"], true, "{info}");
    assert_eq!(format!("nats://127.0.0.1:{}", info["port"]), url, "{info}");
    assert_eq!(info["server_id"], jsz["server_id"], "the monitoring port belongs to another server");

    server.kill();
    assert!(TcpStream::connect(url.trim_start_matches("nats://")).is_err(), "the client port still answers");
    assert!(ureq::get(&server.monitor_url("/healthz")).call().is_err(), "the monitoring port still answers");
}

#[test]
fn cluster_elects_a_new_meta_leader_when_the_leader_is_killed_and_takes_it_back() {
    let t = Instant::now();
    let mut cluster = NatsCluster::start();
    eprintln!("cluster formed in {:?}", t.elapsed());
    assert_eq!(cluster.urls().len(), 3);

    // Three servers, each on the URL the harness gives, fully routed to the other two.
    let mut leaders = Vec::new();
    for i in 0..3 {
        let info = info(&cluster.url(i));
        assert_eq!(info["server_name"], format!("n{i}"), "{info}");
        assert_eq!(info["cluster"], CLUSTER_NAME, "{info}");
        assert_eq!(info["jetstream"], true, "{info}");
        let routez = get_json(&cluster.monitor_url(i, "/routez"));
        assert_eq!(routez["num_routes"], 2, "n{i}: {routez}");
        let jsz = get_json(&cluster.monitor_url(i, "/jsz"));
        assert_eq!(jsz["meta_cluster"]["name"], CLUSTER_NAME, "n{i}: {jsz}");
        assert_eq!(jsz["meta_cluster"]["cluster_size"], 3, "n{i}: {jsz}");
        leaders.push(jsz["meta_cluster"]["leader"].as_str().unwrap_or_default().to_string());
    }
    assert!(["n0", "n1", "n2"].contains(&leaders[0].as_str()), "no meta leader: {leaders:?}");
    assert!(leaders.iter().all(|l| *l == leaders[0]), "the nodes disagree on the meta leader: {leaders:?}");
    let old = leaders[0].clone();
    let old_i: usize = old[1..].parse().unwrap();
    assert_eq!(cluster.meta_leader(), Some(old_i));

    // SIGKILL the leader: the other two elect one of themselves.
    cluster.kill(old_i);
    let t = Instant::now();
    assert!(TcpStream::connect(cluster.url(old_i).trim_start_matches("nats://")).is_err(), "{old} still answers");
    let rest: Vec<usize> = (0..3).filter(|&i| i != old_i).collect();
    assert_eq!(cluster.urls(), rest.iter().map(|&i| cluster.url(i)).collect::<Vec<_>>());
    let new = loop {
        let seen: Vec<Option<String>> = rest.iter().map(|&i| leader_seen_by(&cluster, i)).collect();
        if let [Some(a), Some(b)] = &seen[..]
            && a == b
            && *a != old
        {
            break a.clone();
        }
        assert!(t.elapsed() < Duration::from_secs(30), "no new meta leader 30 s after killing {old}: {seen:?}");
        std::thread::sleep(Duration::from_millis(200));
    };
    eprintln!("new meta leader {new} (was {old}) after {:?}", t.elapsed());
    assert!(rest.iter().any(|&i| cluster.name(i) == new), "{new} is not a live node");
    for &i in &rest {
        let routez = get_json(&cluster.monitor_url(i, "/routez"));
        assert_eq!(routez["num_routes"], 1, "n{i} still routes to the killed node: {routez}");
    }

    // Restarted on its ports and store, the old leader rejoins as a follower of the new one.
    let t = Instant::now();
    cluster.restart(old_i);
    eprintln!("{old} rejoined in {:?}", t.elapsed());
    assert_eq!(cluster.urls().len(), 3);
    assert_eq!(info(&cluster.url(old_i))["server_name"], old);
    for i in 0..3 {
        let routez = get_json(&cluster.monitor_url(i, "/routez"));
        assert_eq!(routez["num_routes"], 2, "n{i}: {routez}");
        assert_eq!(leader_seen_by(&cluster, i).as_deref(), Some(new.as_str()), "n{i}");
    }
}
