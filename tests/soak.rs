//! Soak: one hour of simulated `case2-faults` (`vcan-sim`: dropped, duplicated,
//! late, stuck and corrupted frames, encoder error flags, accelerometer overloads) through the
//! gateway core in-process (`hodo_core::drive::feed_frame`, as live and replay).
//!
//! Checked:
//! - frames in = frames classified (`FrameStats::total`), at the end and at every minute;
//! - no lost sample and no drift in the cycle count: every sample closes a cycle (measured:
//!   3,600,000 cycles for 3,600,000 samples with seed 11; a corrupted frame once cost up to
//!   127 samples by moving the counter reference ahead, 0.45 % of the hour, until the core's
//!   counter plausibility rule, `hodo_core` crate doc, "implausible counter"), every simulated
//!   minute closes 60,000 cycles give or take the one across its boundary, and the
//!   `CycleCounter` of the last `GatewayStatus` is the core's count of cycles (mod 2^32);
//! - no estimator reset: the faults give invalid or missing samples (counted, and the joint's
//!   estimates invalid meanwhile), never a non-finite estimator output, so
//!   `estimator_resets` stays 0; the gaps in the cycle sequence (`cycle_gaps`, after which the
//!   estimator re-primes) are at most the faults that break a sample sequence (dropped, late,
//!   stuck, corrupted).
//!
//! Length: 3600 s simulated when `HODO_FULL_LENGTH=1` (`scripts/test-all` runs
//! `HODO_FULL_LENGTH=1 cargo test --workspace --test soak` in the test build it has just
//! made); otherwise (the workspace test run) 60 s.
#![allow(clippy::expect_used, clippy::unwrap_used, clippy::panic)]

use hodo_testkit::gateway as testkit;

use hodo_core::drive::{feed_frame, flush_cycles};
use hodo_core::Gateway;
use hodo_gateway::config::load_validated;
use vcan_sim::{Scenario, SimOptions, Simulator};

