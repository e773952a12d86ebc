//! Cycle assembly, frame accounting, validity and status of the sans-IO core, driven by
//! synthetic sensor frames (encoded through the DBC codec) and a deterministic stand-in
//! estimator that lets us check which samples each cycle was built from.

use crate::support::default_validated;
use hodo_can::dbc::crc::crc8_j1850;
use hodo_can::frame::{CanId, Frame, TimedFrame, Timestamp};
use hodo_core::drive::{feed_frame, flush_cycles};
use hodo_core::{FrameStats, Gateway};
use hodo_gateway::config::ValidatedConfig;
use hodo_testkit::gateway as testkit;
use testkit::{
    input_tags, tag_values, SensorFrames, TagEstimator, ESTIMATE_FLAGS as FLAG_SIGNALS,
    ESTIMATE_VALUES as VALUE_SIGNALS, TAG_GM_FORCE_N,
};

const MS: u64 = 1_000_000;
const US: u64 = 1_000;

struct Rig {
    v: ValidatedConfig,
    sf: SensorFrames,
    gw: Gateway<TagEstimator>,
    out: Vec<TimedFrame>,
    fed: u64,
}

impl Rig {
    fn new() -> Self {
        let v = default_validated();
        let p = v.params.core().clone();
        let sf = crate::support::sensor_frames(&v);
        let gw = Gateway::with_estimator(&p, TagEstimator::recording());
        Self {
            v,
            sf,
            gw,
            out: Vec::new(),
            fed: 0,
        }
    }
    fn feed(&mut self, tf: TimedFrame) {
        self.fed += 1;
        let out = &mut self.out;
        feed_frame(&mut self.gw, &tf, |o| out.push(o));
    }
    /// Sample k at time k ms + 100 µs, frames 20 µs apart, skipping `skip` indices.
    fn sample(&mut self, k: u64, skip: &[usize]) {
        self.sample_counted(k, k, skip);
    }
    /// Sample `k`'s frames (at sample `k`'s times) carrying the counter of sample `counter`.
    fn sample_counted(&mut self, k: u64, counter: u64, skip: &[usize]) {
        for i in 0..self.sf.len() {
            if !skip.contains(&i) {
                let f = self.sf.frame(i, counter, t_of(k, i));
                self.feed(f);
            }
        }
    }
    fn flush(&mut self) {
        let out = &mut self.out;
        flush_cycles(&mut self.gw, |o| out.push(o));
    }
    fn stats(&self) -> FrameStats {
        self.gw.stats().frames
    }
    /// Decoded signal of an output frame.
    fn sig(&self, f: &Frame, name: &str) -> f64 {
        let m = self
            .v
            .gateway_db
            .message_by_id(f.id())
            .expect("output id in gateway.dbc");
        let s = m
            .signal(name)
            .unwrap_or_else(|| panic!("{} has no {name}", m.name));
        m.decode_signal(f, s).expect("decodes").expect("present")
    }
    fn outputs_named(&self, name: &str) -> Vec<TimedFrame> {
        let id = self.v.gateway_db.message_by_name(name).expect("msg").id;
        self.out
            .iter()
            .filter(|o| o.frame.id() == id)
            .copied()
            .collect()
    }
    fn tags(&self) -> Vec<Vec<Option<u64>>> {
        self.gw_est()
            .inputs
            .iter()
            .map(|i| input_tags(i, 3))
            .collect()
    }
    fn gw_est(&self) -> &TagEstimator {
        self.gw.estimator()
    }
}

fn t_of(k: u64, i: usize) -> Timestamp {
    Timestamp(1_000 * MS + k * MS + 100 * US + i as u64 * 20 * US)
}

/// Every present sensor of every cycle carries the same sample index.
fn assert_never_mixed(tags: &[Vec<Option<u64>>]) {
    for (c, t) in tags.iter().enumerate() {
        let present: Vec<u64> = t.iter().flatten().copied().collect();
        assert!(!present.is_empty(), "cycle {c} had no input");
        // Accelerometer tags are k mod 256; encoder tags are k (mod 262 for the 18-bit count).
        let k = present[0] % 256;
        assert!(
            present
                .iter()
                .all(|&x| x % 256 == k % 256 || (x % 262) == (k % 262)),
            "cycle {c} mixes samples: {t:?}"
        );
    }
}

