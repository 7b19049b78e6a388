//! `dexrec-e2e`: the `dexrec` command line, built inside the end-to-end test package so its tests
//! can run it as a process (Cargo hands integration tests only their own package's binaries).

/// Counts allocations per thread, so the real-time loop can report that its ticks make none.
#[global_allocator]
static ALLOC: dexrec::CountingAlloc = dexrec::CountingAlloc;

fn main() -> std::process::ExitCode {
    dexrec::main()
}
