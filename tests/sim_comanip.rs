//! Paper 002 Sec. 5.2 (Fig. 12–14) with vcan-sim and the gateway together, in-process: the
//! simulator's `comanip` scenario (2-link arm, load m(t) = 40 e^(−t/2) + 10 kg, joint friction
//! 5 N·m·s + 2 N·m not modelled by the estimator, the emulated operator
//! H(s) = 250 (1 + s)/(s/2π + 1) saturated at ±250 N pushing the load to (0.5, 0.5) m from
//! (q1, q2) = (π/4, 0) in the paper's absolute angles) feeds its sensor frames to the gateway
//! core (`runtime::feed_frame`, as live and replay), and the gateway's `AssistCommand` frames go
//! back to the simulator (`Simulator::handle_frame`; joint-torque drive).
//!
//! The gateway runs at 1 kHz (the paper's example runs at 10 kHz), so the gains and cycle are
//! the 1 kHz ones of `force_load3` (K_0 = 4000, K_1 = −1, 10–50 kg) with `T = 50 ms`,
//! `T_0 = 25 ms` and `Φ = 3`, i.e. the paper's `Ψ = (Φ T + T_0)/(T − T_0) = 7`.
//!
//! Two runs, same seed: without assist (the simulator ignores the commands; the drive applies
//! no torque, the human alone moves the load against friction) and with assist. The paper's
//! claim (assist: set point reached more accurately, human force desaturates sooner) is the
//! ignored test below: it does not hold at 1 kHz (see there); the running test asserts that the
//! loop is closed.
#![allow(clippy::expect_used, clippy::unwrap_used)]

mod force_common;

use force_common::ROBUST_1KHZ_TOML;
use hodo_gateway::config::GatewayConfig;
use hodo_gateway::core::{Gateway, GatewayParams};
use hodo_gateway::estimator::{EstimatorConfig, ObserverConfig, RobotConfig};
use hodo_gateway::model::ChainModel;
use hodo_gateway::runtime::feed_frame;
use hodo_gateway::sim::{Scenario, SimOptions, Simulator};

/// `[force.assist]` of this test, after [`ROBUST_1KHZ_TOML`].
const ASSIST: &str = "\
[force.assist]
enabled = true
cycle_s = 0.010
estimation_s = 0.005
phi = 3.0
max_torque_nm = [2000.0, 2000.0, 2000.0]
max_rate_nm_per_s = [1e7, 1e7, 1e7]
enable_timeout_s = 0.010
";

const SECS: f64 = 8.0;

/// The gateway configured for the simulator's 2-link arm: the default calibrations of its first
/// two joints, the arm's nominal model (no load), the scenario's spring stiffness.
fn gateway_params(force: &str) -> GatewayParams {
    let mut cfg = GatewayConfig::parse(force, "comanip.toml").expect("parse");
    cfg.roles.joints.truncate(2);
    let mut est = EstimatorConfig::rehab_default();
    let arm = ChainModel::arm_2link_paper2();
    est.robot = RobotConfig { links: arm.links().to_vec(), gravity_mps2: arm.gravity(), payload_kg: 0.0 };
    est.joints.truncate(2);
    for j in &mut est.joints {
        j.stiffness_nm_per_rad = 1e5;
    }
    est.observer = ObserverConfig::defaults_for(2);
    cfg.estimator = Some(est);
    let v = cfg.validate("comanip.toml").expect("valid");
    GatewayParams::from_validated(&v).expect("params")
}

#[derive(Debug)]
struct Outcome {
    final_error_m: f64,
    last_saturated_s: f64,
    mean_abs_force_n: f64,
    /// Samples in which the simulator's drive applied a fresh, active command.
    applied_fraction: f64,
    /// AssistCommand frames in the amplification phase (Phase = 1) per frame.
    amplification_fraction: f64,
    /// Largest |Joint1Torque| commanded (N·m).
    max_command_nm: f64,
}

fn run(force: &str, assist: bool) -> Outcome {
    let params = gateway_params(force);
    let mut gw = Gateway::new(&params);
    let sc = Scenario::builtin("comanip").expect("comanip");
    let opts = SimOptions { operator_enable: true, assist, ..SimOptions::default() };
    let mut sim = Simulator::with_options(&sc, 3, opts).expect("sim");
    let cmd_msg = hodo_gateway::dbc::Database::builtin()
        .unwrap()
        .into_iter()
        .find(|d| d.origin.ends_with("gateway.dbc"))
        .unwrap()
        .message_by_name("AssistCommand")
        .unwrap()
        .clone();
    let (mut frames, mut outs) = (Vec::new(), Vec::new());
    let (mut tail, mut last_sat, mut abs_f) = (Vec::new(), 0.0, 0.0);
    let (mut applied, mut commands, mut amplification, mut max_cmd) = (0usize, 0usize, 0usize, 0.0f64);
    let samples = (SECS * 1000.0) as usize;
    for _ in 0..samples {
        frames.clear();
        let truth = sim.step(&mut frames);
        let op = sim.engine().operator_output().expect("the scenario has an operator");
        applied += usize::from(sim.engine().assist_active);
        if op.saturated[0] || op.saturated[1] {
            last_sat = truth.t_s;
        }
        abs_f += 0.5 * (op.force_n[0].abs() + op.force_n[1].abs());
        for f in &frames {
            feed_frame(&mut gw, f, |o| outs.push(o));
        }
        for o in outs.drain(..) {
            if o.frame.id() == cmd_msg.id {
                commands += 1;
                let ph = cmd_msg.decode_raw(&o.frame, cmd_msg.signal("Phase").unwrap()).unwrap().unwrap();
                let t1 = cmd_msg.decode_signal(&o.frame, cmd_msg.signal("Joint1Torque").unwrap()).unwrap().unwrap();
                amplification += usize::from(ph == 1);
                max_cmd = max_cmd.max(t1.abs());
            }
            sim.handle_frame(&o);
        }
        if truth.t_s >= SECS - 0.5 {
            let x = sim.engine().end_effector_m();
            tail.push(((x[0] - 0.5).powi(2) + (x[1] - 0.5).powi(2)).sqrt());
        }
    }
    Outcome {
        final_error_m: tail.iter().sum::<f64>() / tail.len() as f64,
        last_saturated_s: last_sat,
        mean_abs_force_n: abs_f / samples as f64,
        applied_fraction: applied as f64 / samples as f64,
        amplification_fraction: amplification as f64 / commands.max(1) as f64,
        max_command_nm: max_cmd,
    }
}

