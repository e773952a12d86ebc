//! The real pipeline across whole lost samples: the simulator's `case1` frames through the core,
//! with samples removed entirely (no frame of them reaches the gateway).
//! - 2 samples lost (≤ `MAX_BRIDGE_SAMPLES`): bridged. The velocity is differenced over the 3
//!   elapsed periods and the observers catch up, so the first cycle after the gap is valid, its
//!   raw HODO differs from a gap-free run of the same seed by less than its own error, the
//!   filtered HODO does not ring, and the run rejoins the gap-free one.
//! - 6 samples lost (more than the bridge): the cycle after the gap must not compute a velocity
//!   or an observer step across it as if it were one period: its HODO estimate is invalid, its
//!   torque (which needs only this cycle's encoders) is valid, and from the next cycle on
//!   everything is valid again and tracks the truth as well as before the gap.

use hodo_can::frame::TimedFrame;
use hodo_core::drive::feed_frame;
use hodo_core::Gateway;
use hodo_estimation::sensors::MAX_BRIDGE_SAMPLES;
use hodo_gateway::config::{GatewayConfig, DEFAULT_CONFIG_ORIGIN};

use hodo_testkit::pinned;
use vcan_sim::{Scenario, Simulator};

const SHORT: std::ops::Range<u64> = 1000..1002;
const LONG: std::ops::Range<u64> = 1500..1506;
/// The value signals of `Joint2_Estimates` compared with the gap-free run.
const VALUES: [&str; 7] = {
    let v = hodo_testkit::gateway::ESTIMATE_VALUES;
    [v[0], v[1], v[2], v[3], v[4], v[5], v[6]]
};

