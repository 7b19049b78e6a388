//! A flood without the token against a real daemon: 25 000 half-open connections (each sent
//! only the start of a request) from child processes, while a take is recorded over a
//! websocket opened before it. `/api/health` answers within 15 s of the flood being in place,
//! the take saves over that websocket, and the daemon stays within its connection cap; a body
//! that stops coming is answered, not held.

mod common;

use std::io::{BufRead, BufReader, Read, Write};
use std::net::TcpStream;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use common::{Daemon, TOKEN};
use serde_json::{Value, json};

/// Connections the flood opens, and how many child processes hold them (the test process's
/// descriptor limit here is 20 000, so each child holds a third).
const FLOOD: usize = 25_000;
const FLOODERS: usize = 3;

/// The daemon's cap on connections (`server/src/daemon/listen/fds.rs`, `MAX_CONNECTIONS`) and
/// the descriptors it keeps besides them (`RESERVE_FDS`).
const MAX_CONNECTIONS: usize = 4096;
const RESERVE_FDS: usize = 256;

/// One flooder: opens `n` connections from its own loopback address (so the three do not share
/// ephemeral ports), sends each the start of a request and no more, prints `ready N`, then holds
/// them until its stdin closes, and prints how many the daemon had closed.
const FLOODER: &str = r#"
import socket, sys
host, port, n, src = sys.argv[1], int(sys.argv[2]), int(sys.argv[3]), sys.argv[4]
socks = []
for _ in range(n):
    s = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
    s.settimeout(60)
    s.bind((src, 0))
    s.connect((host, port))
    try:
        s.send(b"GET /api/health HTTP/1.1\r\nHost: x\r\n")
    except OSError:
        pass
    socks.append(s)
print("ready", len(socks), flush=True)
sys.stdin.read()
closed = 0
for s in socks:
    s.setblocking(False)
    try:
        if s.recv(1) == b"":
            closed += 1
    except BlockingIOError:
        pass
    except OSError:
        closed += 1
print("closed", closed, flush=True)
"#;

/// The descriptors process `pid` holds now.
fn open_fds(pid: u32) -> usize {
    std::fs::read_dir(format!("/proc/{pid}/fd")).map(|d| d.count()).unwrap_or(0)
}

struct Flooder {
    child: Child,
    stdout: BufReader<std::process::ChildStdout>,
}

impl Flooder {
    fn start(port: &str, n: usize, index: usize) -> Flooder {
        let src = format!("127.0.0.{}", 2 + index);
        let mut child = Command::new("python3")
            .args(["-c", FLOODER, "127.0.0.1", port, &n.to_string(), &src])
            .stdin(Stdio::piped())
            .stdout(Stdio::piped())
            .stderr(Stdio::inherit())
            .spawn()
            .expect("python3 runs");
        let stdout = BufReader::new(child.stdout.take().unwrap());
        Flooder { child, stdout }
    }

    /// Waits for its `ready N` line; returns N.
    fn ready(&mut self) -> usize {
        let mut line = String::new();
        self.stdout.read_line(&mut line).unwrap();
        line.strip_prefix("ready ").unwrap_or_else(|| panic!("flooder said {line:?}")).trim().parse().unwrap()
    }

    /// Closes its connections; returns how many the daemon had closed first.
    fn stop(mut self) -> usize {
        drop(self.child.stdin.take());
        let mut line = String::new();
        self.stdout.read_line(&mut line).unwrap();
        assert!(self.child.wait().unwrap().success());
        line.strip_prefix("closed ").unwrap_or_else(|| panic!("flooder said {line:?}")).trim().parse().unwrap()
    }
}

