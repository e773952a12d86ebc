//! Tests of the [`Simulator`](super::Simulator): frames against the truth, seeds, faults,
//! truth and enable frames, assist commands.
#![allow(clippy::expect_used, clippy::unwrap_used, clippy::panic)]

use super::*;
use core::f64::consts::TAU;
use hodo_can::dbc::Database;
use hodo_can::frame::Frame;

fn db(name: &str) -> Database {
    let all = Database::builtin().expect("builtin dbc");
    all.into_iter()
        .find(|d| d.origin.ends_with(name))
        .expect("dbc present")
}

fn decode(db: &Database, f: &Frame, sig: &str) -> f64 {
    let m = db.message_by_id(f.id()).expect("known id");
    let s = m.signal(sig).expect("signal");
    m.decode_signal(f, s).expect("decodes").expect("present")
}

fn run(s: &Scenario, seed: u64, samples: usize) -> (Vec<TruthSample>, Vec<Vec<TimedFrame>>) {
    let mut sim = Simulator::new(s, seed).expect("sim");
    let mut truth = Vec::new();
    let mut frames = Vec::new();
    for _ in 0..samples {
        let mut out = Vec::new();
        truth.push(sim.step(&mut out));
        frames.push(out);
    }
    (truth, frames)
}

/// Angle an ideal gateway reads from a count, with the SENSORS.md calibration (written out
/// here independently of the simulator's tables), unwrapped near `near`.
fn angle(count: f64, offset: f64, dir: f64, near: f64) -> f64 {
    let res = 262_144.0;
    let a = ((count - offset) * dir).rem_euclid(res) / res * TAU;
    a + ((near - a) / TAU).round() * TAU
}

#[test]
fn frames_decode_to_the_truth() {
    let sensors = db("sensors.dbc");
    let s = Scenario::builtin("case2").expect("case2");
    let (truth, frames) = run(&s, 11, 2000);
    let motor_off = [1200.0, 250_000.0, 77_777.0];
    let link_off = [4000.0, 131_072.0, 9000.0];
    let motor_dir = [1.0, -1.0, 1.0];
    let ks = [800.0, 600.0, 300.0];
    let quantum = TAU / 262_144.0;
    let noise_bound = 6.0 * 2.618e-5 * 0.5f64.sqrt();
    let mut checked = 0;
    for (tr, fs) in truth.iter().zip(&frames) {
        assert_eq!(fs.len(), 9, "9 sensor frames per sample without faults");
        assert!(fs.windows(2).all(|w| w[0].time <= w[1].time));
        let t_k = DEFAULT_START_NS + (tr.t_s * 1e9).round() as u64;
        for f in fs {
            assert_eq!(f.iface.as_str(), "can0");
            assert!(f.time.as_nanos() > t_k && f.time.as_nanos() < t_k + 1_000_000);
            assert_eq!(decode(&sensors, &f.frame, "Counter") as u8, tr.counter);
            assert!(f.frame.is_fd());
        }
        for j in 0..3 {
            let m = sensors
                .message_by_name(&format!("Joint{}_MotorEncoder", j + 1))
                .expect("msg");
            let l = sensors
                .message_by_name(&format!("Joint{}_LinkEncoder", j + 1))
                .expect("msg");
            let fm = fs
                .iter()
                .find(|f| f.frame.id() == m.id)
                .expect("motor frame");
            let fl = fs
                .iter()
                .find(|f| f.frame.id() == l.id)
                .expect("link frame");
            let q = angle(
                decode(&sensors, &fl.frame, "Count"),
                link_off[j],
                1.0,
                tr.q[j],
            );
            assert!(
                (q - tr.q[j]).abs() <= quantum / 2.0 + noise_bound,
                "joint {j}: q {q} vs {}",
                tr.q[j]
            );
            let theta = angle(
                decode(&sensors, &fm.frame, "Count"),
                motor_off[j],
                motor_dir[j],
                tr.q[j],
            );
            let tau = ks[j] * (theta - q);
            assert!(
                (tau - tr.tau[j]).abs() <= ks[j] * (quantum + 2.0 * noise_bound),
                "joint {j}: τ {tau} vs {}",
                tr.tau[j]
            );
            assert_eq!(decode(&sensors, &fm.frame, "Error"), 0.0);
            checked += 1;
        }
    }
    assert_eq!(checked, 6000);
}

