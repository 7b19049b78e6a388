//! Simulated demonstrators: determinism across thread counts, the sensor model's noise and roll
//! blindness, the success of the scripted controller and the expert through the retargeter, and
//! what is refused before any episode runs.

use demonstrators::demonstrator::{DemoOptions, Demonstrator, ExpertPose, demonstrate, demonstrate_from};
use demonstrators::leap_noise::LeapSensor;
use demonstrators::{
    DemoError, HumanError, HumanModel, LeapNoise, NoiseError, OptionsError, ScriptedDemonstrator, Synthesizer,
};
use sim::rollout::run_episode;
use sim::{AdroitModel, GaussianMlpPolicy, InitSpace, RelocateEnv, Rng, SimError};

const THJ4: usize = 25;
const LFJ4: usize = 20;

fn expert() -> GaussianMlpPolicy {
    sim::expert_policy()
}

fn successes(demos: &[demonstrators::Demonstration]) -> usize {
    demos.iter().filter(|d| d.success()).count()
}

fn bridged() -> DemoOptions {
    DemoOptions { through_retarget: true, ..DemoOptions::default() }
}

#[test]
fn bad_options_people_and_states_are_refused_before_any_episode_naming_the_value() {
    let model = AdroitModel::load().unwrap();
    let inits = InitSpace::Full.sample_n(2, 0);
    let refused = |who: &Demonstrator, inits: &[sim::InitState], opts: &DemoOptions| {
        demonstrate(&model, who, inits, opts, 1).unwrap_err()
    };
    let e = refused(&Demonstrator::Scripted, &inits, &DemoOptions { horizon: 0, ..DemoOptions::default() });
    assert!(matches!(e, DemoError::Options(OptionsError::ZeroHorizon)), "{e:?}");
    assert_eq!(e.to_string(), "<demonstration options>: horizon is 0; an episode needs at least one step");

    let noise = LeapNoise { correlation_s: -1.0, ..LeapNoise::LOW };
    let e = refused(&Demonstrator::Scripted, &inits, &DemoOptions { noise: Some(noise), ..DemoOptions::default() });
    assert!(
        matches!(e, DemoError::Options(OptionsError::Noise(NoiseError::Correlation { value })) if value == -1.0),
        "{e:?}"
    );
    assert_eq!(e.to_string(), "<demonstration options>: noise: correlation_s = -1 must be a positive number");

    let e = refused(&Demonstrator::Human(HumanModel { skill: 1.5 }), &inits, &DemoOptions::default());
    assert!(matches!(e, DemoError::Human(HumanError::Skill { skill }) if skill == 1.5), "{e:?}");
    assert_eq!(e.to_string(), "<human demonstrator>: skill = 1.5 must be a number in [0, 1]");

    let mut off_table = inits.clone();
    off_table[1].obj_pos[0] = 2.0;
    let e = refused(&Demonstrator::Scripted, &off_table, &DemoOptions::default());
    assert!(matches!(&e, DemoError::Sim(SimError::InitState { index: 1, .. })), "{e:?}");
    assert!(e.to_string().starts_with("initial state 1: obj_pos[0] = 2 is outside"), "{e}");
}

#[test]
fn direct_demonstrations_are_the_existing_rollouts() {
    let model = AdroitModel::load().unwrap();
    let inits = InitSpace::Full.sample_n(2, 7);
    let mut env = RelocateEnv::new(&model);
    let scripted = demonstrate(&model, &Demonstrator::Scripted, &inits, &DemoOptions::default(), 2).unwrap();
    let policy = expert();
    let experts =
        demonstrate(&model, &Demonstrator::Expert(policy.clone()), &inits, &DemoOptions::default(), 2).unwrap();
    for (i, init) in inits.iter().enumerate() {
        let own = ScriptedDemonstrator::new(&model).run_episode(&mut env, init, sim::HORIZON).unwrap();
        assert_eq!(scripted[i].trajectory, own.trajectory, "scripted episode {i}");
        assert_eq!(scripted[i].intended, own.joint_targets, "scripted episode {i}: intended poses");
        let mean = run_episode(&mut env, init, sim::HORIZON, |_, obs| policy.mean_action(&obs.0)).unwrap();
        assert_eq!(experts[i].trajectory, mean, "expert episode {i}");
        assert_eq!(experts[i].states.len(), sim::HORIZON);
        assert!(experts[i].frames.is_empty() && experts[i].targets.is_empty());
        env.reset(init).unwrap();
        assert_eq!(experts[i].states[0], env.env_state(), "states[0] is the reset state");
        // Replaying the actions from the initial state gives the recorded rewards and states.
        for (t, a) in scripted[i].trajectory.actions.iter().enumerate() {
            if t == 0 {
                env.reset(init).unwrap();
            }
            assert_eq!(env.env_state(), scripted[i].states[t], "scripted episode {i}, state {t}");
            let out = env.step(&sim::Action(*a)).unwrap();
            assert_eq!(out.reward, scripted[i].trajectory.rewards[t]);
        }
        assert_eq!(env.env_state(), scripted[i].final_state);
    }
}

