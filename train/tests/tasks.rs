//! Training on the other hand_dapg tasks: tiny DAPG runs on door and on pen from their bundled
//! experts' demonstrations have the task's dimensions end to end, pen's sampled paths stop where
//! the pen drops, and demonstrations of another task are refused naming both tasks.

use sim::rollout::Trajectory;
use sim::{GaussianMlpPolicy, InitState, Rng, Task, TaskModel, expert_policy_for};
use train::demos::collect_task_demos;
use train::policy_net::{MIN_LOG_STD, PolicyNet};
use train::sampler::{SampleSpec, sample_task_batch};
use train::{EvalConfig, TrainConfig, TrainError, TrainOutcome};

/// A tiny DAPG run of `task`: 2 expert demos of `demo_steps` steps, 2 iterations of 4 paths.
fn tiny_run(task: Task, demo_steps: usize, horizon: usize) -> TrainOutcome {
    let model = TaskModel::load(task).unwrap();
    let inits = sim::task::sample_v0_n(task, 2, 77);
    let demos = collect_task_demos(&model, &expert_policy_for(task), &inits, demo_steps, 2).unwrap();
    let mut c = TrainConfig {
        iterations: 2,
        traj_per_iter: 4,
        horizon,
        threads: 2,
        eval: EvalConfig { episodes: 2, ..EvalConfig::default() },
        ..TrainConfig::for_task(task)
    };
    c.bc.epochs = 1;
    c.value.batch_size = 16;
    train::train_from(&c, &demos, &()).unwrap()
}

fn assert_dims(o: &TrainOutcome, task: Task) {
    let spec = task.spec();
    let p = &o.checkpoint.policy;
    assert_eq!((p.obs_dim(), p.act_dim()), (spec.obs_dim, spec.act_dim), "{task}");
    assert_eq!(p.layers[0].n_in, spec.obs_dim);
    p.check_task(task).unwrap();
    let log = &o.checkpoint.state.log;
    assert_eq!(log.len(), 2);
    assert!(log.iter().all(|r| r.kl.is_finite() && r.kl > 0.0 && r.eval_success_rate.is_some()), "{log:?}");
    assert_eq!(o.checkpoint.state.config.task, task);
    assert!(p.source.contains(task.name()), "{}", p.source);
}

#[test]
fn a_tiny_door_run_has_door_dimensions() {
    let o = tiny_run(Task::Door, 30, 30);
    assert_dims(&o, Task::Door);
    assert!(o.checkpoint.state.log.iter().all(|r| r.samples == 4 * 30), "door paths run to the horizon");
    assert_eq!(o.checkpoint.state.bc.as_ref().unwrap().report.samples, 2 * 30);
}

#[test]
fn a_tiny_pen_run_has_pen_dimensions_and_its_horizon() {
    assert_eq!(TrainConfig::for_task(Task::Pen).horizon, 100);
    let o = tiny_run(Task::Pen, 40, 100);
    assert_dims(&o, Task::Pen);
    assert!(o.checkpoint.state.log.iter().all(|r| r.samples <= 4 * 100));
}

#[test]
fn pen_paths_stop_where_the_pen_drops() {
    let model = TaskModel::load(Task::Pen).unwrap();
    // A fresh policy: unit-σ noise around ~0, i.e. flailing fingers that drop the pen.
    let net = PolicyNet::new_mjrl_for(45, 24, &[8], 0.0, MIN_LOG_STD, &mut Rng::seed_from(3));
    let policy: GaussianMlpPolicy = net.to_policy("test");
    let spec = SampleSpec { space: sim::InitSpace::Original, trajectories: 6, horizon: 100, seed: 4, first: 0 };
    let paths = sample_task_batch(&model, &policy, &spec, 2, || {}).unwrap();
    assert_eq!(paths, sample_task_batch(&model, &policy, &spec, 1, || {}).unwrap(), "any thread count");
    let dropped = paths.iter().filter(|p| p.rewards.len() < 100).count();
    assert!(dropped > 0, "lengths {:?}", paths.iter().map(|p| p.rewards.len()).collect::<Vec<_>>());
    for p in &paths {
        let n = p.rewards.len();
        assert_eq!(p.done.last() == Some(&true), n < 100, "a path ends early exactly when its last step is done");
        assert!(p.done[..n - 1].iter().all(|d| !d));
        assert!(matches!(p.init, sim::TaskState::Pen(_)));
        assert_eq!((p.observations[0].len(), p.actions[0].len()), (45, 24));
    }
}

#[test]
fn demos_of_another_task_are_refused_naming_both() {
    let relocate = Trajectory {
        init: InitState::new([0.0, 0.0], [0.0, 0.0, 0.2]),
        observations: vec![[0.0; 39]; 3],
        actions: vec![[0.0; 30]; 3],
        rewards: vec![0.0; 3],
        goal_achieved: vec![false; 3],
    };
    let c = TrainConfig { iterations: 0, ..TrainConfig::for_task(Task::Door) };
    let e = train::train(&c, &[relocate], &()).unwrap_err();
    assert!(matches!(e, TrainError::DemoTask { demo: 0, demo_task: Task::Relocate, task: Task::Door }), "{e}");
    assert!(e.to_string().contains("demo 0 is a relocate demonstration; this run trains door"), "{e}");
    let model = TaskModel::load(Task::Hammer).unwrap();
    let hammer =
        collect_task_demos(&model, &expert_policy_for(Task::Hammer), &sim::task::sample_v0_n(Task::Hammer, 1, 1), 3, 1)
            .unwrap();
    let e = train::train_from(&TrainConfig { iterations: 0, ..TrainConfig::for_task(Task::Pen) }, &hammer, &())
        .unwrap_err()
        .to_string();
    assert!(e.contains("hammer demonstration") && e.contains("trains pen"), "{e}");
}
