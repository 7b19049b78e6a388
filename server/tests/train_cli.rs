//! `dexrec train` and `dexrec failures` as a researcher runs them: BC from recorded episodes,
//! failure ranking of the expert policy, and clear errors before any training starts.

mod common;

use std::process::{Command, Output};

use serde_json::Value;

fn dexrec(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_dexrec")).args(args).output().expect("run dexrec")
}

fn expert() -> String {
    concat!(env!("CARGO_MANIFEST_DIR"), "/../../shared/data/policies/dapg-relocate-v0-policy.json").into()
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

#[test]
fn failures_ranks_the_expert_failures_by_return() {
    let dir = tempfile::tempdir().unwrap();
    let set = dir.path().join("eval.json");
    assert!(
        dexrec(&["spaces", "sample", "--space", "full", "--n", "60", "--seed", "0", "-o", set.to_str().unwrap()])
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
        "--worst",
        "5",
        "--json",
        "-o",
        queue.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let report: Value = serde_json::from_slice(&o.stdout).unwrap();
    let rate = report["failure_rate"].as_f64().unwrap();
    assert!((0.15..=0.55).contains(&rate), "the expert fails about a third of the full space: {rate}");
    let ranked = report["ranked"].as_array().unwrap();
    assert_eq!(ranked.len(), 5);
    let returns: Vec<f64> = ranked.iter().map(|r| r["return"].as_f64().unwrap()).collect();
    assert!(returns.windows(2).all(|w| w[0] <= w[1]), "lowest return first: {returns:?}");
    assert!(ranked.iter().all(|r| r["success"] == false));
    let states: Value = serde_json::from_str(&std::fs::read_to_string(&queue).unwrap()).unwrap();
    assert_eq!(states.as_array().unwrap().len(), 5);
    assert_eq!(states[0], ranked[0]["init"]);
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
