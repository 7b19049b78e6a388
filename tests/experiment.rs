//! `dexrec experiment paper` as a researcher runs it: the whole study at a small scale through the
//! built binary, its outputs checked against each other and against a recomputation of π0's
//! failures; a resumed rerun on another thread count gives the same table; bad input is refused
//! before any work starts.

use std::collections::BTreeMap;
use std::path::Path;
use std::process::{Command, Output};

use serde_json::Value;
use sim::rollout::ActionMode;
use sim::{AdroitModel, Evaluator, GaussianMlpPolicy, load_init_states};

mod common;

fn dexrec(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_dexrec-e2e")).args(args).output().expect("run dexrec")
}

const POLICIES: [&str; 6] = ["30-O", "10-O+20-R", "10-O+20-C", "20-O+10-R", "20-O+10-C", "30-O-leap"];

/// The smallest study that still exercises everything: 1 iteration × 4 trajectories, evaluation
/// on the first 20 states of the 1000-state set after BC and after the iteration.
fn small(out: &Path, threads: &str, extra: &[&str]) -> Output {
    let mut args = vec![
        "experiment",
        "paper",
        "--scale",
        "small",
        "--iterations",
        "1",
        "--traj-per-iter",
        "4",
        "--threads",
        threads,
        "--log",
        "warn",
        "-o",
        out.to_str().unwrap(),
    ];
    args.extend_from_slice(extra);
    dexrec(&args)
}

fn read(p: &Path) -> String {
    std::fs::read_to_string(p).unwrap_or_else(|e| panic!("{}: {e}", p.display()))
}

/// (policy, iteration) → success % per seed, from table.csv.
fn csv_cells(text: &str) -> BTreeMap<(String, usize), Vec<f64>> {
    let mut lines = text.lines();
    let head: Vec<&str> = lines.next().unwrap().split(',').collect();
    let col = |name: &str| head.iter().position(|h| *h == name).unwrap();
    let (p, it, pct, ok, n) = (col("policy"), col("iteration"), col("success_pct"), col("successes"), col("episodes"));
    let mut out: BTreeMap<(String, usize), Vec<f64>> = BTreeMap::new();
    for line in lines {
        let c: Vec<&str> = line.split(',').collect();
        assert_eq!(c.len(), head.len(), "{line}");
        let v: f64 = c[pct].parse().unwrap();
        assert!((0.0..=100.0).contains(&v), "success % out of range: {line}");
        let (ok, n): (f64, f64) = (c[ok].parse().unwrap(), c[n].parse().unwrap());
        assert!((v - 100.0 * ok / n).abs() < 1e-9, "success_pct is successes / episodes: {line}");
        out.entry((c[p].to_string(), c[it].parse().unwrap())).or_default().push(v);
    }
    out
}

/// (policy, iteration) → "mean ± std" from the success tables of table.md (Table III and H1,
/// which repeats 30-O).
fn markdown_cells(text: &str) -> BTreeMap<(String, usize), String> {
    let mut out = BTreeMap::new();
    let mut header: Vec<String> = Vec::new();
    let mut success_section = false;
    for line in text.lines() {
        if let Some(title) = line.strip_prefix("## ") {
            success_section = title.starts_with("Table III (ours)") || title.starts_with("H1");
        }
        if !success_section || !line.starts_with('|') {
            continue;
        }
        let cells: Vec<String> = line.trim_matches('|').split('|').map(|c| c.trim().to_string()).collect();
        if cells[0] == "Policy" {
            header = cells;
            continue;
        }
        if !POLICIES.contains(&cells[0].as_str()) || !cells.iter().any(|c| c.contains('±')) {
            continue;
        }
        for (h, v) in header.iter().zip(&cells) {
            let it = if h == "BC (0)" { Some(0) } else { h.strip_suffix("-iter").and_then(|n| n.parse().ok()) };
            if let (Some(it), false) = (it, h.starts_with("paper")) {
                let prev = out.insert((cells[0].clone(), it), v.clone());
                assert!(prev.is_none() || prev.as_ref() == Some(v), "{} at {it} differs between tables", cells[0]);
            }
        }
    }
    out
}

fn mean_std(v: &[f64]) -> (f64, f64) {
    let m = v.iter().sum::<f64>() / v.len() as f64;
    let s =
        if v.len() < 2 { 0.0 } else { (v.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (v.len() - 1) as f64).sqrt() };
    (m, s)
}