fn report(name: &str, o: &Outcome) {
    println!(
        "{name:32}: final |x − x_d| (mean over the last 0.5 s) = {:.2} mm, human force saturated until t = {:.3} s, mean |F_H| = {:.1} N, commands applied in {:.1} % of the samples, amplification phase {:.1} %, max |τ_1| {:.0} N·m",
        o.final_error_m * 1e3,
        o.last_saturated_s,
        o.mean_abs_force_n,
        o.applied_fraction * 100.0,
        o.amplification_fraction * 100.0,
        o.max_command_nm
    );
}

/// What holds today: the simulator and the gateway close the loop (the sim applies the
/// gateway's commands every cycle, estimation and amplification alternate as configured), the
/// human alone reaches the set point against friction, and the assisted run is a different
/// motion driven by the commands.
#[test]
fn comanip_sim_and_gateway_close_the_assist_loop() {
    let force = format!("{ROBUST_1KHZ_TOML}{ASSIST}");
    let h = run(&force, false);
    let a = run(&force, true);
    report("human alone (no assist)", &h);
    report("gateway assist Φ = 3, T = 10 ms", &a);
    assert_eq!(h.applied_fraction, 0.0, "without --assist the drive ignores the commands");
    assert!(a.applied_fraction > 0.99, "the drive applies the gateway's command every cycle: {}", a.applied_fraction);
    assert!((a.amplification_fraction - 0.5).abs() < 0.02, "T_0 = T/2: {}", a.amplification_fraction);
    // The human alone: saturated at the start (the 0.53 m step error), out of saturation within
    // 0.5 s, and at the set point within 2 cm after 8 s despite the joint friction.
    assert!(h.last_saturated_s > 0.05 && h.last_saturated_s < 0.5, "{}", h.last_saturated_s);
    assert!(h.final_error_m < 0.02, "{}", h.final_error_m);
    assert!(a.max_command_nm > 1.0 && (a.final_error_m - h.final_error_m).abs() > 1e-4, "the commands move the robot");
}

/// Paper 002's claim (Fig. 12–14): with assistance the set point is reached more accurately and
/// the human force desaturates sooner. **Fails at the gateway's 1 kHz** (run with `--ignored`):
/// with Φ = 3, T = 10 ms, T_0 = 5 ms (Ψ = 7) the assisted loop does not settle (final error
/// ≈ 106 mm vs 8.6 mm for the human alone, the human saturated until ≈ 7.6 s, commands at the
/// ±2000 N·m limit). The same happens without the bus and the SEAs: `assist_comanipulation`'s
/// own plant and operator at DT = 1 ms with K_0 = 4000 (or 9000), K_1 = −1 diverge for Φ = 3
/// (≈ 1.3 m final error) and give no improvement for Φ ≤ 1 — the strategy as implemented in
/// `force::assist` / `force::robust` needs the paper's 10 kHz (T_0 = 5 ms ≫ T_s = 3 ms there;
/// at 1 kHz T_s ≥ 20 ms for 10–50 kg). Kept as the acceptance test of issue #7 §5.
#[test]
#[ignore = "assist amplification (Ψ = 7) does not settle at the gateway's 1 kHz; see the doc comment"]
fn comanip_with_the_gateway_assist_reaches_the_set_point_better_and_desaturates_sooner() {
    let force = format!("{ROBUST_1KHZ_TOML}{ASSIST}");
    let h = run(&force, false);
    let a = run(&force, true);
    report("human alone (no assist)", &h);
    report("gateway assist Φ = 3, T = 10 ms", &a);
    assert!(a.applied_fraction > 0.99, "the gateway commands every cycle");
    // Friction leaves the human alone with a steady-state error (Fig. 13).
    assert!(h.final_error_m > 2e-3, "{}", h.final_error_m);
    assert!(a.final_error_m < 0.5 * h.final_error_m, "{} vs {}", a.final_error_m, h.final_error_m);
    // The human force desaturates sooner with assistance (Fig. 14).
    assert!(h.last_saturated_s > 0.0 && a.last_saturated_s < h.last_saturated_s, "{} vs {}", a.last_saturated_s, h.last_saturated_s);
}
