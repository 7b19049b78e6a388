//! The `dexrec` binary's library: command-line definitions and the commands behind them.
//!
//! The binary (`main.rs`) only parses flags, sets up logging and calls [`cmd::run`]; tests call
//! the same functions or run the built binary.
//!
//! # Layout
//!
//! - [`cli`]: the `clap` definitions (flags, help text).
//! - [`cmd`]: one module per subcommand.

pub mod cli;
pub mod cmd;
pub mod daemon;
