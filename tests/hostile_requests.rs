//! Requests a hostile or buggy client sends, against a real daemon: every one the daemon used to
//! accept though wrong (issue 33) is refused as it is parsed, with a 4xx (or a websocket
//! `error`) whose JSON body names the field; queues are linear in their size and capped; every
//! refusal, axum's own and 404/405 included, is `{"error": ...}`. The daemon stays up throughout.

mod common;

use std::time::{Duration, Instant};

use common::{Daemon, TOKEN};
use serde_json::{Value, json};

/// A websocket command refused as it was parsed: an `error` message; returns its text.
fn ws_refused(ws: &mut common::ws::Ws, id: u64, cmd: Value) -> String {
    let m = common::ws::cmd(ws, id, cmd);
    assert_eq!(m["type"], "error", "{m}");
    m["error"].as_str().unwrap().to_string()
}

/// Any request with the token; (status, Content-Type, JSON body or Null).
fn call(d: &Daemon, method: &str, path: &str, body: Option<&[u8]>) -> (u16, String, Value) {
    let req = ureq::request(method, &d.url(path))
        .set("Authorization", &format!("Bearer {TOKEN}"))
        .timeout(Duration::from_secs(120));
    let r = match body {
        Some(b) => req.set("Content-Type", "application/json").send_bytes(b),
        None => req.call(),
    };
    let resp = match r {
        Ok(resp) | Err(ureq::Error::Status(_, resp)) => resp,
        Err(e) => panic!("{method} {path}: transport error: {e}"),
    };
    let (status, ty) = (resp.status(), resp.header("Content-Type").unwrap_or("").to_string());
    let mut bytes = Vec::new();
    std::io::Read::read_to_end(&mut resp.into_reader(), &mut bytes).unwrap();
    (status, ty, serde_json::from_slice(&bytes).unwrap_or(Value::Null))
}

/// A refusal: `status`, a JSON body, and its `error` text (returned).
fn refused(d: &Daemon, method: &str, path: &str, body: Option<&[u8]>, status: u16) -> String {
    let (code, ty, v) = call(d, method, path, body);
    assert_eq!(code, status, "{method} {path}: {v}");
    assert!(ty.starts_with("application/json"), "{method} {path}: Content-Type {ty}");
    v["error"].as_str().unwrap_or_else(|| panic!("{method} {path}: no error text in {v}")).to_string()
}

fn state(i: usize) -> Value {
    let x = -0.2 + 0.4 * (i % 1000) as f64 / 1000.0;
    json!({"obj_pos": [x, 0.1, 0.035], "target_pos": [0.0, -0.1, 0.2]})
}

