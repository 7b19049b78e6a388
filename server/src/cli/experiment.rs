//! `dexrec experiment`'s flags, and the clap names of the study's scale and demonstrator.

use std::path::PathBuf;

use clap::{Args, Subcommand, ValueEnum};
use study::plan::{DemonstratorKind, Scale};

/// `--scale`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum ScaleArg {
    /// Minutes on 2 cores: a smoke run of the whole pipeline (runs as a test).
    Small,
    /// 15–40 min on 2 shared cores (release build): a first look at RL, too short for the
    /// conditions to separate (see the README's results).
    Medium,
    /// The paper's: 800 iterations × 200 trajectories, evaluation on all 1000 states.
    Full,
}

impl From<ScaleArg> for Scale {
    fn from(a: ScaleArg) -> Scale {
        match a {
            ScaleArg::Small => Scale::Small,
            ScaleArg::Medium => Scale::Medium,
            ScaleArg::Full => Scale::Full,
        }
    }
}

/// `--demonstrator`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum DemonstratorArg {
    /// A simulated person who pursues what they see (demonstrators::human, default skill): the stand-in
    /// for the paper's human demonstrators.
    Human,
    /// The privileged reach–grasp–lift–carry controller (succeeds where the expert fails).
    Scripted,
    /// A policy's mean action: the bundled DAPG expert, or `--policy FILE`.
    Expert,
}

impl From<DemonstratorArg> for DemonstratorKind {
    fn from(a: DemonstratorArg) -> DemonstratorKind {
        match a {
            DemonstratorArg::Scripted => DemonstratorKind::Scripted,
            DemonstratorArg::Expert => DemonstratorKind::Expert,
            DemonstratorArg::Human => DemonstratorKind::Human,
        }
    }
}

/// `dexrec experiment ...`.
#[derive(Debug, Subcommand)]
pub enum ExperimentCommand {
    /// The corrective-demonstrations paper's study: the five policies of its Table I and the H1
    /// comparison, trained with DAPG and evaluated at checkpoints (Table III).
    ///
    /// Originals O come from the restrictive space; π0 is trained on 10 and on 20 of them (RL in
    /// the full space); its worst failures on the fixed 1000-state full-space set (seed 0) get
    /// corrective demos C; random extras R come from the full space. Then 30-O, 10-O+20-R,
    /// 10-O+20-C, 20-O+10-R, 20-O+10-C (and 30-O from LeapMotion-like demos) are trained per seed.
    /// Writes table.md, table.csv, curves.svg, manifest.json, states/ and runs/ into -o DIR.
    ///
    /// Scales: small = minutes (4 iterations × 10 trajectories, 20 evaluation states); medium =
    /// 15–40 min on 2 shared cores in a release build (80 × 25, 100 states); full = the paper's
    /// (800 × 200, 1000 states, days on 2 cores). Every scale prints its expected wall time, from a
    /// measured iteration, before training.
    ///
    /// Example: dexrec experiment paper --scale small --seeds 2 -o runs/paper-small
    Paper(PaperArgs),
}

/// `dexrec experiment paper`.
#[derive(Debug, Args)]
pub struct PaperArgs {
    /// Output directory.
    #[arg(short, long)]
    pub out: PathBuf,
    /// How large the study is (the flags below override its numbers).
    #[arg(long, value_enum, default_value = "small")]
    pub scale: ScaleArg,
    /// Training seeds per policy (seed, seed + 1, …); demonstrations are shared by all seeds.
    #[arg(long, default_value_t = 1)]
    pub seeds: usize,
    /// First training seed (hand_dapg's default is 123).
    #[arg(long, default_value_t = 123)]
    pub seed: u64,
    /// Seed of the demonstration states (O: restrictive, R: full) and of the sensor noise.
    #[arg(long, default_value_t = 1)]
    pub demo_seed: u64,
    /// Who demonstrates: a simulated person, the scripted controller, or an expert policy.
    #[arg(long, value_enum, default_value = "human")]
    pub demonstrator: DemonstratorArg,
    /// Expert policy file (dapg-gaussian-mlp-v1) for --demonstrator expert [default: the
    /// bundled DAPG relocate expert].
    #[arg(long)]
    pub policy: Option<PathBuf>,
    /// LeapMotion-like noise level of the H1 demos: low, medium or high.
    #[arg(long, default_value = "medium")]
    pub noise: String,
    /// Skip the H1 comparison (clean vs LeapMotion-like demos).
    #[arg(long)]
    pub no_h1: bool,
    /// RL iterations per policy.
    #[arg(long)]
    pub iterations: Option<usize>,
    /// RL iterations of π0 (default: as --iterations, as the paper).
    #[arg(long)]
    pub pi0_iterations: Option<usize>,
    /// Trajectories per iteration.
    #[arg(long)]
    pub traj_per_iter: Option<usize>,
    /// Behaviour-cloning epochs before RL (hand_dapg: 5).
    #[arg(long)]
    pub bc_epochs: Option<usize>,
    /// Steps per simulated demonstration (default: the task's 200, 2 s). hand_dapg's human demos
    /// run longer than the task (about 400 steps on average); with 400 the person keeps holding
    /// the ball at the target, or has time to grasp again, until its 4 s recording stops.
    /// Training and evaluation episodes stay 200 steps.
    #[arg(long)]
    pub demo_steps: Option<usize>,
    /// Evaluation states: the first N of the 1000-state full-space set.
    #[arg(long)]
    pub eval_states: Option<usize>,
    /// Evaluate (and checkpoint) every N iterations: the points of the curves.
    #[arg(long)]
    pub eval_every: Option<usize>,
    /// Table columns: iterations, comma-separated, multiples of --eval-every (default: the
    /// quarters of --iterations, as 200,400,600,800 of 800).
    #[arg(long, value_delimiter = ',')]
    pub checkpoints: Option<Vec<usize>>,
    /// Worker threads (default: all cores). Results do not depend on it.
    #[arg(long)]
    pub threads: Option<usize>,
    /// `--nice`.
    #[command(flatten)]
    pub nice: super::priority::NiceArgs,
    /// Continue the study in -o DIR: finished runs are read back, unfinished ones resume from
    /// their latest checkpoint. The estimate then also says how much of the plan remains, at the
    /// probe's pace and at the pace the checkpointed runs logged on this --threads (with
    /// --dry-run: how long a resume would take).
    #[arg(long)]
    pub resume: bool,
    /// Record the originals, measure one iteration, print the plan and its expected time; train nothing.
    #[arg(long)]
    pub dry_run: bool,
    /// Train on a daemon's worker pool instead of in this process: demos are uploaded, each run
    /// is a job (POST /api/jobs) that `dexrec serve --workers N` or `dexrec worker` processes
    /// train; results are downloaded into runs/. The numbers equal an in-process run's.
    #[arg(long, conflicts_with = "nats")]
    pub server: Option<String>,
    /// Train on the workers of a NATS JetStream cluster instead (`dexrec worker --nats URL` on
    /// any machine): demos go to the cluster's store, each run is a job on its queue.
    #[command(flatten)]
    pub nats: super::nats::NatsArgs,
    /// The daemon's access token (with --server).
    #[arg(long, env = "DEXREC_TOKEN")]
    pub token: Option<String>,
    /// Seconds between polls of a pool job's state (with --server or --nats).
    #[arg(long, default_value_t = 2.0)]
    pub poll_s: f64,
    /// Print the summary as one JSON object.
    #[arg(long)]
    pub json: bool,
}
