//! Retargeting frames synthesized by MuJoCo forward kinematics recovers the joints (issue 3,
//! "Done when": round trip on expert-rollout states and on random in-limit poses).
//!
//! Figures are printed (`cargo test -p demonstrators --test synth_roundtrip -- --nocapture`).

#![allow(clippy::needless_range_loop)] // joint-indexed loops over fixed tables

use demonstrators::Synthesizer;
use retarget::adroit::idx;
use retarget::kinematics::poses_from_joints;
use retarget::{
    AdroitLimits, Calibration, JOINT_NAMES, MappingConfig, OBSERVABLE_HAND_JOINTS, Retargeter, TrackStatus,
    joints_from_hand_with,
};
use sim::rollout::run_episode;
use sim::{AdroitModel, GaussianMlpPolicy, InitSpace, RelocateEnv, Rng, limits_from_model};

const ARM_SLIDES: [usize; 3] = [0, 1, 2];
const ARM_HINGES: [usize; 3] = [3, 4, 5];

fn expert() -> GaussianMlpPolicy {
    sim::expert_policy()
}

/// Errors accumulated over a set of frames.
#[derive(Default)]
struct Stats {
    frames: usize,
    observable_sq: f64,
    observable_n: usize,
    observable_max: (f64, &'static str),
    slide_sq: f64,
    slide_max: f64,
    hinge_sq: f64,
    hinge_max: f64,
    thj4: Vec<f64>,
    lfj4: Vec<f64>,
    tip_mm: Vec<f64>,
    out_of_limits_max: f64,
}

impl Stats {
    fn add(&mut self, truth: &[f64; 30], got: &[f64; 30], tips_truth: &[[f64; 3]; 5], tips_got: &[[f64; 3]; 5]) {
        self.frames += 1;
        for &j in &OBSERVABLE_HAND_JOINTS {
            let e = (got[j] - truth[j]).abs();
            self.observable_sq += e * e;
            self.observable_n += 1;
            if e > self.observable_max.0 {
                self.observable_max = (e, JOINT_NAMES[j]);
            }
        }
        for j in ARM_SLIDES {
            let e = (got[j] - truth[j]).abs();
            self.slide_sq += e * e;
            self.slide_max = self.slide_max.max(e);
        }
        for j in ARM_HINGES {
            let e = (got[j] - truth[j]).abs();
            self.hinge_sq += e * e;
            self.hinge_max = self.hinge_max.max(e);
        }
        self.thj4.push((got[idx::THJ4] - truth[idx::THJ4]).abs());
        self.lfj4.push((got[idx::LFJ4] - truth[idx::LFJ4]).abs());
        for (a, b) in tips_truth.iter().zip(tips_got) {
            let d = ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt();
            self.tip_mm.push(d * 1000.0);
        }
    }

    fn observable_rms(&self) -> f64 {
        (self.observable_sq / self.observable_n as f64).sqrt()
    }

    fn report(&self, what: &str) {
        let rms = |v: &[f64]| (v.iter().map(|x| x * x).sum::<f64>() / v.len() as f64).sqrt();
        let max = |v: &[f64]| v.iter().copied().fold(0.0, f64::max);
        let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len() as f64;
        let n3 = (3 * self.frames) as f64;
        eprintln!("== round trip: {what} ({} frames)", self.frames);
        eprintln!(
            "   observable hand joints (22): RMS {:.2e} rad, max {:.2e} rad ({})",
            self.observable_rms(),
            self.observable_max.0,
            self.observable_max.1
        );
        eprintln!(
            "   arm slides ARTx..z: RMS {:.2e} m, max {:.2e} m; arm hinges ARRx..z: RMS {:.2e} rad, max {:.2e} rad",
            (self.slide_sq / n3).sqrt(),
            self.slide_max,
            (self.hinge_sq / n3).sqrt(),
            self.hinge_max
        );
        eprintln!("   THJ4 (filled in): RMS {:.3} rad, max {:.3} rad", rms(&self.thj4), max(&self.thj4));
        eprintln!("   LFJ4 (filled in): RMS {:.3} rad, max {:.3} rad", rms(&self.lfj4), max(&self.lfj4));
        eprintln!(
            "   fingertips after re-synthesis: mean {:.3} mm, RMS {:.3} mm, max {:.3} mm",
            mean(&self.tip_mm),
            rms(&self.tip_mm),
            max(&self.tip_mm)
        );
        if self.out_of_limits_max > 0.0 {
            eprintln!(
                "   (states exceeded a joint limit by up to {:.4}; compared with the clamped truth)",
                self.out_of_limits_max
            );
        }
    }