#[test]
fn commands_accepted_though_wrong_are_refused_as_they_are_parsed() {
    let dir = tempfile::tempdir().unwrap();
    let d = Daemon::start(dir.path(), &[]);
    let mut ws = common::ws::connect(&d);

    // reset explicit with qpos/qvel of 1e308 used to run 101 steps: refused, nothing armed.
    let base = json!({"obj_pos": [0.0, 0.0, 0.035], "target_pos": [0.1, 0.1, 0.2]});
    let mut huge = base.clone();
    huge["qpos"] = json!(vec![1e308; 36]);
    let e = ws_refused(&mut ws, 1, json!({"cmd": "reset", "mode": "explicit", "init": huge}));
    assert!(e.contains("qpos[0] = ") && e.contains("within its range"), "{e}");
    let mut fast = base.clone();
    fast["qvel"] = json!(vec![1e308; 36]);
    let e = ws_refused(&mut ws, 2, json!({"cmd": "reset", "mode": "explicit", "init": fast}));
    assert!(e.contains("qvel[0] = "), "{e}");
    // A finger past its range by a radian, and the ball thrown at 50 m/s.
    let mut bent = base.clone();
    let mut q = vec![0.0; 36];
    q[9] = 2.6;
    bent["qpos"] = json!(q);
    assert!(ws_refused(&mut ws, 3, json!({"cmd": "reset", "mode": "explicit", "init": bent})).contains("qpos[9]"));
    let mut thrown = base.clone();
    let mut v = vec![0.0; 36];
    v[31] = 50.0;
    thrown["qvel"] = json!(v);
    assert!(ws_refused(&mut ws, 4, json!({"cmd": "reset", "mode": "explicit", "init": thrown})).contains("qvel[31]"));
    // An unknown field inside `init` is refused as one at the top level is.
    let mut typo = base.clone();
    typo["qpso"] = json!(vec![0.0; 36]);
    let e = ws_refused(&mut ws, 5, json!({"cmd": "reset", "mode": "explicit", "init": typo}));
    assert!(e.contains("unknown field `qpso`"), "{e}");
    let (code, v) = d.control(json!({"cmd": "reset", "mode": "explicit", "init": {"obj_pos": [0.0, 0.0, 0.035], "target_pos": [0.1, 0.1, 0.2], "qpso": []}}));
    assert_eq!(code, 400, "{v}");
    assert!(v["error"].as_str().unwrap().contains("unknown field `qpso`"), "{v}");
    assert_eq!(d.status_now()["phase"], "free", "no refused reset armed anything");

    // start with an operator that is markup, NUL-bearing or 1 MiB (REST: the websocket's frame
    // limit is 64 KiB).
    let r = common::ws::cmd(&mut ws, 6, json!({"cmd": "reset", "mode": "restrictive"}));
    assert_eq!(r["ok"], true, "{r}");
    for (i, bad) in ["<script>alert(1)</script>", "ana\u{0}", "   ", "x\u{202e}y"].into_iter().enumerate() {
        let e = ws_refused(&mut ws, 10 + i as u64, json!({"cmd": "start", "operator": bad}));
        assert!(e.contains("operator: "), "{bad:?}: {e}");
    }
    let big = format!("a\u{0}<script>{}", "o".repeat(1 << 20));
    let (code, v) = d.control(json!({"cmd": "start", "operator": big}));
    assert_eq!(code, 400, "{v}");
    assert!(v["error"].as_str().unwrap().contains("operator: give 1 to 64 characters"), "{v}");
    assert_eq!(d.status_now()["phase"], "armed", "no refused start started recording");

    // Record a short take, then try to save it with each kind of bad tags PATCH refuses.
    let r = common::ws::cmd(&mut ws, 20, json!({"cmd": "start", "operator": "  tester "}));
    assert_eq!(r["ok"], true, "{r}");
    d.wait_status("steps", |s| s["progress"]["steps"].as_u64().unwrap_or(0) >= 5);
    assert_eq!(common::ws::cmd(&mut ws, 21, json!({"cmd": "stop"}))["ok"], true);
    // 10 000 tags in 40 KB (under the websocket's 64 KiB frame limit).
    let e = ws_refused(&mut ws, 22, json!({"cmd": "save", "tags": vec!["t"; 10_000]}));
    assert!(e.contains("tags: 10000 given, at most 32"), "{e}");
    for (i, (tags, why)) in [
        (json!(["ok", ""]), "tags[1]: give 1 to 64"),
        (json!(["  "]), "tags[0]: give 1 to 64"),
        (json!(["a\u{0}b"]), "tags[0]: control characters"),
        (json!(["<b>x</b>"]), "tags[0]: control characters"),
        (json!(["same", "same "]), "tags[1]: `same` is listed twice"),
    ]
    .into_iter()
    .enumerate()
    {
        let e = ws_refused(&mut ws, 30 + i as u64, json!({"cmd": "save", "tags": tags}));
        assert!(e.contains(why), "{e}");
    }
    let (code, v) = d.control(json!({"cmd": "save", "tags": ["x".repeat(1 << 20)]}));
    assert_eq!(code, 400, "{v}");
    assert!(v["error"].as_str().unwrap().contains("tags[0]: give 1 to 64 characters"), "{v}");
    assert_eq!(d.status_now()["phase"], "stopped", "the take waits, unsaved");
    assert!(d.get_json("/api/demos").as_array().unwrap().is_empty());
    let saved = common::ws::cmd(&mut ws, 40, json!({"cmd": "save", "tags": [" good "]}));
    assert_eq!(saved["ok"], true, "{saved}");
    let demo = &saved["result"]["demo"];
    assert_eq!((demo["operator"].as_str(), demo["tags"].clone()), (Some("tester"), json!(["good"])));

    // PATCH follows the same rule with the same words.
    let id = demo["id"].as_i64().unwrap();
    let path = format!("/api/demos/{id}");
    let file = d.download(&format!("{path}/file"));
    assert_eq!(file.status, 200);
    for (tags, why) in [
        (json!(["a\u{0}b"]), "tags[0]: control characters"),
        (json!(vec!["t"; 33]), "tags: 33 given, at most 32"),
        (json!(["<i>"]), "tags[0]: control characters"),
    ] {
        let e = refused(&d, "PATCH", &path, Some(json!({"tags": tags}).to_string().as_bytes()), 400);
        assert!(e.contains(why), "{e}");
    }
    assert_eq!(d.get_json(&path)["tags"], json!(["good"]), "a refused change changes nothing");

    // calibrate's frames are checked as the command is parsed.
    assert!(ws_refused(&mut ws, 50, json!({"cmd": "calibrate", "frames": 0})).contains("frames: 0: give 1 to 250"));
    assert!(ws_refused(&mut ws, 51, json!({"cmd": "calibrate", "frames": 100_000})).contains("frames: 100000"));
    // The demo saved before the refused changes is byte for byte what it was.
    assert_eq!(d.download(&format!("{path}/file")).bytes, file.bytes, "the saved demo changed");
    assert_eq!(d.get_json(&path)["tags"], json!(["good"]));
}

