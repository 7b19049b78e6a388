//! Short real training runs: DAPG is deterministic for a seed whatever the thread count, a run
//! resumed from its on-disk checkpoint ends exactly where the uninterrupted run ends, NPG runs
//! without demos, and bad input is refused before any training starts.

mod common;

use std::sync::Mutex;

use sim::InitSpace;
use sim::rollout::Trajectory;
use train::trainer::{IterationRecord, Progress};
use train::{Algorithm, Checkpoint, EvalConfig, Observer, RunDir, TrainConfig, TrainError, Trainer};

fn config(threads: usize) -> TrainConfig {
    let mut c = TrainConfig {
        algorithm: Algorithm::Dapg,
        space: InitSpace::Full,
        iterations: 3,
        traj_per_iter: 6,
        seed: 42,
        threads,
        checkpoint_every: 1,
        eval: EvalConfig { episodes: 3, every: 2, space: None, seed: Some(5) },
        ..TrainConfig::default()
    };
    c.bc.epochs = 2;
    c
}

/// A record without its wall-clock fields.
fn timeless(r: &IterationRecord) -> IterationRecord {
    IterationRecord {
        time_sampling_s: 0.0,
        time_advantages_s: 0.0,
        time_npg_s: 0.0,
        time_vf_s: 0.0,
        time_eval_s: 0.0,
        ..r.clone()
    }
}

fn assert_same_run(a: &Checkpoint, b: &Checkpoint) {
    assert_eq!(a.policy, b.policy, "policies differ");
    assert_eq!(a.state.baseline, b.state.baseline, "baselines differ");
    assert_eq!(a.state.running_score, b.state.running_score);
    let la: Vec<_> = a.state.log.iter().map(timeless).collect();
    let lb: Vec<_> = b.state.log.iter().map(timeless).collect();
    assert_eq!(la, lb, "logs differ");
}

#[derive(Default)]
struct Events {
    trajectories: Mutex<usize>,
    iterations: Mutex<Vec<usize>>,
    bc_epochs: Mutex<usize>,
}

impl Observer for Events {
    fn progress(&self, e: &Progress<'_>) {
        match e {
            Progress::TrajectoryDone { .. } => *self.trajectories.lock().unwrap() += 1,
            Progress::Iteration(r) => self.iterations.lock().unwrap().push(r.iteration),
            Progress::BcEpoch { .. } => *self.bc_epochs.lock().unwrap() += 1,
            _ => {}
        }
    }
}

#[test]
fn dapg_is_deterministic_across_threads_and_resumes_exactly() {
    let demos = common::expert_demos(4, 3);
    let dir = tempfile::tempdir().unwrap();
    let run_dir = RunDir::create(dir.path().join("run")).unwrap();

    // Run A: one thread, a checkpoint after every iteration, into a directory.
    let events = Events::default();
    let a = train::train(&config(1), &demos, &run_dir.observer(&events)).unwrap();
    assert!(a.finished);
    assert_eq!(*events.trajectories.lock().unwrap(), 3 * 6);
    assert_eq!(*events.iterations.lock().unwrap(), vec![0, 1, 2]);
    assert_eq!(*events.bc_epochs.lock().unwrap(), 2);
    let log = &a.checkpoint.state.log;
    assert_eq!(log.len(), 3);
    for r in log {
        assert_eq!(r.samples, 6 * 200);
        assert!(r.kl > 0.0 && r.kl < 0.1, "KL after a δ = 0.05 step: {}", r.kl);
        assert!(r.alpha > 0.0 && r.alpha.is_finite());
        assert!((0.0..=1.0).contains(&r.sampled_success_rate));
        assert!(r.vf_error_after.is_finite());
    }
    assert_eq!(log[1].demo_advantage, Some(0.01 * 0.95));
    assert_eq!(log[0].eval_success_rate, None);
    assert!(log[1].eval_success_rate.is_some(), "evaluated every 2nd iteration");
    assert!(a.checkpoint.state.bc.as_ref().unwrap().eval.is_some());

    // Run B: two threads, no checkpoints until the end — identical numbers.
    let b = train::train(&TrainConfig { checkpoint_every: 0, ..config(2) }, &demos, &()).unwrap();
    assert_same_run(&a.checkpoint, &b.checkpoint);

    // Run C: resume from the checkpoint after 2 iterations, read back from disk.
    let ck2 = run_dir.load_checkpoint(2).unwrap();
    assert_eq!(ck2.state.completed_iterations, 2);
    let c = train::resume(&config(2), &demos, ck2, &()).unwrap();
    assert_same_run(&a.checkpoint, &c.checkpoint);

    // The directory holds the latest policy, the logs and the plot.
    let latest = run_dir.latest_checkpoint().unwrap().unwrap();
    assert_eq!(latest.state.completed_iterations, 3);
    assert_eq!(sim::GaussianMlpPolicy::load(&run_dir.policy_path()).unwrap(), a.checkpoint.policy);
    let jsonl = std::fs::read_to_string(run_dir.path().join("log.jsonl")).unwrap();
    assert_eq!(jsonl.lines().count(), 3);
    let csv = std::fs::read_to_string(run_dir.path().join("log.csv")).unwrap();
    assert_eq!(csv.lines().count(), 4);
    let svg = std::fs::read_to_string(run_dir.path().join("success.svg")).unwrap();
    assert!(svg.contains("<polyline"));

    // A different seed is a different run and may not resume this one.
    let other = TrainConfig { seed: 43, ..config(1) };
    let e = train::resume(&other, &demos, latest.clone(), &()).unwrap_err();
    let TrainError::Hyperparameters { differences } = &e else { panic!("{e}") };
    let named: Vec<String> = differences.iter().map(ToString::to_string).collect();
    assert_eq!(named, vec!["seed: checkpoint 42, now 43"], "only the seed differs, with both values");
    assert!(e.to_string().contains("seed: checkpoint 42, now 43"), "{e}");
    // Nor may other demonstrations.
    let e = train::resume(&config(1), &demos[..3], latest, &()).unwrap_err();
    assert!(e.to_string().contains("demonstration rows"), "{e}");
}

