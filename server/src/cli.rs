//! Command-line definitions. Every subcommand's `--help` says what it does, what it reads and
//! writes, and gives an example.

use std::path::PathBuf;

use clap::{Args, Parser, Subcommand};
use sim::InitSpace;

/// Record dexterous-hand demonstrations with a LeapMotion, replay them on the 30-DoF Adroit hand
/// in MuJoCo (relocate task), and evaluate or train policies on them.
#[derive(Debug, Parser)]
#[command(name = "dexrec", version, about, long_about = None, propagate_version = true)]
pub struct Cli {
    /// Log level filter (also RUST_LOG), e.g. `info`, `debug`, `dexrec=trace`.
    #[arg(long, global = true, default_value = "info")]
    pub log: String,
    /// What to do.
    #[command(subcommand)]
    pub command: Command,
}

/// Subcommands.
#[derive(Debug, Subcommand)]
pub enum Command {
    /// Roll a policy out with mean actions and report its success rate.
    ///
    /// Example: dexrec eval --policy ../shared/data/policies/dapg-relocate-v0-policy.json --space full --episodes 100
    Eval(EvalArgs),
    /// Play a list of actions from an initial state; print one JSON line per env step.
    ///
    /// Each line: {"step": i, "obs": [39 numbers], "reward": r, "goal_achieved": bool}.
    Play(PlayArgs),
    /// Initial-state spaces: sample states as JSON.
    #[command(subcommand)]
    Spaces(SpacesCommand),
    /// Measure env-step cost against raw mj_step, and thread scaling, in one run.
    Bench(BenchArgs),
}

/// `dexrec eval`.
#[derive(Debug, Args)]
pub struct EvalArgs {
    /// Policy file in the `dapg-gaussian-mlp-v1` JSON format.
    #[arg(long)]
    pub policy: PathBuf,
    /// Initial-state space to sample from: original (DAPG), restrictive or full (the paper's).
    #[arg(long, default_value = "original", conflicts_with = "init_states")]
    pub space: InitSpace,
    /// A JSON array of initial states to use instead of sampling (e.g. from `dexrec spaces sample`).
    #[arg(long)]
    pub init_states: Option<PathBuf>,
    /// Number of episodes (with --init-states: the first N states; default all of them).
    #[arg(long)]
    pub episodes: Option<usize>,
    /// Seed for sampling initial states (and actions with --stochastic).
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Worker threads (default: all cores). Results do not depend on it.
    #[arg(long)]
    pub threads: Option<usize>,
    /// Sample actions from the policy's Gaussian instead of using the mean.
    #[arg(long)]
    pub stochastic: bool,
    /// Print one JSON object (summary + per-episode list) instead of text.
    #[arg(long)]
    pub json: bool,
}

/// `dexrec play`.
#[derive(Debug, Args)]
pub struct PlayArgs {
    /// Initial state: JSON object with obj_pos (3), target_pos (3), optional qpos, qvel (36 each).
    #[arg(long)]
    pub init: PathBuf,
    /// JSON array of actions, each 30 numbers (normalised; clipped to [-1, 1]).
    #[arg(long)]
    pub actions: PathBuf,
}

/// `dexrec spaces ...`.
#[derive(Debug, Subcommand)]
pub enum SpacesCommand {
    /// Sample N initial states from a space; write a JSON array (stdout or -o FILE).
    ///
    /// The paper's evaluation set is `dexrec spaces sample --space full --n 1000 --seed 0`.
    Sample {
        /// original, restrictive or full.
        #[arg(long)]
        space: InitSpace,
        /// How many states.
        #[arg(long)]
        n: usize,
        /// Seed of the portable generator (same seed, same states, on every machine).
        #[arg(long, default_value_t = 0)]
        seed: u64,
        /// Output file (default: stdout).
        #[arg(short, long)]
        output: Option<PathBuf>,
    },
}

/// `dexrec bench`.
#[derive(Debug, Args)]
pub struct BenchArgs {
    /// Env steps per timing round.
    #[arg(long, default_value_t = 2000)]
    pub steps: usize,
    /// Timing rounds (the median is reported).
    #[arg(long, default_value_t = 5)]
    pub rounds: usize,
    /// Episodes for the thread-scaling measurement.
    #[arg(long, default_value_t = 16)]
    pub episodes: usize,
    /// Largest thread count to compare with 1 (default: all cores).
    #[arg(long)]
    pub threads: Option<usize>,
    /// Print JSON.
    #[arg(long)]
    pub json: bool,
}
