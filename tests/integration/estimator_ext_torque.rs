//! The emitted external torque (`Joint{1,2,3}_Estimates.ExtTorque`, the generalized-momentum
//! observer of `hodo_estimation::observer::gm`) against the simulator's true external torque,
//! on `case2` with the plant exactly the gateway's model (`mass_scale = friction_scale = 1`), so
//! that what remains is the observer's own error: noise and lag, not model error.
//!
//! Target, per joint and seed (3 seeds, 20 s, window from 1 s): the RMS error is at most 0.3 ×
//! the true external torque's RMS. The paper's first-order observer (`K_m = 50 /s`, eq. 17) is
//! run beside it on the same frames: its joint-1 error is above the true torque's RMS, which is
//! why it is not the default (the module doc of `gm` says where that error comes from).
//!
//! Where the error lies: its RMS in the bands 0–10 Hz (the human's effort: lag), 10–50 Hz and
//! 50–500 Hz (noise), split by zero-phase Butterworth low-passes (4th order, `sosfiltfilt`) at
//! 10 and 50 Hz. `cargo test --test integration estimator_ext_torque:: -- --nocapture` prints the table that
//! `docs/estimation.md` quotes.

use hodo_core::drive::{feed_frame, flush_cycles};
use hodo_core::Gateway;
use hodo_estimation::estimator::GmConfig;
use hodo_estimation::filter::{sosfiltfilt, SosCoeffs};
use hodo_gateway::config::GatewayConfig;
use hodo_testkit::rms;
use vcan_sim::{Scenario, SimOptions, Simulator};

const DURATION_S: f64 = 20.0;
const TRANSIENT_S: f64 = 1.0;
const FS_HZ: f64 = 1000.0;
const JOINTS: usize = 3;
const SEEDS: [u64; 3] = [1, 2, 3];

/// `case2` with the plant exactly the model.
const EXACT_CASE2: &str = r#"
base = "case2"
name = "case2-exact"
description = "case2 with the plant exactly the gateway's model"
[plant]
mass_scale = 1.0
friction_scale = 1.0
"#;

/// Per joint: (estimate, truth) over the window.
type Run = Vec<(Vec<f64>, Vec<f64>)>;

fn run(seed: u64, gm: Option<GmConfig>) -> Run {
    let mut cfg = GatewayConfig::embedded_default().expect("default config");
    let mut est = cfg.estimator.clone().unwrap_or_default();
    if let Some(gm) = gm {
        est.observer.gm = gm;
    }
    cfg.estimator = Some(est);
    let v = cfg.validate("default").expect("valid");
    let mut gw = Gateway::new(&v.params);
    let sc = Scenario::from_toml(EXACT_CASE2, "case2-exact").expect("scenario");
    let opts = SimOptions {
        sensor_iface: v.sensors_iface,
        gateway_iface: v.gateway_iface,
        ..SimOptions::default()
    };
    let mut sim = Simulator::with_options(&sc, seed, opts).expect("sim");
    let msgs: Vec<_> = (1..=JOINTS)
        .map(|j| {
            let m = v
                .gateway_db
                .message_by_name(&format!("Joint{j}_Estimates"))
                .expect("estimates message");
            let s = (
                m.signal("ExtTorque").unwrap(),
                m.signal("ExtTorqueValid").unwrap(),
            );
            (m.clone(), s)
        })
        .collect();
    let (mut frames, mut outputs, mut truth) = (Vec::new(), Vec::new(), Vec::new());
    let samples = (DURATION_S * FS_HZ).round() as usize;
    for _ in 0..samples {
        frames.clear();
        let t = sim.step(&mut frames);
        truth.push((t.t_s, t.tau_ext));
        frames.sort_by_key(|f| f.time);
        for f in &frames {
            feed_frame(&mut gw, f, |o| outputs.push(o));
        }
    }
    flush_cycles(&mut gw, |o| outputs.push(o));
    msgs.iter()
        .enumerate()
        .map(|(j, (m, (sig, ok)))| {
            let est: Vec<(f64, bool)> = outputs
                .iter()
                .filter(|o| o.frame.id() == m.id)
                .map(|o| {
                    (
                        m.decode_signal(&o.frame, *sig).unwrap().unwrap(),
                        m.decode_signal(&o.frame, *ok).unwrap() == Some(1.0),
                    )
                })
                .collect();
            assert_eq!(est.len(), samples, "one estimate frame per cycle");
            est.iter()
                .zip(&truth)
                .filter(|(_, (t, _))| *t >= TRANSIENT_S)
                .map(|((x, valid), (_, tau))| {
                    assert!(
                        valid,
                        "seed {seed}: joint {} invalid in a fault-free run",
                        j + 1
                    );
                    (*x, tau[j])
                })
                .unzip()
        })
        .collect()
}

