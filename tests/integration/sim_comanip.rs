//! S. Lichiardopol, N. van de Wouw, H. Nijmeijer, "Robust disturbance estimation for human–robotic
//! comanipulation" (John Wiley & Sons, 2013), Sec. 5.2 (Fig. 12–14) with vcan-sim and the gateway
//! together, in-process: the simulator's `comanip` scenario (2-link arm, load m(t) = 40 e^(−t/2) +
//! 10 kg, joint friction 5 N·m·s + 2 N·m not modelled by the estimator, the emulated operator H(s)
//! = 250 (1 + s)/(s/2π + 1) saturated at ±250 N pushing the load to (0.5, 0.5) m from (q1, q2) =
//! (π/4, 0) in the paper's absolute angles) feeds its sensor frames to the gateway core
//! (`hodo_core::drive::feed_frame`, as live and replay), and the gateway's `AssistCommand` frames
//! go back to the simulator (`Simulator::handle_frame`; joint-torque drive).
//!
//! The gateway runs `config/comanip.toml` at 1 kHz (the paper's example runs at 10 kHz): the
//! 1 kHz design of `force::assist` ("Choosing T, T_0 and K_0 at 1 kHz"), `K_0 = 3500`,
//! `K_1 = −1`, q̈ by plain backward difference of the velocity, `T = 50 ms`, `T_0 = 25 ms`,
//! `Φ = 3` (the paper's `Ψ = 7`). The paper's own `T = 10 ms`, `T_0 = 5 ms` needs its 10 kHz estimator
//! (`T_s = 3 ms`); at 1 kHz it does not settle (measured: 339 mm final error).
//!
//! Sensing: the scenario's sensors are those of every other scenario (VLX-60 link encoders,
//! 18-bit with 2.6e-5 rad noise; PCB 356A01 accelerometers). The paper measures velocity with
//! gyroscopes; the bus carries none, and the backward difference of the encoders is far too
//! noisy for the amplified estimate `Ψ K_0 η` (≈ 0.5 kN of noise: the loop does not settle).
//! The gateway therefore runs its accelerometer-aided velocity (`force::velocity`, 3 Hz).
//!
//! Two runs per seed: without assist (the simulator ignores the commands; the drive applies
//! no torque, the human alone moves the load against friction) and with assist.

use hodo_core::drive::feed_frame;
use hodo_core::{Gateway, GatewayParams};
use hodo_force::VelocitySource;
use hodo_gateway::config::GatewayConfig;
use std::path::Path;
use vcan_sim::{Scenario, SimOptions, Simulator};

const SECS: f64 = 8.0;

/// `config/comanip.toml`: the gateway configured for the simulator's 2-link arm and the 1 kHz
/// assist design (the file a user runs with `hodo-gateway run --config`).
fn comanip_config() -> GatewayConfig {
    GatewayConfig::load(&Path::new(env!("CARGO_MANIFEST_DIR")).join("config/comanip.toml"))
        .expect("config/comanip.toml")
}

fn gateway_params(cfg: &GatewayConfig) -> GatewayParams {
    let v = cfg.clone().validate("config/comanip.toml").expect("valid");
    v.params.clone()
}

#[derive(Debug)]
struct Outcome {
    final_error_m: f64,
    last_saturated_s: f64,
    /// First sample at which the human force has left saturation on both axes.
    first_desaturated_s: f64,
    /// Time the human force spent in saturation (either axis), s.
    saturated_s: f64,
    mean_abs_force_n: f64,
    /// Samples in which the simulator's drive applied a fresh, active command.
    applied_fraction: f64,
    /// AssistCommand frames in the amplification phase (Phase = 1) per frame.
    amplification_fraction: f64,
    /// Largest |Joint1Torque| commanded (N·m).
    max_command_nm: f64,
}