#[test]
fn rest_bodies_accepted_though_wrong_are_refused_naming_the_field() {
    let dir = tempfile::tempdir().unwrap();
    let d = Daemon::start(dir.path(), &[]);

    // A calibration whose neutral palm is 1e308 mm away used to be stored and pin the arm.
    let before = d.get_json("/api/calibration");
    let mut far = before["calibration"].clone();
    far["neutral_palm_mm"] = json!([0.0, 1e308, 0.0]);
    let body = json!({"calibration": far}).to_string();
    let e = refused(&d, "POST", "/api/calibration", Some(body.as_bytes()), 400);
    assert!(e.contains("neutral_palm_mm") && e.contains("beyond the 2000 mm"), "{e}");
    let mut typo = before["calibration"].clone();
    typo["hand_offset_rad"] = json!(0);
    let body = json!({"calibration": typo}).to_string();
    assert!(refused(&d, "POST", "/api/calibration", Some(body.as_bytes()), 400).contains("`hand_offset_rad`"));
    let body = json!({"measure": true, "frames": 1_000_000}).to_string();
    assert!(refused(&d, "POST", "/api/calibration", Some(body.as_bytes()), 400).contains("frames: 1000000"));
    assert_eq!(d.get_json("/api/calibration"), before, "nothing refused was applied");

    // Job configurations no worker can run: 422 naming the field; nothing is queued.
    for (config, field) in [
        (json!({"iterations": 1_000_000_000_000u64}), "config.iterations = 1000000000000"),
        (json!({"horizon": 1_000_000_000_000_000u64}), "config.horizon = "),
        (json!({"policy": {"hidden": [100_000, 100_000]}}), "config.policy.hidden[0] = 100000"),
        (json!({"threads": 10_000}), "config.threads = 10000"),
        (json!({"bc": {"learning_rate": 1e308}}), "config.bc.learning_rate = "),
        (json!({"traj_per_iter": 2_000, "horizon": 200}), "config.traj_per_iter × horizon"),
    ] {
        let body = json!({"demos": [], "config": config}).to_string();
        let e = refused(&d, "POST", "/api/jobs", Some(body.as_bytes()), 422);
        assert!(e.starts_with(field), "{config}: {e}");
    }
    assert_eq!(d.get_json("/api/jobs"), json!([]), "a refused job queues nothing");

    // Queue states follow reset's rules: an unknown field, a qpos out of range, the entry named.
    let mut bad = state(1);
    bad["qpso"] = json!([]);
    let body = json!([state(0), bad]).to_string();
    let e = refused(&d, "POST", "/api/queue", Some(body.as_bytes()), 400);
    assert!(e.contains("states[1]: ") && e.contains("unknown field `qpso`"), "{e}");
    let mut bent = state(1);
    bent["qpos"] = json!(vec![1e308; 36]);
    let e = refused(&d, "POST", "/api/queue", Some(json!({"states": [bent]}).to_string().as_bytes()), 400);
    assert!(e.contains("states[0]: qpos[0]"), "{e}");
    assert_eq!(d.get_json("/api/queue"), json!([]));
}

