//! Shared helpers for the end-to-end tests: a real `dexrec serve` process on a free port with
//! its own data directory, small HTTP/websocket clients, a WebDriver client (`webdriver`) and
//! real `nats-server` processes, single and clustered (`nats`), episode files made here
//! (`episodes`), a process's resident memory from `/proc` (`proc`), the checks of a saved demo
//! of door, hammer or pen (`task_demos`) and a websocket client of the control protocol (`ws`).

#![allow(dead_code)]

use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

pub mod episodes;
pub mod nats;
pub mod proc;
pub mod task_demos;
pub mod webdriver;
pub mod ws;

pub const TOKEN: &str = "test-token-123";

/// A demo store with nothing in it, for job queues whose jobs train NPG from scratch and list no
/// demos.
pub struct NoDemos;

impl jobs::DemoCatalog for NoDemos {
    fn check_trainable(&self, _id: i64) -> Result<(), jobs::DemoProblem> {
        Err(jobs::DemoProblem::Missing)
    }
}

/// A tiny but complete run: BC, `iterations` DAPG iterations, evaluation, a checkpoint each.
pub fn tiny_config(iterations: usize) -> serde_json::Value {
    serde_json::json!({
        "iterations": iterations,
        "traj_per_iter": 4,
        "horizon": 40,
        "space": "restrictive",
        "bc": {"epochs": 2},
        "eval": {"episodes": 2},
        "value": {"hidden": [16, 16]},
        "checkpoint_every": 1,
    })
}

/// `serve`'s arguments for a test daemon: 127.0.0.1:0, the test token, `data`.
pub fn serve_args(data: &Path) -> Vec<std::ffi::OsString> {
    let mut args: Vec<std::ffi::OsString> =
        ["serve", "--listen", "127.0.0.1:0", "--token", TOKEN, "--data"].iter().map(Into::into).collect();
    args.push(data.into());
    args
}

/// The repository this test binary was built from.
pub fn repo_root() -> PathBuf {
    PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/.."))
}

/// Installs the binary under test into `prefix` with `scripts/install.sh` (what `make install`
/// runs): `prefix/bin/dexrec` and `prefix/lib/libmujoco.so*`. Returns the installed binary.
pub fn install(prefix: &Path) -> PathBuf {
    let script = repo_root().join("scripts/install.sh");
    let o = Command::new(&script)
        .arg(prefix)
        .arg(env!("CARGO_BIN_EXE_dexrec-e2e"))
        .output()
        .expect("run scripts/install.sh");
    assert!(o.status.success(), "scripts/install.sh failed: {}", String::from_utf8_lossy(&o.stderr));
    prefix.join("bin/dexrec")
}

/// Whether this process is root (user namespaces, mounts and other users need it).
pub fn is_root() -> bool {
    Command::new("id").arg("-u").output().map(|o| String::from_utf8_lossy(&o.stdout).trim() == "0").unwrap_or(false)
}

/// A running daemon; killed on drop.
pub struct Daemon {
    pub child: Child,
    pub base: String,
    pub data: PathBuf,
    /// Taken just before the process was spawned: whatever the daemon measured on its own clock
    /// (host µs since it started) or sent to a page happened within `started.elapsed()`, the
    /// load-independent bound tests hold latencies to.
    pub started: Instant,
}

impl Daemon {
    /// Starts `dexrec serve` on 127.0.0.1:0 with `data` and extra args; waits for its URL line.
    pub fn start(data: &Path, extra: &[&str]) -> Daemon {
        let mut cmd = Command::new(env!("CARGO_BIN_EXE_dexrec-e2e"));
        cmd.args(serve_args(data)).args(extra);
        Self::spawn(cmd, data)
    }