fn run(cfg: &GatewayConfig, assist: bool, seed: u64) -> Outcome {
    let params = gateway_params(cfg);
    let mut gw = Gateway::new(&params);
    let sc = Scenario::builtin("comanip").expect("comanip");
    let opts = SimOptions {
        operator_enable: true,
        assist,
        ..SimOptions::default()
    };
    let mut sim = Simulator::with_options(&sc, seed, opts).expect("sim");
    let cmd_msg = hodo_testkit::gateway::gateway_message("AssistCommand");
    let (mut frames, mut outs) = (Vec::new(), Vec::new());
    let (mut tail, mut last_sat, mut abs_f) = (Vec::new(), 0.0, 0.0);
    let (mut first_desat, mut sat_time) = (None, 0.0);
    let (mut applied, mut commands, mut amplification, mut max_cmd) =
        (0usize, 0usize, 0usize, 0.0f64);
    let samples = (SECS * 1000.0) as usize;
    for _ in 0..samples {
        frames.clear();
        let truth = sim.step(&mut frames);
        let op = sim
            .engine()
            .operator_output()
            .expect("the scenario has an operator");
        applied += usize::from(sim.engine().assist_active);
        if op.saturated[0] || op.saturated[1] {
            last_sat = truth.t_s;
            sat_time += 1e-3;
        } else if first_desat.is_none() {
            first_desat = Some(truth.t_s);
        }
        abs_f += 0.5 * (op.force_n[0].abs() + op.force_n[1].abs());
        for f in &frames {
            feed_frame(&mut gw, f, |o| outs.push(o));
        }
        for o in outs.drain(..) {
            if o.frame.id() == cmd_msg.id {
                commands += 1;
                let ph = cmd_msg
                    .decode_raw(&o.frame, cmd_msg.signal("Phase").unwrap())
                    .unwrap()
                    .unwrap();
                let t1 = cmd_msg
                    .decode_signal(&o.frame, cmd_msg.signal("Joint1Torque").unwrap())
                    .unwrap()
                    .unwrap();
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
        first_desaturated_s: first_desat.unwrap_or(SECS),
        saturated_s: sat_time,
        mean_abs_force_n: abs_f / samples as f64,
        applied_fraction: applied as f64 / samples as f64,
        amplification_fraction: amplification as f64 / commands.max(1) as f64,
        max_command_nm: max_cmd,
    }
}

fn report(name: &str, o: &Outcome) {
    println!(
        "{name:32}: final |x − x_d| (mean over the last 0.5 s) = {:.2} mm, human force saturated until t = {:.3} s (first out at {:.3} s, {:.3} s in total), mean |F_H| = {:.1} N, commands applied in {:.1} % of the samples, amplification phase {:.1} %, max |τ_1| {:.0} N·m",
        o.final_error_m * 1e3,
        o.last_saturated_s,
        o.first_desaturated_s,
        o.saturated_s,
        o.mean_abs_force_n,
        o.applied_fraction * 100.0,
        o.amplification_fraction * 100.0,
        o.max_command_nm
    );
}

/// The loop is closed: the simulator applies the gateway's command every cycle, estimation and
/// amplification alternate as configured, and the human alone reaches the set point against
/// friction.
#[test]
fn comanip_sim_and_gateway_close_the_assist_loop() {
    let cfg = comanip_config();
    let h = run(&cfg, false, 3);
    let a = run(&cfg, true, 3);
    report("human alone (no assist)", &h);
    report("gateway assist Φ = 3, T = 50 ms", &a);
    assert_eq!(
        h.applied_fraction, 0.0,
        "without --assist the drive ignores the commands"
    );
    assert!(
        a.applied_fraction > 0.99,
        "the drive applies the gateway's command every cycle: {}",
        a.applied_fraction
    );
    assert!(
        (a.amplification_fraction - 0.5).abs() < 0.02,
        "T_0 = T/2: {}",
        a.amplification_fraction
    );
    // The human alone: saturated at the start (the 0.53 m step error), out of saturation within
    // 0.5 s, and at the set point within 2 cm after 8 s despite the joint friction.
    assert!(
        h.last_saturated_s > 0.05 && h.last_saturated_s < 0.5,
        "{}",
        h.last_saturated_s
    );
    assert!(h.final_error_m < 0.02, "{}", h.final_error_m);
    assert!(a.max_command_nm > 1.0, "the commands move the robot");
}

/// Lichiardopol et al.'s claim (Fig. 12–14), through the simulator at 1 kHz, for three seeds: with
/// assistance the set point is reached more accurately (friction leaves the human alone with a
/// steady-state error) and the human force leaves saturation sooner and spends less time there.
/// Measured (seed 3): final error 2.41 mm vs 8.62 mm; first out of saturation at 0.147 s vs
/// 0.193 s; mean |F_H| 11.0 N vs 10.8 N.
///
/// And why the aided velocity: with the encoder velocity alone the same design does not
/// settle (printed as a report, not asserted).
#[test]
fn comanip_with_the_gateway_assist_reaches_the_set_point_better_and_desaturates_sooner() {
    let cfg = comanip_config();
    for seed in [1, 2, 3] {
        let h = run(&cfg, false, seed);
        let a = run(&cfg, true, seed);
        report(&format!("seed {seed}: human alone (no assist)"), &h);
        report(&format!("seed {seed}: gateway assist Φ = 3"), &a);
        assert!(
            a.applied_fraction > 0.99,
            "the gateway commands every cycle"
        );
        assert!(h.final_error_m > 2e-3, "{}", h.final_error_m);
        assert!(
            a.final_error_m < 0.4 * h.final_error_m,
            "seed {seed}: {} vs {}",
            a.final_error_m,
            h.final_error_m
        );
        assert!(
            a.first_desaturated_s < 0.85 * h.first_desaturated_s,
            "seed {seed}: {} vs {}",
            a.first_desaturated_s,
            h.first_desaturated_s
        );
        assert!(
            a.saturated_s < h.saturated_s,
            "seed {seed}: {} vs {}",
            a.saturated_s,
            h.saturated_s
        );
    }
    let mut encoder_only = cfg.clone();
    assert_eq!(
        cfg.force.robust.velocity,
        VelocitySource::AccelerometerAided
    );
    encoder_only.force.robust.velocity = VelocitySource::Encoder;
    // A known limitation, reported rather than asserted (an improvement must not fail the test):
    // with the encoder velocity the same design does not settle better than the human alone.
    let h = run(&cfg, false, 3);
    let e = run(&encoder_only, true, 3);
    report("seed 3: assist, encoder velocity", &e);
    println!(
        "known limitation (force::assist sensing notes): assist with the encoder velocity alone {} (final error {:.2} mm vs {:.2} mm for the human alone){}",
        if e.final_error_m > h.final_error_m { "does not settle" } else { "now settles" },
        e.final_error_m * 1e3,
        h.final_error_m * 1e3,
        if e.final_error_m > h.final_error_m { "" } else { ": update the sensing notes of force::assist" }
    );
    assert!(e.final_error_m.is_finite() && e.applied_fraction > 0.99);
}
