//! Shared by the robot tests: the robots of `vcan-sim/scenarios/robot-*.toml` over a built-in
//! scenario, their simulated sensor samples as estimator inputs, and their true parameters.

use hodo_estimation::estimator::EstimatorConfig;
use hodo_estimation::sensors::{AccelSample, CycleInput, EncoderSample, JointInput};
use hodo_identify::chain::{parameters_of, Chain, PARAMS_PER_LINK};
use hodo_identify::{identify, Identified, Options, Payload, Source};
use hodo_model::{ChainModel, JointVector};
use nalgebra::DMatrix;
use vcan_sim::engine::{true_links, Engine};
use vcan_sim::scenario::{parse_toml_with_base, ScenarioSpec};
use vcan_sim::TruthSample;

/// A shortened commissioning procedure (2 levels per joint, two excitation periods).
pub const SHORT: &str = "\n[trajectory.commissioning]\npose_levels = 2\nhold_s = 1.5\n[trajectory.commissioning.excitation]\nperiods = 2\n";

/// Robot `name` (`vcan-sim/scenarios/<name>.toml`, plus `extra` TOML) over the built-in `base`.
pub fn robot(name: &str, extra: &str, base: &str) -> ScenarioSpec {
    let path = format!(
        "{}/../../vcan-sim/scenarios/{name}.toml",
        env!("CARGO_MANIFEST_DIR")
    );
    let text = std::fs::read_to_string(&path).expect("robot file") + extra;
    parse_toml_with_base(&text, &path, Some(base)).expect("valid")
}

/// The scenario's sensor samples as estimator inputs, its payload window, and the truth.
pub fn simulate(
    spec: &ScenarioSpec,
    seed: u64,
) -> (Vec<CycleInput>, Option<(f64, f64)>, Vec<TruthSample>) {
    let mut e = Engine::new(spec, seed).expect("engine");
    let window = e.program().and_then(|p| p.payload_window_s());
    let samples = (spec.duration_s * 1000.0) as usize;
    let n = e.joints();
    let (mut out, mut truth) = (Vec::with_capacity(samples), Vec::with_capacity(samples));
    for _ in 0..samples {
        let (t, s) = e.step_sample();
        let mut c = CycleInput::default();
        for j in 0..n {
            c.joints[j] = JointInput {
                motor: Some(EncoderSample {
                    count: s.motor_count[j],
                    error: false,
                }),
                link: Some(EncoderSample {
                    count: s.link_count[j],
                    error: false,
                }),
                accel: Some(AccelSample {
                    volts: s.accel_volts[j],
                    overload: s.accel_overload[j].iter().any(|&o| o),
                    fault: false,
                }),
            };
        }
        out.push(c);
        truth.push(t);
    }
    (out, window, truth)
}

/// The robot's true chain (as the engine builds it), without load.
pub fn true_model(spec: &ScenarioSpec) -> ChainModel {
    let nom = ChainModel::rehab_3link();
    ChainModel::new(&true_links(spec, &nom), nom.gravity(), 0.0).expect("true model")
}

/// The payload the commissioning scenario carries in its payload segment.
pub const PAYLOAD_KG: f64 = 2.0;
/// Where it carries it, in link 3's frame (m).
pub const PAYLOAD_AT_M: [f64; 2] = [0.2, 0.0];

/// Simulate `spec` (a commissioning run) with `seed` and identify it from the embedded
/// default config, with the payload when the run has a payload segment.
pub fn identify_run(spec: &ScenarioSpec, seed: u64) -> Identified {
    let (log, window, _) = simulate(spec, seed);
    let payload = window.map(|w| Payload {
        mass_kg: PAYLOAD_KG,
        at_m: PAYLOAD_AT_M,
        window_s: w,
    });
    identify(
        &[log],
        &EstimatorConfig::rehab_default(),
        payload,
        &Options::default(),
        |_, _| {},
    )
    .unwrap_or_else(|e| panic!("{}/{seed}: {e}", spec.name))
}

