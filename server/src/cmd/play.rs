//! `dexrec play`: replay a list of actions from an initial state of a task, printing each step
//! as JSON.

use std::io::Write;

use anyhow::Context;
use serde_json::json;
use sim::{Task, TaskEnv, TaskModel};

use crate::cli::PlayArgs;

/// Runs the command.
pub fn run(args: &PlayArgs) -> anyhow::Result<()> {
    let task = args.task;
    let init_text = std::fs::read_to_string(&args.init).with_context(|| format!("reading {}", args.init.display()))?;
    let mut inits = sim::parse_task_states(task, &init_text)
        .map_err(|e| anyhow::anyhow!("{}: {e} (a {task} state)", args.init.display()))?;
    anyhow::ensure!(inits.len() == 1, "{}: expected one initial state, found {}", args.init.display(), inits.len());
    let init = inits.remove(0);
    let actions = read_task_actions(&args.actions, task.spec().act_dim)?;

    let model = TaskModel::load(task).with_context(|| format!("loading the {task} model"))?;
    let mut env = TaskEnv::new(&model);
    env.reset(&init)?;
    let stdout = std::io::stdout();
    let mut out = std::io::BufWriter::new(stdout.lock());
    for (i, a) in actions.iter().enumerate() {
        let step = env.step(a)?;
        let line = if task == Task::Relocate {
            json!({ "step": i, "obs": step.obs, "reward": step.reward, "goal_achieved": step.goal_achieved })
        } else {
            json!({ "step": i, "obs": step.obs, "reward": step.reward, "goal_achieved": step.goal_achieved, "done": step.done })
        };
        writeln!(out, "{line}")?;
    }
    out.flush()?;
    Ok(())
}

/// Reads a JSON array of actions of `act_dim` numbers each; errors name the file and the entry.
pub fn read_task_actions(path: &std::path::Path, act_dim: usize) -> anyhow::Result<Vec<Vec<f64>>> {
    let text = std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
    let value: serde_json::Value =
        serde_json::from_str(&text).map_err(|e| anyhow::anyhow!("{}: not valid JSON: {e}", path.display()))?;
    let items = value.as_array().ok_or_else(|| {
        anyhow::anyhow!("{}: expected a JSON array of actions (each {act_dim} numbers)", path.display())
    })?;
    items
        .iter()
        .enumerate()
        .map(|(i, item)| {
            let row = item
                .as_array()
                .ok_or_else(|| anyhow::anyhow!("{}: action {i} is not an array of numbers", path.display()))?;
            let nums: Vec<f64> = row
                .iter()
                .enumerate()
                .map(|(j, x)| {
                    x.as_f64()
                        .ok_or_else(|| anyhow::anyhow!("{}: action {i}[{j}] is {x}, not a number", path.display()))
                })
                .collect::<anyhow::Result<_>>()?;
            if nums.len() != act_dim {
                let e = sim::SimError::length("action", act_dim, nums.len());
                anyhow::bail!("{}: action {i}: {e}", path.display());
            }
            sim::SimError::check_finite("action", &nums)
                .map_err(|e| anyhow::anyhow!("{}: action {i}: {e}", path.display()))?;
            Ok(nums)
        })
        .collect()
}
