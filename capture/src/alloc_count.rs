//! Counting heap allocations per thread, so the loop can show that its ticks allocate nothing.
//!
//! [`CountingAlloc`] wraps the system allocator and counts, per thread, every allocation
//! (`alloc`, `alloc_zeroed`, and `realloc`, which may move). A binary opts in with
//! `#[global_allocator] static A: CountingAlloc = CountingAlloc;` (the `dexrec` binary does);
//! [`thread_allocs`] then reads the calling thread's count, and the loop puts the difference
//! across each tick's work into its [`crate::loop_stats::TickSample`]. Without the allocator
//! installed the counts stay `None`.
//!
//! The counter is a `const`-initialised thread-local `Cell` without a destructor: reading or
//! bumping it never allocates, locks or registers anything, so it is safe inside the allocator.

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::sync::atomic::{AtomicBool, Ordering};

thread_local! {
    static ALLOCS: Cell<u64> = const { Cell::new(0) };
}

/// Set by the first allocation through [`CountingAlloc`]: counts mean something.
static INSTALLED: AtomicBool = AtomicBool::new(false);

/// The system allocator, counting allocations per thread.
#[derive(Debug, Default, Clone, Copy)]
pub struct CountingAlloc;

fn count() {
    let _ = ALLOCS.try_with(|c| c.set(c.get() + 1));
    if !INSTALLED.load(Ordering::Relaxed) {
        INSTALLED.store(true, Ordering::Relaxed);
    }
}

// SAFETY: every call is forwarded unchanged to `System`; counting touches only a thread-local
// `Cell` and an atomic flag.
unsafe impl GlobalAlloc for CountingAlloc {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        count();
        // SAFETY: the caller upholds `GlobalAlloc::alloc`'s contract, which `System` shares.
        unsafe { System.alloc(layout) }
    }

    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        count();
        // SAFETY: as for `alloc`.
        unsafe { System.alloc_zeroed(layout) }
    }

    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: `ptr` came from `System` through this allocator, with this layout.
        unsafe { System.dealloc(ptr, layout) }
    }

    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        count();
        // SAFETY: as for `dealloc`; `new_size` is the caller's, checked by its contract.
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

/// Allocations made so far by the calling thread, or `None` when [`CountingAlloc`] is not the
/// global allocator.
pub fn thread_allocs() -> Option<u64> {
    if INSTALLED.load(Ordering::Relaxed) { ALLOCS.try_with(Cell::get).ok() } else { None }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[global_allocator]
    static COUNTING: CountingAlloc = CountingAlloc;

    #[test]
    fn each_thread_counts_its_own_allocations() {
        let before = thread_allocs().expect("the counting allocator is installed in this test binary");
        let v: Vec<u64> = Vec::with_capacity(16);
        let grown = v.iter().copied().chain([1, 2, 3]).collect::<Vec<_>>();
        let after = thread_allocs().unwrap();
        assert_eq!(after - before, 2, "two vectors allocated once each");
        // Another thread's allocations do not show here.
        std::thread::spawn(|| (0..100u64).map(|i| vec![i; 4]).collect::<Vec<_>>().len()).join().unwrap();
        let spawned = thread_allocs().unwrap() - after;
        assert!(spawned < 20, "spawning counts a few allocations here, not the child's 100: {spawned}");
        let quiet = thread_allocs().unwrap();
        let sum: u64 = grown.iter().sum::<u64>() + v.len() as u64;
        assert_eq!((thread_allocs().unwrap() - quiet, sum), (0, 6), "arithmetic allocates nothing");
    }
}
