//! Demonstrations as training input: checking them (before any training starts) and that they
//! are of the run's task, building them from loose rows (for the pickle and MCAP loaders),
//! flattening them into a [`Batch`], and collecting demonstrations by rolling out a policy with its
//! mean action.

use sim::rollout::{TaskTrajectory, Trajectory, parallel_map, run_episode, run_task_episode, task_parallel_map};
use sim::{ACT_DIM, AdroitModel, GaussianMlpPolicy, InitState, OBS_DIM, Task, TaskModel, TaskState};

use crate::TrainError;
use crate::gaussian::Batch;

/// A demonstration (or sampled path) as training reads it: its task and its rows. Implemented by
/// relocate's [`Trajectory`] and by [`TaskTrajectory`] of any task.
pub trait Demo: Sync {
    /// The task it was recorded in.
    fn task(&self) -> Task;
    /// The observation rows, one per step.
    fn observation_rows(&self) -> impl ExactSizeIterator<Item = &[f64]>;
    /// The action rows, one per step.
    fn action_rows(&self) -> impl ExactSizeIterator<Item = &[f64]>;
    /// The rewards (empty when not recorded).
    fn rewards(&self) -> &[f64];
}

impl Demo for Trajectory {
    fn task(&self) -> Task {
        Task::Relocate
    }
    fn observation_rows(&self) -> impl ExactSizeIterator<Item = &[f64]> {
        self.observations.iter().map(|o| o.as_slice())
    }
    fn action_rows(&self) -> impl ExactSizeIterator<Item = &[f64]> {
        self.actions.iter().map(|a| a.as_slice())
    }
    fn rewards(&self) -> &[f64] {
        &self.rewards
    }
}

impl Demo for TaskTrajectory {
    fn task(&self) -> Task {
        self.init.task()
    }
    fn observation_rows(&self) -> impl ExactSizeIterator<Item = &[f64]> {
        self.observations.iter().map(Vec::as_slice)
    }
    fn action_rows(&self) -> impl ExactSizeIterator<Item = &[f64]> {
        self.actions.iter().map(Vec::as_slice)
    }
    fn rewards(&self) -> &[f64] {
        &self.rewards
    }
}

/// Checks every demonstration: at least one step, as many observations as actions (and rewards,
/// when present), every number finite. The error names the demo, the field, the step and the value.
pub fn validate_demos<D: Demo>(demos: &[D]) -> Result<(), TrainError> {
    for (d, t) in demos.iter().enumerate() {
        let bad = |field: String, reason: String| TrainError::Demo { demo: d, field, reason };
        let (n_obs, n_act) = (t.observation_rows().len(), t.action_rows().len());
        if n_act == 0 {
            return Err(bad("actions".into(), "is empty; a demonstration needs at least one step".into()));
        }
        if n_obs != n_act {
            return Err(bad(
                "observations".into(),
                format!("has {n_obs} rows but actions has {n_act}; they must pair up step by step"),
            ));
        }
        let rewards = t.rewards();
        if !rewards.is_empty() && rewards.len() != n_act {
            return Err(bad("rewards".into(), format!("has {} values for {n_act} steps", rewards.len())));
        }
        for (s, row) in t.observation_rows().enumerate() {
            if let Some(j) = row.iter().position(|v| !v.is_finite()) {
                return Err(bad(format!("observations[{s}][{j}]"), format!("is {}, not a finite number", row[j])));
            }
        }
        for (s, row) in t.action_rows().enumerate() {
            if let Some(j) = row.iter().position(|v| !v.is_finite()) {
                return Err(bad(format!("actions[{s}][{j}]"), format!("is {}, not a finite number", row[j])));
            }
        }
        if let Some(s) = rewards.iter().position(|v| !v.is_finite()) {
            return Err(bad(format!("rewards[{s}]"), format!("is {}, not a finite number", rewards[s])));
        }
    }
    Ok(())
}

/// The tasks whose observation and action widths are `obs` × `act`, by name (`relocate`,
/// `door`), for error messages.
fn tasks_of_width(obs: usize, act: usize) -> Vec<&'static str> {
    Task::ALL.iter().filter(|t| t.spec().obs_dim == obs && t.spec().act_dim == act).map(|t| t.name()).collect()
}

