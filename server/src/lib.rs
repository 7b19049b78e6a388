//! The `dexrec` binary's library: command-line definitions and the commands behind them.
//!
//! The binary (`main.rs`) calls [`main`], which parses flags, sets up logging and calls
//! [`cmd::run`]; the end-to-end tests (the workspace's `tests/`) run the same [`main`] as their
//! `dexrec-e2e` binary.
//!
//! # Layout
//!
//! - [`cli`]: the `clap` definitions (flags, help text).
//! - [`cmd`]: one module per subcommand.

pub mod cli;
pub mod cmd;
pub mod daemon;

use std::io::IsTerminal;

use clap::Parser;
use tracing_subscriber::EnvFilter;

/// The `dexrec` command line: parse flags, set up logging (stderr; `--log` or `RUST_LOG`), run
/// the command, report an error with its causes.
pub fn main() -> std::process::ExitCode {
    let cli = cli::Cli::parse();
    let filter = EnvFilter::try_from_default_env().unwrap_or_else(|_| EnvFilter::new(&cli.log));
    tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_writer(std::io::stderr)
        .with_target(false)
        .with_ansi(std::io::stderr().is_terminal())
        .init();
    match cmd::run(cli.command) {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e:#}");
            std::process::ExitCode::FAILURE
        }
    }
}
