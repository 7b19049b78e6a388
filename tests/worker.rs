//! Training jobs and workers as real processes: a daemon's job queue, two `dexrec worker`s, one
//! killed with SIGKILL mid-job (every job still finishes exactly once, the killed one resumed
//! from its checkpoint), the lease protocol (stale tokens refused with 409, one completion per
//! job), a restarted worker handing its killed attempt's job back at once, bad job requests,
//! persistence across a restart, the in-process worker, and `--nice`
//! under the kernel's autogroup scheduling.

mod common;

use std::io::Cursor;
use std::process::{Child, Command, Stdio};
use std::time::Duration;

use common::{Daemon, TOKEN, tiny_config};
use serde_json::{Value, json};

/// A short episode MCAP: the first `steps` steps of the bundled fixture recording.
fn demo_mcap(steps: usize) -> Vec<u8> {
    let mut ep = recordings::EpisodeReader::open(common::fixture()).unwrap();
    assert!(ep.steps.len() > steps);
    let next_state = ep.steps[steps].state.clone();
    ep.steps.truncate(steps);
    let last_us = ep.steps[steps - 1].host_time_us;
    ep.frames.retain(|f| f.host_time_us <= last_us);
    let end = ep.end.as_ref().unwrap();
    ep.end = Some(recordings::EpisodeEnd::from_steps(
        &ep.steps,
        recordings::EndReason::Stopped,
        end.end_wall_time_us,
        last_us + 10_000,
        Some(next_state),
    ));
    let (out, _) =
        recordings::write_episode(&ep, Cursor::new(Vec::new()), &recordings::WriterOptions::default()).unwrap();
    out.into_inner()
}

/// Uploads demos of these lengths (through the typed client); returns their ids.
fn upload_demos(d: &Daemon, lengths: &[usize]) -> Vec<i64> {
    let client = d.client();
    lengths
        .iter()
        .map(|&n| {
            let stored = client.upload_demos(&demo_mcap(n)).expect("the upload is stored");
            assert_eq!(stored.len(), 1);
            assert_eq!(stored[0].steps, n as i64);
            stored[0].id
        })
        .collect()
}

fn post_job(d: &Daemon, body: Value) -> i64 {
    let (code, job) = d.post_json("/api/jobs", &body);
    assert_eq!(code, 201, "{job}");
    assert_eq!(job["state"], "queued");
    job["id"].as_i64().unwrap()
}

fn start_worker(d: &Daemon, name: &str, lease_s: &str, work: &std::path::Path) -> Child {
    Command::new(env!("CARGO_BIN_EXE_dexrec-e2e"))
        .args(["worker", "--server", &d.base, "--token", TOKEN, "--name", name, "--lease-s", lease_s])
        .args(["--poll-s", "0.2", "--threads", "1", "--work-dir"])
        .arg(work)
        .stdout(Stdio::null())
        .stderr(Stdio::inherit())
        .spawn()
        .expect("start dexrec worker")
}

fn job(d: &Daemon, id: i64) -> Value {
    d.get_json(&format!("/api/jobs/{id}"))
}

/// The results of a done job: the policy loads, the log has one line per iteration in order.
fn check_results(d: &Daemon, id: i64, iterations: usize) {
    let typed = d.client().job(id).expect("the job, typed");
    assert_eq!((typed.state, typed.completions), (jobs::JobState::Done, 1));
    let policy = d.client().result_file(id, "policy.json").expect("policy.json");
    let policy = sim::GaussianMlpPolicy::from_json(std::str::from_utf8(&policy).unwrap()).expect("a policy file");
    assert_eq!(policy.layers.len(), 3);
    let (code, log) = d.get(&format!("/api/jobs/{id}/files/log.jsonl"));
    assert_eq!(code, 200);
    let lines: Vec<Value> = String::from_utf8(log).unwrap().lines().map(|l| serde_json::from_str(l).unwrap()).collect();
    assert_eq!(lines.len(), iterations, "job {id}: one log line per iteration");
    for (i, l) in lines.iter().enumerate() {
        assert_eq!(l["iteration"], json!(i), "job {id}: iterations in order");
    }
    let (code, csv) = d.get(&format!("/api/jobs/{id}/files/log.csv"));
    assert_eq!(code, 200);
    assert_eq!(String::from_utf8(csv).unwrap().lines().count(), iterations + 1, "header + one row each");
    let (code, svg) = d.get(&format!("/api/jobs/{id}/files/success.svg"));
    assert_eq!(code, 200);
    assert!(svg.starts_with(b"<svg"));
    let j = job(d, id);
    assert_eq!(j["curve"]["points"].as_array().unwrap().len(), iterations, "{j}");
    assert_eq!(j["progress"]["iteration"], json!(iterations));
}

