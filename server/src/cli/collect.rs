//! `dexrec collect`'s flags.

use std::path::PathBuf;

use clap::{ArgGroup, Args, ValueEnum};
use demonstrators::LeapNoise;
use sim::InitSpace;

const AFTER_HELP: &str = "\
Each episode is stored like a human's demo (episode MCAP + index row) in --data, tagged `simulated`,
the demonstrator, `through-retarget` and `noise-<level>`; a daemon serving the same --data lists
them at once.

Noise levels (sensor mm; the retargeter's 1.5 gain applies in the sim), all with thumb/little-finger
roll blindness:
  low     palm 1 mm, hand 1°, joints 2° (0.1 s correlation), a 30-80 ms dropout per 10 s
  medium  palm 3 mm, hand 3°, joints 5° (0.15 s), a 50-150 ms dropout per 3 s
  high    palm 8 mm, hand 6°, joints 10° (0.2 s), an 80-250 ms dropout per 1.7 s

The summary also gives how the demos move: the palm's mean path length, the mean time to reach the
goal (ball within 0.1 m of the target) and the RMS change of the action per step.

Examples:
  dexrec collect --demonstrator human --space full --n 20 --data data
  dexrec collect --demonstrator human --space full --n 1000 --seed 0 --noise low --dry-run
  dexrec collect --demonstrator scripted --space full --n 20 --data data
  dexrec collect --demonstrator expert --space restrictive --n 30 --noise medium --json
  dexrec collect --demonstrator expert --policy runs/pi0/policy.json --space full --n 10
  dexrec collect --demonstrator scripted --init-states failures.json --operator corrective";

/// Who demonstrates.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum DemonstratorKind {
    /// A policy's mean actions: the bundled DAPG expert, or `--policy FILE`.
    Expert,
    /// The privileged scripted reach–grasp–lift–carry controller.
    Scripted,
    /// A simulated person who pursues what they see (hand, ball, target), a new one per
    /// episode from a seeded model with --skill (see demonstrators::human).
    Human,
}

/// `dexrec collect`.
#[derive(Debug, Args)]
// Not required: door, hammer and pen draw their own states (`collect` requires one for relocate).
#[command(group(ArgGroup::new("states").args(["space", "init_states"])))]
#[command(after_help = AFTER_HELP)]
pub struct CollectArgs {
    /// Task: relocate, door, hammer or pen. Door, hammer and pen take `--demonstrator expert`
    /// only (the task's bundled DAPG expert, or --policy of its sizes), from `--n` draws of
    /// their v0 reset distribution (`--seed`), for at most the task's horizon (pen ends early
    /// when the pen drops).
    #[arg(long, default_value = "relocate")]
    pub task: sim::Task,
    /// Who demonstrates: `human` (a simulated person), `expert` (a policy) or `scripted` (the
    /// privileged controller).
    #[arg(long, value_enum)]
    pub demonstrator: DemonstratorKind,
    /// The expert's policy (dapg-gaussian-mlp-v1 JSON); only with --demonstrator expert
    /// [default: the bundled DAPG relocate expert].
    #[arg(long)]
    pub policy: Option<PathBuf>,
    /// How skilled the simulated person is, 0 (slow, wobbly) to 1; only with --demonstrator human.
    #[arg(long, value_name = "0..1")]
    pub skill: Option<f64>,
    /// Sample the initial states from this space (original, restrictive, full) with --seed.
    #[arg(long)]
    pub space: Option<InitSpace>,
    /// Take the initial states from this JSON array (`dexrec failures -o`, `dexrec spaces sample`).
    #[arg(long)]
    pub init_states: Option<PathBuf>,
    /// Episodes to record (with --init-states: the first N states; default all of them).
    #[arg(long, required_unless_present = "init_states")]
    pub n: Option<usize>,
    /// Seed of the sampled states and of the sensor noise (episode i's noise: stream i).
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Drive the sim closed-loop through synthesized Leap frames, the retargeter (One-Euro filter
    /// on) and the daemon's joint tracker, as a human's hand would.
    #[arg(long)]
    pub through_retarget: bool,
    /// A LeapMotion-like sensor between hand and retargeter: low, medium or high jitter and
    /// dropouts, plus thumb/little-finger roll blindness. Implies --through-retarget.
    #[arg(long)]
    pub noise: Option<LeapNoise>,
    /// Steps per episode.
    #[arg(long, default_value_t = sim::HORIZON)]
    pub horizon: usize,
    /// Data directory: the demo store (the same layout as `dexrec serve --data`).
    #[arg(long, default_value = "data")]
    pub data: PathBuf,
    /// Store the demos on NATS JetStream (shared with every station) instead of in --data
    /// (which still holds the episodes being written).
    #[command(flatten)]
    pub nats: super::nats::NatsArgs,
    /// Station name stored with the demos (default: the host name).
    #[arg(long)]
    pub station: Option<String>,
    /// Operator name stored with the demos (default: the demonstrator's name; the rule of
    /// `serve --operator`).
    #[arg(long, value_parser = |s: &str| protocol::Operator::new(s).map(protocol::Operator::into_string).map_err(|e| e.to_string()))]
    pub operator: Option<String>,
    /// Worker threads (default: all cores). The episodes do not depend on it.
    #[arg(long)]
    pub threads: Option<usize>,
    /// Run the episodes and report, but store nothing (e.g. a demonstrator's success on the
    /// 1000-state evaluation set: --space full --n 1000 --seed 0).
    #[arg(long)]
    pub dry_run: bool,
    /// Print the summary as one JSON object.
    #[arg(long)]
    pub json: bool,
}