/// The robot's exact estimator config: the embedded default with every parameter the robot
/// file sets (links, springs, torque offsets, encoder zeros, accelerometer sensitivities,
/// radii, `τ_d`) replaced by the robot's true value.
pub fn exact_config(spec: &ScenarioSpec) -> EstimatorConfig {
    let mut c = EstimatorConfig::rehab_default();
    c.robot.links = true_model(spec).links().to_vec();
    let (p, s) = (&spec.plant, &spec.sensors);
    for (j, jc) in c.joints.iter_mut().enumerate() {
        jc.stiffness_nm_per_rad = p.stiffness_nm_per_rad[j];
        jc.zero_torque_offset_nm = p.torque_offset_nm[j];
        jc.motor_encoder.zero_offset_counts = s.motor_zero_offset[j];
        jc.link_encoder.zero_offset_counts = s.link_zero_offset[j];
        jc.accel.sensitivity_mv_per_g = s.accel_sensitivity_mv_per_g[j];
        jc.accel.mounting_radius_m = s.accel_radius_m[j];
    }
    c.accelerometer.discharge_time_constant_s = s.accel_tau_d_s;
    c
}

/// One checked parameter: name, identified, true, σ, tolerance.
#[derive(Debug)]
pub struct Check {
    pub name: String,
    pub got: f64,
    pub truth: f64,
    pub sigma: f64,
    pub tol: f64,
}

fn param(id: &Identified, table: &str, key: &str) -> (f64, f64) {
    let p = id
        .params
        .iter()
        .find(|p| p.table == table && p.key == key)
        .unwrap_or_else(|| panic!("{table}.{key}"));
    match p.source {
        Source::Identified { sigma } => (p.value, sigma),
        Source::Kept(_) => (p.value, f64::NAN),
    }
}