#[test]
fn complete_cycles_close_when_all_frames_are_in() {
    let mut r = Rig::new();
    for k in 0..100 {
        r.sample(k, &[]);
    }
    r.flush();
    let s = r.stats();
    assert_eq!(
        s,
        FrameStats {
            used: 900,
            ..FrameStats::default()
        }
    );
    assert_eq!(r.gw.stats().cycles, 100);
    assert_eq!(r.gw.stats().cycles_incomplete, 0);
    let tags = r.tags();
    assert_never_mixed(&tags);
    for (k, t) in tags.iter().enumerate() {
        assert_eq!(t[0], Some(k as u64), "cycle {k} is sample {k}");
    }
    // Per cycle: 3 estimates + force, in order, stamped at the completing frame's time.
    let j2 = r.outputs_named("Joint2_Estimates");
    assert_eq!(j2.len(), 100);
    for (k, o) in j2.iter().enumerate() {
        assert_eq!(
            o.time,
            t_of(k as u64, 8),
            "closed by its last frame, no waiting"
        );
        assert_eq!(r.sig(&o.frame, "Counter"), (k % 256) as f64);
        assert_eq!(r.sig(&o.frame, "HodoValid"), 1.0);
        assert_eq!(r.sig(&o.frame, "TorqueValid"), 1.0);
        // Stand-in: Torque = motor − link count = −1 (the other signals: next test).
        assert_eq!(r.sig(&o.frame, "Torque"), -1.0);
        let d = o.frame.data();
        assert_eq!(
            d[d.len() - 1],
            crc8_j1850(&d[..d.len() - 1]),
            "CRC-8 J1850 over all bytes before it"
        );
    }
    let order: Vec<u32> = r.out.iter().take(4).map(|o| o.frame.id().raw()).collect();
    assert_eq!(order, vec![0x201, 0x202, 0x203, 0x210]);
    // Latency = last frame − first frame of the cycle = 8 × 20 µs.
    assert_eq!(r.gw.latency().max_ns(), 160 * US);
}

/// Each axis of the 356A01's conditioner reports its own overload bit; any one of them marks
/// the accelerometer sample overloaded (the sample the estimator gets), none of them does not.
#[test]
fn one_axis_overload_marks_the_accelerometer_sample_overloaded() {
    for axis in [
        None,
        Some("OverloadX"),
        Some("OverloadY"),
        Some("OverloadZ"),
    ] {
        let mut r = Rig::new();
        let m =
            r.v.sensors_db
                .message_by_name("Joint1_Accelerometer")
                .expect("joint 1's accelerometer")
                .clone();
        let accel_index = 2; // motor, link, accelerometer of joint 1
        for k in 0..3 {
            for i in 0..r.sf.len() {
                let mut f = r.sf.frame(i, k, t_of(k, i));
                if i == accel_index {
                    assert_eq!(f.frame.id(), m.id);
                    let mut e = m.encoder();
                    for (n, v) in [("AxisX", 0.1), ("AxisY", 0.1), ("AxisZ", -0.1)] {
                        e.set(m.signal(n).unwrap(), v).unwrap();
                    }
                    e.set_raw(m.signal("Counter").unwrap(), (k % 256) as i64)
                        .unwrap();
                    if let Some(a) = axis {
                        e.set_raw(m.signal(a).unwrap(), 1).unwrap();
                    }
                    f.frame = e.frame();
                }
                r.feed(f);
            }
        }
        r.flush();
        let inputs = &r.gw_est().inputs;
        assert_eq!(inputs.len(), 3, "{axis:?}");
        for inp in inputs {
            let a = inp.joints[0].accel.expect("accelerometer sample");
            assert_eq!(a.overload, axis.is_some(), "{axis:?}: {a:?}");
            assert!(!a.fault);
        }
    }
}

#[test]
fn missing_frame_closes_at_the_bounded_wait_and_invalidates_dependents() {
    let mut r = Rig::new();
    for k in 0..30 {
        // Joint 2 link encoder (index 4) missing in sample 12.
        let skip: &[usize] = if k == 12 { &[4] } else { &[] };
        r.sample(k, skip);
    }
    r.flush();
    assert_eq!(r.gw.stats().cycles, 30);
    assert_eq!(r.gw.stats().cycles_incomplete, 1);
    // The next frame of that sensor (sample 13) follows a gap in its counter.
    assert_eq!(r.stats().used, 30 * 9 - 2);
    assert_eq!(r.stats().counter_gap, 1);
    assert_never_mixed(&r.tags());
    let j1 = r.outputs_named("Joint1_Estimates");
    let j2 = r.outputs_named("Joint2_Estimates");
    // Closed at first frame + 600 µs, before sample 13 arrived.
    assert_eq!(j2[12].time, Timestamp(t_of(12, 0).0 + 600 * US));
    assert_eq!(
        r.sig(&j2[12].frame, "TorqueValid"),
        0.0,
        "joint 2 torque needs its link encoder"
    );
    assert_eq!(
        r.sig(&j1[12].frame, "TorqueValid"),
        1.0,
        "joint 1 torque does not"
    );
    for j in [&j1, &j2] {
        assert_eq!(
            r.sig(&j[12].frame, "HodoValid"),
            0.0,
            "the observers need every encoder"
        );
        assert_eq!(r.sig(&j[11].frame, "HodoValid"), 1.0);
        assert_eq!(
            r.sig(&j[13].frame, "HodoValid"),
            1.0,
            "valid again with the next complete cycle"
        );
    }
    let force = r.outputs_named("InteractionForce");
    assert_eq!(r.sig(&force[12].frame, "GmForceValid"), 0.0);
    assert_eq!(r.sig(&force[13].frame, "GmForceValid"), 1.0);
    assert_eq!(
        r.sig(&force[13].frame, "ForceValid"),
        0.0,
        "stand-in setup runs no robust force estimator"
    );
    // Status windows: the one holding sample 12 reports the stale encoder, the next does not.
    let st = r.outputs_named("GatewayStatus");
    assert!(st.len() >= 2);
    assert_eq!(r.sig(&st[0].frame, "FaultStaleEncoder"), 0.0);
    assert_eq!(r.sig(&st[1].frame, "FaultStaleEncoder"), 1.0);
    assert_eq!(r.sig(&st[1].frame, "CyclesIncomplete"), 1.0);
    // An encoder was missing, not an accelerometer (the 5 ms watchdog does not fire for one
    // sample).
    assert_eq!(r.sig(&st[1].frame, "FaultStaleAccel"), 0.0);
    if st.len() > 2 {
        assert_eq!(r.sig(&st[2].frame, "FaultStaleEncoder"), 0.0);
    }
}

