//! `docs/protocol.md` is the daemon's contract with the page and with scripts: every example in it
//! that names its type (a fenced block opened with ```` ```json TYPE ````) parses into that type and
//! serializes back to the same JSON, and every message type — each websocket command, each server
//! message, each REST body — has at least one such example.

use std::collections::BTreeSet;

use serde::Serialize;
use serde::de::DeserializeOwned;
use serde_json::Value;

const DOC: &str = include_str!("../docs/protocol.md");

/// One tagged example: its type, its JSON values (a block may hold several), its line.
struct Example {
    ty: String,
    values: Vec<Value>,
    line: usize,
}

fn examples() -> Vec<Example> {
    let mut out = Vec::new();
    let mut lines = DOC.lines().enumerate();
    while let Some((i, line)) = lines.next() {
        let Some(ty) = line.trim().strip_prefix("```json ") else { continue };
        let mut body = String::new();
        for (_, l) in lines.by_ref() {
            if l.trim() == "```" {
                break;
            }
            body.push_str(l);
            body.push('\n');
        }
        let values: Vec<Value> = serde_json::Deserializer::from_str(&body)
            .into_iter::<Value>()
            .collect::<Result<_, _>>()
            .unwrap_or_else(|e| panic!("docs/protocol.md:{}: the {ty} example is not JSON: {e}", i + 1));
        assert!(!values.is_empty(), "docs/protocol.md:{}: an empty {ty} example", i + 1);
        out.push(Example { ty: ty.trim().to_string(), values, line: i + 1 });
    }
    out
}

/// Parses `v` as `T` and serializes it back: the same JSON, or what differs.
fn round_trip<T: DeserializeOwned + Serialize>(v: &Value) -> Result<(), String> {
    let parsed: T = serde_json::from_value(v.clone()).map_err(|e| format!("does not parse: {e}"))?;
    let back = serde_json::to_value(&parsed).map_err(|e| format!("does not serialize: {e}"))?;
    if &back == v { Ok(()) } else { Err(format!("serializes back as\n{back:#}")) }
}

fn check(ty: &str, v: &Value) -> Result<(), String> {
    match ty {
        "Request" => round_trip::<protocol::Request>(v),
        "ServerMessage" => round_trip::<protocol::ServerMessage<jobs::Job>>(v),
        "CommandResult" => round_trip::<protocol::CommandResult>(v),
        "Status" => round_trip::<protocol::Status>(v),
        "DemoRecord" => round_trip::<protocol::DemoRecord>(v),
        "QueueItem" => round_trip::<protocol::QueueItem>(v),
        "CalibrationRecord" => round_trip::<protocol::CalibrationRecord>(v),
        "Health" => round_trip::<protocol::rest::Health>(v),
        "ErrorBody" => round_trip::<protocol::rest::ErrorBody>(v),
        "Uploaded" => round_trip::<protocol::rest::Uploaded>(v),
        "QueuePolicyInfo" => round_trip::<protocol::rest::QueuePolicyInfo>(v),
        "TagsPatch" => round_trip::<protocol::rest::TagsPatch>(v),
        "CalibrationRequest" => round_trip::<protocol::CalibrationRequest>(v),
        "SessionRequest" => round_trip::<protocol::SessionRequest>(v),
        "SessionView" => round_trip::<protocol::SessionView>(v),
        "Job" => round_trip::<jobs::Job>(v),
        "JobRequest" => round_trip::<jobs::JobRequest>(v),
        "ClaimRequest" => round_trip::<jobs::ClaimRequest>(v),
        "Claim" => round_trip::<jobs::Claim>(v),
        "ProgressReport" => round_trip::<jobs::ProgressReport>(v),
        "LeaseReply" => round_trip::<jobs::LeaseReply>(v),
        "LeaseRequest" => round_trip::<jobs::LeaseRequest>(v),
        "FailRequest" => round_trip::<jobs::FailRequest>(v),
        "Ranking" => round_trip::<jobs::Ranking>(v),
        other => Err(format!("`{other}` is not a type of the protocol (see check() in tests/protocol_doc.rs)")),
    }
}

#[test]
fn every_example_in_the_protocol_document_round_trips_through_its_type() {
    let mut failures = Vec::new();
    let all = examples();
    for ex in &all {
        for (k, v) in ex.values.iter().enumerate() {
            if let Err(e) = check(&ex.ty, v) {
                failures.push(format!("docs/protocol.md:{} ({} example {}): {e}\n{v:#}", ex.line, ex.ty, k + 1));
            }
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n\n"));
    let messages: usize = all.iter().map(|e| e.values.len()).sum();
    assert!(messages >= 40, "only {messages} example messages in {} blocks", all.len());
}

#[test]
fn every_message_of_the_protocol_has_an_example() {
    let all = examples();
    let types: BTreeSet<&str> = all.iter().map(|e| e.ty.as_str()).collect();
    for ty in [
        "Request",
        "ServerMessage",
        "CommandResult",
        "Status",
        "DemoRecord",
        "QueueItem",
        "CalibrationRecord",
        "Health",
        "ErrorBody",
        "Uploaded",
        "QueuePolicyInfo",
        "TagsPatch",
        "CalibrationRequest",
        "SessionRequest",
        "SessionView",
        "Job",
        "JobRequest",
        "ClaimRequest",
        "Claim",
        "ProgressReport",
        "LeaseReply",
        "LeaseRequest",
        "FailRequest",
        "Ranking",
    ] {
        assert!(types.contains(ty), "docs/protocol.md has no ```json {ty} example");
    }
    let of = |ty: &str, key: &str| -> BTreeSet<String> {
        all.iter()
            .filter(|e| e.ty == ty)
            .flat_map(|e| &e.values)
            .filter_map(|v| v[key].as_str().map(str::to_string))
            .collect()
    };
    let commands = of("Request", "cmd");
    for cmd in ["reset", "start", "stop", "save", "discard", "calibrate", "ping"] {
        assert!(commands.contains(cmd), "no example of the `{cmd}` command");
    }
    let messages = of("ServerMessage", "type");
    for ty in ["hello", "state", "reply", "error", "demos_changed", "job", "jobs_changed", "session"] {
        assert!(messages.contains(ty), "no example of the `{ty}` server message");
    }
    let phases = of("CommandResult", "phase");
    for phase in ["armed", "recording", "stopped", "free"] {
        assert!(phases.contains(phase), "no example of a command result in phase `{phase}`");
    }
}

#[test]
fn a_changed_example_fails_the_round_trip() {
    // The check can fail: an unknown command field, a wrong type, a missing field.
    assert!(check("Request", &serde_json::json!({"cmd": "stop", "now": true})).is_err());
    assert!(check("Status", &serde_json::json!({"phase": "free"})).is_err());
    assert!(check("DemoRecord", &serde_json::json!({"id": "seven"})).is_err());
    assert!(check("Nonsense", &serde_json::json!({})).is_err());
    // Values are checked too: a tag with a NUL, a calibration both measured and given.
    assert!(check("TagsPatch", &serde_json::json!({"tags": ["a\u{0}"]})).is_err());
    assert!(check("CalibrationRequest", &serde_json::json!({"measure": false})).is_err());
}
