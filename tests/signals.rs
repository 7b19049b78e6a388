//! SIGTERM (what `kill`, systemd and Docker send) and SIGINT (Ctrl-C) run one shutdown path: `serve`
//! logs it, closes the take being recorded with end reason `shutdown`, ends the websocket
//! sessions and exits 0; `worker` stops and exits 0.

mod common;

use std::io::{BufRead, BufReader};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use common::{Daemon, TOKEN};
use serde_json::json;
use tungstenite::Message;

fn wait_exit(child: &mut std::process::Child, what: &str) -> std::process::ExitStatus {
    let t = Instant::now();
    loop {
        if let Some(st) = child.try_wait().unwrap() {
            return st;
        }
        assert!(t.elapsed() < Duration::from_secs(30), "{what} did not exit after the signal");
        std::thread::sleep(Duration::from_millis(50));
    }
}

/// `kill -SIG` of `serve` mid-take: the websocket session gets a close frame, the process exits
/// 0, and the next start files the take, closed properly (not cut at a flush), as an incomplete
/// demo whose end record says `shutdown`.
fn a_signal_mid_take_exits_0_and_keeps_the_take(signal: &str) {
    let dir = tempfile::tempdir().unwrap();
    let mut d = Daemon::start(dir.path(), &[]);
    let mut ws = common::ws::connect(&d);
    assert_eq!(common::ws::cmd(&mut ws, 1, json!({"cmd": "reset", "mode": "full"}))["ok"], true);
    assert_eq!(common::ws::cmd(&mut ws, 2, json!({"cmd": "start", "operator": signal}))["ok"], true);
    d.wait_status("recording 50 steps", |s| s["progress"]["steps"].as_u64().unwrap_or(0) >= 50);
    let pid = d.child.id().to_string();
    assert!(Command::new("kill").args([format!("-{signal}"), pid]).status().unwrap().success());
    let closed = loop {
        match ws.read() {
            Ok(Message::Close(_)) => break true,
            Ok(_) => continue,
            Err(_) => break false,
        }
    };
    assert!(closed, "{signal}: the websocket session should end with a close frame");
    let status = wait_exit(&mut d.child, "serve");
    assert_eq!(status.code(), Some(0), "{signal} runs the shutdown path and exits 0: {status}");

    // Restarted on the same data dir, the take is there, its end record saying shutdown.
    let d = Daemon::start(dir.path(), &[]);
    let list = d.get_json("/api/demos");
    let list = list.as_array().unwrap();
    assert_eq!(list.len(), 1, "{list:?}");
    assert_eq!(list[0]["operator"], signal);
    assert!(list[0]["tags"].as_array().unwrap().contains(&json!("incomplete")));
    let (_, bytes) = d.get(&format!("/api/demos/{}/file", list[0]["id"]));
    let ep = recordings::EpisodeReader::from_bytes(&bytes, signal, recordings::ReadMode::Strict).unwrap();
    let end = ep.end.expect("an end record");
    assert_eq!(end.reason, recordings::EndReason::Shutdown);
    assert_eq!(end.steps as usize, ep.steps.len());
    assert!(ep.steps.len() >= 50, "{} steps", ep.steps.len());
}

#[test]
fn sigterm_mid_take_exits_0_and_the_take_is_kept_with_end_reason_shutdown() {
    a_signal_mid_take_exits_0_and_keeps_the_take("TERM");
}

#[test]
fn ctrl_c_mid_take_ends_sessions_closes_the_recording_and_exits_0() {
    a_signal_mid_take_exits_0_and_keeps_the_take("INT");
}

#[test]
fn sigterm_stops_a_worker_and_it_exits_0() {
    let dir = tempfile::tempdir().unwrap();
    let d = Daemon::start(dir.path(), &[]);
    let work = dir.path().join("worker");
    let mut worker = Command::new(env!("CARGO_BIN_EXE_dexrec-e2e"))
        .args(["worker", "--server", &d.base, "--token", TOKEN, "--poll-s", "0.2", "--work-dir"])
        .arg(&work)
        .env("RUST_LOG", "info")
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .expect("start dexrec worker");
    // "worker started" comes after the signal handlers are installed.
    let mut stderr = BufReader::new(worker.stderr.take().unwrap());
    let mut line = String::new();
    while !line.contains("worker started") {
        line.clear();
        assert!(stderr.read_line(&mut line).unwrap() > 0, "the worker ended before it started");
    }
    let pid = worker.id().to_string();
    assert!(Command::new("kill").args(["-TERM", &pid]).status().unwrap().success());
    let mut rest = String::new();
    let drain = std::thread::spawn(move || {
        let _ = std::io::Read::read_to_string(&mut stderr, &mut rest);
        rest
    });
    let status = wait_exit(&mut worker, "worker");
    let logged = drain.join().unwrap();
    assert_eq!(status.code(), Some(0), "{status}: {logged}");
    assert!(logged.contains("SIGTERM"), "the worker says why it stops: {logged}");
}