/// One accelerometer frame missing for one sample (joint 3's, index 8, sample 12): the cycle
/// closes incomplete and the window holding it reports `FaultStaleAccel`, not
/// `FaultStaleEncoder`; the 5 ms watchdog does not fire for one sample, so the flag is the
/// closed cycle's own (cargo-mutants: the accelerometer mask's `!` dropped, which makes a
/// missing accelerometer look like a missing encoder, passed the 20-sample watchdog test).
#[test]
fn a_missing_accelerometer_frame_is_reported_as_such_in_its_window() {
    let mut r = Rig::new();
    for k in 0..30 {
        let skip: &[usize] = if k == 12 { &[8] } else { &[] };
        r.sample(k, skip);
    }
    r.flush();
    assert_eq!(r.gw.stats().cycles_incomplete, 1);
    let st = r.outputs_named("GatewayStatus");
    assert!(st.len() >= 2);
    assert_eq!(r.sig(&st[0].frame, "FaultStaleAccel"), 0.0);
    assert_eq!(r.sig(&st[1].frame, "FaultStaleAccel"), 1.0);
    assert_eq!(r.sig(&st[1].frame, "FaultStaleEncoder"), 0.0);
    assert_eq!(r.sig(&st[1].frame, "CyclesIncomplete"), 1.0);
}

#[test]
fn duplicate_late_and_reordered_frames() {
    let mut r = Rig::new();
    r.sample(0, &[]);
    // Sample 1: frames in reverse order, with frame 3 duplicated (second copy carries sample 1
    // data too, but must be dropped, not double-counted).
    for i in (0..9).rev() {
        let f = r.sf.frame(i, 1, t_of(1, 8 - i));
        r.feed(f);
        if i == 3 {
            r.feed(f);
        }
    }
    // Sample 2 and 3 interleaved across the cycle boundary: the last frame of 2 arrives after
    // the first frames of 3, within 2's bounded wait (two open cycles absorb it).
    let t2 = t_of(2, 0).0;
    let mut t = t2;
    for i in 0..8 {
        let f = r.sf.frame(i, 2, Timestamp(t));
        r.feed(f);
        t += 20 * US;
    }
    for i in 0..3 {
        let f = r.sf.frame(i, 3, Timestamp(t));
        r.feed(f);
        t += 20 * US;
    }
    let f = r.sf.frame(8, 2, Timestamp(t));
    r.feed(f);
    assert!(t < t2 + 600 * US);
    for i in 3..9 {
        t += 20 * US;
        let f = r.sf.frame(i, 3, Timestamp(t));
        r.feed(f);
    }
    // A frame of sample 1 again, long after: late.
    let f = r.sf.frame(0, 1, t_of(4, 0));
    r.feed(f);
    r.sample(4, &[0]);
    let f = r.sf.frame(0, 4, t_of(4, 9));
    r.feed(f);
    r.flush();
    let s = r.stats();
    assert_eq!(s.duplicate, 1);
    assert_eq!(s.late, 1);
    assert_eq!(s.used, 5 * 9);
    assert_eq!(s.total(), r.fed);
    assert_eq!(r.gw.stats().cycles, 5);
    assert_eq!(r.gw.stats().cycles_incomplete, 0);
    let tags = r.tags();
    assert_never_mixed(&tags);
    for (k, t) in tags.iter().enumerate() {
        assert!(t.iter().all(|x| x.is_some()), "cycle {k} complete");
        assert_eq!(t[0], Some(k as u64));
    }
}