impl Drop for Flooder {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

#[test]
fn a_take_over_an_open_websocket_saves_through_25000_half_open_connections() {
    let dir = tempfile::tempdir().unwrap();
    // The take runs until it is stopped (the default horizon, 1000 steps, is 10 s).
    let d = Daemon::start(dir.path(), &["--max-steps", "1000000"]);
    let pid = d.child.id();
    let at_rest = open_fds(pid);
    let mut ws = common::ws::connect(&d);
    let r = common::ws::cmd(&mut ws, 1, json!({"cmd": "reset", "mode": "restrictive"}));
    assert_eq!(r["ok"], true, "{r}");
    let r = common::ws::cmd(&mut ws, 2, json!({"cmd": "start", "operator": "flooded"}));
    assert_eq!(r["ok"], true, "{r}");

    let port = d.base.rsplit(':').next().unwrap().to_string();
    let mut flooders: Vec<Flooder> =
        (0..FLOODERS).map(|i| Flooder::start(&port, FLOOD.div_ceil(FLOODERS), i)).collect();
    let opened: usize = flooders.iter_mut().map(Flooder::ready).sum();
    assert!(opened >= FLOOD, "{opened} connections opened");
    let in_place = Instant::now();

    // /api/health answers again, without the token, within 15 s of the flood being in place.
    let agent = ureq::AgentBuilder::new().timeout(Duration::from_secs(5)).build();
    loop {
        match agent.get(&d.url("/api/health")).call() {
            Ok(r) if r.status() == 200 => break,
            _ => {}
        }
        assert!(in_place.elapsed() < Duration::from_secs(15), "/api/health did not answer within 15 s of the flood");
        std::thread::sleep(Duration::from_millis(100));
    }
    // The daemon stayed under its cap: never near its descriptor limit.
    let during = open_fds(pid);
    eprintln!(
        "flood: {opened} connections in place; /api/health answered {:?} later; {during} descriptors open (at rest {at_rest})",
        in_place.elapsed()
    );
    assert!(during <= MAX_CONNECTIONS + RESERVE_FDS, "{during} descriptors open during the flood (at rest {at_rest})");

    // The take being recorded over the websocket opened before the flood stops and saves.
    let r = common::ws::cmd(&mut ws, 3, json!({"cmd": "stop"}));
    assert_eq!(r["ok"], true, "{r}");
    let steps = r["result"]["steps"].as_u64().unwrap_or(0);
    assert!(steps > 0, "{r}");
    let r = common::ws::cmd(&mut ws, 4, json!({"cmd": "save", "tags": ["flood"]}));
    assert_eq!(r["ok"], true, "the take saves during the flood: {r}");
    let demo = r["result"]["demo"].clone();
    assert_eq!(demo["steps"].as_u64(), Some(steps), "{demo}");
    let (code, bytes) = d.get(&format!("/api/demos/{}/file", demo["id"]));
    assert_eq!(code, 200);
    let ep = recordings::EpisodeReader::from_bytes(&bytes, "flooded", recordings::ReadMode::Strict).unwrap();
    assert_eq!(ep.steps.len() as u64, steps);
    assert_eq!(ep.end.expect("an end record").reason, recordings::EndReason::Stopped);

    // The daemon closed the connections it could not hold (evicted, or timed out reading
    // their headers): at most its cap stayed open, besides any still waiting in the listen
    // backlog (tokio's, 1024) to be accepted.
    let closed: usize = flooders.drain(..).map(Flooder::stop).sum();
    eprintln!("flood: the daemon closed {closed} of the {opened} connections");
    assert!(opened - closed <= MAX_CONNECTIONS + 1024, "{closed} of {opened} flood connections closed by the daemon");

    // After the flood: healthy, and the websocket session still answers.
    assert_eq!(agent.get(&d.url("/api/health")).call().map(|r| r.status()).ok(), Some(200));
    assert_eq!(common::ws::cmd(&mut ws, 5, json!({"cmd": "ping"}))["ok"], true);
    let list = d.get_json("/api/demos");
    assert_eq!(list.as_array().map(Vec::len), Some(1), "{list}");
}

/// Sends `head` and `body` on a fresh connection and reads the answer's status line and body
/// (the read is bounded so a hang fails instead of blocking the suite).
fn raw_request(d: &Daemon, head: &str, body: &[u8]) -> (String, Value, Duration) {
    let addr = d.base.trim_start_matches("http://").to_string();
    let mut s = TcpStream::connect(addr).unwrap();
    s.set_read_timeout(Some(Duration::from_secs(60))).unwrap();
    s.write_all(head.as_bytes()).unwrap();
    s.write_all(body).unwrap();
    let sent = Instant::now();
    let mut answer = Vec::new();
    let _ = s.read_to_end(&mut answer);
    let took = sent.elapsed();
    let text = String::from_utf8_lossy(&answer).into_owned();
    let status = text.lines().next().unwrap_or("").to_string();
    let json = text.split("\r\n\r\n").nth(1).and_then(|b| serde_json::from_str(b).ok()).unwrap_or(Value::Null);
    (status, json, took)
}

#[test]
fn a_body_that_stops_coming_is_answered_not_held() {
    let dir = tempfile::tempdir().unwrap();
    let d = Daemon::start(dir.path(), &[]);
    let kilobyte = vec![0x80u8; 1024];

    // Declares 100 MB (over the upload limit), sends 1 KB: answered within 5 s.
    let head = format!(
        "POST /api/demos HTTP/1.1\r\nHost: x\r\nAuthorization: Bearer {TOKEN}\r\nContent-Type: application/octet-stream\r\nContent-Length: 104857600\r\n\r\n"
    );
    let (status, body, took) = raw_request(&d, &head, &kilobyte);
    assert!(status.starts_with("HTTP/1.1 413"), "{status}");
    assert!(body["error"].as_str().unwrap_or("").contains("104857600"), "{body}");
    assert!(took < Duration::from_secs(5), "answered after {took:?}");

    // The same without the token.
    let head = "POST /api/demos HTTP/1.1\r\nHost: x\r\nContent-Length: 104857600\r\n\r\n";
    let (status, _, took) = raw_request(&d, head, &kilobyte);
    assert!(status.starts_with("HTTP/1.1 4"), "{status}");
    assert!(took < Duration::from_secs(5), "answered after {took:?}");

    // Declares 1 MB (under the limit), sends 1 KB and stops: 408 with a JSON error, the
    // connection closed.
    let head = format!(
        "POST /api/demos HTTP/1.1\r\nHost: x\r\nAuthorization: Bearer {TOKEN}\r\nContent-Type: application/octet-stream\r\nContent-Length: 1000000\r\n\r\n"
    );
    let (status, body, _) = raw_request(&d, &head, &kilobyte);
    assert!(status.starts_with("HTTP/1.1 408"), "{status}");
    assert!(body["error"].as_str().unwrap_or("").contains("stalled"), "{body}");

    // Headers that never end: the connection is closed (no answer is owed).
    let (status, _, _) = raw_request(&d, "GET /api/health HTTP/1.1\r\nHost: x\r\n", b"");
    assert!(status.is_empty() || status.starts_with("HTTP/1.1 408"), "{status}");

    // And the daemon answers as before.
    assert_eq!(ureq::get(&d.url("/api/health")).call().map(|r| r.status()).ok(), Some(200));
}