#[test]
fn accelerometer_frames_carry_the_modelled_volts() {
    let sensors = db("sensors.dbc");
    let s = Scenario::builtin("case1").expect("case1");
    let mut sim = Simulator::new(&s, 2).expect("sim");
    let mut engine = Engine::new(&s.spec, 2).expect("engine");
    let msg = sensors
        .message_by_name("Joint2_Accelerometer")
        .expect("msg");
    for _ in 0..3000 {
        let mut out = Vec::new();
        sim.step(&mut out);
        let (_, sample) = engine.step_sample();
        let f = out.iter().find(|f| f.frame.id() == msg.id).expect("frame");
        for (ax, name) in ["AxisX", "AxisY", "AxisZ"].iter().enumerate() {
            let v = decode(&sensors, &f.frame, name);
            assert!(
                (v - sample.accel_volts[1][ax]).abs() <= 0.0001 + 1e-12,
                "{v} vs {}",
                sample.accel_volts[1][ax]
            );
        }
    }
}

#[test]
fn same_seed_same_frames_different_seed_different() {
    let s = Scenario::builtin("case2-faults").expect("s");
    let (t1, f1) = run(&s, 5, 1500);
    let (t2, f2) = run(&s, 5, 1500);
    let (_, f3) = run(&s, 6, 1500);
    assert_eq!(t1, t2);
    assert_eq!(f1, f2);
    assert_ne!(f1, f3);
}

#[test]
fn fault_rates_roughly_as_configured() {
    let mut s = Scenario::builtin("case1").expect("s");
    let p = 0.01;
    s.spec.faults = scenario::FaultSpec {
        drop: p,
        duplicate: p,
        late: p,
        stuck: 0.002,
        corrupt: p,
        encoder_error: p,
        overload: p,
    };
    let mut sim = Simulator::new(&s, 3).expect("sim");
    let mut all = Vec::new();
    for _ in 0..4000 {
        sim.step(&mut all);
    }
    let st = sim.stats();
    let n = st.sensor_frames as f64;
    assert_eq!(st.sensor_frames, 36_000);
    let within = |count: u64, expect: f64| {
        let sigma = expect.sqrt();
        (count as f64 - expect).abs() < 4.0 * sigma + 1.0
    };
    assert!(within(st.dropped, p * n), "dropped {}", st.dropped);
    let kept = n - st.dropped as f64;
    assert!(within(st.duplicated, p * kept), "dup {}", st.duplicated);
    assert!(within(st.late, p * kept), "late {}", st.late);
    assert!(within(st.corrupted, p * kept), "corrupt {}", st.corrupted);
    assert!(
        within(st.encoder_errors, p * 24_000.0),
        "enc err {}",
        st.encoder_errors
    );
    assert!(
        within(st.overloads, p * 12_000.0),
        "overload {}",
        st.overloads
    );
    assert!(st.stuck > 20 && st.stuck < 80, "stuck {}", st.stuck);
    // The log stays time-ordered with late frames, and every frame count adds up.
    assert!(all.windows(2).all(|w| w[0].time <= w[1].time));
    let pending = st.sensor_frames - st.dropped + st.duplicated - all.len() as u64;
    assert!(pending < 64, "frames still in flight: {pending}");
    // Encoder error frames decode with Error = 1.
    let sensors = db("sensors.dbc");
    let errors = all
        .iter()
        .filter(|f| {
            let m = sensors.message_by_id(f.frame.id()).expect("id");
            m.name.contains("Encoder")
                && m.signal("Error")
                    .and_then(|s| m.decode_raw(&f.frame, s).ok().flatten())
                    == Some(1)
        })
        .count();
    assert!(errors as f64 > 0.5 * p * 24_000.0, "{errors}");
}

#[test]
fn faults_are_off_in_the_named_scenarios() {
    for (name, _) in Scenario::list() {
        let s = Scenario::builtin(name).expect("s");
        assert_eq!(s.spec.faults.any(), *name == "case2-faults", "{name}");
    }
}

