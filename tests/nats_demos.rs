//! `capture::demo_store::nats::NatsDemoStore` against a real `nats-server`: two stations share
//! one store with unique ids, each hears of the other's demos from the index watch, files are
//! checked against their records, a demo is never listed before its file is whole, and deletes
//! take record and file; and `natsbus::kv_create`, the create both stores retry through.

mod common;

use std::sync::Arc;
use std::time::Duration;

use capture::demo_store::DemoStore;
use capture::demo_store::nats::NatsDemoStore;
use capture::store::{DamagedFile, NewDemo};
use common::nats::NatsServer;
use natsbus::{Bus, NatsOptions};

fn station(server: &NatsServer, name: &str) -> (Arc<Bus>, NatsDemoStore) {
    let bus = Arc::new(Bus::connect(NatsOptions::new(server.url(), name)).expect("connect"));
    let store = NatsDemoStore::open(bus.clone(), name).expect("open the demo store");
    (bus, store)
}

fn demo(operator: &str, steps: i64) -> NewDemo {
    NewDemo {
        created_wall_us: 1_700_000_000_000_000 + steps,
        operator: operator.into(),
        mode: protocol::DemoMode::Full,
        init_state: sim::InitState::new([0.1, 0.0], [0.0, 0.0, 0.2]),
        task: sim::Task::Relocate,
        task_init: None,
        steps,
        success: steps % 2 == 0,
        tags: vec!["simulated".into()],
        complete: true,
    }
}

#[test]
fn two_stations_share_one_store_with_unique_ids() {
    let server = NatsServer::start();
    let (_bus_a, a) = station(&server, "a");
    let (bus_b, b) = station(&server, "b");
    let mut b_hears = b.changes().expect("a shared store announces changes");

    // Both stations store at once: every id is handed out once.
    let (ra, rb) = std::thread::scope(|s| {
        let ta = s.spawn(|| (0..6).map(|i| a.insert(demo("ana", i), &[i as u8; 3000], "mcap").unwrap()).collect());
        let tb = s.spawn(|| (0..6).map(|i| b.insert(demo("bo", i), &[100 + i as u8; 200], "mcap").unwrap()).collect());
        let ra: Vec<protocol::DemoRecord> = ta.join().unwrap();
        let rb: Vec<protocol::DemoRecord> = tb.join().unwrap();
        (ra, rb)
    });
    let mut ids: Vec<i64> = ra.iter().chain(&rb).map(|r| r.id).collect();
    ids.sort();
    assert_eq!(ids, (1..=12).collect::<Vec<_>>(), "ids are unique across stations and dense");
    assert!(ra.iter().all(|r| r.station == "a") && rb.iter().all(|r| r.station == "b"));

    // Each station lists every demo, newest first, with the record as stored.
    for s in [&a, &b] {
        let list = s.list().unwrap();
        assert_eq!(list.iter().map(|r| r.id).collect::<Vec<_>>(), (1..=12).rev().collect::<Vec<_>>());
        assert_eq!(s.get(ra[2].id).unwrap().as_ref(), Some(&ra[2]));
    }
    // Station b heard of a's demos (and its own) from the watch.
    let mut heard = 0;
    while b_hears.try_recv().is_ok() {
        heard += 1;
    }
    let t = std::time::Instant::now();
    while heard < 12 && t.elapsed() < Duration::from_secs(5) {
        if b_hears.try_recv().is_ok() {
            heard += 1;
        } else {
            std::thread::sleep(Duration::from_millis(20));
        }
    }
    assert!(heard >= 12, "b heard of {heard} of 12 new demos");

    // Files read back whole and checked; a file replaced behind the store's back fails its check.
    assert_eq!(b.read_verified(&ra[3]).unwrap().unwrap(), vec![3u8; 3000]);
    bus_b.block_on(async {
        let files = bus_b.object_store("dexrec_demos").await.unwrap();
        files.put(&rb[1].file, b"tampered").await.unwrap();
    });
    let err = a.read_verified(&rb[1]).unwrap().unwrap_err();
    assert!(matches!(&err, DamagedFile::Checksum { file, .. } if file.ends_with(&rb[1].file)), "{err:?}");
    let text = err.to_string();
    assert!(text.contains("checksum mismatch") && text.contains(&rb[1].file), "{text}");

    // Delete: gone for both, file too; deleting again says there was none.
    assert!(a.delete(rb[0].id).unwrap());
    assert_eq!(b.get(rb[0].id).unwrap(), None);
    assert!(!b.delete(rb[0].id).unwrap());
    let missing = b.read_verified(&rb[0]).unwrap().unwrap_err();
    assert!(matches!(&missing, DamagedFile::Missing { demo, .. } if *demo == rb[0].id), "{missing:?}");
    assert!(missing.to_string().contains("missing"), "{missing}");
    assert_eq!(b.list().unwrap().len(), 11);
    assert!(a.orphans().unwrap().is_empty());
}