/// Tolerances (stated in docs/commissioning.md): link and motor zeros 10 counts,
/// stiffness 3 %, friction 0.03 N·m·s/rad and 0.03 N·m, the base inertial parameters 3 % of
/// their value (at least 0.003 in SI units), sensitivities 1.5 %, radii 5 mm, τ_d 5 %; and each
/// error within 3σ of the reported standard error, or within half its tolerance.
pub fn checks(spec: &ScenarioSpec, id: &Identified) -> Vec<Check> {
    let n = 3;
    let base = EstimatorConfig::rehab_default();
    let truth = true_model(spec);
    let mut out = Vec::new();
    let se = &spec.sensors;
    let p = &spec.plant;
    for j in 0..n {
        let t = format!("estimator.joints.{}", j + 1);
        let (v, s) = param(id, &format!("{t}.link_encoder"), "zero_offset_counts");
        out.push(Check {
            name: format!("link zero {}", j + 1),
            got: v,
            truth: se.link_zero_offset[j] as f64,
            sigma: s,
            tol: 10.0,
        });
        let (k, ks) = param(id, &t, "stiffness_nm_per_rad");
        out.push(Check {
            name: format!("stiffness {}", j + 1),
            got: k,
            truth: p.stiffness_nm_per_rad[j],
            sigma: ks,
            tol: 0.03 * p.stiffness_nm_per_rad[j],
        });
        let (tau0, _) = param(id, &t, "zero_torque_offset_nm");
        let cal = base.joints[j].motor_encoder;
        let expect = se.motor_zero_offset[j] as f64
            + cal.direction as f64 * (p.torque_offset_nm[j] - tau0)
                / p.stiffness_nm_per_rad[j]
                / cal.quantum_rad();
        let (v, s) = param(id, &format!("{t}.motor_encoder"), "zero_offset_counts");
        out.push(Check {
            name: format!("motor zero {}", j + 1),
            got: v,
            truth: expect,
            sigma: s,
            tol: 10.0,
        });
        let a = format!("{t}.accel");
        let (v, s) = param(id, &a, "sensitivity_mv_per_g.x");
        out.push(Check {
            name: format!("sensitivity x {}", j + 1),
            got: v,
            truth: se.accel_sensitivity_mv_per_g[j][0],
            sigma: s,
            tol: 0.015 * v,
        });
        let (v, s) = param(id, &a, "sensitivity_mv_per_g.y");
        out.push(Check {
            name: format!("sensitivity y {}", j + 1),
            got: v,
            truth: se.accel_sensitivity_mv_per_g[j][1],
            sigma: s,
            tol: 0.015 * v,
        });
        let (v, s) = param(id, &a, "mounting_radius_m");
        out.push(Check {
            name: format!("radius {}", j + 1),
            got: v,
            truth: se.accel_radius_m[j],
            sigma: s,
            tol: 0.005,
        });
    }
    let (v, s) = param(id, "estimator.accelerometer", "discharge_time_constant_s");
    out.push(Check {
        name: "tau_d".into(),
        got: v,
        truth: se.accel_tau_d_s,
        sigma: s,
        tol: 0.05 * se.accel_tau_d_s,
    });
    // Base inertial parameters: the identified columns against the truth regrouped onto them
    // (π_S + T (π_F,true − π_F,base), T from generic states).
    let model = ChainModel::new(&id.config.robot.links, [0.0, -9.80665], 0.0).expect("identified");
    let chain = Chain::of(&truth);
    let got = parameters_of(&model);
    let tru = parameters_of(&truth);
    let bas = parameters_of(&ChainModel::rehab_3link());
    let cols = PARAMS_PER_LINK * n;
    let mut w = DMatrix::zeros(0, cols);
    for s in 0..60 {
        let f = s as f64;
        let q = JointVector::new(
            (0.7 * f).sin() * 2.0,
            (1.1 * f).cos() * 2.0,
            (0.3 * f).sin() * 2.5,
        );
        let dq = JointVector::new((1.3 * f).cos(), (0.9 * f).sin(), (2.1 * f).cos());
        let ddq = JointVector::new(
            (0.4 * f).sin() * 4.0,
            (1.7 * f).cos() * 3.0,
            (0.8 * f).sin() * 5.0,
        );
        let y = chain.regressor(&q, &dq, &ddq, 0.01);
        let r0 = w.nrows();
        w = w.insert_rows(r0, n, 0.0);
        for j in 0..n {
            for c in 0..cols {
                w[(r0 + j, c)] = y[j][c];
            }
        }
    }
    // Selected = the columns whose parameter is reported as identified.
    let kinds = ["mass_kg", "", "", "viscous_nms", "coulomb_nm"];
    let mut sel = Vec::new();
    for c in 0..cols {
        let i = c / PARAMS_PER_LINK;
        let kind = c % PARAMS_PER_LINK;
        let identified = if kind == 1 || kind == 2 {
            true
        } else {
            matches!(param(id, &format!("estimator.robot.links.{}", i + 1), kinds[kind]).1, s if s.is_finite())
        };
        if identified {
            sel.push(c);
        }
    }
    let fixed: Vec<usize> = (0..cols).filter(|c| !sel.contains(c)).collect();
    let ws = DMatrix::from_fn(w.nrows(), sel.len(), |r, k| w[(r, sel[k])]);
    let wf = DMatrix::from_fn(w.nrows(), fixed.len(), |r, k| w[(r, fixed[k])]);
    let t = ws.clone().svd(true, true).solve(&wf, 1e-12).expect("solve");
    for (k, &c) in sel.iter().enumerate() {
        let mut expect = tru[c];
        for (f, &cf) in fixed.iter().enumerate() {
            expect += t[(k, f)] * (tru[cf] - bas[cf]);
        }
        let names = ["m", "m·c", "I+m·c²", "b", "f_c"];
        let tol = match c % PARAMS_PER_LINK {
            3 | 4 => 0.03,
            _ => (0.03 * expect.abs()).max(0.003),
        };
        out.push(Check {
            name: format!(
                "{} link {}",
                names[c % PARAMS_PER_LINK],
                c / PARAMS_PER_LINK + 1
            ),
            got: got[c],
            truth: expect,
            sigma: f64::NAN,
            tol,
        });
    }
    out
}

pub fn assert_checks(label: &str, checks: &[Check]) {
    let mut bad = Vec::new();
    for c in checks {
        let err = c.got - c.truth;
        eprintln!(
            "{label} {:<16} got {:>12.5} true {:>12.5} err {:>10.3e} σ {:>9.2e} tol {:.3e}",
            c.name, c.got, c.truth, err, c.sigma, c.tol
        );
        if !(err.abs() <= c.tol)
            || (c.sigma.is_finite() && err.abs() > 3.0 * c.sigma && err.abs() > 0.5 * c.tol)
        {
            bad.push(c.name.clone());
        }
    }
    assert!(
        bad.is_empty(),
        "{label}: out of tolerance or beyond 3σ: {bad:?}"
    );
}
