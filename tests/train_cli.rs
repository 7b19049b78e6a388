//! `dexrec train` and `dexrec failures` as a researcher runs them: BC from recorded episodes,
//! failure ranking of the expert policy, and clear errors before any training starts.

mod common;

use std::process::{Command, Output};

use serde_json::Value;

fn dexrec(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_dexrec-e2e")).args(args).output().expect("run dexrec")
}

/// The vendored expert policy file (what `--policy FILE` would name).
fn expert() -> String {
    concat!(env!("CARGO_MANIFEST_DIR"), "/../sim/policies/dapg-relocate-v0-policy.json").into()
}

#[test]
fn bc_only_training_from_an_episode_writes_a_loadable_policy_and_logs() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("run");
    let fixture = common::fixture();
    let o = dexrec(&[
        "train",
        "--demos",
        fixture.to_str().unwrap(),
        "--iterations",
        "0",
        "--bc-epochs",
        "3",
        "--out",
        out.to_str().unwrap(),
        "--threads",
        "2",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let policy = sim::GaussianMlpPolicy::load(&out.join("policy.json")).expect("a dapg-gaussian-mlp-v1 policy");
    // Input normalisation comes from the demo statistics: in_shift is the mean observation.
    let ep = recordings::EpisodeReader::open(&fixture).unwrap();
    let mean0 = ep.steps.iter().map(|s| s.obs[30]).sum::<f64>() / ep.steps.len() as f64;
    assert!((policy.in_shift[30] - mean0).abs() < 1e-9, "{} vs {mean0}", policy.in_shift[30]);
    let o = dexrec(&["eval", "--policy", out.join("policy.json").to_str().unwrap(), "--episodes", "2", "--json"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
}

/// `--out` holding a run is refused without `--resume` or `--force`, naming the directory and
/// both fixes; a refused `--resume` names each differing hyperparameter with both values;
/// `--force` clears the old run's files (its checkpoints too) and keeps the rest.
#[test]
fn train_into_an_existing_run_needs_resume_or_force_and_a_refused_resume_names_the_differences() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("run");
    let fixture = common::fixture();
    let train = |extra: &[&str]| {
        let mut args = vec!["train", "--demos", fixture.to_str().unwrap(), "--iterations", "0"];
        args.extend(["--out", out.to_str().unwrap(), "--threads", "2"]);
        args.extend(extra);
        dexrec(&args)
    };
    let o = train(&["--bc-epochs", "1"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let first = std::fs::read(out.join("policy.json")).unwrap();
    let checkpoint = out.join("checkpoints/iter_00000.state.json");
    let state = |p: &std::path::Path| -> Value { serde_json::from_slice(&std::fs::read(p).unwrap()).unwrap() };
    assert_eq!(state(&checkpoint)["config"]["bc"]["epochs"], 1);
    std::fs::write(out.join("notes.txt"), "mine").unwrap();

    let o = train(&["--bc-epochs", "2"]);
    assert!(!o.status.success(), "a second run into the same --out is refused");
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(e.contains(&format!("{} already holds a training run (policy.json", out.display())), "{e}");
    assert!(e.contains("--resume") && e.contains("--force"), "{e}");
    assert_eq!(std::fs::read(out.join("policy.json")).unwrap(), first, "nothing was overwritten");

    let o = train(&["--bc-epochs", "2", "--seed", "7", "--resume"]);
    assert!(!o.status.success(), "a resume with other hyperparameters is refused");
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(e.contains("trained with different hyperparameters"), "{e}");
    assert!(e.contains("bc.epochs: checkpoint 1, now 2") && e.contains("seed: checkpoint 123, now 7"), "{e}");
    assert!(!e.contains("threads:"), "what may change on resume is not named: {e}");

    let o = train(&["--bc-epochs", "1", "--resume", "--force"]);
    assert!(!o.status.success(), "--resume and --force contradict each other");

    let o = train(&["--bc-epochs", "2", "--force"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert_eq!(state(&checkpoint)["config"]["bc"]["epochs"], 2, "the old run's checkpoint was replaced");
    assert_eq!(std::fs::read_to_string(out.join("notes.txt")).unwrap(), "mine", "other files stay");
    let o = train(&["--bc-epochs", "2", "--resume"]);
    assert!(o.status.success(), "the new run resumes: {}", String::from_utf8_lossy(&o.stderr));
}

/// The paper's evaluation set: 1000 full-space states (`spaces sample --space full --n 1000 --seed 0`).
/// The reference (~40%) comes from a 50-state sample; on these 1000 states the expert fails 33.9%.
#[test]
fn failures_on_the_1000_state_set_finds_the_expert_gap_ranked_by_return() {
    let dir = tempfile::tempdir().unwrap();
    let set = dir.path().join("eval.json");
    assert!(
        dexrec(&["spaces", "sample", "--space", "full", "--n", "1000", "--seed", "0", "-o", set.to_str().unwrap()])
            .status
            .success()
    );
    let queue = dir.path().join("queue.json");
    let o = dexrec(&[
        "failures",
        "--policy",
        &expert(),
        "--init-states",
        set.to_str().unwrap(),
        "--threads",
        "2",
        "--json",
        "-o",
        queue.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let report: Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(report["episodes"], 1000);
    let rate = report["failure_rate"].as_f64().unwrap();
    println!("expert failure rate on the 1000-state full-space set: {:.1}%", 100.0 * rate);
    assert!((0.25..=0.45).contains(&rate), "the expert fails roughly a third of the full space: {rate}");
    let ranked = report["ranked"].as_array().unwrap();
    assert_eq!(ranked.len() as u64, report["failures"].as_u64().unwrap(), "without --worst every failure is listed");
    let returns: Vec<f64> = ranked.iter().map(|r| r["return"].as_f64().unwrap()).collect();
    assert!(returns.windows(2).all(|w| w[0] <= w[1]), "lowest return first");
    assert!(ranked.iter().all(|r| r["success"] == false && r["goal_steps"].as_u64().unwrap() <= 25));
    let states: Value = serde_json::from_str(&std::fs::read_to_string(&queue).unwrap()).unwrap();
    assert_eq!(states.as_array().unwrap().len(), ranked.len());
    assert_eq!(states[0], ranked[0]["init"], "the queue starts with the worst failure");

    // Check the ranking against independent rollouts: the 5 worst failures and 5 states that are
    // not in the list (so they succeeded) rolled out again one by one.
    let inits = sim::load_init_states(&set).unwrap();
    let failed: std::collections::HashSet<usize> =
        ranked.iter().map(|r| r["index"].as_u64().unwrap() as usize).collect();
    let mut probe: Vec<usize> = ranked[..5].iter().map(|r| r["index"].as_u64().unwrap() as usize).collect();
    probe.extend((0..1000).filter(|i| !failed.contains(i)).step_by(97).take(5));
    let evaluator = sim::Evaluator::new(sim::AdroitModel::load().unwrap(), 1);
    let policy = sim::GaussianMlpPolicy::load(std::path::Path::new(&expert())).unwrap();
    let picked: Vec<sim::InitState> = probe.iter().map(|&i| inits[i].clone()).collect();
    let again = evaluator.evaluate(&policy, &picked, sim::rollout::ActionMode::Mean, || {}).unwrap();
    for (k, (&i, ep)) in probe.iter().zip(&again).enumerate() {
        if k < 5 {
            assert!(!ep.success, "state {i} is listed as a failure");
            assert_eq!(ep.total_return, returns[k], "state {i}: same return as in the report");
        } else {
            assert!(ep.success, "state {i} is not listed, so it must succeed");
            assert!(ep.total_return >= returns[0], "a success scores above the worst failure");
        }
    }

    // --worst keeps the head of the same list.
    let o = dexrec(&[
        "failures",
        "--policy",
        &expert(),
        "--init-states",
        queue.to_str().unwrap(),
        "--worst",
        "3",
        "--json",
        "-o",
        dir.path().join("q3.json").to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let again: Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(again["episodes"].as_u64().unwrap() as usize, ranked.len());
    assert_eq!(again["failures"].as_u64().unwrap() as usize, ranked.len(), "every listed state fails again");
    let head: Vec<f64> = again["ranked"].as_array().unwrap().iter().map(|r| r["return"].as_f64().unwrap()).collect();
    assert_eq!(head, returns[..3].to_vec());
}

#[test]
fn bad_demos_and_policies_fail_before_training_starts() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("run");
    let text = dir.path().join("notes.txt");
    std::fs::write(&text, "not a demo").unwrap();
    let o = dexrec(&["train", "--demos", text.to_str().unwrap(), "--iterations", "0", "--out", out.to_str().unwrap()]);
    assert!(!o.status.success());
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(e.contains("notes.txt") && e.contains("not a demonstration file"), "{e}");
    assert!(!out.join("policy.json").exists());

    // A damaged pickle (NaN and wrong-shape pickles are refused by the same reader; see the
    // recordings crate's tests and the daemon's upload test).
    let ep = recordings::EpisodeReader::open(common::fixture()).unwrap();
    let demo = recordings::DapgDemo::from_episode(&ep).unwrap();
    let bytes = recordings::dapg_pickle_bytes(std::slice::from_ref(&demo)).unwrap();
    let bad = dir.path().join("cut.pickle");
    std::fs::write(&bad, &bytes[..bytes.len() / 2]).unwrap();
    let o = dexrec(&["train", "--demos", bad.to_str().unwrap(), "--iterations", "0", "--out", out.to_str().unwrap()]);
    assert!(!o.status.success());
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(e.contains("cut.pickle"), "{e}");
    assert!(!out.join("policy.json").exists(), "nothing trained");

    // A policy file of another format.
    let other = dir.path().join("torch.json");
    std::fs::write(&other, r#"{"format": "torch-state-dict"}"#).unwrap();
    let set = dir.path().join("s.json");
    assert!(dexrec(&["spaces", "sample", "--space", "full", "--n", "2", "-o", set.to_str().unwrap()]).status.success());
    let o = dexrec(&[
        "failures",
        "--policy",
        other.to_str().unwrap(),
        "--init-states",
        set.to_str().unwrap(),
        "-o",
        dir.path().join("q.json").to_str().unwrap(),
    ]);
    assert!(!o.status.success());
    assert!(String::from_utf8_lossy(&o.stderr).contains("torch-state-dict"));
}

/// Each thread's nice value (`/proc/PID/task/TID/stat`, field 19) of a running process.
fn thread_nices(pid: u32) -> Vec<i64> {
    let Ok(tasks) = std::fs::read_dir(format!("/proc/{pid}/task")) else { return Vec::new() };
    tasks
        .filter_map(|t| std::fs::read_to_string(t.ok()?.path().join("stat")).ok())
        // After the command name in parentheses the fields start at the third, the state.
        .filter_map(|stat| stat.rsplit_once(')')?.1.split_whitespace().nth(16)?.parse().ok())
        .collect()
}

/// A training run told `--nice 7` runs every sampling thread at nice 7 (they inherit it from
/// the thread that lowered itself before starting them), and, leading its own session, lowers
/// the session's autogroup too, since under autogroup scheduling nice only ranks threads within
/// a session.
#[test]
fn a_training_run_at_nice_7_samples_on_threads_at_nice_7_in_a_group_at_nice_7() {
    use std::io::Read;
    use std::time::{Duration, Instant};
    let dir = tempfile::tempdir().unwrap();
    let fixture = common::fixture();
    let mut child = Command::new("setsid")
        .arg(env!("CARGO_BIN_EXE_dexrec-e2e"))
        .args(["train", "--demos", fixture.to_str().unwrap(), "--iterations", "1000", "--bc-epochs", "1"])
        .args(["--traj-per-iter", "40", "--threads", "2", "--nice", "7", "--out"])
        .arg(dir.path().join("run"))
        .env("NO_COLOR", "1")
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .expect("start dexrec train");
    let pid = child.id();
    let mut stderr = child.stderr.take().unwrap();
    let log = std::thread::spawn(move || {
        let mut log = String::new();
        let _ = stderr.read_to_string(&mut log);
        log
    });
    // The sampler's threads live while a batch is sampled: watch until both are seen (a hang
    // guard, not a timing).
    let deadline = Instant::now() + Duration::from_secs(300);
    let mut nices = thread_nices(pid);
    while nices.len() < 3 && Instant::now() < deadline {
        std::thread::sleep(Duration::from_millis(5));
        nices = thread_nices(pid);
    }
    let group = std::fs::read_to_string(format!("/proc/{pid}/autogroup")).ok();
    child.kill().unwrap();
    child.wait().unwrap();
    let log = log.join().unwrap();
    assert!(nices.len() >= 3, "the sampler's two threads were never seen: {nices:?}\n{log}");
    assert!(nices.iter().all(|&n| n == 7), "threads' nice values {nices:?}\n{log}");
    let autogroup = common::autogroup_scheduling();
    if autogroup {
        assert!(log.contains("dexrec train's session runs at autogroup nice 7"), "{log}");
        let group = group.expect("a /proc autogroup line");
        assert!(group.trim().ends_with(" nice 7"), "{group}");
    }
}
