//! `dexrec collect`: simulated demonstrations recorded into the store.

use clap::Args;

/// `dexrec collect`.
#[derive(Debug, Args)]
pub struct CollectArgs {
    /// Episodes to record.
    #[arg(long)]
    pub n: usize,
}

/// Runs the command.
pub fn run(_args: &CollectArgs) -> anyhow::Result<()> {
    anyhow::bail!("dexrec collect is not implemented yet")
}