    /// Starts `dexrec serve` listening on `listen` (e.g. the port a killed daemon had, to start
    /// it again where its page reconnects) with `data` and extra args; waits for its URL line.
    pub fn start_listening(data: &Path, listen: &str, extra: &[&str]) -> Daemon {
        let mut cmd = Command::new(env!("CARGO_BIN_EXE_dexrec-e2e"));
        cmd.args(["serve", "--listen", listen, "--token", TOKEN, "--data"]).arg(data).args(extra);
        Self::spawn(cmd, data)
    }

    /// The `host:port` this daemon listens on.
    pub fn listen_addr(&self) -> String {
        self.base.trim_start_matches("http://").to_string()
    }

    /// Starts `cmd`, a command that ends up running `serve` with [`serve_args`] (`data`, the test
    /// token, a free port) and prints its URL line first; waits until it answers.
    pub fn spawn(mut cmd: Command, data: &Path) -> Daemon {
        let started = Instant::now();
        let mut child = cmd.stdout(Stdio::piped()).stderr(Stdio::inherit()).spawn().expect("start dexrec serve");
        let stdout = child.stdout.take().unwrap();
        let mut line = String::new();
        BufReader::new(stdout).read_line(&mut line).expect("read the URL line");
        let url = line.trim().rsplit(' ').next().unwrap().to_string();
        let base = url.split("/?").next().unwrap().to_string();
        assert!(base.starts_with("http://127.0.0.1:"), "unexpected first line: {line}");
        let d = Daemon { child, base, data: data.to_path_buf(), started };
        d.wait_healthy();
        d
    }

    pub fn wait_healthy(&self) {
        let t = Instant::now();
        while t.elapsed() < Duration::from_secs(20) {
            if ureq::get(&format!("{}/api/health", self.base)).call().is_ok() {
                return;
            }
            std::thread::sleep(Duration::from_millis(50));
        }
        panic!("daemon at {} never became healthy", self.base);
    }

    /// The typed client of the daemon's jobs and demos API (what workers and the study use).
    pub fn client(&self) -> jobs::Client {
        jobs::Client::new(&self.base, TOKEN)
    }

    pub fn url(&self, path: &str) -> String {
        format!("{}{path}", self.base)
    }

    pub fn ws_url(&self) -> String {
        format!("{}/ws?token={TOKEN}", self.base.replacen("http://", "ws://", 1))
    }

    /// GET with the token; returns (status, body).
    pub fn get(&self, path: &str) -> (u16, Vec<u8>) {
        status_body(ureq::get(&self.url(path)).set("Authorization", &format!("Bearer {TOKEN}")).call())
    }

    /// GET a file with the token: its status, `Content-Type`, the file name of its
    /// `Content-Disposition`, and its bytes.
    pub fn download(&self, path: &str) -> Download {
        let resp = match ureq::get(&self.url(path)).set("Authorization", &format!("Bearer {TOKEN}")).call() {
            Ok(resp) => resp,
            Err(ureq::Error::Status(_, resp)) => resp,
            Err(e) => panic!("GET {path}: transport error: {e}"),
        };
        let status = resp.status();
        let content_type = resp.header("Content-Type").unwrap_or("").to_string();
        let filename = resp
            .header("Content-Disposition")
            .and_then(|d| d.split("filename=\"").nth(1))
            .map(|n| n.trim_end_matches('"').to_string())
            .unwrap_or_default();
        let mut bytes = Vec::new();
        std::io::Read::read_to_end(&mut resp.into_reader(), &mut bytes).unwrap();
        Download { status, content_type, filename, bytes }
    }

    pub fn get_json(&self, path: &str) -> serde_json::Value {
        let (code, body) = self.get(path);
        assert_eq!(code, 200, "GET {path}: {}", String::from_utf8_lossy(&body));
        serde_json::from_slice(&body).unwrap()
    }

