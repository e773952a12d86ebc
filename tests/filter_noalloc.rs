//! The per-sample path (`SosFilter::step`, `process_in_place`, `reset`, `set_steady_state`,
//! `is_finite`) does not allocate (counting global allocator, armed only around the calls).

#![allow(clippy::unwrap_used, clippy::expect_used)]

use hodo_gateway::filter::{SosCoeffs, SosFilter, MAX_ORDER};
use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::sync::atomic::{AtomicUsize, Ordering};

struct Counting;
static ALLOCS: AtomicUsize = AtomicUsize::new(0);
thread_local! {
    static ARMED: Cell<bool> = const { Cell::new(false) };
}

// SAFETY: forwards to the system allocator; only counts.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, l: Layout) -> *mut u8 {
        if ARMED.with(|a| a.get()) {
            ALLOCS.fetch_add(1, Ordering::Relaxed);
        }
        // SAFETY: same contract as ours.
        unsafe { System.alloc(l) }
    }
    unsafe fn dealloc(&self, p: *mut u8, l: Layout) {
        // SAFETY: same contract as ours.
        unsafe { System.dealloc(p, l) }
    }
}

#[global_allocator]
static A: Counting = Counting;

fn armed<R>(f: impl FnOnce() -> R) -> (R, usize) {
    let before = ALLOCS.load(Ordering::Relaxed);
    ARMED.with(|a| a.set(true));
    let r = f();
    ARMED.with(|a| a.set(false));
    (r, ALLOCS.load(Ordering::Relaxed) - before)
}

#[test]
fn per_sample_filtering_does_not_allocate() {
    let mut block = vec![0.25_f64; 256];
    for order in 1..=MAX_ORDER {
        let c = SosCoeffs::butterworth_lowpass(order, 50.0, 1000.0).unwrap();
        let mut f = SosFilter::new(c);
        let (sum, n) = armed(|| {
            let mut s = 0.0;
            for i in 0..2000 {
                s += f.step(if i % 3 == 0 { 1.0 } else { -0.5 });
            }
            f.process_in_place(&mut block);
            s += f64::from(u8::from(f.is_finite()));
            f.reset();
            f.set_steady_state(2.0);
            s + f.step(f64::NAN)
        });
        assert!(sum.is_nan());
        assert_eq!(n, 0, "order {order}: {n} allocations on the per-sample path");
    }
    // The counter does count (the test can fail).
    let (v, n) = armed(|| vec![1.0_f64; 8]);
    assert_eq!(v.len(), 8);
    assert!(n >= 1);
}
