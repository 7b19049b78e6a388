//! `dexrec worker`: claims training jobs from a daemon under a lease and runs them.

use clap::Args;

/// `dexrec worker`.
#[derive(Debug, Args)]
pub struct WorkerArgs {
    /// Daemon base URL, e.g. http://127.0.0.1:8080.
    #[arg(long)]
    pub server: String,
    /// The daemon's access token.
    #[arg(long, env = "DEXREC_TOKEN")]
    pub token: String,
}

/// Runs the command.
pub fn run(_args: &WorkerArgs) -> anyhow::Result<()> {
    anyhow::bail!("dexrec worker is not implemented yet")
}
