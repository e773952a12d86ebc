//! The fused acceleration (`hodo_estimation::fusion`, `FusedAccel`) against every other estimate,
//! as emitted (decoded from the gateway's `Joint2_Estimates` frames, f32 on the bus), over 3
//! seeds each of `case1`, `case2` and `disturbance` (vcan-sim, in-process, embedded default
//! config, 10 s, window from 1 s: the observers' and filters' transient).
//!
//! Target: per run, the joint-2 RMS error against the simulator's truth of the
//! fused estimate is at most 0.7 × that of the best other estimate of the same run (HODO
//! filtered, SOSML, momentum observer, accelerometers — each through the 50 Hz Butterworth), and
//! no worse than the best other in each of the bands 0–1, 1–5 and 5–8 Hz.
//!
//! Band errors: the error signal split by zero-phase Butterworth low-passes (4th order, run
//! forward and backward: `sosfiltfilt`, checked against SciPy in `crates/hodo-estimation/tests/filter_scipy.rs`) at 1, 5
//! and 8 Hz; 0–1 Hz = LP₁, 1–5 Hz = LP₅ − LP₁, 5–8 Hz = LP₈ − LP₅ (zero-phase, so the
//! differences are exact complementary splits). `cargo test --release --test fusion_target --
//! --nocapture` prints the table the README's claims section quotes.

use hodo_core::drive::{feed_frame, flush_cycles};
use hodo_core::Gateway;
use hodo_estimation::filter::{sosfiltfilt, SosCoeffs};
use hodo_gateway::config::GatewayConfig;
use hodo_testkit::rms;
use vcan_sim::{Scenario, SimOptions, Simulator};

const DURATION_S: f64 = 10.0;
const TRANSIENT_S: f64 = 1.0;
const FS_HZ: f64 = 1000.0;

/// Other estimates, then the fused one: (name, signal, validity signal).
const SIGNALS: [(&str, &str, &str); 5] = [
    ("HODO", "HodoAccel", "HodoValid"),
    ("SOSML", "SosmlAccel", "SosmlValid"),
    ("momentum", "MomentumAccel", "MomentumValid"),
    ("accelerometers", "AccelerometerAccel", "AccelerometerValid"),
    ("fused", "FusedAccel", "FusedValid"),
];
const FUSED: usize = 4;

/// Per estimate: the joint-2 error samples in the window.
fn run(scenario: &str, seed: u64) -> Vec<Vec<f64>> {
    run_with(scenario, seed, true)
}

/// As [`run`], with the HODO's external-torque compensation (Sec. V-C) on or off.
fn run_with(scenario: &str, seed: u64, compensation: bool) -> Vec<Vec<f64>> {
    let mut cfg = GatewayConfig::embedded_default().expect("default config");
    let mut est = cfg.estimator.clone().unwrap_or_default();
    est.observer.external_torque_compensation = compensation;
    cfg.estimator = Some(est);
    let v = cfg.validate("default").expect("valid");
    let mut gw = Gateway::new(&v.params);
    let sc = Scenario::builtin(scenario).expect("scenario");
    let opts = SimOptions {
        sensor_iface: v.sensors_iface,
        gateway_iface: v.gateway_iface,
        ..SimOptions::default()
    };
    let mut sim = Simulator::with_options(&sc, seed, opts).expect("sim");
    let m = v
        .gateway_db
        .message_by_name("Joint2_Estimates")
        .expect("Joint2_Estimates");
    let sigs: Vec<_> = SIGNALS
        .iter()
        .map(|(_, s, ok)| (m.signal(s).expect(s), m.signal(ok).expect(ok)))
        .collect();
    let mut truth = Vec::new();
    let mut est: Vec<Vec<f64>> = vec![Vec::new(); SIGNALS.len()];
    let mut frames = Vec::new();
    let mut outputs = Vec::new();
    let samples = (DURATION_S * FS_HZ).round() as usize;
    for _ in 0..samples {
        frames.clear();
        let t = sim.step(&mut frames);
        truth.push((t.t_s, t.ddq[1]));
        frames.sort_by_key(|f| f.time);
        for f in &frames {
            feed_frame(&mut gw, f, |o| outputs.push(o));
        }
    }
    flush_cycles(&mut gw, |o| outputs.push(o));
    for (i, o) in outputs.iter().filter(|o| o.frame.id() == m.id).enumerate() {
        for (k, (s, ok)) in sigs.iter().enumerate() {
            let valid = m.decode_signal(&o.frame, *ok).unwrap() == Some(1.0);
            // Valid from the 2nd cycle on (the velocity needs two angles).
            assert!(
                valid || i < 2,
                "{scenario}/{seed}: {} invalid at cycle {i} of a fault-free run",
                SIGNALS[k].0
            );
            est[k].push(m.decode_signal(&o.frame, *s).unwrap().unwrap());
        }
    }
    assert_eq!(est[0].len(), samples, "one frame per cycle");
    est.iter()
        .map(|e| {
            e.iter()
                .zip(&truth)
                .filter(|(_, (t, _))| *t >= TRANSIENT_S)
                .map(|(x, (_, a))| x - a)
                .collect()
        })
        .collect()
}