#[test]
fn two_workers_three_jobs_one_killed_mid_job_every_job_finishes_exactly_once() {
    let dir = tempfile::tempdir().unwrap();
    let d = Daemon::start(&dir.path().join("data"), &["--workers", "0"]);
    let demos = upload_demos(&d, &[60, 90, 120]);
    let long = 30;
    let a = post_job(&d, json!({"demos": demos, "config": tiny_config(long), "name": "long"}));
    let b = post_job(&d, json!({"demos": demos[..2], "config": tiny_config(3)}));
    let c = post_job(&d, json!({"demos": demos[1..], "config": tiny_config(3)}));

    // The first worker claims the oldest job.
    let mut victim = start_worker(&d, "victim", "3", &dir.path().join("victim"));
    let limit = Duration::from_secs(120);
    d.wait_json(&format!("/api/jobs/{a}"), "job a claimed", limit, |j| j["worker"] == "victim");
    let mut survivor = start_worker(&d, "survivor", "3", &dir.path().join("survivor"));
    // Kill the victim once it has a checkpoint to resume from, mid-run.
    let before = d.wait_json(&format!("/api/jobs/{a}"), "job a checkpointed", limit, |j| {
        j["checkpoint_iterations"].as_u64().unwrap_or(0) >= 1
    });
    victim.kill().unwrap();
    victim.wait().unwrap();
    assert_eq!(before["state"], "running", "killed mid-job: {before}");
    assert!(before["progress"]["iteration"].as_u64().unwrap() < long as u64, "{before}");
    let done_at_kill = before["checkpoint_iterations"].as_u64().unwrap();
    let (code, checkpoint) = d.get(&format!("/api/jobs/{a}/checkpoint"));
    assert_eq!(code, 200);
    let checkpoint: Value = serde_json::from_slice(&checkpoint).unwrap();
    assert_eq!(checkpoint["format"], "dexrec-job-checkpoint-v1");
    let victims_first = checkpoint["state"]["log"][0].clone();

    for id in [a, b, c] {
        d.wait_json(&format!("/api/jobs/{id}"), "every job finished", Duration::from_secs(180), |j| {
            j["state"] != "queued" && j["state"] != "running"
        });
    }
    survivor.kill().unwrap();
    survivor.wait().unwrap();

    let ja = job(&d, a);
    assert_eq!(ja["state"], "done", "{ja}");
    assert_eq!(ja["attempts"], 2, "claimed again after the victim's lease expired: {ja}");
    assert_eq!(ja["lost_leases"], 1);
    assert_eq!(ja["completions"], 1);
    assert_eq!(ja["completed_by"], "survivor (attempt 2)");
    let resumed = ja["resumed_from"].as_u64().expect("the second attempt resumed from a checkpoint");
    assert!(resumed >= done_at_kill, "resumed from {resumed}, the victim had checkpointed {done_at_kill}");
    check_results(&d, a, long);
    // Resumed exactly: the log equals an uninterrupted run of the same config on the same demos.
    let files: Vec<_> = [60, 90, 120]
        .iter()
        .map(|&n| {
            let p = dir.path().join(format!("demo-{n}.mcap"));
            std::fs::write(&p, demo_mcap(n)).unwrap();
            p
        })
        .collect();
    let trajectories = recordings::load_demos(&files).unwrap().relocate_trajectories().unwrap();
    let mut config: train::TrainConfig = serde_json::from_value(tiny_config(long)).unwrap();
    config.threads = 1;
    let uninterrupted = train::train(&config, &trajectories, &()).unwrap();
    let (_, log) = d.get(&format!("/api/jobs/{a}/files/log.jsonl"));
    let untimed = |mut v: Value| {
        v.as_object_mut().unwrap().retain(|k, _| !k.starts_with("time_"));
        v
    };
    let resumed_log: Vec<Value> =
        String::from_utf8(log).unwrap().lines().map(|l| untimed(serde_json::from_str(l).unwrap())).collect();
    let reference: Vec<Value> =
        uninterrupted.checkpoint.state.log.iter().map(|r| untimed(serde_json::to_value(r).unwrap())).collect();
    assert_eq!(resumed_log, reference, "the killed-and-resumed job matches an uninterrupted run");
    // ...and its first iterations were not run again: their records (timings included) are the victim's.
    let (_, log) = d.get(&format!("/api/jobs/{a}/files/log.jsonl"));
    let first: Value = serde_json::from_str(String::from_utf8(log).unwrap().lines().next().unwrap()).unwrap();
    assert_eq!(first, victims_first, "iteration 0 comes from the victim's checkpoint");
    for id in [b, c] {
        let j = job(&d, id);
        assert_eq!(j["state"], "done", "{j}");
        assert_eq!(j["attempts"], 1, "{j}");
        assert_eq!(j["completions"], 1, "{j}");
        assert_eq!(j["completed_by"], "survivor (attempt 1)", "{j}");
        assert!(j["bc"]["eval"]["success_rate"].is_number(), "BC's evaluation is kept: {j}");
        check_results(&d, id, 3);
    }
    // The list is newest first.
    let ids: Vec<i64> = d.get_json("/api/jobs").as_array().unwrap().iter().map(|j| j["id"].as_i64().unwrap()).collect();
    assert_eq!(ids, vec![c, b, a]);
}