#[test]
fn identical_for_any_thread_count_and_chunking() {
    let model = AdroitModel::load().unwrap();
    let inits = InitSpace::Full.sample_n(5, 3);
    let opts = DemoOptions { noise: Some(LeapNoise::HIGH), horizon: 80, seed: 11, ..DemoOptions::default() };
    let who = Demonstrator::Scripted;
    let one = demonstrate(&model, &who, &inits, &opts, 1).unwrap();
    let three = demonstrate(&model, &who, &inits, &opts, 3).unwrap();
    assert_eq!(one, three, "1 thread vs 3 threads");
    let tail = demonstrate_from(&model, &who, &inits[2..], 2, &opts, 2, || {}).unwrap();
    assert_eq!(&one[2..], &tail[..], "episodes 2.. run on their own are the same episodes");
    assert_eq!(one[0].frames.len(), 80);
    assert_eq!(one[0].frames[0].frame_id, 1);
    assert_eq!(one[0].frames[1].device_time_us - one[0].frames[0].device_time_us, 10_000);
    // Episode i's noise is its own: two episodes of the same state differ.
    let twice = demonstrate(&model, &who, &[inits[0].clone(), inits[0].clone()], &opts, 1).unwrap();
    assert_ne!(twice[0].frames, twice[1].frames);
}

#[test]
fn noise_changes_the_frames_reproducibly_by_seed() {
    let model = AdroitModel::load().unwrap();
    let inits = InitSpace::Full.sample_n(1, 5);
    let who = Demonstrator::Scripted;
    let run = |noise: Option<LeapNoise>, seed: u64| {
        let opts = DemoOptions { noise, seed, horizon: 60, ..bridged() };
        demonstrate(&model, &who, &inits, &opts, 1).unwrap().remove(0)
    };
    let clean = run(None, 0);
    let a = run(Some(LeapNoise::MEDIUM), 4);
    assert_eq!(a, run(Some(LeapNoise::MEDIUM), 4), "same seed, same episode");
    let b = run(Some(LeapNoise::MEDIUM), 5);
    assert_ne!(a.frames, b.frames, "another seed, other noise");
    assert_ne!(a.frames, clean.frames);
    assert_ne!(a.trajectory.actions, clean.trajectory.actions, "the noise reaches the actions");
    // Clean frames retarget to the intended pose (up to the filter): the tracked targets follow.
    assert!(clean.tracked.iter().all(|t| *t));
}

/// Palm positions of a sequence of frames (NaN for a frame without a hand).
fn palm_x(frames: &[retarget::HandFrame]) -> Vec<f64> {
    frames.iter().map(|f| f.hands.first().map_or(f64::NAN, |h| h.palm.position_mm[0])).collect()
}