/// RMS of `e` in the bands 0–1, 1–5, 5–8 Hz (module doc).
fn bands(e: &[f64]) -> [f64; 3] {
    let lp = |f: f64| {
        let c = SosCoeffs::butterworth_lowpass(4, f, FS_HZ).unwrap();
        sosfiltfilt(&c, e).unwrap()
    };
    let (l1, l5, l8) = (lp(1.0), lp(5.0), lp(8.0));
    let diff = |a: &[f64], b: &[f64]| -> Vec<f64> { a.iter().zip(b).map(|(x, y)| x - y).collect() };
    [rms(&l1), rms(&diff(&l5, &l1)), rms(&diff(&l8, &l5))]
}

#[test]
fn fused_estimate_beats_every_other_by_the_0_7_target() {
    let runs: Vec<(&str, u64)> = ["case1", "case2", "disturbance"]
        .iter()
        .flat_map(|s| (1..=3).map(move |seed| (*s, seed)))
        .collect();
    // Two cores: the runs in two threads.
    let results: Vec<_> = std::thread::scope(|sc| {
        let (a, b) = runs.split_at(runs.len() / 2);
        let h: Vec<_> = [a, b]
            .into_iter()
            .map(|part| {
                sc.spawn(move || {
                    part.iter()
                        .map(|(s, seed)| run(s, *seed))
                        .collect::<Vec<_>>()
                })
            })
            .collect();
        h.into_iter().flat_map(|h| h.join().unwrap()).collect()
    });
    let mut failures = Vec::new();
    println!("run                total RMS (rad/s²): HODO SOSML momentum accel | fused (ratio) ; bands 0-1/1-5/5-8 Hz: best other | fused");
    for ((scenario, seed), errs) in runs.iter().zip(&results) {
        let total: Vec<f64> = errs.iter().map(|e| rms(e)).collect();
        let best = total[..FUSED].iter().copied().fold(f64::INFINITY, f64::min);
        let b: Vec<[f64; 3]> = errs.iter().map(|e| bands(e)).collect();
        let mut best_band = [f64::INFINITY; 3];
        for x in &b[..FUSED] {
            for i in 0..3 {
                best_band[i] = best_band[i].min(x[i]);
            }
        }
        let ratio = total[FUSED] / best;
        if *seed == 1 {
            for (k, (name, _, _)) in SIGNALS.iter().enumerate() {
                println!(
                    "  {scenario} s1 {name:<15} total {:.3}  bands 0-1 {:.3}  1-5 {:.3}  5-8 {:.3}",
                    total[k], b[k][0], b[k][1], b[k][2]
                );
            }
        }
        println!(
            "{scenario:<11} s{seed}  {:.3} {:.3} {:.3} {:.3} | {:.3} ({ratio:.3}) ; {:.3}/{:.3}/{:.3} | {:.3}/{:.3}/{:.3}",
            total[0], total[1], total[2], total[3], total[FUSED],
            best_band[0], best_band[1], best_band[2], b[FUSED][0], b[FUSED][1], b[FUSED][2]
        );
        if ratio > 0.7 {
            failures.push(format!("{scenario}/{seed}: total ratio {ratio:.3} > 0.7"));
        }
        for (i, band) in ["0-1", "1-5", "5-8"].iter().enumerate() {
            if b[FUSED][i] > best_band[i] {
                failures.push(format!(
                    "{scenario}/{seed}: band {band} Hz fused {:.4} > best other {:.4}",
                    b[FUSED][i], best_band[i]
                ));
            }
        }
    }
    assert!(failures.is_empty(), "{failures:#?}");
}

/// The HODO paper's Fig. 8: the external-torque compensation (Sec. V-C, `f* = f + M̂⁻¹τ̂_ext`) lowers
/// the HODO's acceleration error in 0–5 Hz on `case2` (human torques band-limited to 8 Hz).
/// Measured over 3 seeds as emitted (HODO through the 50 Hz Butterworth), the 0–5 Hz band = LP₅ of
/// the error (module doc). Asserted: lower with the compensation on every seed.
#[test]
fn external_torque_compensation_lowers_the_0_5_hz_error() {
    let lp5 = |e: &[f64]| {
        let c = SosCoeffs::butterworth_lowpass(4, 5.0, FS_HZ).unwrap();
        rms(&sosfiltfilt(&c, e).unwrap())
    };
    let runs: Vec<_> = std::thread::scope(|sc| {
        let h: Vec<_> = [true, false]
            .into_iter()
            .map(|on| {
                sc.spawn(move || {
                    (1..=3)
                        .map(|seed| lp5(&run_with("case2", seed, on)[0]))
                        .collect::<Vec<_>>()
                })
            })
            .collect();
        h.into_iter().map(|h| h.join().unwrap()).collect()
    });
    println!(
        "case2, HODO 0-5 Hz RMS error with / without external-torque compensation: {:.3?} / {:.3?}",
        runs[0], runs[1]
    );
    for (on, off) in runs[0].iter().zip(&runs[1]) {
        assert!(on < off, "with {on} vs without {off}");
    }
}
