//! Studies run end to end: the corrective-demonstrations paper's Table I policies and its
//! clean-versus-LeapMotion comparison (H1), from simulated demonstrators to tables and plots.
//!
//! This crate owns the study's plan and bookkeeping: which demonstrations, which runs, in which
//! order, and what the tables say. It trains through `train` (in this process) or through a
//! daemon's worker pool (`jobs::Client`); it owns no command line (the `dexrec experiment`
//! subcommand resolves flags into a [`plan::Plan`]) and no store.
//!
//! # Layout
//!
//! - [`plan`]: [`plan::Plan`], every number of a study (scales `small` / `medium` / `full`, the
//!   Table I policies, the initial-state sets), checked before work starts; the paper's figures.
//! - [`demos`]: demonstration sets recorded with `demonstrators::demonstrate` (scripted or expert;
//!   clean or LeapMotion-like through the retargeter); [`demo_sets`]: [`demo_sets::DemoSets`],
//!   the sets of one study (O, R, LeapMotion-like O, C) and which of them each policy trains on.
//! - [`run`]: [`run::RunJob`] and [`run::Executor`] (one DAPG run, in-process or elsewhere), and
//!   reading evaluations back out of a run's log; [`pool`]: [`pool::Pool`], the same runs as jobs
//!   on a daemon's worker pool.
//! - [`study`]: [`study::run`], the study in the paper's order, step by step; [`resume`]: where
//!   each run lives and what a `--resume` still has to do; [`pace`]: the iteration times its
//!   checkpoints logged, which price it; [`estimate`]: [`estimate::Estimate`], the measured cost
//!   of the plan and of what is left, printed before training.
//! - [`failures`]: π0's failure search, its worst episodes as Condition A's corrective states.
//! - [`manifest`]: [`manifest::Manifest`], `manifest.json`; [`choices`]: how the study fills the
//!   paper's gaps, as the manifest records them.
//! - [`table`]: `table.md` and `table.csv`; [`plot`]: `curves.svg`.
//! - [`compare`]: the paper's pairwise comparisons with intervals, tests and verdicts.
//! - [`stats`]: confidence intervals over seeds and the paired permutation test over states.
//! - [`error`]: [`StudyError`], why a study stopped.
#![deny(missing_docs)]

pub mod choices;
pub mod compare;
pub mod demo_sets;
pub mod demos;
pub mod error;
pub mod estimate;
pub mod failures;
pub mod manifest;
pub mod pace;
pub mod plan;
pub mod plot;
pub mod pool;
pub mod resume;
pub mod run;
pub mod stats;
pub mod study;
pub mod table;

pub use error::StudyError;
