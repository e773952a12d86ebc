//! A counting global allocator for the no-allocation tests. A test binary installs it with
//!
//! ```text
//! #[global_allocator]
//! static A: hodo_testkit::alloc::Counting = hodo_testkit::alloc::Counting;
//! ```
//!
//! It forwards to the system allocator and counts allocations made on a thread while that
//! thread is armed (`ARMED`), in a per-thread counter, so neither the test harness's own
//! threads nor another armed test running in parallel disturb the count.

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;

/// The allocator (it counts only once a binary installs it as its `#[global_allocator]`).
#[derive(Debug)]
pub struct Counting;

thread_local! {
    /// Whether allocations on this thread are counted.
    pub static ARMED: Cell<bool> = const { Cell::new(false) };
    /// Allocations counted on this thread while armed.
    pub static ALLOCS: Cell<usize> = const { Cell::new(0) };
}

// SAFETY: forwards to the system allocator; only counts.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, l: Layout) -> *mut u8 {
        if ARMED.with(|a| a.get()) {
            ALLOCS.with(|n| n.set(n.get() + 1));
        }
        // SAFETY: same contract as ours.
        unsafe { System.alloc(l) }
    }
    unsafe fn dealloc(&self, p: *mut u8, l: Layout) {
        // SAFETY: same contract as ours.
        unsafe { System.dealloc(p, l) }
    }
}

/// Run `f` armed; returns its result and the number of allocations it made on this thread.
pub fn armed<R>(f: impl FnOnce() -> R) -> (R, usize) {
    let before = ALLOCS.with(|n| n.get());
    ARMED.with(|a| a.set(true));
    let r = f();
    ARMED.with(|a| a.set(false));
    (r, ALLOCS.with(|n| n.get()) - before)
}

/// Allocations counted on this thread so far.
pub fn count() -> usize {
    ALLOCS.with(|n| n.get())
}

/// Reset this thread's count.
pub fn reset() {
    ALLOCS.with(|n| n.set(0));
}