#[test]
fn every_frame_class_is_counted_exactly_once() {
    let mut r = Rig::new();
    r.sample(0, &[]);
    let t = t_of(1, 0);
    let iface = r.v.sensors_iface;
    // Unknown id (a truth frame or anything else).
    r.feed(TimedFrame {
        time: t,
        iface,
        frame: Frame::classic(CanId::Standard(0x7AB), &[1, 2]).unwrap(),
    });
    // Wrong length: a sensor id with 3 bytes; and a remote frame.
    let good = r.sf.frame(0, 1, t);
    let short = Frame::fd(good.frame.id(), &good.frame.data()[..3], Default::default()).unwrap();
    r.feed(TimedFrame {
        time: t,
        iface,
        frame: short,
    });
    r.feed(TimedFrame {
        time: t,
        iface,
        frame: Frame::remote(good.frame.id(), 5).unwrap(),
    });
    // Extended id 0x101 is not the standard 0x101.
    r.feed(TimedFrame {
        time: t,
        iface,
        frame: Frame::fd(
            CanId::Extended(0x101),
            good.frame.data(),
            Default::default(),
        )
        .unwrap(),
    });
    // Error frame.
    r.feed(TimedFrame {
        time: t,
        iface,
        frame: Frame::error(0x4, &[0; 8]).unwrap(),
    });
    // Invalid value: encoder error flag, accelerometer fault (sample 1, still completes it).
    for i in 0..9 {
        let f = r.sf.frame_with(i, 1, t_of(1, i), i == 0 || i == 5);
        r.feed(f);
    }
    // Counter gap: sample 2 skipped entirely; sample 3's frames are each after a gap.
    r.sample(3, &[]);
    for k in 4..15 {
        r.sample(k, &[]);
    }
    r.flush();
    let s = r.stats();
    assert_eq!(s.unknown_id, 2);
    assert_eq!(s.wrong_length, 2);
    assert_eq!(s.error_frame, 1);
    assert_eq!(s.invalid_value, 2);
    assert_eq!(s.counter_gap, 9);
    assert_eq!(s.used, 9 + 7 + 11 * 9);
    assert_eq!(s.duplicate + s.late, 0);
    assert_eq!(s.total(), r.fed, "each frame in exactly one class");
    let j1 = r.outputs_named("Joint1_Estimates");
    let j2 = r.outputs_named("Joint2_Estimates");
    let j3 = r.outputs_named("Joint3_Estimates");
    // Cycle 1: joint-1 motor encoder flagged an error, joint-2 accelerometer a fault.
    assert_eq!(r.sig(&j1[1].frame, "TorqueValid"), 0.0);
    assert_eq!(r.sig(&j2[1].frame, "TorqueValid"), 1.0);
    assert_eq!(
        r.sig(&j1[1].frame, "AccelerometerValid"),
        0.0,
        "needs every encoder"
    );
    assert_eq!(
        r.sig(&j3[1].frame, "AccelerometerValid"),
        0.0,
        "needs the accelerometers of links 1..=3"
    );
    assert_eq!(r.sig(&j1[2].frame, "AccelerometerValid"), 1.0);
    let st = r.outputs_named("GatewayStatus");
    let last = st.last().unwrap();
    let f = &last.frame;
    assert_eq!(r.sig(f, "FramesUnknownId"), 2.0);
    assert_eq!(r.sig(f, "FramesWrongLength"), 2.0);
    assert_eq!(r.sig(f, "FramesError"), 1.0);
    assert_eq!(r.sig(f, "FramesInvalidValue"), 2.0);
    assert_eq!(r.sig(f, "FramesCounterGap"), 9.0);
    assert_eq!(r.sig(f, "FaultInvalidEncoder"), 1.0);
    assert_eq!(r.sig(f, "FaultInvalidAccel"), 1.0);
}

/// An invalid value is reported by its sensor kind: an encoder's `Error` flag alone sets
/// `FaultInvalidEncoder` only, an accelerometer's `SensorFault` alone `FaultInvalidAccel`
/// only, in the window holding the sample (cargo-mutants: the accelerometer mask's `!`
/// dropped, which reports an invalid accelerometer as an invalid encoder, passed the test
/// above, where both are flagged together).
#[test]
fn an_invalid_value_is_reported_by_its_sensor_kind() {
    for (bad, enc, acc) in [(4usize, 1.0, 0.0), (5, 0.0, 1.0)] {
        let mut r = Rig::new();
        for k in 0..30u64 {
            if k == 12 {
                for i in 0..9 {
                    let f = r.sf.frame_with(i, k, t_of(k, i), i == bad);
                    r.feed(f);
                }
            } else {
                r.sample(k, &[]);
            }
        }
        r.flush();
        let st = r.outputs_named("GatewayStatus");
        assert!(st.len() >= 2);
        let f = &st[1].frame;
        assert_eq!(r.sig(f, "FramesInvalidValue"), 1.0, "sensor {bad}");
        assert_eq!(r.sig(f, "FaultInvalidEncoder"), enc, "sensor {bad}");
        assert_eq!(r.sig(f, "FaultInvalidAccel"), acc, "sensor {bad}");
        assert_eq!(r.sig(&st[0].frame, "FaultInvalidEncoder"), 0.0);
        assert_eq!(r.sig(&st[0].frame, "FaultInvalidAccel"), 0.0);
    }
}