#[test]
fn lost_samples_are_bridged_when_few_and_reprime_when_many() {
    assert!(
        SHORT.end - SHORT.start <= u64::from(MAX_BRIDGE_SAMPLES)
            && LONG.end - LONG.start > u64::from(MAX_BRIDGE_SAMPLES)
    );
    // The default config with the estimator pinned (gains, filters, options of
    // `support/pinned.rs`; accelerometers without gravity compensation): the bounds below were
    // measured with it and must not move with the defaults.
    let mut c = GatewayConfig::embedded_default().expect("default config");
    c.estimator = Some(pinned::pinned_estimator(false));
    let v = c.validate(DEFAULT_CONFIG_ORIGIN).expect("pinned config");
    let params = v.params.clone();
    let mut gw = Gateway::new(&params);
    // The same seed without a gap: the reference the bridged cycles are compared with.
    let mut gw_ref = Gateway::new(&params);
    let mut sim = Simulator::new(&Scenario::builtin("case1").expect("case1"), 3).expect("sim");
    let msg = v
        .gateway_db
        .message_by_name("Joint2_Estimates")
        .expect("Joint2_Estimates");
    let sig = |f: &TimedFrame, name: &str| {
        msg.decode_signal(&f.frame, msg.signal(name).expect("signal"))
            .expect("decodes")
            .expect("present")
    };
    // (HodoValid, TorqueValid, HodoAccelRaw, HodoAccel) per Joint2_Estimates frame, one per kept sample.
    let mut rows = Vec::new();
    let mut truths = Vec::new();
    let mut frames = Vec::new();
    let mut kept = Vec::new(); // sample index of each cycle the gateway saw
    let mut ref_rows = Vec::new(); // VALUES of the gap-free run, per sample
    let mut gap_rows = Vec::new(); // VALUES of the run with gaps, per kept sample
    for k in 0..2000u64 {
        frames.clear();
        let truth = sim.step(&mut frames);
        frames.sort_by_key(|f| f.time);
        for f in &frames {
            feed_frame(&mut gw_ref, f, |o| {
                if o.frame.id() == msg.id {
                    ref_rows.push(VALUES.map(|n| sig(&o, n)));
                }
            });
        }
        if SHORT.contains(&k) || LONG.contains(&k) {
            continue;
        }
        truths.push(truth);
        kept.push(k);
        for f in &frames {
            feed_frame(&mut gw, f, |o| {
                if o.frame.id() == msg.id {
                    rows.push((
                        sig(&o, "HodoValid"),
                        sig(&o, "TorqueValid"),
                        sig(&o, "HodoAccelRaw"),
                        sig(&o, "HodoAccel"),
                    ));
                    gap_rows.push(VALUES.map(|n| sig(&o, n)));
                }
            });
        }
    }
    assert_eq!(gw.stats().cycle_gaps, 2, "{}", gw.stats());
    assert!(
        rows.len() + 1 >= kept.len(),
        "one Joint2_Estimates per kept sample (the last may still be open)"
    );
    let err = |i: usize| rows[i].2 - truths[i].ddq[1];
    let rms = |r: std::ops::Range<usize>| {
        let n = r.len() as f64;
        (r.map(|i| err(i).powi(2)).sum::<f64>() / n).sqrt()
    };
    let at = |k: u64| kept.iter().position(|&x| x == k).expect("kept sample");

    // Filtered HODO: RMS error against the truth over a window.
    let frms = |r: std::ops::Range<usize>| {
        let n = r.len() as f64;
        (r.map(|i| (rows[i].3 - truths[i].ddq[1]).powi(2))
            .sum::<f64>()
            / n)
            .sqrt()
    };

    // Short gap: valid at once, no kick (raw or after the Butterworth, whose ring-down from a
    // kick would last ≈ 30 cycles).
    let s = at(SHORT.end);
    let noise = rms(s - 400..s);
    assert!(
        rows[s - 1].0 == 1.0 && rows[s].0 == 1.0 && rows[s].1 == 1.0,
        "bridged: valid across the short gap: {:?}",
        &rows[s - 1..=s]
    );
    println!(
        "short gap: raw HODO error right after {:.3}, RMS before {noise:.3} rad/s^2",
        err(s)
    );
    // Against the gap-free run of the same seed (identical up to the gap): the two lost samples
    // cost less than the estimate's own error. The catch-up steps run on the first good cycle's
    // measurements, not the lost ones, so the bridged cycles differ from the gap-free run, but
    // the raw HODO by less than its error RMS (`noise`) over the 40 cycles after the gap.
    let max_diff = |c: usize, w: std::ops::Range<usize>| {
        w.map(|i| (gap_rows[i][c] - ref_rows[kept[i] as usize][c]).abs())
            .fold(0.0, f64::max)
    };
    assert_eq!(ref_rows.len(), 2000);
    for (c, name) in VALUES.iter().enumerate() {
        println!(
            "short gap vs the gap-free run: {name} max |diff| 400 before {:.4}, 40 after {:.4}, 41..400 after {:.4}",
            max_diff(c, s - 400..s),
            max_diff(c, s..s + 40),
            max_diff(c, s + 40..s + 400)
        );
        assert_eq!(max_diff(c, 0..s), 0.0, "{name}: identical before the gap");
    }
    assert!(
        max_diff(0, s..s + 40) < noise,
        "kick after the bridged gap: raw HODO {} from the gap-free run (error RMS {noise})",
        max_diff(0, s..s + 40)
    );
    // Once the transient has passed (40 cycles, the Butterworth's ring-down), the bridged run
    // rejoins the gap-free one because the observers' clocks stayed aligned: measured (seed 3,
    // deterministic) 0.028 rad/s² filtered HODO and 0.0002 N·m external torque; without the
    // catch-up steps (clocks 2 ms behind) 0.075 and 0.0010. Bounds: 1.5× the measured values.
    for (c, measured) in [(1, 0.0284), (6, 0.0002)] {
        let d = max_diff(c, s + 40..s + 400);
        assert!(
            d < 1.5 * measured,
            "{}: {d} from the gap-free run 41..400 cycles after the bridged gap",
            VALUES[c]
        );
    }
    let (f_before, f_after) = (frms(s - 200..s), frms(s..s + 40));
    println!("short gap: filtered HODO RMS error 200 cycles before {f_before:.3}, 40 after {f_after:.3} rad/s^2");
    // What remains is the observers' small transient after catching up on one measurement
    // (≈ 1.9 rad/s² peak after the filter here); re-priming instead, or holding a raw noise
    // sample in the filter, rings several times larger.
    assert!(
        f_after < 2.5 * f_before.max(0.05),
        "filtered HODO rings after the bridged gap: {f_after} vs {f_before}"
    );

    // Long gap: re-primes.
    let l = at(LONG.end);
    assert_eq!(rows[l - 1].0, 1.0, "valid before the gap");
    assert_eq!(
        rows[l].0, 0.0,
        "HODO across the long gap must be invalid (it would span 7 ms as 1 ms)"
    );
    assert_eq!(rows[l].1, 1.0, "torque needs only this cycle's encoders");
    assert!(
        rows[l + 1..].iter().all(|r| r.0 == 1.0 && r.1 == 1.0),
        "valid again from the next cycle on"
    );
    let before = rms(l - 400..l);
    let recovered = rms(l + 1..l + 400);
    println!("long gap: raw HODO RMS error, 400 cycles before: {before:.3}, 400 after: {recovered:.3} rad/s^2");
    assert!(recovered < 1.5 * before, "{recovered} vs {before}");
}