/// A worker killed mid-job and started again on the same work directory hands the dead attempt's
/// job back at once (the lease kept in the attempt's directory), instead of leaving it until a
/// 600 s lease runs out: the job is claimed again with no lease lost and finishes once.
#[test]
fn a_worker_restarted_on_its_work_directory_hands_its_killed_attempts_job_back_at_once() {
    let dir = tempfile::tempdir().unwrap();
    let d = Daemon::start(&dir.path().join("data"), &["--workers", "0"]);
    let demos = upload_demos(&d, &[60, 90]);
    let iterations = 30;
    let a = post_job(&d, json!({"demos": demos, "config": tiny_config(iterations)}));
    let work = dir.path().join("work");
    let mut first = start_worker(&d, "w", "600", &work);
    let limit = Duration::from_secs(120);
    let before = d.wait_json(&format!("/api/jobs/{a}"), "job a checkpointed", limit, |j| {
        j["checkpoint_iterations"].as_u64().unwrap_or(0) >= 1
    });
    first.kill().unwrap();
    first.wait().unwrap();
    assert_eq!(before["state"], "running", "killed mid-job: {before}");
    let lease_ends = before["lease_expires_wall_us"].as_i64().unwrap();
    let mut again = start_worker(&d, "w", "600", &work);
    let claimed = d.wait_json(&format!("/api/jobs/{a}"), "job a claimed again", limit, |j| j["attempts"] == 2);
    let done = d.wait_json(&format!("/api/jobs/{a}"), "job a done", Duration::from_secs(180), |j| j["state"] == "done");
    again.kill().unwrap();
    again.wait().unwrap();
    assert!(
        claimed["started_wall_us"].as_i64().unwrap() < lease_ends,
        "claimed again before the killed attempt's lease ran out: {claimed}"
    );
    assert_eq!(done["lost_leases"], 0, "handed back, not lost: {done}");
    assert_eq!(done["completions"], 1);
    assert_eq!(done["completed_by"], "w (attempt 2)");
    assert!(done["resumed_from"].as_u64().is_some(), "resumed from the killed attempt's checkpoint: {done}");
    check_results(&d, a, iterations);
    let left: Vec<String> =
        std::fs::read_dir(&work).unwrap().map(|e| e.unwrap().file_name().to_string_lossy().into_owned()).collect();
    assert!(
        !left.iter().any(|n| n.ends_with(&format!("-job-{a}-attempt-1"))),
        "the killed attempt's directory is gone: {left:?}"
    );
}

