//! The per-sample path (`SosFilter::step`, `process_in_place`, `reset`, `set_steady_state`,
//! `is_finite`) does not allocate (counting global allocator, armed only around the calls).

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use hodo_estimation::filter::{SosCoeffs, SosFilter, MAX_ORDER};

#[global_allocator]
static A: hodo_testkit::alloc::Counting = hodo_testkit::alloc::Counting;
use counting_alloc::armed;
use hodo_testkit::alloc as counting_alloc;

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
        assert_eq!(
            n, 0,
            "order {order}: {n} allocations on the per-sample path"
        );
    }
    // The counter does count (the test can fail).
    let (v, n) = armed(|| vec![1.0_f64; 8]);
    assert_eq!(v.len(), 8);
    assert!(n >= 1);
}