/// RMS of `e` in 0–10, 10–50 and 50–500 Hz (module doc).
fn bands(e: &[f64]) -> [f64; 3] {
    let lp =
        |f: f64| sosfiltfilt(&SosCoeffs::butterworth_lowpass(4, f, FS_HZ).unwrap(), e).unwrap();
    let (l10, l50) = (lp(10.0), lp(50.0));
    let mid: Vec<f64> = l50.iter().zip(&l10).map(|(a, b)| a - b).collect();
    let high: Vec<f64> = e.iter().zip(&l50).map(|(a, b)| a - b).collect();
    [rms(&l10), rms(&mid), rms(&high)]
}

/// Per joint: (error RMS / truth RMS, error RMS, truth RMS, band RMS).
fn judge(r: &Run) -> Vec<(f64, f64, f64, [f64; 3])> {
    r.iter()
        .map(|(x, t)| {
            let e: Vec<f64> = x.iter().zip(t).map(|(a, b)| a - b).collect();
            let (err, truth) = (rms(&e), rms(t));
            (err / truth, err, truth, bands(&e))
        })
        .collect()
}

#[test]
fn the_external_torque_error_is_at_most_0_3_of_the_true_torque_on_every_joint() {
    let paper = GmConfig {
        km_per_s: Some(vec![50.0; JOINTS]),
        order: None,
        cutoff_hz: None,
    };
    // Two cores: the default and the paper's observer in two threads.
    let (default, first_order): (Vec<Run>, Vec<Run>) = std::thread::scope(|sc| {
        let a = sc.spawn(|| SEEDS.iter().map(|&s| run(s, None)).collect());
        let b = sc.spawn(|| SEEDS.iter().map(|&s| run(s, Some(paper.clone()))).collect());
        (a.join().unwrap(), b.join().unwrap())
    });
    println!("observer               seed joint | truth RMS | error RMS (ratio) | error 0-10 / 10-50 / 50-500 Hz (N·m)");
    let mut failures = Vec::new();
    for (name, runs) in [
        ("Butterworth 3, 25 Hz", &default),
        ("first order, 50 /s", &first_order),
    ] {
        for (seed, r) in SEEDS.iter().zip(runs) {
            for (j, (ratio, err, truth, b)) in judge(r).into_iter().enumerate() {
                println!(
                    "{name:<22} s{seed}   j{}    | {truth:.3}     | {err:.3} ({ratio:.2})      | {:.3} / {:.3} / {:.3}",
                    j + 1,
                    b[0],
                    b[1],
                    b[2]
                );
                if runs == &default && ratio > 0.3 {
                    failures.push(format!(
                        "seed {seed} joint {}: ratio {ratio:.3} > 0.3",
                        j + 1
                    ));
                }
                if runs == &first_order && j == 0 && ratio <= 1.0 {
                    failures.push(format!(
                        "seed {seed}: the first-order observer's joint-1 ratio {ratio:.3} is not above 1"
                    ));
                }
            }
        }
    }
    assert!(failures.is_empty(), "{failures:#?}");
}
