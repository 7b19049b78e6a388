//! The same hand frames drive each hand_dapg task's joints: all 24 hand joints always, of the arm
//! what the model has. The four joint lists are `sim::task`'s `arm_joints` (relocate ARTx ARTy
//! ARTz ARRx ARRy ARRz, door ARTz ARRx ARRy ARRz, hammer ARRx ARRy, pen none) followed by the 24
//! hand joints, as the models list their actuated joints in qpos order.

use retarget::synthetic::{SynthOptions, frame_with, hand_from_joints, sample_frames};
use retarget::{AdroitLimits, HAND_JOINT_NAMES, JOINT_NAMES, ModelJoints, Retargeter, SensorMap, TrackStatus};

const TASKS: [(&str, &[&str]); 4] = [
    ("relocate", &["ARTx", "ARTy", "ARTz", "ARRx", "ARRy", "ARRz"]),
    ("door", &["ARTz", "ARRx", "ARRy", "ARRz"]),
    ("hammer", &["ARRx", "ARRy"]),
    ("pen", &[]),
];

fn at(name: &str) -> usize {
    JOINT_NAMES.iter().position(|n| *n == name).unwrap()
}

/// A task's joint list with the model's (= the default table's) ranges for each name.
fn joints(arm: &[&str]) -> ModelJoints {
    let names: Vec<&str> = arm.iter().copied().chain(HAND_JOINT_NAMES).collect();
    let d = AdroitLimits::DEFAULT;
    let jr: Vec<(f64, f64)> = names.iter().map(|n| (d.joint_range[at(n)][0], d.joint_range[at(n)][1])).collect();
    let cr: Vec<(f64, f64)> = names.iter().map(|n| (d.ctrl_range[at(n)][0], d.ctrl_range[at(n)][1])).collect();
    ModelJoints::new(&names, &jr, &cr).unwrap()
}

#[test]
fn every_task_gets_the_relocate_targets_of_the_joints_it_has() {
    let frames = sample_frames(300, 11);
    let mut relocate = Retargeter::new(AdroitLimits::DEFAULT);
    let mut others: Vec<(&str, Vec<&str>, Retargeter)> = TASKS
        .iter()
        .map(|(task, arm)| {
            let names: Vec<&str> = arm.iter().copied().chain(HAND_JOINT_NAMES).collect();
            (*task, names, Retargeter::for_model(joints(arm)))
        })
        .collect();
    let mut tracked = 0;
    for f in &frames {
        let want = relocate.update(f);
        tracked += usize::from(want.status == TrackStatus::Tracked);
        // relocate through `new` is all 30 in order: the model vectors are the 30-joint ones.
        assert_eq!(want.model_targets.as_slice(), &want.targets.0[..]);
        assert_eq!(want.model_action.as_slice(), &want.action[..]);
        for (task, names, r) in &mut others {
            let got = r.update(f);
            assert_eq!(got.status, want.status, "{task}");
            assert_eq!(got.model_targets.len(), names.len(), "{task}");
            assert_eq!(got.model_action.len(), names.len(), "{task}");
            for (k, name) in names.iter().enumerate() {
                assert_eq!(got.model_targets[k], want.targets.0[at(name)], "{task} {name} target");
                assert_eq!(got.model_action[k], want.action[at(name)], "{task} {name} action");
            }
            // The hand joints are the last 24 of every task's list, identical bit for bit.
            let hand = &got.model_targets[names.len() - 24..];
            assert_eq!(hand, &want.targets.0[6..], "{task}");
        }
    }
    assert!(tracked > 100, "the sample frames track ({tracked} of {})", frames.len());
}

#[test]
fn a_models_own_range_clamps_its_joint() {
    // A door model whose ARTz range is narrower than relocate's: the target stops at its end.
    let arm = ["ARTz", "ARRx", "ARRy", "ARRz"];
    let names: Vec<&str> = arm.iter().copied().chain(HAND_JOINT_NAMES).collect();
    let d = AdroitLimits::DEFAULT;
    let mut jr: Vec<(f64, f64)> = names.iter().map(|n| (d.joint_range[at(n)][0], d.joint_range[at(n)][1])).collect();
    let cr: Vec<(f64, f64)> = names.iter().map(|n| (d.ctrl_range[at(n)][0], d.ctrl_range[at(n)][1])).collect();
    jr[0] = (-0.3, 0.05);
    let mut r = Retargeter::for_model(ModelJoints::new(&names, &jr, &cr).unwrap()).without_filter();
    let mut q = [0.0; 30];
    q[at("ARTz")] = 0.3;
    q[at("FFJ2")] = 0.8;
    let out = r.update(&frame_with(hand_from_joints(&q, &SensorMap::default(), &SynthOptions::default()), 1, 0));
    assert_eq!(out.status, TrackStatus::Tracked);
    assert_eq!(out.model_targets[0], 0.05, "ARTz clamped to the model's range");
    assert!((out.model_targets[names.iter().position(|n| *n == "FFJ2").unwrap()] - 0.8).abs() < 1e-6);
}
