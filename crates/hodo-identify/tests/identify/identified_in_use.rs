//! The identified config in use: on each robot of `vcan-sim/scenarios/robot-*.toml`, the
//! commissioning run (shortened: 8 poses, two excitation periods) is identified, then a `case2`
//! run of the same robot (20 s, window from 1 s) is estimated twice, with the identified config
//! and with the robot's exact one (every parameter the robot file sets at its true value). The
//! sensor samples go straight into the estimator (`EstimatorState`), which is what `replay`
//! runs on the decoded frames.
//!
//! Asserted per robot and seed (4 robots × 3 seeds): every identified parameter within its
//! tolerance (docs/commissioning.md) and its error within 3σ of its standard error or half its
//! tolerance (`common::checks`); and with the identified config:
//! - the `Torque` bias (mean of estimate − truth) at most 0.05 N·m on every joint;
//! - the `ExtTorque` RMS error at most 1.15 × the exact config's, and at most 0.3 × the true
//!   external torque's RMS, on every joint;
//! - every acceleration estimate's RMS error against the true `q̈` (HODO, SOSML, momentum,
//!   accelerometers, fused) at most 5 % above the exact config's, on every joint.
//!
//! And so that this says something about the identification: with the embedded default config
//! (the model's nominal robot) every robot has a torque bias above 0.05 N·m on some joint.
//!
//! `cargo test -p hodo-identify --test identify identified_in_use:: -- --nocapture` prints the table that
//! docs/commissioning.md quotes.

use crate::common::{assert_checks, checks, exact_config, identify_run, robot, simulate, SHORT};
use hodo_estimation::estimator::{
    CycleOutput, EstimatorConfig, EstimatorParams, EstimatorState, JointEstimate,
};
use hodo_estimation::sensors::CycleInput;
use vcan_sim::TruthSample;

const ROBOTS: [&str; 4] = ["robot-a", "robot-b", "robot-c", "robot-d"];
const SEEDS: [u64; 3] = [1, 2, 3];
const JOINTS: usize = 3;
const TRANSIENT_S: f64 = 1.0;

/// An acceleration estimate of a joint's output.
type Accel = fn(&JointEstimate) -> f64;

/// Acceleration estimates, by name.
const ACCELS: [(&str, Accel); 5] = [
    ("HODO", |e| e.hodo),
    ("SOSML", |e| e.sosml),
    ("momentum", |e| e.momentum),
    ("accelerometers", |e| e.accelerometer),
    ("fused", |e| e.fused),
];

/// Per joint: torque bias, ext-torque RMS error, true ext-torque RMS, acceleration RMS errors.
#[derive(Debug, Clone, Copy)]
struct Scores {
    torque_bias: [f64; JOINTS],
    ext_rms: [f64; JOINTS],
    ext_truth_rms: [f64; JOINTS],
    accel_rms: [[f64; ACCELS.len()]; JOINTS],
}

fn estimate(cfg: &EstimatorConfig, inputs: &[CycleInput], truth: &[TruthSample]) -> Scores {
    let p = EstimatorParams::from_config(cfg).expect("valid config");
    let mut st = EstimatorState::new(&p);
    let outs: Vec<CycleOutput> = inputs.iter().map(|c| st.step(&p, c)).collect();
    let mut s = Scores {
        torque_bias: [0.0; JOINTS],
        ext_rms: [0.0; JOINTS],
        ext_truth_rms: [0.0; JOINTS],
        accel_rms: [[0.0; ACCELS.len()]; JOINTS],
    };
    let mut n = 0.0;
    for (o, t) in outs.iter().zip(truth).filter(|(_, t)| t.t_s >= TRANSIENT_S) {
        n += 1.0;
        for j in 0..JOINTS {
            let e = &o.joints[j];
            assert!(
                e.valid.torque && e.valid.ext_torque && e.valid.hodo && e.valid.fused,
                "invalid estimate at {} s",
                t.t_s
            );
            s.torque_bias[j] += e.torque_nm - t.tau[j];
            s.ext_rms[j] += (e.ext_torque_nm - t.tau_ext[j]).powi(2);
            s.ext_truth_rms[j] += t.tau_ext[j].powi(2);
            for (k, (_, get)) in ACCELS.iter().enumerate() {
                s.accel_rms[j][k] += (get(e) - t.ddq[j]).powi(2);
            }
        }
    }
    for j in 0..JOINTS {
        s.torque_bias[j] /= n;
        s.ext_rms[j] = (s.ext_rms[j] / n).sqrt();
        s.ext_truth_rms[j] = (s.ext_truth_rms[j] / n).sqrt();
        for k in 0..ACCELS.len() {
            s.accel_rms[j][k] = (s.accel_rms[j][k] / n).sqrt();
        }
    }
    s
}