#[test]
fn a_queue_is_linear_in_its_size_and_capped() {
    let dir = tempfile::tempdir().unwrap();
    let d = Daemon::start(dir.path(), &[]);
    let mem = common::proc::Resident::of(d.child.id());

    // 16 000 states (1.2 s before: every entry was ranked against every other).
    let states: Vec<Value> = (0..16_000).map(state).collect();
    let t = Instant::now();
    let (code, _, q) = call(&d, "POST", "/api/queue", Some(json!(states).to_string().as_bytes()));
    eprintln!("POST /api/queue with 16 000 states: {code} in {:?}", t.elapsed());
    assert_eq!(code, 200);
    let q = q.as_array().unwrap();
    assert_eq!(q.len(), 16_000);
    assert_eq!(
        (q[0]["rank"].as_u64(), q[15_999]["rank"].as_u64(), q[7]["of"].as_u64()),
        (Some(1), Some(16_000), Some(16_000))
    );
    // Each GET used to start another spinning thread; now each answers the same queue.
    for _ in 0..5 {
        let (code, _, again) = call(&d, "GET", "/api/queue", None);
        assert_eq!((code, again.as_array().map(Vec::len)), (200, Some(16_000)));
    }

    // 10^6 states, 63 MB (no answer in 100 s and 5.4 GB before): refused at the maximum.
    let one = state(3).to_string();
    let mut body = String::with_capacity(one.len() * 1_000_000 + 2);
    body.push('[');
    for i in 0..1_000_000 {
        if i > 0 {
            body.push(',');
        }
        body.push_str(&one);
    }
    body.push(']');
    let t = Instant::now();
    let (e, above) = mem.peak_above(|| refused(&d, "POST", "/api/queue", Some(body.as_bytes()), 413));
    let took = t.elapsed();
    eprintln!(
        "POST /api/queue with 10^6 states ({} MB): 413 in {took:?}; peak resident {} MB above the size before it",
        body.len() / 1_000_000,
        above / 1_000_000
    );
    assert!(e.contains("states: more than 20000 states"), "{e}");
    // The body is held once (≤ 64 MiB) and the parse stops at 20 000 states.
    assert!(above < 300_000_000, "peak {above} B above the size before the request");
    assert_eq!(call(&d, "GET", "/api/queue", None).2.as_array().map(Vec::len), Some(16_000), "nothing changed");
    // The same maximum as a wrapped body, and the one just under it is taken.
    let over: Vec<Value> = (0..20_001).map(state).collect();
    let e = refused(&d, "POST", "/api/queue", Some(json!({"states": over}).to_string().as_bytes()), 413);
    assert!(e.contains("at most 20000"), "{e}");
    let full: Vec<Value> = (0..20_000).map(state).collect();
    let (code, _, q) = call(&d, "POST", "/api/queue", Some(json!({"states": full}).to_string().as_bytes()));
    assert_eq!((code, q.as_array().map(Vec::len)), (200, Some(20_000)));
    assert_eq!(call(&d, "GET", "/api/health", None).0, 200, "the daemon is up");
}

#[test]
fn every_refusal_is_a_json_body_naming_what_was_wrong() {
    let dir = tempfile::tempdir().unwrap();
    let d = Daemon::start(dir.path(), &[]);
    // 404: no route, no file.
    let e = refused(&d, "GET", "/api/nope", None, 404);
    assert!(e.contains("GET /api/nope") && e.contains("no such route"), "{e}");
    assert!(refused(&d, "GET", "/nope.html", None, 404).contains("/nope.html"));
    assert!(refused(&d, "GET", "/api/demos/77", None, 404).contains("no demo 77"));
    // 405.
    let e = refused(&d, "POST", "/api/status", Some(b"{}"), 405);
    assert!(e.contains("POST /api/status") && e.contains("method not allowed"), "{e}");
    assert!(refused(&d, "DELETE", "/api/queue", None, 405).contains("method not allowed"));
    // A path segment that is not an id: the route names the parameter.
    let e = refused(&d, "GET", "/api/demos/abc", None, 400);
    assert!(e.contains("/api/demos/{id}") && e.contains("abc"), "{e}");
    assert!(refused(&d, "GET", "/api/jobs/1.5", None, 400).contains("{id}"));
    // A query value of the wrong type names the query field.
    let e = refused(&d, "GET", "/api/queue/1/rollout?summary=maybe", None, 400);
    assert!(e.contains("summary"), "{e}");
    // Bodies: not JSON, not UTF-8, the wrong shape.
    assert!(refused(&d, "POST", "/api/control", Some(b"{nope"), 400).contains("not valid JSON"));
    assert!(refused(&d, "POST", "/api/control", Some(&[0xff, 0xfe]), 400).contains("UTF-8"));
    assert!(refused(&d, "POST", "/api/queue", Some(b"{\"states\": 3}"), 400).contains("states"));
    assert!(refused(&d, "PATCH", "/api/demos/1", Some(b"{\"tag\": []}"), 400).contains("tag"));
    // Without the token: 401, JSON too.
    let r = ureq::get(&d.url("/api/status")).call();
    let Err(ureq::Error::Status(401, resp)) = r else { panic!("no 401: {r:?}") };
    assert!(resp.header("Content-Type").unwrap_or("").starts_with("application/json"));
}

#[test]
fn serve_refuses_an_operator_the_protocol_would_refuse() {
    let dir = tempfile::tempdir().unwrap();
    for bad in ["<script>", " ", &"o".repeat(65)] {
        let out = std::process::Command::new(env!("CARGO_BIN_EXE_dexrec-e2e"))
            .args(common::serve_args(dir.path()))
            .args(["--operator", bad])
            .output()
            .unwrap();
        assert!(!out.status.success(), "--operator {bad:?} was accepted");
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(err.contains("--operator") && err.contains("operator: "), "{bad:?}: {err}");
    }
}