/// Checks that every demonstration is of `task`: recorded in it ([`TrainError::DemoTask`] names
/// both tasks) and with rows of its widths (the error names the demo, the row, both widths and
/// the tasks the rows would fit: `demo 0: actions[0]: has 30 values; a door action has 28 (rows
/// of 39 × 30 are relocate's)`).
pub fn check_task<D: Demo>(demos: &[D], task: Task) -> Result<(), TrainError> {
    let spec = task.spec();
    for (d, t) in demos.iter().enumerate() {
        if t.task() != task {
            return Err(TrainError::DemoTask { demo: d, demo_task: t.task(), task });
        }
        let (Some(o), Some(a)) = (t.observation_rows().next(), t.action_rows().next()) else { continue };
        let fits = tasks_of_width(o.len(), a.len());
        let whose = match fits.as_slice() {
            [] => String::new(),
            names => format!(" (rows of {} × {} are {}'s)", o.len(), a.len(), names.join(" or ")),
        };
        if o.len() != spec.obs_dim {
            return Err(TrainError::Demo {
                demo: d,
                field: "observations[0]".into(),
                reason: format!("has {} values; a {task} observation has {}{whose}", o.len(), spec.obs_dim),
            });
        }
        if a.len() != spec.act_dim {
            return Err(TrainError::Demo {
                demo: d,
                field: "actions[0]".into(),
                reason: format!("has {} values; a {task} action has {}{whose}", a.len(), spec.act_dim),
            });
        }
    }
    Ok(())
}

/// Builds demonstration `demo` from loose rows (e.g. a DAPG pickle's `observations` T×39,
/// `actions` T×30, `rewards` T), checking every shape and value.
pub fn demo_from_rows(
    demo: usize,
    init: InitState,
    observations: &[Vec<f64>],
    actions: &[Vec<f64>],
    rewards: &[f64],
) -> Result<Trajectory, TrainError> {
    let bad = |field: String, reason: String| TrainError::Demo { demo, field, reason };
    let rows = |name: &str, v: &[Vec<f64>], width: usize| -> Result<Vec<Vec<f64>>, TrainError> {
        for (s, r) in v.iter().enumerate() {
            if r.len() != width {
                return Err(bad(format!("{name}[{s}]"), format!("has {} values; expected {width}", r.len())));
            }
        }
        Ok(v.to_vec())
    };
    let obs = rows("observations", observations, OBS_DIM)?;
    let act = rows("actions", actions, ACT_DIM)?;
    let traj = Trajectory {
        init,
        observations: obs.iter().map(|r| std::array::from_fn(|i| r[i])).collect(),
        actions: act.iter().map(|r| std::array::from_fn(|i| r[i])).collect(),
        rewards: rewards.to_vec(),
        goal_achieved: Vec::new(),
    };
    validate_demos(std::slice::from_ref(&traj)).map_err(|e| match e {
        TrainError::Demo { field, reason, .. } => TrainError::Demo { demo, field, reason },
        other => other,
    })?;
    Ok(traj)
}

/// All steps of the trajectories as one batch, in order; the widths are those of the first row
/// (0 × 0 when there is none).
pub fn to_batch<D: Demo>(trajs: &[D]) -> Batch {
    let (obs_dim, act_dim) = trajs
        .iter()
        .find_map(|t| Some((t.observation_rows().next()?.len(), t.action_rows().next()?.len())))
        .unwrap_or((0, 0));
    to_batch_of(trajs, obs_dim, act_dim)
}

/// All steps of the trajectories as one batch of rows `obs_dim` × `act_dim` wide, in order (the
/// rows are the caller's to have checked, e.g. with [`check_task`]).
pub fn to_batch_of<D: Demo>(trajs: &[D], obs_dim: usize, act_dim: usize) -> Batch {
    let n: usize = trajs.iter().map(|t| t.action_rows().len()).sum();
    let mut b = Batch { obs: Vec::with_capacity(n * obs_dim), act: Vec::with_capacity(n * act_dim), obs_dim, act_dim };
    for t in trajs {
        t.observation_rows().for_each(|o| b.obs.extend_from_slice(o));
        t.action_rows().for_each(|a| b.act.extend_from_slice(a));
    }
    b
}

