//! The scripted demonstrator's demonstrations can be cloned: behaviour cloning on 30 of them
//! (restrictive space) relocates the ball in the space they came from, and does so far more often
//! than BC on the same script with near-critical damping in every phase, whose arm actions are
//! mostly velocity feedback that a policy, seeing no velocities, cannot reproduce.
//!
//! Measured with the CLI (`dexrec collect` + `dexrec train --iterations 0 --bc-epochs 100` +
//! `dexrec eval`, 50 restrictive states): 1–14 of 50 over 6 BC seeds, against 0–3 of 50 with
//! near-critical damping throughout (4 seeds).

mod common;

use demonstrators::{DemoOptions, Demonstrator, ScriptedDemonstrator};
use sim::JointTracker;
use sim::rollout::Trajectory;
use sim::{AdroitModel, InitSpace, RelocateEnv};

/// BC only, 100 epochs, evaluated on 50 restrictive-space states; returns the success rate.
fn bc_success(demos: &[Trajectory]) -> f64 {
    common::bc_on_restrictive(demos, 100, 3, 50).success_rate
}

#[test]
fn bc_clones_scripted_demos_and_not_the_velocity_feedback_ones() {
    let model = AdroitModel::load().unwrap();
    let inits = InitSpace::Restrictive.sample_n(30, 1);
    let cloneable: Vec<Trajectory> =
        demonstrators::demonstrate(&model, &Demonstrator::Scripted, &inits, &DemoOptions::default(), 2)
            .unwrap()
            .into_iter()
            .map(|d| d.trajectory)
            .collect();
    let mut env = RelocateEnv::new(&model);
    let stiff: Vec<Trajectory> = inits
        .iter()
        .map(|init| {
            let mut d = ScriptedDemonstrator::new(&model);
            *d.tracker_mut() = JointTracker::near_critical(&model);
            d.run_episode(&mut env, init, sim::HORIZON).unwrap().trajectory
        })
        .collect();
    // Both demonstrate well: the difference below is in how they act, not in what they achieve.
    for (name, set) in [("cloneable", &cloneable), ("near-critical", &stiff)] {
        let ok = set.iter().enumerate().filter(|(i, t)| t.summary(*i).success).count();
        assert!(ok >= 28, "{name}: only {ok}/30 demonstrations succeed");
    }
    let (a, b) = (bc_success(&cloneable), bc_success(&stiff));
    println!("BC success on 50 restrictive states: scripted {:.0}%, near-critical {:.0}%", 100.0 * a, 100.0 * b);
    assert!(a >= 0.1, "BC on the scripted demos succeeds on only {:.0}%", 100.0 * a);
    assert!(a >= b + 0.08, "BC: scripted {:.0}% is not clearly above near-critical {:.0}%", 100.0 * a, 100.0 * b);
}
