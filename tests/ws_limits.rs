//! Small faults a hostile or buggy client makes over the websocket and REST, against a real
//! daemon: a message over the websocket's limit is closed with 1009 and a reason, and the
//! daemon carries on; a burst of reset/discard commands leaves `allocating_ticks` where the
//! docs say.

mod common;

use common::Daemon;
use serde_json::{Value, json};
use tungstenite::Message;
use tungstenite::protocol::frame::coding::CloseCode;

/// Reads until the server's close frame (state messages before it are skipped); `None` if the
/// connection ended without one.
fn close_frame(ws: &mut common::ws::Ws) -> Option<(CloseCode, String)> {
    loop {
        match ws.read() {
            Ok(Message::Close(frame)) => return frame.map(|f| (f.code, f.reason.to_string())),
            Ok(_) => continue,
            Err(_) => return None,
        }
    }
}

#[test]
fn a_message_over_64_kib_is_closed_with_1009_and_a_reason_and_the_daemon_carries_on() {
    let dir = tempfile::tempdir().unwrap();
    let d = Daemon::start(dir.path(), &[]);
    let mut ws = common::ws::connect(&d);
    assert_eq!(common::ws::cmd(&mut ws, 1, json!({"cmd": "reset", "mode": "restrictive"}))["ok"], true);

    // 70 KiB of a command's text: a JSON string field padded past the limit.
    let pad = "x".repeat(70 * 1024);
    let big = json!({"cmd": "start", "operator": pad, "id": 2}).to_string();
    assert!(big.len() > 70 * 1024);
    ws.send(Message::text(big.clone())).unwrap();
    let (code, reason) = close_frame(&mut ws).expect("a close frame, not a dropped connection");
    assert_eq!(code, CloseCode::Size, "1009 Message Too Big");
    assert_eq!(u16::from(code), 1009);
    assert_eq!(reason, format!("message of {} bytes is over the limit of 65536 bytes", big.len()));
    // The close handshake completes: the connection then ends.
    assert!(ws.read().is_err());

    // A binary message over the limit is closed the same way.
    let mut ws = common::ws::connect(&d);
    ws.send(Message::binary(vec![0u8; 65 * 1024])).unwrap();
    let (code, reason) = close_frame(&mut ws).expect("a close frame");
    assert_eq!((u16::from(code), reason.as_str()), (1009, "message of 66560 bytes is over the limit of 65536 bytes"));

    // A message of exactly the limit is read and carried out (white space pads the command).
    let mut ws = common::ws::connect(&d);
    let stop = r#"{"cmd": "stop", "id": 3}"#;
    let at_limit = format!("{stop}{}", " ".repeat(65536 - stop.len()));
    assert_eq!(at_limit.len(), 65536);
    ws.send(Message::text(at_limit)).unwrap();
    let answer = loop {
        let m: Value = serde_json::from_str(ws.read().unwrap().to_text().unwrap()).unwrap();
        if m["type"] == "reply" || m["type"] == "error" {
            break m;
        }
    };
    assert_eq!((&answer["id"], &answer["error"]), (&json!(3), &json!("not recording")), "{answer}");

    // Past the websocket layer's own cap (1 MiB) the connection ends too; the daemon stays up.
    let mut huge = common::ws::connect(&d);
    let _ = huge.send(Message::binary(vec![0u8; 2 << 20]));
    if let Some((code, _)) = close_frame(&mut huge) {
        assert_eq!(u16::from(code), 1009);
    }

    // The daemon carries on: a new websocket works, and the recording state was not touched.
    let mut ws = common::ws::connect(&d);
    let r = common::ws::cmd(&mut ws, 4, json!({"cmd": "discard"}));
    assert_eq!(r["ok"], true, "the reset before the oversize message is still armed: {r}");
    assert_eq!(common::status_body(ureq::get(&d.url("/api/health")).call()).0, 200);
}

/// The loop's `allocating_ticks` (of the last 1000 ticks, those that allocated) once the
/// published stats cover every tick up to now.
fn allocating_ticks_now(d: &Daemon) -> u64 {
    let t = d.get_json("/api/status")["stats"]["ticks"].as_u64().unwrap();
    // The stats thread publishes every few ticks: wait until it has counted ticks past this one.
    let s = d.wait_status("stats past the commands", |s| s["stats"]["ticks"].as_u64().unwrap_or(0) >= t + 10);
    s["stats"]["allocating_ticks"].as_u64().expect("dexrec-e2e counts allocations")
}

/// docs/realtime.md: a tick in the free or armed phase allocates nothing, and carrying out a
/// command there (reset, discard) is part of the tick. A burst of them over the websocket and
/// REST leaves `allocating_ticks` at 0 (it read one allocating tick per reset before).
#[test]
fn a_burst_of_reset_and_discard_leaves_allocating_ticks_at_zero_outside_recording() {
    let dir = tempfile::tempdir().unwrap();
    let d = Daemon::start(dir.path(), &[]);
    let mut ws = common::ws::connect(&d);
    assert_eq!(allocating_ticks_now(&d), 0, "idle in the free phase");
    let explicit = json!({"cmd": "reset", "mode": "explicit",
        "init": {"obj_pos": [0.05, -0.02, 0.035], "target_pos": [0.1, 0.1, 0.2]}});
    let modes = ["restrictive", "original", "full"];
    let mut id = 0;
    // A burst, then pair by pair (each pair checked while it is surely inside the 1000-tick window).
    for round in 0..40 {
        id += 1;
        let reset = if round % 4 == 3 { explicit.clone() } else { json!({"cmd": "reset", "mode": modes[round % 3]}) };
        if round % 2 == 0 {
            assert_eq!(common::ws::cmd(&mut ws, id, reset)["ok"], true);
            let (code, body) = d.control(json!({"cmd": "discard"}));
            assert_eq!(code, 200, "{body}");
        } else {
            let (code, body) = d.control(reset);
            assert_eq!(code, 200, "{body}");
            assert_eq!(common::ws::cmd(&mut ws, id, json!({"cmd": "discard"}))["ok"], true);
        }
        if round >= 30 {
            assert_eq!(allocating_ticks_now(&d), 0, "after reset/discard round {round}");
        }
    }
    // Ending armed is the same.
    assert_eq!(common::ws::cmd(&mut ws, id + 1, json!({"cmd": "reset", "mode": "restrictive"}))["ok"], true);
    assert_eq!(allocating_ticks_now(&d), 0, "armed");
    assert_eq!(d.status_now()["phase"], "armed");
}