#[test]
fn a_file_without_its_record_is_never_listed() {
    let server = NatsServer::start();
    let (bus, a) = station(&server, "a");
    let kept = a.insert(demo("ana", 4), b"whole", "mcap").unwrap();
    // What a station that died between the file and the record leaves behind.
    bus.block_on(async {
        let files = bus.object_store("dexrec_demos").await.unwrap();
        files.put("demo-000099-deadbeef.mcap", b"half").await.unwrap();
    });
    let (_bus_b, b) = station(&server, "b");
    assert_eq!(b.list().unwrap(), vec![kept]);
    assert_eq!(b.orphans().unwrap(), vec!["demo-000099-deadbeef.mcap".to_string()]);
    // A record that is not one is named, not skipped silently.
    bus.block_on(async {
        let index = bus.jetstream().get_key_value("dexrec_demos").await.unwrap();
        index.put("demo.7", "not json".into()).await.unwrap();
    });
    let err = b.list().unwrap_err().to_string();
    assert!(err.contains("store row 7") && err.contains("demo index"), "{err}");
}

#[test]
fn collect_stores_its_demos_on_the_cluster_not_in_its_data_dir() {
    let server = NatsServer::start();
    let dir = tempfile::tempdir().unwrap();
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_dexrec-e2e"))
        .args(["collect", "--demonstrator", "scripted", "--space", "restrictive", "--n", "2", "--horizon", "30"])
        .args(["--nats", &server.url(), "--station", "robot", "--json", "--log", "warn", "--data"])
        .arg(dir.path())
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let summary: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let (_bus, b) = station(&server, "b");
    let listed = b.list().unwrap();
    let ids: Vec<i64> = listed.iter().rev().map(|r| r.id).collect();
    assert_eq!(serde_json::json!(ids), summary["ids"], "{summary}");
    assert!(listed.iter().all(|r| r.station == "robot" && r.steps == 30), "{listed:?}");
    // Each downloads whole and reads back as an episode of 30 steps.
    for r in &listed {
        let bytes = b.read_verified(r).unwrap().unwrap();
        let ep = recordings::EpisodeReader::from_bytes(&bytes, &r.file, recordings::ReadMode::Strict).unwrap();
        assert_eq!(ep.steps.len(), 30);
    }
    let local = capture::store::Store::open(dir.path()).unwrap();
    assert!(local.list().unwrap().is_empty(), "nothing stored locally");
}

/// A private certificate authority and a certificate for 127.0.0.1 it signed, made with
/// `openssl`: (ca.pem, server-cert.pem, server-key.pem).
fn private_ca(dir: &std::path::Path) -> (std::path::PathBuf, std::path::PathBuf, std::path::PathBuf) {
    let run = |args: &[&str]| {
        let out = std::process::Command::new("openssl").args(args).current_dir(dir).output().expect("run openssl");
        assert!(out.status.success(), "openssl {args:?}: {}", String::from_utf8_lossy(&out.stderr));
    };
    run(&[
        "req",
        "-x509",
        "-newkey",
        "rsa:2048",
        "-nodes",
        "-days",
        "1",
        "-subj",
        "/CN=dexrec test CA",
        "-keyout",
        "ca-key.pem",
        "-out",
        "ca.pem",
    ]);
    run(&[
        "req",
        "-newkey",
        "rsa:2048",
        "-nodes",
        "-subj",
        "/CN=127.0.0.1",
        "-keyout",
        "server-key.pem",
        "-out",
        "server.csr",
    ]);
    std::fs::write(dir.join("san.ext"), "subjectAltName=IP:127.0.0.1\n").unwrap();
    run(&[
        "x509",
        "-req",
        "-in",
        "server.csr",
        "-CA",
        "ca.pem",
        "-CAkey",
        "ca-key.pem",
        "-CAcreateserial",
        "-days",
        "1",
        "-extfile",
        "san.ext",
        "-out",
        "server-cert.pem",
    ]);
    (dir.join("ca.pem"), dir.join("server-cert.pem"), dir.join("server-key.pem"))
}