#[test]
fn npg_from_scratch_needs_no_demos_and_changes_the_policy() {
    let c = TrainConfig {
        algorithm: Algorithm::Npg,
        iterations: 1,
        traj_per_iter: 4,
        horizon: 100,
        threads: 2,
        eval: EvalConfig { episodes: 0, ..EvalConfig::default() },
        ..TrainConfig::default()
    };
    let mut t = Trainer::new(&c, &[], &()).unwrap();
    let before = t.policy();
    assert_eq!(before.in_scale, [1.0; 39], "NPG alone uses no normalisation");
    let rec = t.step(&()).unwrap().clone();
    assert_eq!(rec.demo_advantage, None);
    assert_eq!(rec.samples, 400);
    assert!(rec.kl > 0.0);
    assert_ne!(t.policy().layers, before.layers);
    assert!(t.bc().is_none());
}

#[derive(Default)]
struct Silent {
    events: Mutex<usize>,
}

impl Observer for Silent {
    fn progress(&self, _: &Progress<'_>) {
        *self.events.lock().unwrap() += 1;
    }
}

#[test]
fn bad_input_is_refused_before_training() {
    let good = common::expert_demos(1, 0);
    let obs = Silent::default();
    let expect = |demos: &[Trajectory], c: &TrainConfig, needle: &str| {
        let e = match Trainer::new(c, demos, &obs) {
            Ok(_) => panic!("accepted bad input ({needle})"),
            Err(e) => e.to_string(),
        };
        assert!(e.contains(needle), "`{e}` lacks `{needle}`");
    };
    let c = config(1);
    let mut nan = good[0].clone();
    nan.observations[17][33] = f64::NAN;
    expect(&[good[0].clone(), nan], &c, "demo 1: observations[17][33]: is NaN");
    let mut short = good[0].clone();
    short.actions.truncate(150);
    expect(&[short], &c, "has 200 rows but actions has 150");
    expect(&[], &c, "dapg needs at least one demonstration");
    expect(&good, &TrainConfig { traj_per_iter: 0, ..config(1) }, "traj_per_iter");
    let mut bad_lr = config(1);
    bad_lr.value.learning_rate = -1.0;
    expect(&good, &bad_lr, "value.learning_rate");
    // Rows of the wrong width, as a loader would hand them over.
    let e = train::demos::demo_from_rows(2, good[0].init.clone(), &[vec![0.0; 38]], &[vec![0.0; 30]], &[0.0])
        .unwrap_err()
        .to_string();
    assert!(e.contains("demo 2: observations[0]: has 38 values; expected 39"), "{e}");
    assert_eq!(*obs.events.lock().unwrap(), 0, "no training step ran");
}