/// Rolls `policy` out with its mean action from each initial state (`horizon` steps), in parallel:
/// demonstrations from an expert policy.
pub fn collect_mean_action_demos(
    model: &AdroitModel,
    policy: &GaussianMlpPolicy,
    inits: &[InitState],
    horizon: usize,
    threads: usize,
) -> Result<Vec<Trajectory>, TrainError> {
    for (i, s) in inits.iter().enumerate() {
        s.validate().map_err(|e| TrainError::Demo { demo: i, field: "init".into(), reason: e.to_string() })?;
    }
    parallel_map(
        model,
        inits.len(),
        threads,
        |env, i| run_episode(env, &inits[i], horizon, |_, obs| policy.mean_action(&obs.0)),
        || {},
    )
    .into_iter()
    .map(|r| r.map_err(TrainError::from))
    .collect()
}

/// Rolls `policy` out with its mean action from each initial state of `model`'s task (up to
/// `horizon` steps, fewer at `done`), in parallel: demonstrations of any task from an expert.
pub fn collect_task_demos(
    model: &TaskModel,
    policy: &GaussianMlpPolicy,
    inits: &[TaskState],
    horizon: usize,
    threads: usize,
) -> Result<Vec<TaskTrajectory>, TrainError> {
    policy.check_task(model.task())?;
    sim::rollout::validate_task_inits(model.task(), inits)?;
    task_parallel_map(
        model,
        inits.len(),
        threads,
        |env, i| run_task_episode(env, &inits[i], horizon, |_, obs, a| policy.mean_action_into(obs, a)),
        || {},
    )
    .into_iter()
    .map(|r| r.map_err(TrainError::from))
    .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn demo(steps: usize) -> Trajectory {
        Trajectory {
            init: InitState::new([0.0, 0.0], [0.0, 0.0, 0.2]),
            observations: vec![[0.1; OBS_DIM]; steps],
            actions: vec![[0.2; ACT_DIM]; steps],
            rewards: vec![1.0; steps],
            goal_achieved: vec![false; steps],
        }
    }

    #[test]
    fn bad_demos_are_named() {
        assert!(validate_demos(&[demo(3), demo(2)]).is_ok());
        let mut d = demo(3);
        d.actions[1][7] = f64::NAN;
        let e = validate_demos(&[demo(2), d]).unwrap_err().to_string();
        assert!(e.contains("demo 1") && e.contains("actions[1][7]") && e.contains("NaN"), "{e}");
        let mut d = demo(3);
        d.observations.pop();
        let e = validate_demos(&[d]).unwrap_err().to_string();
        assert!(e.contains("2 rows") && e.contains("actions has 3"), "{e}");
        let e = validate_demos(&[demo(0)]).unwrap_err().to_string();
        assert!(e.contains("empty"), "{e}");
        let mut d = demo(2);
        d.rewards[1] = f64::INFINITY;
        assert!(validate_demos(&[d]).unwrap_err().to_string().contains("rewards[1]"));
    }

    #[test]
    fn rows_of_the_wrong_width_are_refused() {
        let init = InitState::new([0.0, 0.0], [0.0, 0.0, 0.2]);
        let obs = vec![vec![0.0; OBS_DIM]; 2];
        let act = vec![vec![0.0; ACT_DIM], vec![0.0; 28]];
        let e = demo_from_rows(4, init.clone(), &obs, &act, &[]).unwrap_err().to_string();
        assert!(e.contains("demo 4") && e.contains("actions[1]") && e.contains("28 values; expected 30"), "{e}");
        let act = vec![vec![0.0; ACT_DIM]; 2];
        let t = demo_from_rows(0, init, &obs, &act, &[0.5, 0.5]).unwrap();
        assert_eq!(to_batch(&[t.clone(), t]).len(), 4);
    }
}