#[test]
fn truth_frames_and_operator_enable() {
    let truth_db = db("truth.dbc");
    let gw = db("gateway.dbc");
    let s = Scenario::builtin("load").expect("load");
    let opts = SimOptions {
        truth_iface: IfaceName::new("vcan9"),
        operator_enable: true,
        ..SimOptions::default()
    };
    let mut sim = Simulator::with_options(&s, 1, opts).expect("sim");
    for k in 0..300u32 {
        let mut out = Vec::new();
        let tr = sim.step(&mut out);
        // 2-link arm: 4 sensor frames + 2 truth joints + end effector + enable.
        assert_eq!(out.len(), 2 * 3 + 2 + 1 + 1);
        let ee = truth_db.message_by_name("Truth_EndEffector").expect("m");
        let f = out
            .iter()
            .find(|f| f.frame.id() == ee.id)
            .expect("truth frame");
        assert_eq!(f.iface.as_str(), "vcan9");
        assert!((decode(&truth_db, &f.frame, "Mass") - tr.mass_kg).abs() < 1e-5 * tr.mass_kg);
        assert!((decode(&truth_db, &f.frame, "Fx") - tr.force_n[0]).abs() < 1e-5);
        let j1 = truth_db.message_by_name("Truth_Joint1").expect("m");
        let f = out
            .iter()
            .find(|f| f.frame.id() == j1.id)
            .expect("truth frame");
        assert!((decode(&truth_db, &f.frame, "Q") - tr.q[0]).abs() < 1e-6);
        let en = gw.message_by_name("AssistEnable").expect("m");
        let f = out
            .iter()
            .find(|f| f.frame.id() == en.id)
            .expect("enable frame");
        assert_eq!(f.iface.as_str(), "can1");
        assert_eq!(decode(&gw, &f.frame, "Enable"), 1.0);
        assert_eq!(decode(&gw, &f.frame, "Counter") as u32, k % 256);
    }
}

fn assist_frame(gw: &Database, torque2: f64, active: bool, good_crc: bool) -> Frame {
    let m = gw.message_by_name("AssistCommand").expect("m");
    let mut e = m.encoder();
    e.set(m.signal("Joint2Torque").expect("s"), torque2)
        .expect("set");
    e.set_raw(m.signal("Active").expect("s"), i64::from(active))
        .expect("set");
    let crc = hodo_can::dbc::crc::crc8_j1850(&e.payload()[..15]) ^ u8::from(!good_crc);
    e.set_raw(m.signal("Crc").expect("s"), i64::from(crc))
        .expect("set");
    e.frame()
}

#[test]
fn assist_commands_move_the_robot_only_when_enabled() {
    let gw = db("gateway.dbc");
    let s = Scenario::builtin("case1").expect("s");
    let run_with = |assist: bool, good_crc: bool| {
        let opts = SimOptions {
            assist,
            ..SimOptions::default()
        };
        let mut sim = Simulator::with_options(&s, 1, opts).expect("sim");
        let mut last = TruthSample::default();
        for _ in 0..500 {
            let f = TimedFrame {
                time: sim.now(),
                iface: opts.gateway_iface,
                frame: assist_frame(&gw, 5.0, true, good_crc),
            };
            sim.handle_frame(&f);
            let mut out = Vec::new();
            last = sim.step(&mut out);
        }
        (last, sim.stats())
    };
    let (base, _) = run_with(false, true);
    let (pushed, st) = run_with(true, true);
    let (rejected, st_bad) = run_with(true, false);
    assert_eq!(st.assist_commands, 500);
    assert_eq!(st_bad.assist_rejected, 500);
    // +5 N·m on joint 2's motor: the link-loop stiffness (≈ 0.1 kg·m² · (2π·3)²) yields
    // a positive deviation of a few hundredths of a radian.
    assert!(
        pushed.q[1] - base.q[1] > 0.01,
        "{} vs {}",
        pushed.q[1],
        base.q[1]
    );
    assert_eq!(rejected.q, base.q);
}

#[test]
fn now_advances_by_one_millisecond() {
    let s = Scenario::builtin("chirp").expect("s");
    let mut sim = Simulator::new(&s, 1).expect("sim");
    assert_eq!(sim.now().as_nanos(), DEFAULT_START_NS);
    let mut out = Vec::new();
    for _ in 0..3 {
        sim.step(&mut out);
    }
    assert_eq!(sim.now().as_nanos(), DEFAULT_START_NS + 3_000_000);
    assert_eq!(out.len(), 9, "single joint: 3 frames per sample");
}

#[test]
fn unknown_scenario_lists_known() {
    match Scenario::builtin("case9") {
        Err(SimError::UnknownScenario { known, .. }) => {
            for (n, _) in Scenario::list() {
                assert!(known.contains(n));
            }
        }
        other => panic!("{other:?}"),
    }
}