#[test]
fn soak_one_hour_of_case2_faults() {
    let v = load_validated(None).expect("the embedded default config validates");
    let mut gw = Gateway::new(&v.params);
    let sc = Scenario::builtin("case2-faults").expect("case2-faults");
    let opts = SimOptions {
        sensor_iface: v.sensors_iface,
        gateway_iface: v.gateway_iface,
        ..SimOptions::default()
    };
    let mut sim = Simulator::with_options(&sc, 11, opts).expect("sim");
    let status = testkit::gateway_message("GatewayStatus");
    let cycle_sig = status.signal("CycleCounter").unwrap();
    let mut frames = Vec::with_capacity(64);
    let (mut fed, mut outputs, mut empty_samples) = (0u64, 0u64, 0u64);
    let mut last_status_cycles: Option<i64> = None;
    // Cycles closed in each simulated minute.
    let (mut per_minute, mut cycles_before) = (Vec::new(), 0u64);
    let soak_s: u64 = if testkit::full_length() { 3600 } else { 60 };
    let samples = soak_s * 1000;
    let started = std::time::Instant::now();
    for k in 0..samples {
        frames.clear();
        sim.step(&mut frames);
        frames.sort_by_key(|f: &hodo_can::frame::TimedFrame| f.time);
        if frames.is_empty() {
            empty_samples += 1;
        }
        for f in &frames {
            feed_frame(&mut gw, f, |o| {
                outputs += 1;
                if o.frame.id() == status.id {
                    last_status_cycles = status.decode_raw(&o.frame, cycle_sig).unwrap();
                }
            });
        }
        fed += frames.len() as u64;
        if k % 60_000 == 59_999 {
            assert_eq!(gw.stats().frames.total(), fed, "at {} s", (k + 1) / 1000);
            per_minute.push(gw.stats().cycles - cycles_before);
            cycles_before = gw.stats().cycles;
        }
    }
    // The status frame reports the cycles closed before it; compare before the final flush.
    let cycles_at_status = gw.stats().cycles;
    flush_cycles(&mut gw, |_| outputs += 1);
    let wall = started.elapsed().as_secs_f64();
    let st = gw.stats();
    let s = st.frames;
    let sim_stats = sim.stats();
    println!(
        "soak: {soak_s} s of case2-faults simulated in {wall:.1} s wall; {fed} frames in, {} classified: \
         used {} unknown_id {} wrong_length {} counter_gap {} duplicate {} late {} invalid_value {} error {}",
        s.total(), s.used, s.unknown_id, s.wrong_length, s.counter_gap, s.duplicate, s.late,
        s.invalid_value, s.error_frame
    );
    println!(
        "soak: {samples} samples, {} cycles (incomplete {}, gaps {}), estimator resets {}, {outputs} outputs, {} status; \
         faults injected: {} dropped, {} duplicated, {} late, {} stuck, {} corrupted, {} encoder errors, {} overloads",
        st.cycles, st.cycles_incomplete, st.cycle_gaps, st.estimator_resets, st.status_frames,
        sim_stats.dropped, sim_stats.duplicated, sim_stats.late, sim_stats.stuck,
        sim_stats.corrupted, sim_stats.encoder_errors, sim_stats.overloads
    );
    assert_eq!(s.total(), fed, "frames in = frames classified");
    assert!(sim_stats.dropped > 0 && sim_stats.duplicated > 0 && sim_stats.corrupted > 0);
    let (lo, hi) = (
        per_minute.iter().min().copied().unwrap_or(0),
        per_minute.iter().max().copied().unwrap_or(0),
    );
    println!(
        "soak: cycles per simulated minute: min {lo} max {hi} (60000 samples each); {} samples without any frame",
        empty_samples
    );
    assert!(st.cycles <= samples, "never more cycles than samples");
    // Every sample closes its cycle: a dropped, late, duplicated, stuck or corrupted frame costs
    // at most its own sample's completeness, never the sample. The bound allows for a corrupted
    // counter that lands, within the plausibility window, on a sample not yet open (the frames
    // of the sample it skips would be late); measured: 0 lost over the hour with seed 11.
    let lost_allowed = (samples / 100_000).max(1);
    assert!(
        samples - st.cycles <= lost_allowed,
        "{} of {samples} samples closed no cycle",
        samples - st.cycles
    );
    assert!(st.cycle_gaps <= lost_allowed, "{} gaps", st.cycle_gaps);
    // No drift: every minute closes its 60,000 cycles, give or take the cycle that closes
    // across a minute's boundary and the losses allowed above.
    for (m, &c) in per_minute.iter().enumerate() {
        assert!(
            c.abs_diff(60_000) <= 1 + lost_allowed,
            "minute {m}: {c} cycles"
        );
    }
    // The status at the last 10 ms boundary counts the cycles closed up to then: at most the
    // cycles of one status period (10) behind the count before the flush.
    let reported = last_status_cycles.expect("status frames") as u64;
    let behind = (cycles_at_status % (1 << 32)).wrapping_sub(reported);
    assert!(
        behind <= 10,
        "status CycleCounter {reported} vs {cycles_at_status} cycles"
    );
    assert_eq!(st.estimator_resets, 0, "no estimator reset");
    // A gap in the cycle sequence (the estimator re-primes) comes from a fault that breaks a
    // sensor's sample sequence: a dropped, late, stuck or corrupted frame (measured: 959 gaps
    // for 68,000 such faults).
    let sequence_faults =
        sim_stats.dropped + sim_stats.late + sim_stats.stuck + sim_stats.corrupted;
    assert!(
        st.cycle_gaps <= sequence_faults,
        "{} gaps but only {sequence_faults} faults that break a sample sequence",
        st.cycle_gaps
    );
    assert_eq!(sim_stats.frames_lost, 0);
}
