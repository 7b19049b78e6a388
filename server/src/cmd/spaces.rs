//! `dexrec spaces sample`: initial states as a JSON array.

use std::path::Path;

use sim::{InitSpace, save_init_states};

/// Samples `n` states of `space` from `seed`; writes them to `output` or stdout.
pub fn sample(space: InitSpace, n: usize, seed: u64, output: Option<&Path>) -> anyhow::Result<()> {
    let states = space.sample_n(n, seed);
    match output {
        Some(path) => {
            save_init_states(path, &states)?;
            tracing::info!(path = %path.display(), n, space = space.name(), seed, "wrote initial states");
        }
        None => println!("{}", serde_json::to_string_pretty(&states)?),
    }
    Ok(())
}
