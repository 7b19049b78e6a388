//! `dexrec export --format dapg`: episode MCAP files (and DAPG pickles, passed through) → one
//! hand_dapg demo pickle.

use anyhow::Context;
use recordings::{read_demo_file, write_dapg_pickle_file};

use crate::cli::ExportArgs;

/// Runs the command.
pub fn run(args: &ExportArgs) -> anyhow::Result<()> {
    anyhow::ensure!(args.format == "dapg", "unknown --format `{}`: only `dapg` is supported", args.format);
    let mut demos = Vec::new();
    for p in &args.episodes {
        demos.extend(read_demo_file(p).with_context(|| format!("reading {}", p.display()))?);
    }
    let bytes = write_dapg_pickle_file(&demos, &args.output)?;
    let steps: usize = demos.iter().map(|d| d.len()).sum();
    tracing::info!(demos = demos.len(), steps, bytes, "wrote {}", args.output.display());
    Ok(())
}