/// table.md, table.csv, curves.svg and the --json summary agree; returns the csv.
fn check_tables(out: &Path, summary: &Value, seeds: usize) -> String {
    // table.csv: one row per policy × seed × evaluation (after BC, after iteration 1).
    let csv = read(&out.join("table.csv"));
    assert_eq!(csv.lines().count(), 1 + POLICIES.len() * seeds * 2);
    let cells = csv_cells(&csv);
    assert!(cells.values().all(|v| v.len() == seeds), "{seeds} seed(s) per cell");
    // table.md's numbers are the csv's means ± their 95% interval (none with one seed).
    let md = read(&out.join("table.md"));
    let md_cells = markdown_cells(&md);
    assert_eq!(md_cells.len(), POLICIES.len() * 2, "{md}");
    for ((p, it), v) in &cells {
        let (mean, std) = mean_std(v);
        let want = match v.len() {
            1 => format!("{mean:.1} ± –"),
            2 => format!("{mean:.1} ± {:.1}", 12.706 * std / 2f64.sqrt()),
            n => panic!("no t quantile here for {n} seeds"),
        };
        assert_eq!(md_cells[&(p.clone(), *it)], want, "{p} at {it}");
    }
    // The paper's comparisons: each pair at each evaluation, Δ the csv's difference of means,
    // a paired test over the evaluation states, no verdict off the paper's checkpoints.
    let comparisons = summary["comparisons"].as_array().expect("comparisons in the summary");
    let pairs = [
        "10-O+20-C|10-O+20-R",
        "20-O+10-C|20-O+10-R",
        "10-O+20-R|30-O",
        "10-O+20-C|30-O",
        "20-O+10-R|30-O",
        "20-O+10-C|30-O",
        "30-O|30-O-leap",
    ];
    assert_eq!(comparisons.len(), pairs.len() * 2, "{comparisons:?}");
    for c in comparisons {
        let (a, b, it) =
            (c["a"].as_str().unwrap(), c["b"].as_str().unwrap(), c["iteration"].as_u64().unwrap() as usize);
        assert!(pairs.contains(&format!("{a}|{b}").as_str()), "{a} vs {b}");
        let want = mean_std(&cells[&(a.to_string(), it)]).0 - mean_std(&cells[&(b.to_string(), it)]).0;
        assert!((c["diff"]["diff"].as_f64().unwrap() - want).abs() < 1e-9, "{a} vs {b} at {it}");
        assert_eq!(c["test"]["states"], 20, "{a} vs {b} at {it}: paired over the 20 evaluation states");
        let p = c["test"]["p_value"].as_f64().unwrap();
        assert!(0.0 < p && p <= 1.0, "{p}");
        assert_eq!(c["verdict"], Value::Null, "iteration {it} is none of the paper's checkpoints");
        let row = format!("| {a} vs {b} | {it} | {:+.1} ± – | {p:.4} | – | – |", want);
        assert!(md.contains(&row), "table.md lacks `{row}`:\n{md}");
    }
    assert!(md.contains("| 10-O+20-C | 66.6 | 92.7 | 97.9 | 99.3 |"), "the paper's Table III is beside ours: {md}");
    // ... and the summary's results are the same numbers.
    let results = summary["results"].as_array().unwrap();
    assert_eq!(results.len(), cells.len());
    for r in results {
        let v = &cells[&(r["policy"].as_str().unwrap().to_string(), r["iteration"].as_u64().unwrap() as usize)];
        assert!((r["mean_pct"].as_f64().unwrap() - mean_std(v).0).abs() < 1e-9);
        assert!((r["std_pct"].as_f64().unwrap() - mean_std(v).1).abs() < 1e-9);
    }
    let svg = read(&out.join("curves.svg"));
    for p in POLICIES {
        assert!(svg.contains(&format!(r#"data-policy="{p}""#)), "curve of {p}");
    }
    csv
}

#[test]
fn small_study_writes_consistent_tables_and_resumes_identically() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("study");
    let o = small(&out, "2", &["--json"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(stderr.contains("expected wall time"), "the estimate is printed before training: {stderr}");
    let summary: Value = serde_json::from_slice(&o.stdout).expect("--json prints one object");
    for f in ["table.md", "table.csv", "curves.svg", "manifest.json", "states/eval.json"] {
        assert!(out.join(f).is_file(), "{f} missing");
    }
    let m: Value = serde_json::from_str(&read(&out.join("manifest.json"))).unwrap();
    assert_eq!(m["format"], "dexrec-experiment-paper-v1");
    assert_eq!((m["plan"]["iterations"].as_u64(), m["plan"]["eval_every"].as_u64()), (Some(1), Some(1)));
    assert_eq!(m["plan"]["eval_states"], 20);
    assert_eq!(m["plan"]["seeds"], serde_json::json!([123]));
    assert!(m["estimate"]["iteration_s"].as_f64().unwrap() > 0.0);

    // Five policies + H1, 30 demos each; C and R of the same originals have the same count.
    let names: Vec<&str> =
        m["plan"]["policies"].as_array().unwrap().iter().map(|p| p["name"].as_str().unwrap()).collect();
    assert_eq!(names, POLICIES);
    let count_of = |policy: &str, prefix: &str| -> u64 {
        m["policy_demos"][policy]
            .as_array()
            .unwrap()
            .iter()
            .filter(|s| s[0].as_str().unwrap().starts_with(prefix))
            .map(|s| s[1].as_u64().unwrap())
            .sum()
    };
    for p in POLICIES {
        assert_eq!(count_of(p, ""), 30, "{p} trains on 30 demos");
    }
    assert_eq!(count_of("10-O+20-C", "corrective"), count_of("10-O+20-R", "random"));
    assert_eq!(count_of("20-O+10-C", "corrective"), count_of("20-O+10-R", "random"));
    assert_eq!((count_of("10-O+20-C", "corrective"), count_of("20-O+10-C", "corrective")), (20, 10));
    let sets: BTreeMap<&str, &Value> =
        m["demo_sets"].as_array().unwrap().iter().map(|s| (s["name"].as_str().unwrap(), s)).collect();
    assert_eq!(sets["corrective-10-O"]["count"], 20);
    assert_eq!(sets["corrective-20-O"]["count"], 10);
    assert_eq!(sets["originals-leap"]["through_retarget"], true);
    assert_eq!(sets["originals-leap"]["noise"], "medium");
    assert_eq!(
        sets["originals"]["successes"], 30,
        "the default demonstrator, the simulated person, succeeds on every restrictive state"
    );
    let csv = check_tables(&out, &summary, 1);

    // The corrective states are π0's worst failures on the evaluation states, in rank order.
    let model = AdroitModel::load().unwrap();
    let eval = load_init_states(&out.join("states/eval.json")).unwrap();
    assert_eq!(eval, sim::InitSpace::Full.sample_n(1000, 0)[..20].to_vec(), "a prefix of the 1000-state set");
    for f in m["failures"].as_array().unwrap() {
        let policy = GaussianMlpPolicy::load(Path::new(f["policy"].as_str().unwrap())).unwrap();
        let results = Evaluator::new(model.clone(), 2).evaluate(&policy, &eval, ActionMode::Mean, || {}).unwrap();
        let wanted = f["wanted"].as_u64().unwrap() as usize;
        let report = train::failures::rank(&results, Some(wanted));
        assert_eq!(f["failures"].as_u64().unwrap() as usize, report.failures);
        let listed = f["corrective"].as_array().unwrap();
        assert_eq!(listed.len(), wanted);
        for (k, r) in report.ranked.iter().enumerate() {
            assert_eq!(listed[k]["eval_index"].as_u64().unwrap() as usize, r.index, "{} rank {k}", f["pi0"]);
            assert_eq!(listed[k]["return"].as_f64().unwrap(), r.total_return);
            assert_eq!(listed[k]["init"], serde_json::to_value(&eval[r.index]).unwrap());
        }
        let file = format!("states/corrective-{}.json", f["pi0"].as_str().unwrap().trim_start_matches("pi0-"));
        let states = load_init_states(&out.join(file)).unwrap();
        assert_eq!(states[0], eval[listed[0]["eval_index"].as_u64().unwrap() as usize]);
    }

    // Without --resume an existing study is refused. With it, on one thread, every run is read
    // back (30-O, removed, is retrained): their demos must match the checkpoints' digests, so
    // demos and π0's failures are recomputed identically, and the rows are the same (H1 left out
    // to keep the rerun short).
    let o = small(&out, "2", &[]);
    assert!(!o.status.success());
    assert!(String::from_utf8_lossy(&o.stderr).contains("--resume"), "{}", String::from_utf8_lossy(&o.stderr));
    // A dry run with --resume prices what the checkpoints lack: with 30-O's run directory gone,
    // its one iteration (and its BC) is all that is left to train.
    std::fs::remove_dir_all(out.join("runs/30-O/seed-123")).unwrap();
    let o = small(&out, "2", &["--resume", "--no-h1", "--dry-run", "--json"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let dry: Value = serde_json::from_slice(&o.stdout).expect("--json prints one object");
    let e = &dry["estimate"];
    let (total, done) = (e["iterations"].as_u64().unwrap(), e["done_iterations"].as_u64().unwrap());
    assert_eq!(done, total - 1, "every run but 30-O is at its last iteration: {e}");
    // Left: 30-O's BC and iteration, its two evaluations and the π0s' failure searches (on the 20
    // states), and the 20 + 10 corrective demos, recorded again on every run of the study.
    let f = |k: &str| e[k].as_f64().unwrap();
    let want = f("bc_s") + f("iteration_s") + 4.0 * 20.0 * f("trajectory_s") + 30.0 * f("demo_s");
    assert!((f("remaining_s") - want).abs() <= 1e-9 * want, "{e}");
    assert!(f("remaining_s") < f("expected_s"), "{e}");
    // At the pace the plan's other runs logged (all on 2 threads, one iteration each, the π0s'
    // included; H1 is not planned): the same work at their logs' median iteration and
    // trajectory times.
    let mut dirs = vec![out.join("runs/pi0-10-O"), out.join("runs/pi0-20-O")];
    dirs.extend(POLICIES.iter().filter(|p| !p.starts_with("30-O")).map(|p| out.join(format!("runs/{p}/seed-123"))));
    let logs: Vec<Value> = dirs
        .iter()
        .map(|d| serde_json::from_str(read(&d.join("log.jsonl")).lines().next().unwrap()).unwrap())
        .collect();
    assert_eq!(e["logged_runs"].as_u64(), Some(logs.len() as u64), "{e}");
    let median = |key: &dyn Fn(&Value) -> f64| {
        let mut v: Vec<f64> = logs.iter().map(key).collect();
        v.sort_by(f64::total_cmp);
        let n = v.len();
        if n % 2 == 1 { v[n / 2] } else { (v[n / 2 - 1] + v[n / 2]) / 2.0 }
    };
    let t = |r: &Value, k: &str| r[k].as_f64().unwrap();
    let iteration =
        median(&|r| t(r, "time_sampling_s") + t(r, "time_advantages_s") + t(r, "time_npg_s") + t(r, "time_vf_s"));
    let traj_per_iter = m["plan"]["traj_per_iter"].as_f64().unwrap();
    let trajectory = median(&|r| t(r, "time_sampling_s") / traj_per_iter);
    let want = f("bc_s") + iteration + 4.0 * 20.0 * trajectory + 30.0 * f("demo_s");
    assert!((f("remaining_logged_s") - want).abs() <= 1e-9 * want, "{e}");
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(stderr.contains(&format!("at the pace its {} checkpointed runs logged", logs.len())), "{stderr}");
    assert!(stderr.contains(&format!("the checkpoints hold {done} of those iterations")), "{stderr}");
    assert!(!out.join("runs/30-O/seed-123").exists(), "a dry run trains nothing");

    // The resume retrains 30-O from scratch, on one thread, to the same numbers.
    let o = small(&out, "1", &["--resume", "--no-h1"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let rerun = read(&out.join("table.csv"));
    let without_h1: Vec<&str> = csv.lines().filter(|l| !l.starts_with("30-O-leap,")).collect();
    assert_eq!(rerun.lines().collect::<Vec<_>>(), without_h1, "same numbers on rerun, whatever --threads");
    let again: Value = serde_json::from_str(&read(&out.join("manifest.json"))).unwrap();
    assert_eq!(again["failures"], m["failures"]);
}

#[test]
fn bad_input_is_refused_before_work_starts() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("never");
    let o_str = out.to_str().unwrap();
    let cases: [(&[&str], &str); 6] = [
        (&["--scale", "huge"], "possible values: small, medium, full"),
        (&["--seeds", "0"], "--seeds 0: must be at least 1"),
        (&["--demonstrator", "expert", "--policy", "/nonexistent/expert.json"], "/nonexistent/expert.json"),
        (&["--checkpoints", "3"], "--checkpoints 3"),
        (&["--noise", "loud"], "unknown noise level `loud`"),
        // The expert needs no file (the bundled one is the default); the script reads none.
        (&["--policy", "expert.json"], "only read with --demonstrator expert"),
    ];
    for (extra, wanted) in cases {
        let mut args = vec!["experiment", "paper", "-o", o_str];
        args.extend_from_slice(extra);
        let o = dexrec(&args);
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(!o.status.success(), "{extra:?} was accepted");
        assert!(err.contains(wanted), "{extra:?}: {err}");
        assert!(!out.exists(), "{extra:?}: nothing is written");
    }
}

/// The same study on a daemon's worker pool gives the in-process numbers. Ignored by default
/// (two studies and a daemon: about 2 minutes in debug on a busy 2-core machine); run it with
/// `cargo test -p e2e --test experiment -- --ignored`.
#[test]
#[ignore]
fn the_worker_pool_gives_the_in_process_numbers() {
    let dir = tempfile::tempdir().unwrap();
    let daemon = common::Daemon::start(&dir.path().join("data"), &["--workers", "1", "--worker-threads", "2"]);
    let pooled = dir.path().join("pooled");
    let o = small(&pooled, "2", &["--no-h1", "--server", &daemon.base, "--token", common::TOKEN, "--poll-s", "0.2"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let jobs = daemon.get_json("/api/jobs");
    assert_eq!(jobs.as_array().unwrap().len(), 7, "2 π0 runs + 5 policies, one job each");
    assert!(jobs.as_array().unwrap().iter().all(|j| j["state"] == "done"));
    let local = dir.path().join("local");
    let o = small(&local, "2", &["--no-h1"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert_eq!(read(&pooled.join("table.csv")), read(&local.join("table.csv")));
    assert!(pooled.join("runs/10-O+20-C/seed-123/policy.json").is_file(), "results are downloaded into runs/");
}

/// Issue 13's check: the study on a NATS JetStream server with two `dexrec worker --nats`
/// processes gives the in-process table (about 50 s here: the study twice).
#[test]
fn the_study_on_nats_with_two_workers_gives_the_in_process_numbers() {
    let server = common::nats::NatsServer::start();
    let dir = tempfile::tempdir().unwrap();
    let workers: Vec<std::process::Child> = ["w1", "w2"]
        .iter()
        .map(|name| {
            Command::new(env!("CARGO_BIN_EXE_dexrec-e2e"))
                .args(["worker", "--nats", &server.url(), "--name", name, "--threads", "1", "--poll-s", "0.2"])
                .arg("--work-dir")
                .arg(dir.path().join(name))
                .args(["--log", "warn"])
                .stdout(std::process::Stdio::null())
                .spawn()
                .expect("start dexrec worker --nats")
        })
        .collect();
    struct Killed(Vec<std::process::Child>);
    impl Drop for Killed {
        fn drop(&mut self) {
            for c in &mut self.0 {
                let _ = c.kill();
                let _ = c.wait();
            }
        }
    }
    let _workers = Killed(workers);
    let on_nats = dir.path().join("nats");
    let o = small(&on_nats, "2", &["--no-h1", "--nats", &server.url(), "--poll-s", "0.2"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    // Every run was a job on the cluster, done once, and both workers trained some.
    let bus = natsbus::Bus::connect(natsbus::NatsOptions::new(server.url(), "check")).unwrap();
    let queue = jobs::NatsJobs::open(
        std::sync::Arc::new(bus),
        60.0,
        std::sync::Arc::new(NoDemos),
        std::sync::Arc::new(clock::SystemClock),
    )
    .expect("the job queue");
    let all = jobs::JobQueue::list(&queue).unwrap();
    assert_eq!(all.len(), 7, "2 π0 runs + 5 policies, one job each");
    assert!(all.iter().all(|j| j.state == jobs::JobState::Done && j.completions == 1), "{all:?}");
    let by: std::collections::BTreeSet<String> = all
        .iter()
        .filter_map(|j| j.completed_by.as_deref().map(|w| w.split(' ').next().unwrap().to_string()))
        .collect();
    assert_eq!(by.len(), 2, "both workers trained: {by:?}");
    let local = dir.path().join("local");
    let o = small(&local, "2", &["--no-h1"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert_eq!(read(&on_nats.join("table.csv")), read(&local.join("table.csv")));
    // table.md too: its comparisons' tests need every evaluation's per-state outcomes, which the
    // workers' logs and BC summaries carry back.
    assert_eq!(read(&on_nats.join("table.md")), read(&local.join("table.md")));
    assert!(on_nats.join("runs/10-O+20-C/seed-123/policy.json").is_file(), "results are downloaded into runs/");
}

/// The check above lists jobs only.
struct NoDemos;

impl jobs::DemoCatalog for NoDemos {
    fn check_trainable(&self, _id: i64) -> Result<(), jobs::DemoProblem> {
        Err(jobs::DemoProblem::Missing)
    }
}