#[test]
fn status_every_10_ms_with_counters_latency_and_crc() {
    let mut r = Rig::new();
    for k in 0..55 {
        r.sample(k, &[]);
    }
    r.flush();
    let st = r.outputs_named("GatewayStatus");
    // First frame at 1000.1 ms: status at +10, +20, … ≤ last input time (1054.26 ms).
    assert_eq!(st.len(), 5);
    for (n, s) in st.iter().enumerate() {
        assert_eq!(s.time, Timestamp(t_of(0, 0).0 + (n as u64 + 1) * 10 * MS));
        assert_eq!(r.sig(&s.frame, "Counter"), n as f64);
        let d = s.frame.data();
        assert_eq!(d[31], crc8_j1850(&d[..31]));
        assert_eq!(
            r.sig(&s.frame, "WorstLatency"),
            160.0,
            "µs, first → last frame of a cycle"
        );
        // A clean run: no fault flag of any kind.
        for fault in [
            "FaultStaleEncoder",
            "FaultStaleAccel",
            "FaultInvalidEncoder",
            "FaultInvalidAccel",
            "FaultInterfaceDown",
            "FaultOverrun",
            "FaultEstimator",
        ] {
            assert_eq!(r.sig(&s.frame, fault), 0.0, "{fault}");
        }
        assert_eq!(r.sig(&s.frame, "Joint2Valid"), 1.0);
        assert_eq!(r.sig(&s.frame, "ForceValid"), 0.0);
    }
    // At +10 ms, samples 0..=9 are closed (sample 10 starts at 1010.1 ms).
    assert_eq!(r.sig(&st[0].frame, "CycleCounter"), 10.0);
    assert_eq!(r.sig(&st[0].frame, "FramesUsed"), 90.0);
}

#[test]
fn watchdog_reports_a_stale_accelerometer_and_recovers() {
    let mut r = Rig::new();
    for k in 0..60 {
        // Joint 3 accelerometer (index 8) silent for samples 10..=29.
        let skip: &[usize] = if (10..30).contains(&k) { &[8] } else { &[] };
        r.sample(k, skip);
    }
    r.flush();
    let st = r.outputs_named("GatewayStatus");
    let stale: Vec<f64> = st
        .iter()
        .map(|s| r.sig(&s.frame, "FaultStaleAccel"))
        .collect();
    // Windows (0.1, 10.1], (10.1, 20.1], … ms: samples 10..=29 fall in the 2nd and 3rd.
    assert_eq!(stale, vec![0.0, 1.0, 1.0, 0.0, 0.0]);
    assert!(st
        .iter()
        .all(|s| r.sig(&s.frame, "FaultStaleEncoder") == 0.0));
    let j3 = r.outputs_named("Joint3_Estimates");
    let j2 = r.outputs_named("Joint2_Estimates");
    assert_eq!(r.sig(&j3[15].frame, "AccelerometerValid"), 0.0);
    assert_eq!(
        r.sig(&j3[15].frame, "HodoValid"),
        1.0,
        "encoder-only estimates stay valid"
    );
    assert_eq!(r.sig(&j2[15].frame, "AccelerometerValid"), 1.0);
    assert_eq!(r.sig(&j3[31].frame, "AccelerometerValid"), 1.0);
}

/// The watchdog tells encoders from accelerometers by the sensor's slot: joint 2's link
/// encoder (slot 4) silent for samples 10..=29 is a stale *encoder* in the windows holding
/// them, never a stale accelerometer (cargo-mutants: the slot mask `1 << slot` as `1 >> slot`,
/// right for slot 0 only, passed the accelerometer test above).
#[test]
fn watchdog_reports_a_stale_encoder_of_a_later_slot_as_an_encoder() {
    let mut r = Rig::new();
    for k in 0..60 {
        let skip: &[usize] = if (10..30).contains(&k) { &[4] } else { &[] };
        r.sample(k, skip);
    }
    r.flush();
    let st = r.outputs_named("GatewayStatus");
    let flag = |name: &str| -> Vec<f64> { st.iter().map(|s| r.sig(&s.frame, name)).collect() };
    assert_eq!(flag("FaultStaleEncoder"), vec![0.0, 1.0, 1.0, 0.0, 0.0]);
    assert_eq!(flag("FaultStaleAccel"), vec![0.0; 5]);
}

#[test]
fn watchdog_reports_silence_when_no_cycle_closes() {
    let mut r = Rig::new();
    r.sample(0, &[]);
    // Nothing for 50 ms, then a junk frame: the deadlines in between emit status frames.
    let t = Timestamp(t_of(0, 0).0 + 50 * MS);
    r.feed(TimedFrame {
        time: t,
        iface: r.v.sensors_iface,
        frame: Frame::classic(CanId::Standard(0x7FF), &[]).unwrap(),
    });
    let st = r.outputs_named("GatewayStatus");
    assert_eq!(st.len(), 5);
    assert_eq!(
        r.sig(&st[0].frame, "FaultStaleEncoder"),
        1.0,
        "5 ms watchdog"
    );
    assert_eq!(r.sig(&st[4].frame, "FaultStaleAccel"), 1.0);
    assert_eq!(r.sig(&st[4].frame, "CycleCounter"), 1.0);
}

