//! `dexrec experiment`: studies run end to end.

use clap::Subcommand;

/// `dexrec experiment ...`.
#[derive(Debug, Subcommand)]
pub enum ExperimentCommand {
    /// The corrective-demonstrations paper's study (Table I policies, Table III).
    Paper,
}

/// Runs the command.
pub fn run(_command: ExperimentCommand) -> anyhow::Result<()> {
    anyhow::bail!("dexrec experiment is not implemented yet")
}