    /// POST JSON to /api/control.
    pub fn control(&self, cmd: serde_json::Value) -> (u16, serde_json::Value) {
        let r = ureq::post(&self.url("/api/control"))
            .set("Authorization", &format!("Bearer {TOKEN}"))
            .send_string(&cmd.to_string());
        let (code, body) = status_body(r);
        (code, serde_json::from_slice(&body).unwrap_or(serde_json::Value::Null))
    }

    pub fn upload(&self, bytes: &[u8]) -> (u16, serde_json::Value) {
        let r = ureq::post(&self.url("/api/demos"))
            .set("Authorization", &format!("Bearer {TOKEN}"))
            .set("Content-Type", "application/octet-stream")
            .send_bytes(bytes);
        let (code, body) = status_body(r);
        (code, serde_json::from_slice(&body).unwrap_or(serde_json::Value::Null))
    }

    pub fn delete(&self, path: &str) -> u16 {
        status_body(ureq::delete(&self.url(path)).set("Authorization", &format!("Bearer {TOKEN}")).call()).0
    }

    /// Waits until the status satisfies `pred` (bounded; for phases, not timing).
    pub fn wait_status(&self, what: &str, pred: impl Fn(&serde_json::Value) -> bool) -> serde_json::Value {
        let t = Instant::now();
        loop {
            let s = self.get_json("/api/status");
            if pred(&s) {
                return s;
            }
            assert!(t.elapsed() < Duration::from_secs(30), "timed out waiting for {what}: {s}");
            std::thread::sleep(Duration::from_millis(50));
        }
    }

    /// The status as of now: snapshots are built on the viewer thread, so one read right after
    /// a command's reply may still show the tick before it. Waits (bounded) for a state whose
    /// tick started after this call on the daemon's clock (µs since it started, which is less
    /// than `started.elapsed()`), so every command answered before the call is in it.
    pub fn status_now(&self) -> serde_json::Value {
        let bound_us = i64::try_from(self.started.elapsed().as_micros()).unwrap();
        self.wait_status("a state after the last reply", |s| s["state_host_us"].as_i64().unwrap_or(0) > bound_us)
    }

    /// POST a JSON body with the token; returns (status, JSON body or Null).
    pub fn post_json(&self, path: &str, body: &serde_json::Value) -> (u16, serde_json::Value) {
        self.post_text(path, &body.to_string())
    }

    /// POST raw text with the token; returns (status, JSON body or Null).
    pub fn post_text(&self, path: &str, body: &str) -> (u16, serde_json::Value) {
        let r = ureq::post(&self.url(path))
            .set("Authorization", &format!("Bearer {TOKEN}"))
            .set("Content-Type", "application/json")
            .send_string(body);
        let (code, body) = status_body(r);
        (code, serde_json::from_slice(&body).unwrap_or(serde_json::Value::Null))
    }

    /// PUT bytes with the token; returns (status, JSON body or Null).
    pub fn put(&self, path: &str, bytes: &[u8]) -> (u16, serde_json::Value) {
        let r = ureq::put(&self.url(path)).set("Authorization", &format!("Bearer {TOKEN}")).send_bytes(bytes);
        let (code, body) = status_body(r);
        (code, serde_json::from_slice(&body).unwrap_or(serde_json::Value::Null))
    }

    /// Polls GET `path` until `pred` holds (bounded by `limit`; for progress, not timing).
    pub fn wait_json(
        &self,
        path: &str,
        what: &str,
        limit: Duration,
        pred: impl Fn(&serde_json::Value) -> bool,
    ) -> serde_json::Value {
        let t = Instant::now();
        loop {
            let v = self.get_json(path);
            if pred(&v) {
                return v;
            }
            assert!(t.elapsed() < limit, "timed out waiting for {what}: {v}");
            std::thread::sleep(Duration::from_millis(50));
        }
    }

    pub fn kill9(&mut self) {
        let _ = Command::new("kill").args(["-9", &self.child.id().to_string()]).status();
        let _ = self.child.wait();
    }
}