#[test]
fn non_finite_estimate_is_sent_invalid_and_resets_the_estimator() {
    let v = default_validated();
    let p = v.params.core().clone();
    let sf = crate::support::sensor_frames(&v);
    let mut est = TagEstimator::default();
    est.nan_at = Some(3);
    let mut gw = Gateway::with_estimator(&p, est);
    let mut out = Vec::new();
    for k in 0..20 {
        for i in 0..9 {
            feed_frame(&mut gw, &sf.frame(i, k, t_of(k, i)), |o| out.push(o));
        }
    }
    assert_eq!(gw.stats().estimator_resets, 1);
    assert_eq!(gw.estimator().resets, 1);
    let id = v.gateway_db.message_by_name("Joint1_Estimates").unwrap().id;
    let m = v.gateway_db.message_by_id(id).unwrap();
    let j1: Vec<&TimedFrame> = out.iter().filter(|o| o.frame.id() == id).collect();
    let get = |f: &Frame, n: &str| m.decode_signal(f, m.signal(n).unwrap()).unwrap().unwrap();
    assert_eq!(get(&j1[3].frame, "HodoValid"), 0.0);
    assert_eq!(get(&j1[3].frame, "HodoAccel"), 0.0, "non-finite sent as 0");
    assert_eq!(get(&j1[4].frame, "HodoValid"), 1.0);
    let sid = v.gateway_db.message_by_name("GatewayStatus").unwrap().id;
    let sm = v.gateway_db.message_by_id(sid).unwrap();
    let st: Vec<&TimedFrame> = out.iter().filter(|o| o.frame.id() == sid).collect();
    assert_eq!(
        sm.decode_signal(&st[0].frame, sm.signal("FaultEstimator").unwrap())
            .unwrap(),
        Some(1.0)
    );
}

/// Whole samples lost (no frame of them at all) or a long silence: the estimator is told once
/// (`CycleEstimator::gap`) before the next cycle, and `cycle_gaps` counts it. An incomplete but
/// present sample, or consecutive samples, are no gap.
#[test]
fn whole_lost_samples_and_silence_are_announced_as_gaps() {
    let mut r = Rig::new();
    for k in 0..10 {
        r.sample(k, &[]);
    }
    r.sample(10, &[4]); // one frame missing: incomplete, not a gap
    for k in 11..20 {
        r.sample(k, &[]);
    }
    assert_eq!((r.gw_est().gaps, r.gw.stats().cycle_gaps), (0, 0));
    // Samples 20..=22 lost entirely.
    for k in 23..30 {
        r.sample(k, &[]);
    }
    assert_eq!((r.gw_est().gaps, r.gw.stats().cycle_gaps), (1, 1));
    // A silence longer than FORGET_AFTER_PERIODS; the sensors come back with counter 256 + 30,
    // which is the successor of 29 modulo 256 — still a gap, as the reference was forgotten.
    for k in 256 + 30..256 + 40 {
        r.sample(k, &[]);
    }
    r.flush();
    assert_eq!((r.gw_est().gaps, r.gw.stats().cycle_gaps), (2, 2));
    assert!(
        r.gw.stats().to_string().contains(" gaps=2"),
        "{}",
        r.gw.stats()
    );
    // Gaps are not estimator inputs: one recorded input per closed cycle.
    assert_eq!(r.tags().len() as u64, r.gw.stats().cycles);
}

/// One frame whose counter bits are corrupted (here bit 6: sample 10's frame 4 says 74) must
/// not move the counter reference: before the plausibility rule it opened a cycle for 74, and
/// every genuine frame of samples 11..=19 was then `late` (the `case2-faults` soak lost 0.45 %
/// of its cycles that way). A genuine jump (sensor nodes restarted with another counter, no
/// silence) is accepted as soon as a second sensor carries the same counter.
#[test]
fn a_corrupted_counter_is_refused_and_a_confirmed_jump_is_accepted() {
    let mut r = Rig::new();
    for k in 0..10 {
        r.sample(k, &[]);
    }
    r.sample(10, &[4]);
    let f = r.sf.frame(4, 10 + 64, t_of(10, 4));
    r.feed(f);
    for k in 11..20 {
        r.sample(k, &[]);
    }
    let s = r.stats();
    assert_eq!((s.invalid_value, s.late), (1, 0), "{s:?}");
    assert_eq!(r.gw.stats().cycle_gaps, 0);
    // The sensors jump by 100 samples at sample 20's time.
    for k in 20..30 {
        r.sample_counted(k, k + 100, &[]);
    }
    r.flush();
    let s = r.stats();
    assert_eq!(
        s.invalid_value, 2,
        "the jump's first frame waits for a second sensor: {s:?}"
    );
    assert_eq!(s.total(), r.fed);
    assert_eq!(
        r.gw.stats().cycles,
        30,
        "no sample lost but the jump's first frame"
    );
    assert_eq!(r.gw.stats().cycle_gaps, 1, "the jump is a gap");
    assert_eq!(
        r.gw.stats().cycles_incomplete,
        2,
        "sample 10 without frame 4, sample 120 without frame 0"
    );
    assert_never_mixed(&r.tags());
}