#[test]
fn the_lease_protocol_refuses_stale_tokens_and_completes_once_and_jobs_survive_a_restart() {
    let dir = tempfile::tempdir().unwrap();
    let data = dir.path().join("data");
    let mut d = Daemon::start(&data, &["--workers", "0"]);
    let demos = upload_demos(&d, &[50]);
    let id = post_job(&d, json!({"demos": demos, "config": tiny_config(1), "name": "by hand"}));

    let (code, claim) = d.post_json("/api/jobs/claim", &json!({"worker": "a", "lease_s": 1}));
    assert_eq!(code, 200, "{claim}");
    assert_eq!(claim["job"]["id"], id);
    assert_eq!((claim["attempt"].as_u64(), claim["resume_from"].clone()), (Some(1), Value::Null));
    let stale = claim["lease"].as_str().unwrap().to_string();
    let (code, reply) = d.post_json(&format!("/api/jobs/{id}/progress"), &json!({"lease": stale, "phase": "bc"}));
    assert_eq!(code, 200, "{reply}");
    assert_eq!(job(&d, id)["progress"]["phase"], "bc");
    let (code, body) = d.post_json(&format!("/api/jobs/{id}/progress"), &json!({"lease": "0123"}));
    assert_eq!(code, 409, "a made-up lease: {body}");

    // Nothing is claimable while a's lease holds; once it expires, b claims the same job.
    let t = std::time::Instant::now();
    let fresh = loop {
        let (code, claim) = d.post_json("/api/jobs/claim", &json!({"worker": "b", "lease_s": 30}));
        if code == 200 {
            assert_eq!((claim["job"]["id"].as_i64(), claim["attempt"].as_u64()), (Some(id), Some(2)), "{claim}");
            break claim["lease"].as_str().unwrap().to_string();
        }
        assert_eq!(code, 204, "{claim}");
        assert!(t.elapsed() < Duration::from_secs(30), "the lease never expired");
        std::thread::sleep(Duration::from_millis(100));
    };
    let j = job(&d, id);
    assert_eq!(
        (j["attempts"].as_u64(), j["lost_leases"].as_u64(), j["worker"].as_str()),
        (Some(2), Some(1), Some("b"))
    );
    assert_eq!(d.delete(&format!("/api/demos/{}", demos[0])), 409, "a running job's demo cannot be deleted");
    assert_eq!(d.get(&format!("/api/demos/{}", demos[0])).0, 200);

    // The stale token is refused everywhere, with a reason.
    let (code, body) = d.post_json(&format!("/api/jobs/{id}/progress"), &json!({"lease": stale}));
    assert_eq!(code, 409);
    assert!(body["error"].as_str().unwrap().contains("stale"), "{body}");
    assert_eq!(d.put(&format!("/api/jobs/{id}/files/policy.json?lease={stale}"), b"{}").0, 409);
    assert_eq!(d.post_json(&format!("/api/jobs/{id}/complete"), &json!({"lease": stale})).0, 409);
    assert_eq!(d.post_json(&format!("/api/jobs/{id}/fail"), &json!({"lease": stale, "error": "x"})).0, 409);

    // Completion checks the uploads, then happens exactly once.
    let (code, body) = d.post_json(&format!("/api/jobs/{id}/complete"), &json!({"lease": fresh}));
    assert_eq!(code, 422, "nothing uploaded yet: {body}");
    assert!(body["error"].as_str().unwrap().contains("policy.json"), "{body}");
    let expert = sim::expert::EXPERT_POLICY_JSON.as_bytes();
    for (name, bytes) in [
        ("policy.json", expert),
        ("log.jsonl", b"{\"iteration\": 0}\n"),
        ("log.csv", b"iteration\n0\n"),
        ("success.svg", b"<svg/>"),
    ] {
        assert_eq!(d.put(&format!("/api/jobs/{id}/files/{name}?lease={fresh}"), bytes).0, 204, "{name}");
    }
    assert_eq!(d.put(&format!("/api/jobs/{id}/files/evil.sh?lease={fresh}"), b"x").0, 400);
    assert_eq!(d.get(&format!("/api/jobs/{id}/files/policy.json")).0, 404, "no results before completion");
    let (code, done) = d.post_json(&format!("/api/jobs/{id}/complete"), &json!({"lease": fresh}));
    assert_eq!(code, 200, "{done}");
    assert_eq!((done["state"].as_str(), done["completions"].as_u64()), (Some("done"), Some(1)));
    assert_eq!(done["completed_by"], "b (attempt 2)");
    let (code, again) = d.post_json(&format!("/api/jobs/{id}/complete"), &json!({"lease": fresh}));
    assert_eq!(code, 409, "a second completion is refused: {again}");
    assert_eq!(d.post_json(&format!("/api/jobs/{id}/complete"), &json!({"lease": stale})).0, 409);
    assert_eq!(d.post_json(&format!("/api/jobs/{id}/progress"), &json!({"lease": fresh})).0, 409);
    assert_eq!(d.post_json(&format!("/api/jobs/{id}/cancel"), &json!({})).0, 409, "a done job stays done");
    assert_eq!(job(&d, id)["completions"], 1);
    assert_eq!(d.get(&format!("/api/jobs/{id}/files/policy.json")), (200, expert.to_vec()));

    // Cancelling: a cancelled job is never claimed; the oldest claimable job goes first.
    let queued = post_job(&d, json!({"demos": demos, "config": tiny_config(1)}));
    let younger = post_job(&d, json!({"demos": demos, "config": tiny_config(1)}));
    let (code, c) = d.post_json(&format!("/api/jobs/{queued}/cancel"), &json!({}));
    assert_eq!((code, c["state"].as_str()), (200, Some("cancelled")), "{c}");
    let (code, claim) = d.post_json("/api/jobs/claim", &json!({"worker": "c", "lease_s": 60}));
    assert_eq!((code, claim["job"]["id"].as_i64()), (200, Some(younger)), "{claim}");
    assert_eq!(d.post_json("/api/jobs/claim", &json!({"worker": "c", "lease_s": 60})).0, 204);
    let (code, c) = d.post_json(&format!("/api/jobs/{younger}/cancel"), &json!({}));
    assert_eq!((code, c["state"].as_str()), (200, Some("cancelled")), "a running job can be cancelled: {c}");
    let lease = claim["lease"].as_str().unwrap();
    let (code, body) = d.post_json(&format!("/api/jobs/{younger}/progress"), &json!({"lease": lease}));
    assert_eq!(code, 409, "its worker learns at its next call: {body}");
    assert!(body["error"].as_str().unwrap().contains("cancelled"), "{body}");

    // Everything survives a crash of the daemon.
    d.kill9();
    let d = Daemon::start(&data, &["--workers", "0"]);
    let after = job(&d, id);
    assert_eq!((after["state"].as_str(), after["attempts"].as_u64()), (Some("done"), Some(2)), "{after}");
    assert_eq!(job(&d, queued)["state"], "cancelled");
    assert_eq!(d.get(&format!("/api/jobs/{id}/files/policy.json")), (200, expert.to_vec()));
    assert_eq!(d.get("/api/jobs/99").0, 404);
}

