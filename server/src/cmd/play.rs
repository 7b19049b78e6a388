//! `dexrec play`: replay a list of actions from an initial state, printing each step as JSON.

use std::io::Write;

use anyhow::Context;
use serde_json::json;
use sim::{Action, AdroitModel, RelocateEnv};

use crate::cli::PlayArgs;

/// Runs the command.
pub fn run(args: &PlayArgs) -> anyhow::Result<()> {
    let init_text = std::fs::read_to_string(&args.init).with_context(|| format!("reading {}", args.init.display()))?;
    let mut inits =
        sim::spaces::parse_init_states(&init_text).map_err(|e| anyhow::anyhow!("{}: {e}", args.init.display()))?;
    anyhow::ensure!(inits.len() == 1, "{}: expected one initial state, found {}", args.init.display(), inits.len());
    let init = inits.remove(0);
    let actions = read_actions(&args.actions)?;

    let model = AdroitModel::load()?;
    let mut env = RelocateEnv::new(&model);
    env.reset(&init)?;
    let stdout = std::io::stdout();
    let mut out = std::io::BufWriter::new(stdout.lock());
    for (i, a) in actions.iter().enumerate() {
        let step = env.step(a)?;
        let line = json!({ "step": i, "obs": step.obs.0.to_vec(), "reward": step.reward, "goal_achieved": step.goal_achieved });
        writeln!(out, "{line}")?;
    }
    out.flush()?;
    Ok(())
}

/// Reads a JSON array of 30-number arrays; errors name the file and the entry.
pub fn read_actions(path: &std::path::Path) -> anyhow::Result<Vec<Action>> {
    let text = std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
    let value: serde_json::Value =
        serde_json::from_str(&text).map_err(|e| anyhow::anyhow!("{}: not valid JSON: {e}", path.display()))?;
    let items = value
        .as_array()
        .ok_or_else(|| anyhow::anyhow!("{}: expected a JSON array of actions (each 30 numbers)", path.display()))?;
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
            Action::from_slice(&nums).map_err(|e| anyhow::anyhow!("{}: action {i}: {e}", path.display()))
        })
        .collect()
}
