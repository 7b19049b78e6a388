//! `dexrec export --format dapg`: episode MCAP files → one hand_dapg demo pickle.

use anyhow::Context;
use recordings::{EpisodeReader, demos_from_episodes, write_dapg_pickle_file};

use crate::cli::ExportArgs;

/// Runs the command.
pub fn run(args: &ExportArgs) -> anyhow::Result<()> {
    anyhow::ensure!(args.format == "dapg", "unknown --format `{}`: only `dapg` is supported", args.format);
    let episodes = args
        .episodes
        .iter()
        .map(|p| EpisodeReader::open(p).with_context(|| format!("reading {}", p.display())))
        .collect::<anyhow::Result<Vec<_>>>()?;
    let demos = demos_from_episodes(&episodes)?;
    let bytes = write_dapg_pickle_file(&demos, &args.output)?;
    let steps: usize = demos.iter().map(|d| d.len()).sum();
    tracing::info!(demos = demos.len(), steps, bytes, "wrote {}", args.output.display());
    Ok(())
}