#[test]
fn a_tls_server_is_reached_with_its_ca_and_refused_without_it() {
    let certs = tempfile::tempdir().unwrap();
    let (ca, cert, key) = private_ca(certs.path());
    let server =
        NatsServer::start_with(&["--tls", "--tlscert", cert.to_str().unwrap(), "--tlskey", key.to_str().unwrap()]);
    let url = format!("tls://127.0.0.1:{}", server.port());
    let dir = tempfile::tempdir().unwrap();
    let collect = |extra: &[&str]| {
        std::process::Command::new(env!("CARGO_BIN_EXE_dexrec-e2e"))
            .args(["collect", "--demonstrator", "scripted", "--space", "restrictive", "--n", "1", "--horizon", "20"])
            .args(["--nats", &url, "--station", "tls", "--log", "warn", "--data"])
            .arg(dir.path())
            .args(extra)
            .output()
            .unwrap()
    };
    // Without the CA the server's certificate is not trusted: a clear error naming the URL.
    let refused = collect(&[]);
    assert!(!refused.status.success());
    let err = String::from_utf8_lossy(&refused.stderr);
    assert!(err.contains(&url) && err.contains("--nats-tls-ca"), "{err}");
    // With it, the demo is stored over TLS.
    let stored = collect(&["--nats-tls-ca", ca.to_str().unwrap()]);
    assert!(stored.status.success(), "{}", String::from_utf8_lossy(&stored.stderr));
    let mut options = NatsOptions::new(url.clone(), "check");
    options.tls_ca = Some(ca);
    let bus = Arc::new(Bus::connect(options).expect("connect over TLS"));
    let store = NatsDemoStore::open(bus, "check").unwrap();
    let listed = store.list().unwrap();
    assert_eq!(listed.len(), 1);
    assert_eq!((listed[0].station.as_str(), listed[0].steps), ("tls", 20));
}

#[test]
fn the_store_benchmark_times_both_backends_and_leaves_nothing_behind() {
    let server = NatsServer::start();
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_dexrec-e2e"))
        .args(["bench", "--nats", &server.url(), "--rounds", "3", "--json", "--log", "warn"])
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let report: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let ops = report["ops"].as_array().unwrap();
    let names: Vec<&str> = ops.iter().map(|o| o["op"].as_str().unwrap()).collect();
    assert_eq!(
        names,
        ["save a demo", "list the demos", "read a demo back (checked)", "queue a job", "claim + hand back a job"]
    );
    for o in ops {
        let (l, n, r) = (o["local_ms"].as_f64().unwrap(), o["nats_ms"].as_f64().unwrap(), o["ratio"].as_f64().unwrap());
        assert!(l > 0.0 && n > 0.0 && (r - n / l).abs() < 1e-9 * r.max(1.0), "{o}");
    }
    // --rounds 3 is three rounds: three demos saved, each operation timed three times.
    assert_eq!((report["rounds"].as_u64(), report["listed"].as_u64()), (Some(3), Some(3)), "{report}");
    assert!(report["demo_bytes"].as_u64().unwrap() > 100_000, "{report}");
    // Its streams and buckets are gone; a deployment's would be untouched.
    let bus = Bus::connect(NatsOptions::new(server.url(), "check")).unwrap();
    let left: Vec<String> = bus.block_on(async {
        let mut names = bus.jetstream().stream_names();
        let mut all = Vec::new();
        while let Some(n) = futures_next(&mut names).await {
            all.push(n);
        }
        all
    });
    assert!(left.is_empty(), "streams left behind: {left:?}");
}

async fn futures_next<S: futures::Stream<Item = Result<String, E>> + Unpin, E: std::fmt::Debug>(
    s: &mut S,
) -> Option<String> {
    futures::StreamExt::next(s).await.map(|r| r.unwrap())
}

/// `natsbus::kv_create`, which stores demo records and job entries: a retry of a create whose
/// reply was lost finds its own value and counts as stored, leaving the entry as it was; another
/// writer's value at the key is `Taken` and stays.
#[test]
fn a_create_retried_after_a_lost_reply_is_stored_once_and_a_clash_is_taken() {
    let server = NatsServer::start();
    let bus = Bus::connect(NatsOptions::new(server.url(), "create")).unwrap();
    bus.block_on(async {
        let kv = bus.key_value("create_check", 1).await.unwrap();
        // Each writer knows its value by its bytes (as the job queue does).
        let create = |value: &'static str| {
            natsbus::kv_create(&kv, "demo.7", value.into(), "create demo.7", move |held| held == value.as_bytes())
        };
        assert_eq!(create("station a, sha 1f").await.unwrap(), natsbus::Created::Stored);
        let first = kv.entry("demo.7").await.unwrap().unwrap();
        // The retry: the key exists, holding what this writer stored.
        assert_eq!(create("station a, sha 1f").await.unwrap(), natsbus::Created::Stored);
        // Another writer under the same id: refused, and the stored value is untouched.
        assert_eq!(create("station b, sha 09").await.unwrap(), natsbus::Created::Taken);
        let now = kv.entry("demo.7").await.unwrap().unwrap();
        assert_eq!((now.revision, &now.value[..]), (first.revision, &b"station a, sha 1f"[..]));
    });
}
