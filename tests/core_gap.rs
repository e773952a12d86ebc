//! The real pipeline across whole lost samples: the simulator's `case1` frames through the core,
//! with 5 samples removed entirely. The cycle after the gap must not compute a velocity or an
//! observer step across it: its HODO/SOSML/momentum estimates are invalid, its torque (which
//! needs only this cycle's encoders) is valid, and from the next cycle on everything is valid
//! again and tracks the truth as well as before the gap.

use hodo_gateway::config::load_validated;
use hodo_gateway::core::{Gateway, GatewayParams};
use hodo_gateway::frame::TimedFrame;
use hodo_gateway::runtime::feed_frame;
use hodo_gateway::sim::{Scenario, Simulator};

const LOST: std::ops::Range<u64> = 1500..1505;

#[test]
fn cycle_after_lost_samples_reprimes_instead_of_spanning_the_gap() {
    let v = load_validated(None).expect("default config");
    let params = GatewayParams::from_validated(&v).expect("params");
    let mut gw = Gateway::new(&params);
    let mut sim = Simulator::new(&Scenario::builtin("case1").expect("case1"), 3).expect("sim");
    let msg = v.gateway_db.message_by_name("Joint2_Estimates").expect("Joint2_Estimates");
    let sig = |f: &TimedFrame, name: &str| msg.decode_signal(&f.frame, msg.signal(name).expect("signal")).expect("decodes").expect("present");
    // (sample index, HodoValid, TorqueValid, HODO raw error vs truth) per Joint2_Estimates frame.
    let mut rows = Vec::new();
    let mut truths = Vec::new();
    let mut frames = Vec::new();
    let mut kept = Vec::new(); // sample index of each cycle the gateway saw
    for k in 0..2000u64 {
        frames.clear();
        let truth = sim.step(&mut frames);
        if LOST.contains(&k) {
            continue;
        }
        truths.push(truth);
        kept.push(k);
        frames.sort_by_key(|f| f.time);
        for f in &frames {
            feed_frame(&mut gw, f, |o| {
                if o.frame.id() == msg.id {
                    rows.push((sig(&o, "HodoValid"), sig(&o, "TorqueValid"), sig(&o, "HodoAccelRaw")));
                }
            });
        }
    }
    assert_eq!(gw.stats().cycle_gaps, 1, "{}", gw.stats());
    let after = kept.iter().position(|&k| k == LOST.end).expect("first sample after the gap");
    assert_eq!(rows.len(), kept.len(), "one Joint2_Estimates per kept sample (the last may still be open)");
    assert_eq!(rows[after - 1].0, 1.0, "valid before the gap");
    assert_eq!(rows[after].0, 0.0, "HODO across the gap must be invalid (it would span 6 ms as 1 ms)");
    assert_eq!(rows[after].1, 1.0, "torque needs only this cycle's encoders");
    assert!(rows[after + 1..].iter().all(|r| r.0 == 1.0 && r.1 == 1.0), "valid again from the next cycle on");
    // The raw HODO error after recovery is of the size it had before the gap.
    let rms = |r: std::ops::Range<usize>| {
        let n = r.len() as f64;
        (r.map(|i| (rows[i].2 - truths[i].ddq[1]).powi(2)).sum::<f64>() / n).sqrt()
    };
    let before = rms(after - 400..after);
    let recovered = rms(after + 50..after + 450);
    println!("HODO raw RMS error, 400 cycles before the gap: {before:.3}, 50..450 cycles after: {recovered:.3} rad/s^2");
    assert!(recovered < 1.5 * before, "{recovered} vs {before}");
}
