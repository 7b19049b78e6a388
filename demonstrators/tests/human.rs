//! The simulated person (`demonstrators::human`): nearly always succeeds with the glove, keeps succeeding
//! through the LeapMotion-like sensor where the script and the expert fail because it pursues
//! what it sees, differs from episode to episode, and is the same person for the same seed.

use demonstrators::demonstrator::{DemoOptions, Demonstrator, demonstrate, demonstrate_from};
use demonstrators::{DemoStats, HumanModel, LeapNoise};
use sim::{AdroitModel, InitSpace};

fn successes(demos: &[demonstrators::Demonstration]) -> usize {
    demos.iter().filter(|d| d.success()).count()
}

fn person() -> Demonstrator {
    Demonstrator::Human(HumanModel::default())
}

#[test]
fn with_the_glove_the_person_succeeds_on_nearly_every_full_space_state() {
    let model = AdroitModel::load().unwrap();
    let inits = InitSpace::Full.sample_n(100, 0);
    let demos = demonstrate(&model, &person(), &inits, &DemoOptions::default(), 2).unwrap();
    let ok = successes(&demos);
    println!("human, glove: {ok}/100 full-space states");
    // Measured: 97 of 100.
    assert!(ok >= 90, "the simulated person succeeds on only {ok} of 100 full-space states");
    // Its demos are no replay of the script's: it takes other paths at other speeds.
    let scripted = demonstrate(&model, &Demonstrator::Scripted, &inits[..10], &DemoOptions::default(), 2).unwrap();
    for (i, (h, s)) in demos.iter().zip(&scripted).enumerate() {
        assert_ne!(h.trajectory.actions, s.trajectory.actions, "episode {i}");
    }
}

#[test]
fn through_the_sensor_the_person_adapts_where_the_script_cannot() {
    let model = AdroitModel::load().unwrap();
    let inits = InitSpace::Full.sample_n(60, 0);
    let opts = DemoOptions { noise: Some(LeapNoise::LOW), seed: 0, ..DemoOptions::default() };
    let human = successes(&demonstrate(&model, &person(), &inits, &opts, 2).unwrap());
    let scripted = successes(&demonstrate(&model, &Demonstrator::Scripted, &inits, &opts, 2).unwrap());
    println!("low LeapMotion noise, 60 full-space states: human {human}, scripted {scripted}");
    // Measured on 100 states: human 95, scripted 71 (the script follows its timed path whatever
    // the robot's hand does; the person heads for the waypoint from where it sees the palm).
    assert!(human >= 51, "the person succeeds on only {human} of 60 states through the sensor");
    assert!(human >= scripted + 6, "person {human} vs script {scripted}: pursuit should adapt to the sensor");
}

#[test]
fn each_episode_is_another_person_and_the_same_seed_the_same_one() {
    let model = AdroitModel::load().unwrap();
    let init = InitSpace::Full.sample_n(1, 5);
    let four = vec![init[0].clone(); 4];
    let opts = DemoOptions { horizon: 120, seed: 3, ..DemoOptions::default() };
    let demos = demonstrate(&model, &person(), &four, &opts, 2).unwrap();
    // The same state, four people: four different paths and paces.
    let stats: Vec<DemoStats> = demos.iter().map(|d| DemoStats::of(&d.trajectory)).collect();
    for i in 0..4 {
        for j in i + 1..4 {
            assert_ne!(demos[i].trajectory.actions, demos[j].trajectory.actions, "people {i} and {j}");
            assert_ne!(stats[i].path_length_m, stats[j].path_length_m, "people {i} and {j}");
        }
    }
    // Episode 2 alone, on one thread, is the same person as in the batch.
    let again = demonstrate_from(&model, &person(), &four[2..3], 2, &opts, 1, || {}).unwrap();
    assert_eq!(again[0].trajectory, demos[2].trajectory);
    // Another seed, other people.
    let other = demonstrate(&model, &person(), &four[..1], &DemoOptions { seed: 4, ..opts.clone() }, 1).unwrap();
    assert_ne!(other[0].trajectory.actions, demos[0].trajectory.actions);
}

#[test]
fn a_clumsier_person_takes_longer_to_reach_the_goal() {
    let model = AdroitModel::load().unwrap();
    let inits = InitSpace::Full.sample_n(12, 2);
    let mean = |skill: f64| {
        let demos = demonstrate(&model, &Demonstrator::Human(HumanModel { skill }), &inits, &DemoOptions::default(), 2)
            .unwrap();
        let stats: Vec<DemoStats> = demos.iter().map(|d| DemoStats::of(&d.trajectory)).collect();
        demonstrators::DemoStatsSummary::of(&stats)
    };
    let (practised, clumsy) = (mean(1.0), mean(0.2));
    println!("skill 1: {practised:?}\nskill 0.2: {clumsy:?}");
    let (tp, tc) = (practised.mean_time_to_goal_s.unwrap(), clumsy.mean_time_to_goal_s.unwrap_or(f64::INFINITY));
    // Measured: 1.16 s against 0.88 s, all 12 reaching it in both.
    assert!(tc > tp + 0.1, "skill 0.2 reaches the goal in {tc:.2} s, skill 1 in {tp:.2} s");
}

#[test]
fn an_impossible_skill_is_refused_with_its_value() {
    let model = AdroitModel::load().unwrap();
    let who = Demonstrator::Human(HumanModel { skill: 2.0 });
    let err = demonstrate(&model, &who, &InitSpace::Full.sample_n(1, 0), &DemoOptions::default(), 1).unwrap_err();
    assert!(err.to_string().contains("skill = 2"), "{err}");
}
