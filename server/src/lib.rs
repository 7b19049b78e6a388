//! The `dexrec` binary's library: command-line definitions and the commands behind them.
//!
//! The binary (`main.rs`) only parses flags, sets up logging and calls [`cmd::run`]; tests call
//! the same functions or run the built binary.
//!
//! # Layout
//!
//! - [`cli`]: the `clap` definitions (flags, help text).
//! - [`cmd`]: one module per subcommand.
//! - [`source`]: hand sources (LeapC device behind the `leap` feature, MCAP replay).
//! - [`headless`]: the pipeline on a recording without server or pacing.
//! - [`clock`]: host monotonic and wall time.
//! - [`experiment`]: studies run end to end (the paper's Table III).

pub mod cli;
pub mod clock;
pub mod cmd;
pub mod daemon;
pub mod experiment;
pub mod headless;
pub mod source;