impl Drop for Daemon {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

/// A downloaded file (see [`Daemon::download`]).
pub struct Download {
    pub status: u16,
    pub content_type: String,
    pub filename: String,
    pub bytes: Vec<u8>,
}

/// The private Python with numpy that `make test` installs (`scripts/pyenv.sh`).
pub fn python() -> PathBuf {
    let py = PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/../.deps/py/bin/python"));
    assert!(py.exists(), "{} is missing: `make test` creates it (scripts/pyenv.sh)", py.display());
    py
}

/// Runs `script` with `args` under the private Python; returns stdout, panicking with stderr.
pub fn run_python(script: &str, args: &[&str]) -> String {
    let out = Command::new(python()).arg("-c").arg(script).args(args).output().expect("python runs");
    assert!(out.status.success(), "python failed:\n{}", String::from_utf8_lossy(&out.stderr));
    String::from_utf8_lossy(&out.stdout).into_owned()
}

pub fn status_body(r: Result<ureq::Response, ureq::Error>) -> (u16, Vec<u8>) {
    let resp = match r {
        Ok(resp) => resp,
        Err(ureq::Error::Status(_, resp)) => resp,
        Err(e) => panic!("transport error: {e}"),
    };
    let code = resp.status();
    let mut body = Vec::new();
    std::io::Read::read_to_end(&mut resp.into_reader(), &mut body).unwrap();
    (code, body)
}

pub fn fixture() -> PathBuf {
    PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/../recordings/fixtures/scripted-relocate.mcap"))
}

/// Whether the kernel schedules by session groups, where `--nice` also lowers a session
/// leader's `/proc/PID/autogroup`: the check the commands make.
#[allow(unused_imports)]
pub use jobs::priority::autogroup_scheduling;

/// Parses JSON as a strict reader would: an object with the same key twice is an error (which
/// `serde_json::Value` would silently resolve to the last one).
pub fn parse_json_strict(bytes: &[u8]) -> Result<serde_json::Value, serde_json::Error> {
    serde_json::from_slice::<Strict>(bytes).map(|s| s.0)
}

/// A JSON value whose objects have each key once.
struct Strict(serde_json::Value);

impl<'de> serde::Deserialize<'de> for Strict {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct V;
        impl<'de> serde::de::Visitor<'de> for V {
            type Value = Strict;
            fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
                f.write_str("a JSON value")
            }
            fn visit_bool<E>(self, v: bool) -> Result<Strict, E> {
                Ok(Strict(v.into()))
            }
            fn visit_i64<E>(self, v: i64) -> Result<Strict, E> {
                Ok(Strict(v.into()))
            }
            fn visit_u64<E>(self, v: u64) -> Result<Strict, E> {
                Ok(Strict(v.into()))
            }
            fn visit_f64<E>(self, v: f64) -> Result<Strict, E> {
                Ok(Strict(v.into()))
            }
            fn visit_str<E>(self, v: &str) -> Result<Strict, E> {
                Ok(Strict(v.into()))
            }
            fn visit_unit<E>(self) -> Result<Strict, E> {
                Ok(Strict(serde_json::Value::Null))
            }
            fn visit_seq<A: serde::de::SeqAccess<'de>>(self, mut a: A) -> Result<Strict, A::Error> {
                let mut out = Vec::new();
                while let Some(Strict(v)) = a.next_element()? {
                    out.push(v);
                }
                Ok(Strict(out.into()))
            }
            fn visit_map<A: serde::de::MapAccess<'de>>(self, mut a: A) -> Result<Strict, A::Error> {
                let mut out = serde_json::Map::new();
                while let Some((k, Strict(v))) = a.next_entry::<String, Strict>()? {
                    if out.insert(k.clone(), v).is_some() {
                        return Err(serde::de::Error::custom(format!("duplicate key `{k}`")));
                    }
                }
                Ok(Strict(out.into()))
            }
        }
        d.deserialize_any(V)
    }
}
