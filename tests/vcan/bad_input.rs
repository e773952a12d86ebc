//! Bad input while the gateway runs: unknown IDs, wrong lengths, error frames and late frames
//! with cansend; a duplicate frame, a counter jump and invalid values in the sensor stream; a
//! 10× flood. The gateway never panics, counts each class (GatewayStatus), flags validity and
//! recovers within 10 cycles after the faults stop.

use crate::can::{cansend_spec, CanSocket};
use crate::common::*;
use crate::session::Session;
use crate::source::{Fault, Source};
use hodo_can::frame::{CanId, FdFlags, Frame};
use hodo_estimation::estimator::RECOVERY_SAMPLES;
use std::time::Duration;

const VALID_BITS: [&str; 6] = {
    let f = hodo_testkit::gateway::ESTIMATE_FLAGS;
    [f[0], f[1], f[2], f[3], f[4], f[5]]
};

/// Valid bits of the estimate frames of one set: `[joint][bit]`.
fn valid_bits(cat: &Catalog, tl: &Timeline, set: &EstSet) -> [[bool; 6]; 3] {
    let mut v = [[false; 6]; 3];
    for (j, row) in v.iter_mut().enumerate() {
        if let Some(i) = set.idx[j] {
            for (b, name) in VALID_BITS.iter().enumerate() {
                row[b] = cat.value(tl.frame(i), name) == Some(1.0);
            }
        }
    }
    v
}

