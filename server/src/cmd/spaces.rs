//! `dexrec spaces sample`: initial states as a JSON array — relocate's from its spaces, the other
//! tasks' from their v0 reset (with mj_envs' `get_env_state` keys) — and [`space_for`], the one
//! check that a relocate-only `--space` is not given with another task.

use std::path::Path;

use anyhow::Context;
use sim::task_env::sample_v0_complete;
use sim::{InitSpace, Task, TaskModel, save_init_states, save_task_states};

/// `--space` as `task` takes it: relocate's (`default` when not given), none for the other
/// tasks, which refuse one clearly.
pub fn space_for(
    task: Task,
    space: Option<InitSpace>,
    default: Option<InitSpace>,
) -> anyhow::Result<Option<InitSpace>> {
    match (task, space) {
        (Task::Relocate, s) => Ok(s.or(default)),
        (_, None) => Ok(None),
        (t, Some(s)) => anyhow::bail!(
            "--space {s} is one of relocate's initial-state spaces (the corrective-demonstrations paper's); \
             {t} starts from its v0 reset ({}): drop --space",
            t.spec().env_id
        ),
    }
}

/// Samples `n` states of `task` (relocate: of `space`) from `seed`; writes them to `output` or
/// stdout.
pub fn sample(task: Task, space: Option<InitSpace>, n: usize, seed: u64, output: Option<&Path>) -> anyhow::Result<()> {
    if task == Task::Relocate {
        let space = space.context("--space is required for relocate: original, restrictive or full")?;
        let states = space.sample_n(n, seed);
        match output {
            Some(path) => {
                save_init_states(path, &states)?;
                tracing::info!(path = %path.display(), n, space = space.name(), seed, "wrote initial states");
            }
            None => println!("{}", serde_json::to_string_pretty(&states)?),
        }
        return Ok(());
    }
    space_for(task, space, None)?;
    let model = TaskModel::load(task).with_context(|| format!("loading the {task} model"))?;
    let states = sample_v0_complete(&model, n, seed)?;
    match output {
        Some(path) => {
            save_task_states(path, &states)?;
            tracing::info!(path = %path.display(), n, task = task.name(), seed, "wrote initial states");
        }
        None => println!("{}", serde_json::to_string_pretty(&states)?),
    }
    Ok(())
}
