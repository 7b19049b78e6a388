//! The `dexrec` binary: everything is [`dexrec::main`] (the end-to-end tests build the same entry
//! point as their `dexrec-e2e` binary).

fn main() -> std::process::ExitCode {
    dexrec::main()
}