/// (identified, exact, default) scores of one robot and seed.
fn run(name: &str, seed: u64) -> (Scores, Scores, Scores) {
    let commissioning = robot(name, SHORT, "commissioning");
    let id = identify_run(&commissioning, seed);
    assert_checks(&format!("{name}/{seed}"), &checks(&commissioning, &id));
    let mut case2 = robot(name, "", "case2");
    case2.duration_s = 20.0;
    let (inputs, _, truth) = simulate(&case2, seed);
    (
        estimate(&id.config, &inputs, &truth),
        estimate(&exact_config(&case2), &inputs, &truth),
        estimate(&EstimatorConfig::rehab_default(), &inputs, &truth),
    )
}

#[test]
fn the_identified_config_does_what_the_exact_one_does() {
    let runs: Vec<(&str, u64)> = ROBOTS
        .iter()
        .flat_map(|r| SEEDS.iter().map(move |s| (*r, *s)))
        .collect();
    // Two cores: the runs in two threads.
    let results: Vec<(Scores, Scores, Scores)> = std::thread::scope(|sc| {
        let (a, b) = runs.split_at(runs.len() / 2);
        let h: Vec<_> = [a, b]
            .into_iter()
            .map(|part| sc.spawn(move || part.iter().map(|(r, s)| run(r, *s)).collect::<Vec<_>>()))
            .collect();
        h.into_iter().flat_map(|h| h.join().unwrap()).collect()
    });
    println!(
        "robot/seed j | torque bias (N·m) | ExtTorque RMS: identified / exact / truth (ratio to truth) | worst accel ratio identified/exact"
    );
    let mut failures = Vec::new();
    for ((name, seed), (id, ex, default)) in runs.iter().zip(&results) {
        for j in 0..JOINTS {
            let (worst_k, worst) = (0..ACCELS.len())
                .map(|k| (k, id.accel_rms[j][k] / ex.accel_rms[j][k]))
                .fold((0, 0.0), |a, b| if b.1 > a.1 { b } else { a });
            println!(
                "{name}/{seed} j{} | {:+.4} | {:.3} / {:.3} / {:.3} ({:.2}) | {worst:.3} ({})",
                j + 1,
                id.torque_bias[j],
                id.ext_rms[j],
                ex.ext_rms[j],
                id.ext_truth_rms[j],
                id.ext_rms[j] / id.ext_truth_rms[j],
                ACCELS[worst_k].0
            );
            let label = format!("{name}/{seed} joint {}", j + 1);
            if id.torque_bias[j].abs() > 0.05 {
                failures.push(format!(
                    "{label}: torque bias {:+.4} N·m",
                    id.torque_bias[j]
                ));
            }
            if id.ext_rms[j] > 1.15 * ex.ext_rms[j] {
                failures.push(format!(
                    "{label}: ExtTorque {:.4} > 1.15 × exact {:.4}",
                    id.ext_rms[j], ex.ext_rms[j]
                ));
            }
            if id.ext_rms[j] > 0.3 * id.ext_truth_rms[j] {
                failures.push(format!(
                    "{label}: ExtTorque {:.4} > 0.3 × truth {:.4}",
                    id.ext_rms[j], id.ext_truth_rms[j]
                ));
            }
            if worst > 1.05 {
                failures.push(format!(
                    "{label}: {} error {worst:.3} × the exact config's",
                    ACCELS[worst_k].0
                ));
            }
        }
        let worst_default = default
            .torque_bias
            .iter()
            .fold(0.0f64, |a, b| a.max(b.abs()));
        println!("{name}/{seed}    | default config: worst torque bias {worst_default:.3} N·m");
        if worst_default <= 0.05 {
            failures.push(format!(
                "{name}/{seed}: the default config's torque bias {worst_default:.4} N·m: not a mismatched robot"
            ));
        }
    }
    assert!(failures.is_empty(), "{failures:#?}");
}