#[test]
fn the_sensor_has_the_documented_jitter_and_dropouts() {
    let model = AdroitModel::load().unwrap();
    let mut synth = Synthesizer::new(&model).unwrap();
    let mut q = [0.0; 30];
    q[1] = 0.1;
    let clean = synth.hand(&q).unwrap().palm.position_mm[0];
    // No joint jitter here: wrist jitter would move the palm centre too.
    let noise = LeapNoise { joint_sigma_rad: 0.0, ..LeapNoise::HIGH };
    let mut sensor = LeapSensor::new(&model, noise.clone(), 0.01, Rng::seed_from(9)).unwrap();
    let n = 6000;
    let frames: Vec<_> =
        (0..n).map(|k| sensor.observe(&mut synth, &q, k as u64 + 1, k as i64 * 10_000).unwrap().frame).collect();
    let lost = frames.iter().filter(|f| f.hands.is_empty() || f.hands[0].confidence < 0.1).count();
    // Dropouts cover rate × mean length of the time: 0.6/s × 0.165 s ≈ 10 %.
    let expected = noise.dropout_rate_hz * 0.5 * (noise.dropout_s.0 + noise.dropout_s.1);
    let share = lost as f64 / n as f64;
    println!("dropout share {share:.3} (expected ≈ {expected:.3})");
    assert!((share - expected).abs() < 0.5 * expected, "dropout share {share}, expected ≈ {expected}");
    // The palm wanders by palm_sigma_mm (the rotation jitter turns the hand about the palm
    // centre, so it adds nothing), and slowly: neighbours are close.
    let xs: Vec<f64> = palm_x(&frames).into_iter().filter(|x| x.is_finite()).map(|x| x - clean).collect();
    let std = (xs.iter().map(|x| x * x).sum::<f64>() / xs.len() as f64).sqrt();
    println!("palm x jitter {std:.2} mm (σ = {} mm)", noise.palm_sigma_mm);
    assert!((std - noise.palm_sigma_mm).abs() < 0.3 * noise.palm_sigma_mm, "palm jitter {std} mm");
    let steps: Vec<f64> = xs.windows(2).map(|w| (w[1] - w[0]).abs()).collect();
    let mean_step = steps.iter().sum::<f64>() / steps.len() as f64;
    assert!(mean_step < 0.3 * std, "frame-to-frame change {mean_step} mm: white noise, not a wander");
    // Every hand is valid.
    assert!(frames.iter().all(|f| f.validate().is_ok()));
}

#[test]
fn roll_blind_frames_carry_no_trace_of_thj4_or_lfj4() {
    let model = AdroitModel::load().unwrap();
    let mut synth = Synthesizer::new(&model).unwrap();
    // Poses the scripted demonstrator means along an episode (reach, grasp, carry).
    let demo =
        demonstrate(&model, &Demonstrator::Scripted, &InitSpace::Full.sample_n(1, 2), &DemoOptions::default(), 1)
            .unwrap()
            .remove(0);
    let range = model.joint_range();
    for noise in [LeapNoise::roll_blind_only(), LeapNoise::MEDIUM] {
        let mut a = LeapSensor::new(&model, noise.clone(), 0.01, Rng::seed_from(1)).unwrap();
        let mut b = LeapSensor::new(&model, noise.clone(), 0.01, Rng::seed_from(1)).unwrap();
        let mut r = Rng::seed_from(2);
        for (k, q) in demo.intended.iter().enumerate().step_by(5) {
            let mut other = *q;
            other[THJ4] = r.uniform(range[THJ4].0, range[THJ4].1);
            other[LFJ4] = r.uniform(range[LFJ4].0, range[LFJ4].1);
            let t = k as i64 * 10_000;
            let fa = a.observe(&mut synth, q, k as u64, t).unwrap();
            let fb = b.observe(&mut synth, &other, k as u64, t).unwrap();
            assert_eq!(fa, fb, "{}: frame {k} depends on THJ4/LFJ4", noise.name);
        }
    }
    // Without blindness the rolls show.
    let seeing = LeapNoise { roll_blind: false, ..LeapNoise::roll_blind_only() };
    let mut s = LeapSensor::new(&model, seeing, 0.01, Rng::seed_from(1)).unwrap();
    let q = demo.intended[120];
    let mut other = q;
    other[THJ4] = q[THJ4] + 0.3;
    assert_ne!(s.observe(&mut synth, &q, 1, 0).unwrap().frame, s.observe(&mut synth, &other, 2, 10_000).unwrap().frame);
    // A blind frame is drawn at the retargeter's own prior: it reads back the drawn rolls.
    let mut blind = LeapSensor::new(&model, LeapNoise::roll_blind_only(), 0.01, Rng::seed_from(1)).unwrap();
    let mut rt = retarget::Retargeter::new(sim::limits_from_model(&model).unwrap()).without_filter();
    for q in demo.intended.iter().step_by(20) {
        let seen = blind.observe(&mut synth, q, 1, 0).unwrap();
        let drawn = seen.drawn_qpos.unwrap();
        let out = rt.update(&seen.frame);
        for j in [THJ4, LFJ4] {
            assert!(
                (out.targets.0[j] - drawn[j]).abs() < 0.02,
                "joint {j}: read {} drawn {}",
                out.targets.0[j],
                drawn[j]
            );
        }
    }
}