/// A corrupted counter just before a genuine jump (no plausible frame in between) must not
/// block the jump: the jump's first frame replaces the pending, unconfirmed counter, and the
/// second sensor's frame confirms it (cargo-mutants: with the pending counter kept whatever the
/// new frame says, every frame of the jump was refused).
#[test]
fn a_corrupted_counter_right_before_a_jump_does_not_block_it() {
    let mut r = Rig::new();
    for k in 0..10 {
        r.sample(k, &[]);
    }
    // At sample 10's time: frame 4 says 10 + 64 (corrupted), then every sensor jumps by 100.
    let f = r.sf.frame(4, 10 + 64, t_of(10, 4));
    r.feed(f);
    for k in 10..20 {
        r.sample_counted(k, k + 100, &[]);
    }
    r.flush();
    let s = r.stats();
    assert_eq!(
        s.invalid_value, 2,
        "the corrupted frame and the jump's first frame only: {s:?}"
    );
    assert_eq!(r.gw.stats().cycles, 20, "{:?}", r.gw.stats());
    assert_never_mixed(&r.tags());
}

/// A driver that does not drain the transmit queue: the queue keeps its first
/// `QUEUE_CAPACITY` frames and every later frame is counted `queue_overflows`, one each:
/// nothing is lost silently (cargo-mutants: the count as `*=` stayed at 0).
#[test]
fn a_full_transmit_queue_counts_every_frame_it_refuses() {
    let mut r = Rig::new();
    for k in 0..40 {
        for i in 0..r.sf.len() {
            let f = r.sf.frame(i, k, t_of(k, i));
            r.gw.handle_frame(f.time, &f);
        }
    }
    let s = *r.gw.stats();
    let cap = hodo_core::QUEUE_CAPACITY as u64;
    assert_eq!(s.frames_out, cap, "{s:?}");
    // Per closed cycle 3 estimate frames and the force frame, plus the status frames: each one
    // counted, sent or refused.
    assert!(s.queue_overflows > 0, "{s:?}");
    assert_eq!(
        s.frames_out + s.queue_overflows,
        4 * s.cycles + s.status_frames,
        "{s:?}"
    );
    let mut drained = 0;
    while r.gw.poll_transmit().is_some() {
        drained += 1;
    }
    assert_eq!(drained, cap);
}

/// A cycle closed by its deadline is an overrun only when it is handled *more* than one sample
/// period after the deadline: exactly one period late is still on time (cargo-mutants: `>` →
/// `>=` flagged it). Judged on the first `GatewayStatus` frame's `FaultOverrun`.
#[test]
fn a_cycle_closed_one_period_after_its_deadline_is_not_an_overrun() {
    let overrun_with_delay = |extra_ns: u64| {
        let mut r = Rig::new();
        let period = r.v.params.core().sample_period_ns;
        r.sample(0, &[4]); // incomplete: closes at its deadline
        let deadline = r.gw.next_cycle_deadline().expect("open cycle");
        let out = &mut r.out;
        r.gw.handle_timeout(Timestamp(deadline.0 + period + extra_ns));
        while let Some(o) = r.gw.poll_transmit() {
            out.push(o);
        }
        // Then on time until the first status frame.
        let status_after = r.v.params.core().status_period_ns / MS + 3;
        for k in 3..status_after + 3 {
            r.sample(k, &[]);
        }
        let status = r.outputs_named("GatewayStatus");
        assert!(!status.is_empty(), "a status frame within the run");
        r.sig(&status[0].frame, "FaultOverrun")
    };
    assert_eq!(
        overrun_with_delay(0),
        0.0,
        "one period after the deadline: on time"
    );
    assert_eq!(overrun_with_delay(1), 1.0, "one period and 1 ns: late");
}