#[test]
fn bad_job_requests_are_refused_naming_the_field_and_nothing_is_queued() {
    let dir = tempfile::tempdir().unwrap();
    let data = dir.path().join("data");
    let d = Daemon::start(&data, &["--workers", "0"]);
    let demos = upload_demos(&d, &[40, 40]);
    let ok = tiny_config(1);
    let cases: Vec<(&str, String, u16, Vec<&str>)> = vec![
        ("unknown demo", json!({"demos": [demos[0], 999], "config": ok}).to_string(), 404, vec!["demos[1]", "999"]),
        (
            "unknown config field",
            json!({"demos": demos, "config": {"iteratons": 3}}).to_string(),
            400,
            vec!["iteratons", "remove or rename"],
        ),
        (
            "unknown nested field",
            json!({"demos": demos, "config": {"bc": {"epoch": 2}}}).to_string(),
            400,
            vec!["config.bc", "epoch"],
        ),
        (
            "wrong type",
            json!({"demos": demos, "config": {"iterations": "ten"}}).to_string(),
            400,
            vec!["config.iterations"],
        ),
        ("out of range", json!({"demos": demos, "config": {"gamma": 1.5}}).to_string(), 422, vec!["gamma", "[0, 1]"]),
        (
            "zero batch",
            json!({"demos": demos, "config": {"bc": {"batch_size": 0}}}).to_string(),
            422,
            vec!["bc.batch_size"],
        ),
        ("NaN", format!(r#"{{"demos": {demos:?}, "config": {{"lam_0": NaN}}}}"#), 400, vec!["NaN"]),
        ("no demos for BC", json!({"demos": [], "config": ok}).to_string(), 422, vec!["demos", "npg"]),
        (
            "duplicate demo",
            json!({"demos": [demos[0], demos[0]], "config": ok}).to_string(),
            422,
            vec!["demos[1]", "already"],
        ),
        ("unknown top-level field", json!({"demo": demos}).to_string(), 400, vec!["demo"]),
        ("not JSON", "train please".to_string(), 400, vec!["job request"]),
    ];
    for (what, body, status, words) in cases {
        let (code, reply) = d.post_text("/api/jobs", &body);
        assert_eq!(code, status, "{what}: {reply}");
        let msg = reply["error"].as_str().unwrap_or_default();
        for w in words {
            assert!(msg.contains(w), "{what}: `{msg}` should mention `{w}`");
        }
    }
    // A damaged demo file is caught before anything is queued.
    let rec = d.get_json(&format!("/api/demos/{}", demos[1]));
    let path = data.join("demos").join(rec["file"].as_str().unwrap());
    let mut bytes = std::fs::read(&path).unwrap();
    let at = bytes.len() / 2;
    bytes[at] ^= 0xff;
    std::fs::write(&path, bytes).unwrap();
    let (code, reply) = d.post_json("/api/jobs", &json!({"demos": demos, "config": ok}));
    assert_eq!(code, 422, "{reply}");
    let msg = reply["error"].as_str().unwrap();
    assert!(msg.contains("demos[1]") && msg.contains("checksum"), "{msg}");
    assert_eq!(d.get_json("/api/jobs"), json!([]), "nothing was queued");
    // NPG alone needs no demos.
    post_job(&d, json!({"demos": [], "config": {"algorithm": "npg", "iterations": 1}}));
}

#[test]
fn the_in_process_worker_trains_a_job_and_viewers_see_it_live() {
    let dir = tempfile::tempdir().unwrap();
    let d = Daemon::start(&dir.path().join("data"), &["--workers", "1", "--worker-threads", "1"]);
    let demos = upload_demos(&d, &[80]);
    let (mut ws, _) = tungstenite::connect(d.ws_url()).expect("websocket connects");
    // The first state message comes from inside the session loop, after it subscribed to jobs.
    while serde_json::from_str::<Value>(ws.read().unwrap().to_text().unwrap()).unwrap()["type"] != "state" {}
    let id = post_job(&d, json!({"demos": demos, "config": tiny_config(2)}));
    // Job messages arrive as the job moves: queued, running with records, done.
    let mut states = Vec::new();
    let mut points_seen = 0;
    loop {
        let m: Value = serde_json::from_str(ws.read().unwrap().to_text().unwrap()).unwrap();
        if m["type"] != "job" || m["job"]["id"] != id {
            continue;
        }
        let state = m["job"]["state"].as_str().unwrap().to_string();
        points_seen = points_seen.max(m["job"]["curve"]["points"].as_array().unwrap().len());
        if states.last() != Some(&state) {
            states.push(state.clone());
        }
        if state == "done" || state == "failed" {
            break;
        }
    }
    assert_eq!(states, ["queued", "running", "done"]);
    assert_eq!(points_seen, 2, "the live curve reached every iteration");
    let j = job(&d, id);
    assert!(j["worker"].as_str().unwrap().contains("in-process"), "{j}");
    assert_eq!(j["config"]["threads"], 0, "the job's config is kept as queued");
    check_results(&d, id, 2);
}

/// Starts `dexrec worker --nice 7` (in a session of its own with `setsid`), reads its log until
/// the worker has started (its nice and session group are set by then); returns the process's
/// autogroup line (`/autogroup-N nice K`, None where the kernel has none) and the log so far.
fn worker_with_nice(d: &Daemon, own_session: bool, work: &std::path::Path) -> (Option<String>, String) {
    use std::io::BufRead;
    let exe = env!("CARGO_BIN_EXE_dexrec-e2e");
    let mut cmd = if own_session { Command::new("setsid") } else { Command::new(exe) };
    if own_session {
        cmd.arg(exe);
    }
    let mut child = cmd
        .args(["worker", "--server", &d.base, "--token", TOKEN, "--nice", "7", "--poll-s", "0.2", "--work-dir"])
        .arg(work)
        .env("NO_COLOR", "1")
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .expect("start dexrec worker");
    let mut log = String::new();
    for line in std::io::BufReader::new(child.stderr.take().unwrap()).lines() {
        let line = line.expect("the worker's log");
        log.push_str(&line);
        log.push('\n');
        if line.contains("worker started") {
            break;
        }
    }
    let group = std::fs::read_to_string(format!("/proc/{}/autogroup", child.id())).ok();
    child.kill().unwrap();
    child.wait().unwrap();
    (group.map(|g| g.trim().to_string()), log)
}

/// Under the kernel's autogroup scheduling nice ranks threads only within a session, so a
/// worker leading its own session lowers that session's group to its `--nice`, and one started
/// from a shared session (this test's) leaves the group alone and says how to lower it.
#[test]
fn a_worker_in_its_own_session_lowers_the_sessions_cpu_group_and_one_in_a_shared_session_says_how() {
    let dir = tempfile::tempdir().unwrap();
    let d = Daemon::start(&dir.path().join("data"), &["--workers", "0"]);
    let autogroup = common::autogroup_scheduling();
    let (own, own_log) = worker_with_nice(&d, true, &dir.path().join("own"));
    let (shared, shared_log) = worker_with_nice(&d, false, &dir.path().join("shared"));
    let ours = std::fs::read_to_string("/proc/self/autogroup").ok().map(|g| g.trim().to_string());
    if !autogroup {
        // Nothing to lower and nothing to say.
        assert!(!own_log.contains("autogroup") && !shared_log.contains("autogroup"), "{own_log}{shared_log}");
        return;
    }
    let own = own.expect("a /proc autogroup line");
    assert!(own.ends_with(" nice 7"), "{own}\n{own_log}");
    assert_ne!(Some(&own), ours.as_ref(), "its own session has its own group");
    assert!(own_log.contains("autogroup nice 7"), "{own_log}");
    // In this test's session: the group is this test's, untouched, and the log says what to do.
    assert_eq!(shared, ours, "{shared_log}");
    assert!(shared_log.contains("setsid dexrec worker") && shared_log.contains("/proc/$$/autogroup"), "{shared_log}");
}