#[test]
fn scripted_and_expert_succeed_through_the_retargeter() {
    let model = AdroitModel::load().unwrap();
    let inits = InitSpace::Full.sample_n(20, 0);
    let scripted = demonstrate(&model, &Demonstrator::Scripted, &inits, &bridged(), 2).unwrap();
    let n = successes(&scripted);
    println!("scripted through the retargeter: {n}/20 full-space states");
    assert!(n >= 17, "scripted through the retargeter: only {n}/20");
    // Bridged: frames, the retargeter's targets and the tracker's actions, all recorded.
    let d = &scripted[0];
    assert_eq!((d.frames.len(), d.targets.len(), d.tracked.len()), (200, 200, 200));
    assert!(d.trajectory.actions.iter().flatten().all(|a| (-1.0..=1.0).contains(a)));
    let expert = demonstrate(&model, &Demonstrator::Expert(expert()), &inits, &bridged(), 2).unwrap();
    let n = successes(&expert);
    println!("expert through the retargeter: {n}/20 full-space states");
    assert!(n >= 11, "expert through the retargeter: only {n}/20");
}

/// The success-rate table of the report: every combination on the same full-space states
/// (`InitSpace::Full.sample_n(N, 0)`, N = 100 unless `DEMO_N` says otherwise).
/// `cargo test -p demonstrators --release --test demonstrator -- --ignored --nocapture success_table`
#[test]
#[ignore = "measurement (minutes): prints the success-rate table"]
fn success_table() {
    let env_num = |name: &str, default: usize| std::env::var(name).ok().and_then(|v| v.parse().ok()).unwrap_or(default);
    let (n, threads) = (env_num("DEMO_N", 100), env_num("DEMO_THREADS", 2));
    let only = std::env::var("DEMO_ONLY").unwrap_or_default();
    let model = AdroitModel::load().unwrap();
    let inits = InitSpace::Full.sample_n(n, 0);
    let noisy = |l: LeapNoise| DemoOptions { noise: Some(l), ..bridged() };
    let mut unfiltered = bridged();
    unfiltered.retarget.filter.enabled = false;
    let scripted = || Demonstrator::Scripted;
    let expert = || Demonstrator::Expert(expert());
    let rows: Vec<(&str, Demonstrator, DemoOptions)> = vec![
        ("scripted direct", scripted(), DemoOptions::default()),
        ("scripted through retarget", scripted(), bridged()),
        ("scripted through retarget, no filter", scripted(), unfiltered.clone()),
        ("scripted roll blindness only", scripted(), noisy(LeapNoise::roll_blind_only())),
        ("scripted noise low", scripted(), noisy(LeapNoise::LOW)),
        ("scripted noise medium", scripted(), noisy(LeapNoise::MEDIUM)),
        ("scripted noise high", scripted(), noisy(LeapNoise::HIGH)),
        (
            "scripted medium without dropouts",
            scripted(),
            noisy(LeapNoise { dropout_rate_hz: 0.0, ..LeapNoise::MEDIUM }),
        ),
        (
            "scripted medium without joint jitter",
            scripted(),
            noisy(LeapNoise { joint_sigma_rad: 0.0, ..LeapNoise::MEDIUM }),
        ),
        (
            "scripted medium without hand-pose jitter",
            scripted(),
            noisy(LeapNoise { palm_sigma_mm: 0.0, rotation_sigma_rad: 0.0, ..LeapNoise::MEDIUM }),
        ),
        ("expert direct", expert(), DemoOptions::default()),
        ("expert through retarget", expert(), bridged()),
        ("expert through retarget, no filter", expert(), unfiltered),
        (
            "expert through retarget, equilibrium pose",
            expert(),
            DemoOptions { expert_pose: ExpertPose::Equilibrium, ..bridged() },
        ),
        ("expert noise low", expert(), noisy(LeapNoise::LOW)),
        ("expert noise medium", expert(), noisy(LeapNoise::MEDIUM)),
        ("expert noise high", expert(), noisy(LeapNoise::HIGH)),
    ];
    println!("| demonstrator | successes / {n} | mean return | seconds ({threads} threads) |");
    println!("|---|---|---|---|");
    for (name, who, opts) in rows {
        if !only.is_empty() && !name.contains(&only) {
            continue;
        }
        let t = std::time::Instant::now();
        let demos = demonstrate(&model, &who, &inits, &opts, threads).unwrap();
        let ret = demos.iter().map(|d| d.summary(0).total_return).sum::<f64>() / n as f64;
        println!("| {name} | {} | {ret:.0} | {:.1} |", successes(&demos), t.elapsed().as_secs_f64());
    }
}