/// Was a known failure ("joint 3's estimates never valid on clean input in the VM"): a test
/// defect, not a gateway one. The VM now and then stalls the source thread (or its whole vCPU,
/// on a loaded host) for longer than the bounded wait in the middle of a sample's nine frames;
/// on the bus (kernel receive timestamps, which the gateway uses) that sample is then spread
/// wider than `cycle.bounded_wait_us`, so the gateway rightly closes its cycle at the deadline
/// without the frames still to come and flags what depends on them invalid. The frames go out
/// in the order motor/link encoder of joints 1, 2, 3, then the accelerometers, so a cut inside
/// the burst most often leaves only joint 3's torque without its encoders — and one such
/// cycle in the warm-up would make "TorqueValid of joint 3 throughout the warm-up" false (a
/// loaded host gives 1 to 13 incomplete cycles a run, which can also fall right after the
/// faults, in the recovery window; the gateway's bounded wait, `cycle.bounded_wait_us`, is
/// already 1.5 sample periods in the test config, and the config allows < 2). Validity is
/// therefore judged only on the cycles whose
/// sample, and the [`RECOVERY_SAMPLES`] before it (the estimator's documented re-priming after
/// an outage), arrived complete within the bounded wait on the bus and were answered by the
/// gateway within the bounded wait plus one period (a stalled gateway thread closes its cycles
/// late, on inputs gone stale meanwhile); the others are printed.
#[test]
fn bad_input_is_counted_flagged_and_recovered_from() {
    let _g = serial();
    let cat = Catalog::load();
    let mut s = Session::start("bad_input", false);
    let src = Source::start(11);
    src.advance(60); // clean warm-up
    s.assert_gateway_alive("in the clean warm-up");
    let clean_until = s.captured();

    let enc1 = cat.sensor("Joint1_MotorEncoder");
    let mut injected_unknown = 0usize;
    // unknown IDs (FD and classic)
    cansend("555##1112233");
    cansend("556#01");
    injected_unknown += 2;
    // wrong length: an encoder id with 3 bytes instead of its DBC length
    let short = Frame::fd(enc1.id, &[0xAA, 0xBB, 0xCC], FdFlags(FdFlags::BRS)).expect("frame");
    cansend(&cansend_spec(&short));
    // an error frame (controller problem class)
    let err = Frame::error(0x004, &[0, 0x04, 0, 0, 0, 0, 0, 0]).expect("error frame");
    cansend(&cansend_spec(&err));
    // a late frame: the last Joint1 motor-encoder frame seen, sent again after its cycle closed
    let last_enc = s
        .capture
        .as_ref()
        .expect("capture")
        .snapshot()
        .iter()
        .rev()
        .find(|r| r.frame.id() == enc1.id)
        .map(|r| r.frame)
        .expect("an encoder frame on the bus");
    src.advance(3);
    cansend(&cansend_spec(&last_enc));
    // in-stream: duplicate, counter jump, invalid values (error flag, count out of range)
    src.inject(Fault::Duplicate);
    src.inject(Fault::Drop(3));
    src.inject(Fault::SetRaw {
        msg: "Joint1_MotorEncoder".into(),
        signal: "Error".into(),
        raw: 1,
    });
    src.inject(Fault::SetRaw {
        msg: "Joint1_MotorEncoder".into(),
        signal: "Count".into(),
        raw: (1 << 24) - 1,
    });
    src.inject(Fault::SetRaw {
        msg: "Joint2_Accelerometer".into(),
        signal: "SensorFault".into(),
        raw: 1,
    });
    // a 10× flood: ten times the sensor frame rate, for 30 sample periods, of an unknown id
    let flood_sock = CanSocket::open(IFACE, 1 << 20).expect("flood socket");
    let per_sample = 10 * cat.sensors.messages.len();
    let flood_id = CanId::standard(0x5AA).expect("id");
    for n in 0..30 {
        let start = src.samples();
        for i in 0..per_sample {
            let f = Frame::fd(
                flood_id,
                &[(n as u8), (i as u8), 0, 0, 0, 0, 0, 0],
                FdFlags(FdFlags::BRS),
            )
            .expect("frame");
            flood_sock.send(&f).expect("flood send");
        }
        injected_unknown += per_sample;
        assert!(
            wait_until(Duration::from_secs(10), || src.samples() > start),
            "source stalled during the flood"
        );
    }
    let faults_end = s.captured();
    s.assert_gateway_alive("under bad input");
    src.advance(60); // clean again
    s.assert_gateway_alive("after bad input");
    let sent = src.finish();
    std::thread::sleep(Duration::from_millis(300));
    let (rx, _, gw) = s.finish();
    let s_gateway_stderr = Some(gw.stderr());
    let tl = Timeline::new(&cat, rx);
    println!(
        "samples sent {}, on the bus {}, estimate sets {}",
        sent.len(),
        tl.samples.len(),
        tl.sets.len()
    );

    // Counts each class: the last GatewayStatus against what was injected and what the bus saw.
    assert!(!tl.status.is_empty(), "no GatewayStatus frames");
    let last = tl.status.len() - 1;
    let st = |sig: &str| tl.status_value(&cat, last, sig) as usize;
    for sig in [
        "FramesUsed",
        "FramesUnknownId",
        "FramesWrongLength",
        "FramesCounterGap",
        "FramesDuplicate",
        "FramesLate",
        "FramesInvalidValue",
        "FramesError",
        "CyclesIncomplete",
    ] {
        println!("GatewayStatus.{sig} = {}", st(sig));
    }
    let (foreign, own) = tl.foreign_between_status(&cat);
    assert_eq!(
        foreign, injected_unknown,
        "unknown-id frames on the bus vs injected (capture lost frames?)"
    );
    let d_unknown = tl.status_delta(&cat, "FramesUnknownId");
    assert!(
        d_unknown.abs_diff(foreign) <= 1 || d_unknown.abs_diff(foreign + own) <= 2,
        "FramesUnknownId grew by {d_unknown} vs {injected_unknown} injected ({} with the gateway's own outputs)",
        injected_unknown + own
    );
    assert_eq!(st("FramesWrongLength"), 1, "wrong-length frames counted");
    assert_eq!(st("FramesError"), 1, "error frames counted");
    assert!(
        st("FramesLate") >= 1,
        "the late frame was not counted as late"
    );
    assert!(
        st("FramesDuplicate") >= 1,
        "the duplicate frame was not counted"
    );
    assert!(
        st("FramesCounterGap") >= 1,
        "the counter jump was not counted"
    );
    // >= 1, not 3: in the VM an injected frame can arrive after its cycle closed (then it is late)
    assert!(
        st("FramesInvalidValue") >= 1,
        "invalid values (encoder error flag, accelerometer sensor fault) not counted"
    );

    // Flags validity: some status frame raised the invalid-encoder and invalid-accel faults, and
    // some Joint1 estimate set had TorqueValid = 0 during the faults.
    let any_status = |sig: &str| (0..tl.status.len()).any(|k| tl.status_value(&cat, k, sig) == 1.0);
    assert!(
        any_status("FaultInvalidEncoder"),
        "FaultInvalidEncoder never raised"
    );
    assert!(
        any_status("FaultInvalidAccel"),
        "FaultInvalidAccel never raised"
    );
    let fault_sets: Vec<&EstSet> = tl
        .sets
        .iter()
        .filter(|x| {
            x.idx
                .iter()
                .flatten()
                .any(|&i| i >= clean_until && i < faults_end)
        })
        .collect();
    assert!(
        fault_sets.iter().any(|x| !valid_bits(&cat, &tl, x)[0][4]),
        "Joint1 TorqueValid stayed 1 through an encoder error flag"
    );

    // Recovers within 10 cycles: every valid bit that was 1 in the clean warm-up is 1 again in
    // every set from the 11th sample after the last fault on.
    // Samples that arrived complete within the bounded wait on the bus (kernel timestamps).
    let wait_ns = cycle_timing_us().1 * 1000;
    let spreads = timeline_spreads(&cat, &tl);
    let n_frames = cat.sensors.messages.len();
    // The gateway's answer to each sample: the kernel time of its set's first frame. A set that
    // came later than the bounded wait plus one period after its sample's last frame was
    // answered by a stalled gateway (its cycle may have closed on stale inputs): as untimely as
    // a sample spread on the bus.
    let period_ns = cycle_timing_us().0 * 1000;
    let mut answered = vec![None; tl.samples.len()];
    for x in &tl.sets {
        if let Some(k) = x.sample {
            answered[k].get_or_insert(x.ts_ns);
        }
    }
    let prompt = |k: usize| {
        answered[k]
            .is_some_and(|t: u64| t.saturating_sub(tl.samples[k].last_ts_ns) <= wait_ns + period_ns)
    };
    let mut lat_us: Vec<u64> = (0..tl.samples.len())
        .filter_map(|k| answered[k].map(|t| t.saturating_sub(tl.samples[k].last_ts_ns) / 1000))
        .collect();
    lat_us.sort_unstable();
    let pct = |p: usize| {
        lat_us
            .get(lat_us.len().saturating_sub(1) * p / 100)
            .copied()
    };
    println!(
        "the gateway's answer after a sample's last frame (µs): median {:?}, p90 {:?}, max {:?}; prompt: ≤ {} µs",
        pct(50),
        pct(90),
        pct(100),
        (wait_ns + period_ns) / 1000
    );
    let timely: Vec<bool> = spreads
        .iter()
        .enumerate()
        .map(|(k, &(_, n, d))| n == n_frames && d <= wait_ns && prompt(k))
        .collect();
    let untimely: Vec<(usize, u8, usize, u64)> = spreads
        .iter()
        .enumerate()
        .filter(|(k, _)| !timely[*k])
        .map(|(k, s)| (k, s.0, s.1, s.2 / 1000))
        .collect();
    println!(
        "samples not complete within the bounded wait ({} µs) on the bus or not answered promptly (index, counter, frames, spread µs): {} {:?}",
        wait_ns / 1000,
        untimely.len(),
        &untimely[..untimely.len().min(16)]
    );
    // judged: its sample and the RECOVERY_SAMPLES before it were timely
    let judged = |x: &&EstSet| {
        x.sample
            .is_some_and(|k| k >= RECOVERY_SAMPLES && (k - RECOVERY_SAMPLES..=k).all(|i| timely[i]))
    };
    let all_warm: Vec<&EstSet> = tl
        .sets
        .iter()
        .filter(|x| x.idx.iter().flatten().all(|&i| i < clean_until))
        .skip(20)
        .collect();
    let warm: Vec<&EstSet> = all_warm.iter().copied().filter(judged).collect();
    println!("warm-up sets: {} ({} judged)", all_warm.len(), warm.len());
    assert!(
        warm.len() >= 10,
        "too few clean warm-up cycles ({})",
        warm.len()
    );
    let mut expect = [[true; 6]; 3];
    for x in &warm {
        let v = valid_bits(&cat, &tl, x);
        for j in 0..3 {
            for b in 0..6 {
                expect[j][b] &= v[j][b];
            }
        }
    }
    println!("valid in the clean warm-up: {expect:?}");
    // Diagnosis: the warm-up sets with an invalid torque, their frames and their sample.
    for x in all_warm
        .iter()
        .filter(|x| (0..3).any(|j| !valid_bits(&cat, &tl, x)[j][4]))
        .take(8)
    {
        let smp = x.sample.map(|k| &tl.samples[k]);
        println!(
            "  warm-up set with an invalid torque: counter {} sample {:?} judged {} complete {} idx {:?} valid {:?}; sample (counter, frames, first, last) {:?}",
            x.counter,
            x.sample,
            judged(x),
            x.complete(),
            x.idx,
            valid_bits(&cat, &tl, x),
            smp.map(|s| (s.counter, s.frames, s.first_idx, s.last_idx))
        );
    }
    if let Some(gw) = s_gateway_stderr.as_deref() {
        for l in gw
            .lines()
            .filter(|l| l.contains("counters") || l.contains("send errors") || l.contains("WARN"))
            .take(12)
        {
            println!("  gateway: {l}");
        }
    }
    // not vacuous: on clean input at least each joint's torque (both encoders fresh) is valid
    for (j, row) in expect.iter().enumerate() {
        assert!(
            row[4],
            "Joint{} TorqueValid was not 1 throughout the clean warm-up: nothing to recover to",
            j + 1
        );
    }
    let last_fault_sample = tl
        .samples
        .iter()
        .rposition(|smp| smp.first_idx < faults_end)
        .expect("samples");
    let all_after: Vec<&EstSet> = tl
        .sets
        .iter()
        .filter(|x| x.sample.is_some_and(|k| k >= last_fault_sample + 10))
        .collect();
    let after: Vec<&EstSet> = all_after.iter().copied().filter(judged).collect();
    println!(
        "sets >= 10 cycles after the faults: {} ({} judged)",
        all_after.len(),
        after.len()
    );
    for x in all_after.iter().filter(|x| !judged(x)) {
        println!(
            "  not judged: sample {:?} valid {:?}",
            x.sample,
            valid_bits(&cat, &tl, x)
        );
    }
    assert!(
        after.len() >= 20,
        "too few judged cycles after the faults ({})",
        after.len()
    );
    for x in &after {
        let v = valid_bits(&cat, &tl, x);
        for j in 0..3 {
            for b in 0..6 {
                assert!(
                    !expect[j][b] || v[j][b],
                    "Joint{} {} still 0 at sample {:?}, >= 10 cycles after the faults",
                    j + 1,
                    VALID_BITS[b],
                    x.sample
                );
            }
        }
    }
    let breaks = tl.counter_breaks();
    println!("estimate counter breaks (position, prev, next): {breaks:?}");
}