    fn assert_done_when(&self) {
        assert!(self.observable_rms() <= 0.05, "observable RMS {}", self.observable_rms());
        assert!(self.observable_max.0 <= 0.15, "observable max {:?}", self.observable_max);
        assert!(self.slide_max <= 1e-3, "arm slide max {} m", self.slide_max);
        assert!(self.hinge_max <= 0.05, "arm hinge max {} rad", self.hinge_max);
    }
}

/// Synthesizes a frame for `q`, retargets it (stateless), re-synthesizes the result, and
/// accumulates the errors.
fn round_trip(synth: &mut Synthesizer, limits: &AdroitLimits, q: &[f64; 30], stats: &mut Stats) -> [f64; 30] {
    let mut truth = *q;
    for (i, t) in truth.iter_mut().enumerate() {
        let [lo, hi] = limits.joint_range[i];
        stats.out_of_limits_max = stats.out_of_limits_max.max(lo - *t).max(*t - hi);
        *t = t.clamp(lo, hi);
    }
    let hand = synth.hand(&truth).unwrap();
    hand.validate().unwrap();
    let got = joints_from_hand_with(&hand, &Calibration::default(), &MappingConfig::default(), limits).0;
    let tips_truth = synth.fingertips_m(&truth).unwrap();
    let tips_got = synth.fingertips_m(&got).unwrap();
    stats.add(&truth, &got, &tips_truth, &tips_got);
    got
}

#[test]
fn the_default_tables_and_kinematic_constants_are_the_models() {
    let model = AdroitModel::load().unwrap();
    let limits = limits_from_model(&model).unwrap();
    for i in 0..30 {
        for k in 0..2 {
            let (a, b) = (limits.joint_range[i][k], AdroitLimits::DEFAULT.joint_range[i][k]);
            assert!((a - b).abs() < 1e-12, "joint_range of {}: model {a}, default {b}", JOINT_NAMES[i]);
            let (a, b) = (limits.ctrl_range[i][k], AdroitLimits::DEFAULT.ctrl_range[i][k]);
            assert!((a - b).abs() < 1e-12, "ctrl_range of {}: model {a}, default {b}", JOINT_NAMES[i]);
        }
    }
    // retarget's own forward kinematics (constants copied from the XML) against MuJoCo's.
    let mut synth = Synthesizer::new(&model).unwrap();
    let mut rng = Rng::seed_from(11);
    for _ in 0..50 {
        let q: [f64; 30] = std::array::from_fn(|i| {
            let [lo, hi] = limits.joint_range[i];
            rng.uniform(lo, hi)
        });
        let mj = synth.poses(&q).unwrap();
        let ours = poses_from_joints(&q);
        let close = |what: &str, a: &[f64], b: &[f64]| {
            for (x, y) in a.iter().zip(b) {
                assert!((x - y).abs() < 1e-9, "{what}: MuJoCo {a:?}, retarget {b:?}");
            }
        };
        close("forearm pos", &mj.forearm.pos_m, &ours.forearm.pos_m);
        close("forearm rot", mj.forearm.rot.as_flattened(), ours.forearm.rot.as_flattened());
        close("palm pos", &mj.palm.pos_m, &ours.palm.pos_m);
        close("palm rot", mj.palm.rot.as_flattened(), ours.palm.rot.as_flattened());
        for (d, (a, b)) in mj.digits.iter().zip(&ours.digits).enumerate() {
            close(&format!("digit {d} tip"), &a.tip_m, &b.tip_m);
            close(&format!("digit {d} distal rot"), a.distal.rot.as_flattened(), b.distal.rot.as_flattened());
            close(&format!("digit {d} proximal pos"), &a.proximal.pos_m, &b.proximal.pos_m);
            if let (Some(x), Some(y)) = (a.metacarpal, b.metacarpal) {
                close(&format!("digit {d} metacarpal pos"), &x.pos_m, &y.pos_m);
                close(&format!("digit {d} metacarpal rot"), x.rot.as_flattened(), y.rot.as_flattened());
            }
        }
    }
}

#[test]
fn random_in_limit_poses_round_trip() {
    let model = AdroitModel::load().unwrap();
    let limits = limits_from_model(&model).unwrap();
    let mut synth = Synthesizer::new(&model).unwrap();
    let mut rng = Rng::seed_from(2024);
    let mut stats = Stats::default();
    for _ in 0..300 {
        let q: [f64; 30] = std::array::from_fn(|i| {
            let [lo, hi] = limits.joint_range[i];
            rng.uniform(lo, hi)
        });
        round_trip(&mut synth, &limits, &q, &mut stats);
    }
    stats.report("300 random in-limit poses (sim::Rng seed 2024)");
    stats.assert_done_when();
}

#[test]
fn expert_rollout_states_round_trip() {
    let model = AdroitModel::load().unwrap();
    let limits = limits_from_model(&model).unwrap();
    let policy = expert();
    let mut env = RelocateEnv::new(&model);
    let mut synth = Synthesizer::new(&model).unwrap();
    let mut rng = Rng::seed_from(0);
    let mut stats = Stats::default();
    for _ in 0..5 {
        let init = InitSpace::Original.sample(&mut rng);
        let traj = run_episode(&mut env, &init, sim::HORIZON, |_, obs| policy.mean_action(&obs.0)).unwrap();
        for obs in traj.observations.iter().step_by(10) {
            let q: [f64; 30] = std::array::from_fn(|i| obs[i]);
            round_trip(&mut synth, &limits, &q, &mut stats);
        }
    }
    stats.report("5 expert-policy episodes (original space, seed 0), every 10th state");
    stats.assert_done_when();
}

#[test]
fn the_stateful_retargeter_without_filter_matches_the_stateless_mapping() {
    let model = AdroitModel::load().unwrap();
    let limits = limits_from_model(&model).unwrap();
    let mut synth = Synthesizer::new(&model).unwrap();
    let mut r = Retargeter::new(limits.clone()).without_filter();
    let mut rng = Rng::seed_from(5);
    for k in 0..20 {
        let q: [f64; 30] = std::array::from_fn(|i| {
            let [lo, hi] = limits.joint_range[i];
            rng.uniform(lo, hi)
        });
        let frame = synth.frame(&q, k, k as i64 * 10_000).unwrap();
        let out = r.update(&frame);
        assert_eq!(out.status, TrackStatus::Tracked);
        let direct =
            joints_from_hand_with(&frame.hands[0], &Calibration::default(), &MappingConfig::default(), &limits);
        for i in 0..30 {
            // The filter path normalises to the action scale and back: equal up to rounding.
            assert!((out.targets.0[i] - direct.0[i]).abs() < 1e-12, "{}", JOINT_NAMES[i]);
        }
        // The action drives the env's actuators to exactly these targets.
        let ctrl = model.action_to_ctrl(&out.action);
        for i in 0..30 {
            let [lo, hi] = limits.ctrl_range[i];
            assert!((ctrl[i] - out.targets.0[i].clamp(lo, hi)).abs() < 1e-9, "{}", JOINT_NAMES[i]);
        }
    }
}
