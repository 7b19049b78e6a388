//! The simulated person's demonstrations clone better than the scripted controller's once
//! behaviour cloning has run long enough to fit them: 25 restrictive-space demos of each (demo set
//! 1, what `dexrec collect --space restrictive --n 25 --seed 1` records), BC alone with 100 epochs,
//! the mean action on 100 restrictive states (seed 5), BC seeds 0–2.
//!
//! Measured with `train/examples/cloneability.rs` (`EPOCHS=100 BC_SEEDS="0 1 2"`): on this set the
//! person 50, 24, 11 of 100 (mean 28.3), the script 10, 17, 6 (11.0); over demo sets 1–6 the person
//! 28.0 and the script 17.2, the person ahead on every set. The 5-epoch version of this
//! comparison does not hold, and this test does not stand for it: with hand_dapg's 5 epochs the
//! script is ahead on all 12 sets measured (8.55 against 5.35 of 100; see the README), because five
//! epochs of 25 × 200 rows leave both fits short and the person's per-episode variability costs
//! more there than its state feedback gains.

mod common;

use demonstrators::{DemoOptions, Demonstrator, HumanModel};
use sim::rollout::Trajectory;
use sim::{AdroitModel, InitSpace};

const BC_EPOCHS: usize = 100;
const BC_SEEDS: [u64; 3] = [0, 1, 2];

/// 25 demos of `who` at the restrictive states of demo set 1.
fn demos(model: &AdroitModel, who: &Demonstrator) -> Vec<Trajectory> {
    let opts = DemoOptions { seed: 1, ..DemoOptions::default() };
    demonstrators::demonstrate(model, who, &InitSpace::Restrictive.sample_n(25, 1), &opts, 2)
        .unwrap()
        .into_iter()
        .map(|d| d.trajectory)
        .collect()
}

#[test]
fn bc_clones_the_simulated_person_better_than_the_script() {
    let model = AdroitModel::load().unwrap();
    let person = demos(&model, &Demonstrator::Human(HumanModel::default()));
    let script = demos(&model, &Demonstrator::Scripted);
    let ok = |set: &[Trajectory]| set.iter().enumerate().filter(|(i, t)| t.summary(*i).success).count();
    // Both demonstrate the task well; what differs is how well a policy can copy them.
    let (person_demos_ok, script_demos_ok) = (ok(&person), ok(&script));
    assert!(
        person_demos_ok >= 23 && script_demos_ok >= 23,
        "demo successes: person {person_demos_ok}, script {script_demos_ok}"
    );

    let person_ok: Vec<usize> =
        BC_SEEDS.iter().map(|&s| common::bc_on_restrictive(&person, BC_EPOCHS, s, 100).successes).collect();
    let script_ok: Vec<usize> =
        BC_SEEDS.iter().map(|&s| common::bc_on_restrictive(&script, BC_EPOCHS, s, 100).successes).collect();
    let mean = |v: &[usize]| v.iter().sum::<usize>() as f64 / v.len() as f64;
    let (p, s) = (mean(&person_ok), mean(&script_ok));
    println!("BC {BC_EPOCHS} epochs, successes of 100 restrictive states: person {person_ok:?}, script {script_ok:?}");
    assert!(p >= 15.0, "BC on the person's demos succeeds on only {p:.1} of 100 ({person_ok:?})");
    assert!(p >= s + 8.0, "BC: person {p:.1} ({person_ok:?}) is not clearly above the script {s:.1} ({script_ok:?})");
}