/// Every emitted estimate carries its own channel: the stand-in gives each channel of each joint
/// a distinct value and clears the validity flags in a pattern that runs through every
/// combination, and each decoded signal of every joint's frame, and the GM force with its flag,
/// must be the value (rounded to float32, the signals' type) and flag of its own channel in
/// that very cycle. Swapping two signals, two flags, two joints or a sign fails here.
#[test]
fn every_estimate_signal_and_flag_is_its_own_channel() {
    let mut r = Rig::new();
    r.gw = Gateway::with_estimator(r.v.params.core(), TagEstimator::patterned());
    let cycles = 128u64;
    for k in 0..cycles {
        r.sample(k, &[]);
    }
    r.flush();
    assert_eq!(r.gw.stats().cycles, cycles);
    let inputs = r.gw_est().inputs.clone();
    let force = r.outputs_named("InteractionForce");
    assert_eq!(force.len() as u64, cycles);
    let mut seen = [[0usize; 2]; 7];
    for j in 0..3 {
        let frames = r.outputs_named(&format!("Joint{}_Estimates", j + 1));
        assert_eq!(frames.len() as u64, cycles);
        for (k, o) in frames.iter().enumerate() {
            let ji = &inputs[k].joints[j];
            let (m, l) = (ji.motor.unwrap().count, ji.link.unwrap().count);
            let want = tag_values(f64::from(m), f64::from(l), ji.accel.unwrap().volts[0]);
            for (name, w) in VALUE_SIGNALS.iter().zip(want) {
                assert_eq!(
                    r.sig(&o.frame, name),
                    f64::from(w as f32),
                    "joint {} cycle {k}: {name}",
                    j + 1
                );
            }
            for (c, name) in FLAG_SIGNALS.iter().enumerate() {
                let on = TagEstimator::valid_at(k as u64, j, c);
                assert_eq!(
                    r.sig(&o.frame, name),
                    f64::from(u8::from(on)),
                    "joint {} cycle {k}: {name}",
                    j + 1
                );
                seen[c][usize::from(on)] += 1;
            }
        }
    }
    assert!(seen.iter().all(|s| s[0] > 0 && s[1] > 0), "{seen:?}");
    for (k, o) in force.iter().enumerate() {
        assert_eq!(r.sig(&o.frame, "GmFx"), TAG_GM_FORCE_N[0], "cycle {k}");
        assert_eq!(r.sig(&o.frame, "GmFy"), TAG_GM_FORCE_N[1], "cycle {k}");
        assert_eq!(
            r.sig(&o.frame, "GmForceValid"),
            f64::from(u8::from(k % 3 != 0)),
            "cycle {k}"
        );
    }
    // The status frame's per-joint flag is "HODO and torque sent valid" in the last cycle
    // closed before it (the last InteractionForce emitted before it).
    let (force_id, status_id) = (
        force[0].frame.id(),
        r.outputs_named("GatewayStatus")[0].frame.id(),
    );
    let mut closed = 0u64;
    let mut statuses = 0;
    for o in &r.out {
        if o.frame.id() == force_id {
            closed += 1;
        } else if o.frame.id() == status_id && closed > 0 {
            statuses += 1;
            let last = closed - 1;
            for j in 0..3 {
                let want = TagEstimator::valid_at(last, j, 0) && TagEstimator::valid_at(last, j, 4);
                assert_eq!(
                    r.sig(&o.frame, &format!("Joint{}Valid", j + 1)),
                    f64::from(u8::from(want)),
                    "status after cycle {last}, joint {}",
                    j + 1
                );
            }
        }
    }
    assert!(statuses >= 10, "{statuses} status frames");
}

/// The stand-in estimator with one value channel of joint 1 (index into [`VALUE_SIGNALS`])
/// set to 1e39 N·m or rad/s²: finite, but beyond `f32`.
struct Unencodable(TagEstimator, usize);

impl hodo_core::CycleEstimator for Unencodable {
    fn step(
        &mut self,
        input: &hodo_estimation::sensors::CycleInput,
    ) -> hodo_estimation::estimator::CycleOutput {
        let mut out = self.0.step(input);
        let e = &mut out.joints[0];
        let slot = [
            &mut e.hodo_raw,
            &mut e.hodo,
            &mut e.sosml,
            &mut e.momentum,
            &mut e.accelerometer,
            &mut e.torque_nm,
            &mut e.ext_torque_nm,
            &mut e.fused,
        ];
        if let Some(v) = slot.into_iter().nth(self.1) {
            *v = 1e39;
        }
        out
    }
    fn reset(&mut self) {
        self.0.reset();
    }
}

/// A finite value that does not encode (beyond the `f32` of the DBC) is sent as 0 with its
/// flag cleared, and only its own flag: both HODO values carry `HodoValid`, every other value
/// its own flag (the estimates are otherwise all valid).
#[test]
fn a_value_that_does_not_encode_clears_its_own_flag_only() {
    // Value channel → flag index in FLAG_SIGNALS.
    let flag_of = [0usize, 0, 1, 2, 3, 4, 5, 6];
    for (ch, &fl) in flag_of.iter().enumerate() {
        let mut r = Rig::new();
        let mut gw = Gateway::with_estimator(
            r.v.params.core(),
            Unencodable(TagEstimator::recording(), ch),
        );
        let mut out = Vec::new();
        for k in 0..4 {
            for i in 0..r.sf.len() {
                feed_frame(&mut gw, &r.sf.frame(i, k, t_of(k, i)), |o| out.push(o));
            }
        }
        flush_cycles(&mut gw, |o| out.push(o));
        r.out = out;
        let frames = r.outputs_named("Joint1_Estimates");
        assert_eq!(frames.len(), 4);
        for o in &frames {
            assert_eq!(
                r.sig(&o.frame, VALUE_SIGNALS[ch]),
                0.0,
                "{}",
                VALUE_SIGNALS[ch]
            );
            for (c, name) in FLAG_SIGNALS.iter().enumerate() {
                assert_eq!(
                    r.sig(&o.frame, name),
                    if c == fl { 0.0 } else { 1.0 },
                    "{} too large: {name}",
                    VALUE_SIGNALS[ch]
                );
            }
        }
        // Joint 2 is untouched.
        let j2 = r.outputs_named("Joint2_Estimates");
        assert!(j2
            .iter()
            .all(|o| FLAG_SIGNALS.iter().all(|n| r.sig(&o.frame, n) == 1.0)));
    }
}
