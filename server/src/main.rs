//! The `dexrec` binary: everything is [`dexrec::main`] (the end-to-end tests build the same entry
//! point as their `dexrec-e2e` binary).

/// Counts allocations per thread, so the real-time loop can report that its ticks make none.
#[global_allocator]
static ALLOC: dexrec::CountingAlloc = dexrec::CountingAlloc;

fn main() -> std::process::ExitCode {
    dexrec::main()
}
