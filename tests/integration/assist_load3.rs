//! The comanipulation assist (S. Lichiardopol, N. van de Wouw, H. Nijmeijer, "Robust disturbance
//! estimation for human–robotic comanipulation" (John Wiley & Sons, 2013), Sec. 4) on the vertical
//! rehabilitation robot, closed loop through vcan-sim and the gateway core in-process (as
//! `sim_comanip` on the arm): the simulator's `load3-comanip` scenario (the 3-link robot of `load3`
//! in joint-torque drive, a constant 8 kg leg at the end effector, the emulated operator of
//! Lichiardopol et al., eq. 55, passive for the first 0.5 s, then pushing the load to (0.45, 0.30)
//! m) feeds its sensor frames to the gateway (`hodo_core::drive::feed_frame`), and the gateway's
//! `AssistCommand` frames go back to the simulator.
//!
//! The gateway runs the default gains (`K_0 = 4000`, `K_1 = −1`, 3–15 kg), the default assist
//! cycle (`T = 50 ms`, `T_0 = 25 ms`, `Φ = 1`, `Ψ = 3`) and the default load-weight
//! calibration (`force::weight`, `T_w = 0.2 s`), with the accelerometer-aided velocity (and
//! the accelerometers' gravity compensation it needs on this robot), the backward-difference
//! acceleration (the sources the loop model accepts for assist, `force::loop_model`) and
//! torque limits above the 8 kg leg's holding torque (≈ 90 N·m at joint 1 with the links).
//!
//! The load's weight: with the estimate holding `F_E + m g`, amplifying it drives the load
//! down with `Ψ m g`; the gateway measures `m̂` while the operator is passive and holds it with
//! a gravity term, and the amplification applies `Ψ` to the human's force only.
//!
//! The amplification phase's deadband and damping (`force::assist`, "Deadband and damping":
//! `deadband_n = 4`, `damping_n_s_per_m = 400`) hold the residual bias of the estimate (mass
//! error, friction booked during the calibration) instead of amplifying and integrating it.
//! With `deadband_n = 3` two of seven noise seeds ran away (below, `passive_operator_over_noise_seeds`).

use hodo_can::dbc::crc::crc8_j1850;
use hodo_core::drive::feed_frame;
use hodo_core::{Gateway, GatewayParams};
use hodo_force::{AccelSource, VelocitySource};
use hodo_gateway::config::GatewayConfig;
use hodo_model::{ChainModel, JointVector};
use hodo_testkit::gateway::gateway_message;
use vcan_sim::scenario::builtin_spec;
use vcan_sim::{Scenario, SimOptions, Simulator};

/// The leg's mass in `load3-comanip` (kg).
const LEG_KG: f64 = 8.0;
/// The simulator's seed of the sensor noise (one realisation; the passive test also reports
/// seeds 1–7).
const SEED: u64 = 5;
/// The operator starts pushing at (s).
const OPERATOR_START_S: f64 = 0.5;

/// The test's config with `[force.assist] phi = phi`.
fn config(phi: f64) -> GatewayConfig {
    let text = "\
[force.robust]
velocity = \"accelerometer_aided\"
acceleration = \"numdiff\"
numdiff_tau_s = 0.0
[force.assist]
enabled = true
allow_on_gravity_robot = true
max_torque_nm = [300.0, 200.0, 100.0]
max_rate_nm_per_s = [1e6, 1e6, 1e6]
deadband_n = 4.0
damping_n_s_per_m = 400.0
";
    let mut c = GatewayConfig::parse(text, "assist_load3.toml").expect("parse");
    c.force.assist.phi = phi;
    // The estimation core of `config/load3.toml`: the built-in robot with the scenario's stiff
    // SEAs (so the measured joint torque is the plant's; the assist itself does not use it)
    // and the accelerometers' gravity compensation.
    let load3 = GatewayConfig::parse(include_str!("../../config/load3.toml"), "config/load3.toml")
        .expect("config/load3.toml");
    c.estimator = load3.estimator;
    assert!(c
        .estimator
        .as_ref()
        .is_some_and(|e| e.accelerometer.gravity_compensation));
    assert_eq!(c.force.robust.acceleration, AccelSource::Numdiff);
    assert_eq!(c.force.robust.velocity, VelocitySource::AccelerometerAided);
    c
}

/// [`config`] with the joint friction of `load3-comanip` (5 N·m·s, 2 N·m per joint, as an
/// identification would give it) in the estimator's model and in `τ_lin`
/// (`force.robust.model_friction`), a shorter cycle (`T = 20 ms`, `T_0 = 5 ms`: three time
/// constants `(m + K_1)/K_0` of the 8 kg leg's estimation loop) and `F_db = 2 N`, `D = 300`.
fn config_friction_compensated(phi: f64) -> GatewayConfig {
    let mut c = config(phi);
    c.force.robust.model_friction = true;
    c.force.assist.cycle_s = 0.020;
    c.force.assist.estimation_s = 0.005;
    c.force.assist.deadband_n = 2.0;
    c.force.assist.damping_n_s_per_m = 300.0;
    // `config/load3.toml`'s estimation core with the scenario's friction, as the admittance
    // assist's config has it.
    c.estimator = load3_comanip().estimator;
    c
}

/// The validated parameters of `cfg`; with `phi > 0` validation refuses the assist on this
/// robot (see the last test), so the config is validated with `phi = 0` and the assist's
/// `phi` is set afterwards, to measure what the refusal prevents.
fn params(cfg: &GatewayConfig) -> GatewayParams {
    let mut c = cfg.clone();
    let phi = c.force.assist.phi;
    c.force.assist.phi = 0.0;
    let p = c.validate("assist_load3.toml").expect("valid").params;
    let a = &cfg.force.assist;
    let mut force = p.force().clone();
    force.assist = hodo_force::AssistParams::new(
        a.enabled,
        a.cycle_s,
        a.estimation_s,
        phi,
        a.max_torque_nm,
        a.max_rate_nm_per_s,
        a.enable_timeout_s,
        1e-3,
        3,
    )
    .expect("valid")
    .with_damping_n_s_per_m(a.damping_n_s_per_m)
    .expect("valid")
    .with_deadband_n(a.deadband_n)
    .expect("valid");
    with_force(&p, force)
}

/// `p` with other force parameters (verified again by `GatewayParams::new`).
fn with_force(p: &GatewayParams, force: hodo_force::ForceParams) -> GatewayParams {
    GatewayParams::new(p.core().clone(), p.estimator().clone(), force).expect("verified gains")
}

/// `config/load3-comanip.toml`, the admittance assist's config (standalone).
fn load3_comanip() -> GatewayConfig {
    GatewayConfig::load(std::path::Path::new(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/config/load3-comanip.toml"
    )))
    .expect("config/load3-comanip.toml")
}

#[derive(Clone, Copy, PartialEq, Debug)]
enum Mode {
    /// The gateway's commands.
    Assist,
    /// The human alone: the drive holds the robot's and the leg's true weight (ideal gravity
    /// compensation from the simulator's state, computed by this test), no assist.
    HumanAlone,
}

struct Outcome {
    /// End-effector position per sample (m).
    x: Vec<[f64; 2]>,
    /// Phase bit of the command in effect per sample (false before any).
    amplification: Vec<bool>,
    /// Operator saturated per sample.
    saturated: Vec<bool>,
    /// Samples in which the drive applied an active command.
    applied: usize,
    /// The operator's force per sample (N, base frame; zero while passive).
    operator_n: Vec<[f64; 2]>,
    /// The gateway's estimate of the external force without the leg's weight per sample: the
    /// `InteractionForce` frame's `Fx`, `Fy` (`F̂_E + m̂ g_vec`) less the true weight `m g_vec`,
    /// which is `F̂_E` up to the calibration's mass error (N; NaN before the first frame).
    estimate_n: Vec<[f64; 2]>,
}

fn run(params: &GatewayParams, operator: bool, mode: Mode, secs: f64) -> Outcome {
    run_seeded(params, operator, mode, secs, SEED)
}

/// [`run`] with the simulator's noise seed `seed`.
fn run_seeded(params: &GatewayParams, operator: bool, mode: Mode, secs: f64, seed: u64) -> Outcome {
    let mut gw = Gateway::new(params);
    let mut spec = builtin_spec("load3-comanip").expect("scenario");
    spec.operator.enabled = operator;
    let sc = Scenario::from_spec(spec);
    let opts = SimOptions {
        operator_enable: true,
        assist: true,
        ..SimOptions::default()
    };
    let mut sim = Simulator::with_options(&sc, seed, opts).expect("sim");
    let msg = gateway_message("AssistCommand");
    let sig = |n: &str| msg.signal(n).unwrap();
    let (t1, t2, t3, act, ph, crc) = (
        sig("Joint1Torque"),
        sig("Joint2Torque"),
        sig("Joint3Torque"),
        sig("Active"),
        sig("Phase"),
        sig("Crc"),
    );
    let hold_model = ChainModel::rehab_3link().with_payload_kg(LEG_KG);
    let mut out = Outcome {
        x: vec![],
        amplification: vec![],
        saturated: vec![],
        applied: 0,
        operator_n: vec![],
        estimate_n: vec![],
    };
    let force_msg = gateway_message("InteractionForce");
    let (fx, fy) = (
        force_msg.signal("Fx").unwrap(),
        force_msg.signal("Fy").unwrap(),
    );
    let weight_n = [0.0, -LEG_KG * 9.81];
    let mut estimate = [f64::NAN; 2];
    let (mut frames, mut outs) = (Vec::new(), Vec::new());
    let mut phase = false;
    for _ in 0..(secs * 1000.0) as usize {
        frames.clear();
        let truth = sim.step(&mut frames);
        out.applied += usize::from(sim.engine().assist_active);
        out.saturated.push(
            sim.engine()
                .operator_output()
                .is_some_and(|o| o.saturated[0] || o.saturated[1]),
        );
        for f in &frames {
            feed_frame(&mut gw, f, |o| outs.push(o));
        }
        for mut o in outs.drain(..) {
            if o.frame.id() == force_msg.id {
                let f = |s| force_msg.decode_signal(&o.frame, s).ok().flatten();
                if let (Some(x), Some(y)) = (f(fx), f(fy)) {
                    estimate = [x - weight_n[0], y - weight_n[1]];
                }
            }
            if o.frame.id() == msg.id {
                match mode {
                    Mode::Assist => {
                        phase = msg.decode_raw(&o.frame, ph).unwrap() == Some(1);
                    }
                    Mode::HumanAlone => {
                        let q = JointVector::new(truth.q[0], truth.q[1], truth.q[2]);
                        let g = hold_model.gravity_torque(&q);
                        let mut e = msg.encoder();
                        e.set(t1, g[0]).unwrap();
                        e.set(t2, g[1]).unwrap();
                        e.set(t3, g[2]).unwrap();
                        e.set_raw(act, 1).unwrap();
                        let c = crc8_j1850(&e.payload()[..msg.len - 1]);
                        e.set_raw(crc, i64::from(c)).unwrap();
                        o.frame = e.frame();
                    }
                }
            }
            sim.handle_frame(&o);
        }
        out.x.push(sim.engine().end_effector_m());
        out.operator_n.push(
            sim.engine()
                .operator_output()
                .map_or([0.0; 2], |o| o.force_n),
        );
        out.estimate_n.push(estimate);
        out.amplification.push(phase);
    }
    out
}

fn dist(a: [f64; 2], b: [f64; 2]) -> f64 {
    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2)).sqrt()
}

/// Largest distance from `x[from]` over `x[from..to]`, over the samples whose amplification
/// flag is `amp` (`None`: all).
fn drift(o: &Outcome, from: usize, to: usize, amp: Option<bool>) -> f64 {
    (from..to)
        .filter(|&k| amp.is_none_or(|a| o.amplification[k] == a))
        .map(|k| dist(o.x[k], o.x[from]))
        .fold(0.0, f64::max)
}

/// Operator force zero, t = 0.5..2.5 s (after the 0.2 s calibration and the stop of its creep):
/// the largest drift (m) in the estimation and in the amplification phases, the fraction
/// of those samples in the amplification phase, and the largest `|F̂_E|` (N: the residual bias
/// of the estimate, which the design keeps inside the deadband).
fn hold(p: &GatewayParams) -> (f64, f64, f64, f64) {
    hold_seeded(p, SEED)
}

/// [`hold`] with the simulator's noise seed `seed`.
fn hold_seeded(p: &GatewayParams, seed: u64) -> (f64, f64, f64, f64) {
    let o = run_seeded(p, false, Mode::Assist, 2.5, seed);
    let (from, to) = (500, 2500);
    let bias = o.estimate_n[from..to]
        .iter()
        .map(|e| e[0].hypot(e[1]))
        .fold(0.0, f64::max);

    let amp = o.amplification[from..to].iter().filter(|&&a| a).count();
    assert!(
        o.applied as f64 > 0.99 * o.x.len() as f64,
        "the drive applies the commands"
    );
    (
        drift(&o, from, to, Some(false)),
        drift(&o, from, to, Some(true)),
        amp as f64 / (to - from) as f64,
        bias,
    )
}

/// Operator force zero. The weight separation removes the drive-down of the amplified weight:
/// without it (`weight = None`) the amplification applies `Ψ (F̂_E ≈ m g)` and the leg falls.
/// With it the remaining bias of the held estimate (the mass error, the joint friction the
/// estimator booked during the calibration's creep) is inside the deadband: the amplification
/// phase holds it and its damping brakes the velocity the phase would otherwise leave to the
/// estimation phase. The criterion: drift ≤ 5 mm over 2 s in both phases, `Φ = 0` and
/// `Φ = 1` (measured ≈ 1 mm; without the deadband and the damping 30 mm and 220 mm). The
/// premise is checked too: the largest `|F̂_E|` stays below `F_db = 4 N` (measured 3.3 N;
/// without the weight separation 35–75 N). This is one noise realisation ([`SEED`]); the next
/// test runs twelve.
#[test]
fn passive_operator_the_weight_is_held_and_not_amplified() {
    let mut rows = vec![];
    for phi in [0.0, 1.0] {
        let p = params(&config(phi));
        assert!(
            p.force().weight.is_some(),
            "gravity in the plane: calibration on"
        );
        let mut f = p.force().clone();
        f.weight = None;
        let no_weight = with_force(&p, f);
        let with = hold(&p);
        let without = hold(&no_weight);
        println!(
            "Φ = {phi}: drift over 2 s with the weight held: estimation phase {:.2} mm, amplification phase {:.2} mm ({:.0} % of the samples), largest |F̂_E| {:.2} N; without: {:.0} mm / {:.0} mm",
            with.0 * 1e3,
            with.1 * 1e3,
            with.2 * 1e2,
            with.3,
            without.0 * 1e3,
            without.1 * 1e3
        );
        // T_0 = T/2: half of the samples are in the amplification phase.
        assert!((with.2 - 0.5).abs() < 0.02, "{}", with.2);
        rows.push((phi, with, without));
    }
    for (phi, with, without) in rows {
        // The limit, in both phases.
        assert!(
            with.0 <= 5e-3 && with.1 <= 5e-3,
            "Φ = {phi}: drift {:?} m over 2 s, limit 5 mm",
            with
        );
        // The residual bias is held, not amplified, only while it is inside the deadband.
        assert!(
            with.3 < 4.0,
            "Φ = {phi}: |F̂_E| up to {} N, F_db = 4 N",
            with.3
        );
        // Without the weight separation the leg falls (measured > 500 mm): the test's scenario
        // does exercise the weight.
        assert!(without.0.max(without.1) > 0.1, "Φ = {phi}: {without:?}");
    }
}

/// The passive hold of the test above (`Φ = 1`) over the simulator's noise seeds 1–12: the
/// criterion (≤ 5 mm over 2 s, both phases) for every one (measured 0.5–1.0 mm).
/// With `F_db = 3 N` it fails for 2 of the first 7 (seeds 2 and 6: noise lifts the frozen
/// estimate's x component over the deadband once, and from then on it alternates in sign from
/// one assist cycle to the next, ±13–23 N, a period-2 oscillation of the cycle-to-cycle loop,
/// while the leg drifts by 27–31 mm); `F_db = 4 N` (or `D = 800 N·s/m`, or `F_db = 5 N` with
/// `D = 600`) holds all twelve within 1.5 mm. A brief excursion of `|F̂_E|` over `F_db` is not
/// a failure by itself (seed 6 reaches 4.4 N and holds): printed, not asserted.
#[test]
fn passive_operator_over_noise_seeds() {
    let p = params(&config(1.0));
    for seed in 1..=12 {
        let (e, a, _, bias) = hold_seeded(&p, seed);
        println!(
            "seed {seed}: drift over 2 s: estimation phase {:.2} mm, amplification phase {:.2} mm, largest |F̂_E| {bias:.2} N",
            e * 1e3,
            a * 1e3,
        );
        assert!(
            e <= 5e-3 && a <= 5e-3,
            "seed {seed}: drift {e} / {a} m over 2 s, limit 5 mm"
        );
    }
}

/// The estimate the amplification phase amplifies, against the operator's force it stands
/// for, over the samples `from..to`: (rms of `|F̂_E − F_H|` at the freezes, i.e. the first
/// sample of each amplification phase against the operator's force of the sample before;
/// rms of `|F_H|` there; rms of `|F̂_E − F_H|` 3 ms into each estimation phase), N.
fn freeze_errors(o: &Outcome, from: usize, to: usize) -> (f64, f64, f64) {
    let err = |k: usize, j: usize| {
        let (e, h) = (o.estimate_n[k], o.operator_n[j]);
        (e[0] - h[0]).hypot(e[1] - h[1])
    };
    let rms = |v: &[f64]| (v.iter().map(|x| x * x).sum::<f64>() / v.len().max(1) as f64).sqrt();
    let (mut at_freeze, mut force, mut early) = (vec![], vec![], vec![]);
    for k in from.max(1)..to.min(o.x.len() - 3) {
        if o.amplification[k] && !o.amplification[k - 1] {
            at_freeze.push(err(k, k - 1));
            force.push(o.operator_n[k - 1][0].hypot(o.operator_n[k - 1][1]));
        }
        if !o.amplification[k] && o.amplification[k - 1] && !o.amplification[k + 3] {
            early.push(err(k + 3, k + 3));
        }
    }
    (rms(&at_freeze), rms(&force), rms(&early))
}

/// The final error (m): the mean distance from the operator's set point over the last 0.5 s.
fn final_error_m(o: &Outcome) -> f64 {
    let setpoint = builtin_spec("load3-comanip")
        .expect("scenario")
        .operator
        .setpoint_m;
    let k0 = o.x.len() - 500;
    o.x[k0..].iter().map(|&x| dist(x, setpoint)).sum::<f64>() / 500.0
}

/// Time from the operator's start until its force first leaves saturation on both axes (s).
fn first_desaturated_s(o: &Outcome) -> f64 {
    let start = (OPERATOR_START_S * 1000.0) as usize;
    (start..o.saturated.len())
        .find(|&k| !o.saturated[k])
        .map_or(f64::INFINITY, |k| (k - start) as f64 * 1e-3)
}

/// Operator pushing to a set point: the assist (Φ = 1, weight held) against the human alone
/// (the robot then holds the robot's and the leg's true weight, ideally), the comparison
/// `sim_comanip` makes on the arm: final error and time to leave saturation, printed, with the
/// frozen estimate's error against the operator's force over the approach (28 N rms for
/// `|F_H|` ≈ 97 N rms; `force::assist`, "What limits it").
#[test]
fn pushing_operator_assist_against_the_human_alone() {
    let p = params(&config(1.0));
    let secs = 6.0;
    let h = run(&p, true, Mode::HumanAlone, secs);
    let a = run(&p, true, Mode::Assist, secs);
    let (eh, ea) = (final_error_m(&h), final_error_m(&a));
    let (sh, sa) = (first_desaturated_s(&h), first_desaturated_s(&a));
    let (fe, fh, fe3) = freeze_errors(&a, 500, 1500);
    println!(
        "assist Φ = 1, 0.5-1.5 s: the frozen estimate is off the operator's force by {fe:.1} N rms (|F_H| {fh:.1} N rms); 3 ms into an estimation phase by {fe3:.1} N rms"
    );
    println!(
        "human alone: final error {:.2} mm, out of saturation after {:.3} s; assist Φ = 1: {:.2} mm, {:.3} s",
        eh * 1e3,
        sh,
        ea * 1e3,
        sa
    );
    // Speed over the last 0.5 s: the human alone has stopped, the assisted leg still creeps.
    let speed = |o: &Outcome| dist(o.x[o.x.len() - 1], o.x[o.x.len() - 501]) / 0.5;
    println!(
        "speed over the last 0.5 s: human alone {:.2} mm/s, assist {:.2} mm/s",
        speed(&h) * 1e3,
        speed(&a) * 1e3
    );
    assert!(
        h.saturated[(OPERATOR_START_S * 1000.0) as usize],
        "the step to the set point saturates the operator"
    );
    // The human alone ends 7.1 mm from the set point (the operator's 250 N/m: 1.8 N against
    // the joints' Coulomb friction of 2 N·m each), creeping at 0.9 mm/s. The assisted leg ends
    // 37 mm away, creeping at 4 mm/s (both printed): near F_db = 4 N the gain on
    // the frozen estimate is ≈ 0, and the estimation phase holds the leg half of each cycle. It
    // does not beat the human alone here (measured 36.8 mm vs 7.1 mm, 50 ms vs 42 ms; 8.9 mm
    // and 60 ms without the deadband and damping). Reported, not asserted
    // either way: this is the reason `Φ > 0` stays refused on this robot. The bound is the
    // convergence check: well below the 285 mm from the start to the set point, 1.36 times
    // the measured assist error.
    assert!(eh < 0.02 && ea < 0.05, "{eh} / {ea} m");
}

/// The friction-compensated variant ([`config_friction_compensated`]): the estimate amplified
/// is then the human's force rather than the human's force less the friction, and the shorter
/// cycle starts the first amplification phase 5 ms after the operator's step instead of 25 ms.
/// Asserted: the passive leg's drift limit (5 mm over 2 s, both phases, `Φ = 0` and `Φ = 1`;
/// measured ≈ 2 mm with the test's seed; not with every seed: seed 4 drifts by 6–17 mm, so
/// unlike the default design's this hold is not robust) and the time to leave saturation against the human alone (measured 40 ms
/// vs 42 ms), and the passive estimate inside the deadband. The final error is printed only:
/// it is not robust to the design's parameters (4.2 mm here, but 8–40 mm for `F_db` in
/// 0.5–2 N and `D` in 300–700 N·s/m), so it does not show that the assist beats the human
/// alone. Printed as well: the frozen estimate against the operator's force (188 N rms over
/// the approach: `T_0 = 5 ms` freezes the switch transient; `force::assist`, "What limits it").
#[test]
fn friction_compensated_variant_passive_hold_and_saturation_time() {
    for phi in [0.0, 1.0] {
        let p = params(&config_friction_compensated(phi));
        let (e, a, _, bias) = hold(&p);
        println!(
            "friction compensated, Φ = {phi}: drift over 2 s: estimation phase {:.2} mm, amplification phase {:.2} mm, largest |F̂_E| {bias:.2} N",
            e * 1e3,
            a * 1e3
        );
        assert!(e <= 5e-3 && a <= 5e-3, "Φ = {phi}: {e} / {a} m, limit 5 mm");
        // Inside this variant's deadband F_db = 2 N (measured 1.7-1.9 N).
        assert!(bias < 2.0, "Φ = {phi}: |F̂_E| up to {bias} N, F_db = 2 N");
    }
    let p = params(&config_friction_compensated(1.0));
    let h = run(&p, true, Mode::HumanAlone, 6.0);
    let a = run(&p, true, Mode::Assist, 6.0);
    let (sh, sa) = (first_desaturated_s(&h), first_desaturated_s(&a));
    let (fe, fh, fe3) = freeze_errors(&a, 500, 1500);
    println!(
        "friction compensated, 0.5-1.5 s: the frozen estimate is off the operator's force by {fe:.1} N rms (|F_H| {fh:.1} N rms); 3 ms into an estimation phase by {fe3:.1} N rms"
    );
    println!(
        "friction compensated: human alone {:.2} mm, {:.3} s; assist Φ = 1: {:.2} mm, {:.3} s",
        final_error_m(&h) * 1e3,
        sh,
        final_error_m(&a) * 1e3,
        sa
    );
    assert!(sa < sh, "assist {sa} s vs human alone {sh} s");
}

/// Without the load-weight calibration, or with an amplification `Φ > 0`, the assist is
/// refused on this robot, with the reason.
#[test]
fn assist_without_the_weight_calibration_or_with_phi_is_refused_on_the_vertical_robot() {
    let e = config(1.0)
        .validate("assist_load3.toml")
        .map(|_| ())
        .expect_err("refused");
    let s = e.to_string();
    assert!(
        s.contains("force.assist.phi") && s.contains("gravity in its plane"),
        "{s}"
    );
    let mut cfg = config(0.0);
    cfg.force.assist.weight_calibration_s = 0.0;
    let e = cfg
        .validate("assist_load3.toml")
        .map(|_| ())
        .expect_err("refused");
    let s = e.to_string();
    assert!(
        s.contains("force.assist.weight_calibration_s") && s.contains("load's weight"),
        "{s}"
    );
}

/// Without `allow_on_gravity_robot`, Lichiardopol et al.'s assist (`law = "multiplexed"`) is
/// refused on this robot (even `Φ = 0`: the passive operator is held only with the deadband and
/// damping, and the pushing operator does not beat the human alone), and the message names the
/// override and the admittance law.
#[test]
fn assist_is_refused_on_the_vertical_robot_unless_explicitly_allowed() {
    let mut cfg = config(0.0);
    cfg.force.assist.allow_on_gravity_robot = false;
    let s = cfg
        .validate("assist_load3.toml")
        .map(|_| ())
        .expect_err("refused")
        .to_string();
    assert!(
        s.contains("force.assist.enabled")
            && s.contains("gravity in its plane")
            && s.contains("allow_on_gravity_robot"),
        "{s}"
    );
    assert!(s.contains("admittance"), "{s}");
    cfg.force.assist.allow_on_gravity_robot = true;
    assert!(cfg.validate("assist_load3.toml").is_ok());
    // The admittance law needs no override, and still needs the weight calibration.
    let mut adm = load3_comanip();
    assert!(adm.validate("config/load3-comanip.toml").is_ok());
    adm.force.assist.weight_calibration_s = 0.0;
    let s = adm
        .validate("config/load3-comanip.toml")
        .map(|_| ())
        .expect_err("refused")
        .to_string();
    assert!(s.contains("force.assist.weight_calibration_s"), "{s}");
}

/// The admittance assist (`force::admittance`, `config/load3-comanip.toml` on `config/load3.toml`'s
/// estimation core): the validated parameters `demo --scenario load3-comanip` runs. No override:
/// this law is accepted on a robot with gravity in its plane.
fn admittance_params() -> GatewayParams {
    let c = load3_comanip();
    assert!(!c.force.assist.allow_on_gravity_robot);
    c.validate("config/load3-comanip.toml")
        .expect("valid")
        .params
        .clone()
}

/// The admittance assist with the operator passive, over the simulator's noise seeds 1–12: the
/// criterion, drift ≤ 5 mm over 2 s (0.5–2.5 s, assisting: `Phase = 1`), for every
/// seed (measured 0.13–0.68 mm), and while the weight calibrates (0–0.45 s, `Phase = 0`: the
/// position loop brings the leg back from the nominal load's sag, 0.24–1.7 mm). The position
/// loop holds the leg; the human-force estimate at rest (standard deviation ≈ 0.5 N in x,
/// 0.2 N in y) crosses the 1 N deadband only briefly, so the reference hardly moves (printed:
/// the reported force less the true weight, which also holds the calibration's mass error,
/// up to 1.6 N). Unlike Lichiardopol et al.'s law, nothing here depends on a bias being held by a
/// deadband on a force that is integrated.
#[test]
fn admittance_passive_operator_is_held_over_noise_seeds() {
    let p = admittance_params();
    let cal = (p
        .force()
        .weight
        .expect("gravity: calibration on")
        .calibration_steps()) as usize;
    assert_eq!(cal, 450);
    for seed in 1..=12 {
        let o = run_seeded(&p, false, Mode::Assist, 2.5, seed);
        assert!(
            o.applied as f64 > 0.99 * o.x.len() as f64,
            "seed {seed}: the drive applies the commands"
        );
        assert!(
            o.amplification[500..].iter().all(|&a| a)
                && !o.amplification[10..cal].iter().any(|&a| a),
            "seed {seed}: phases"
        );
        let (assisting, calibrating) = (drift(&o, 500, 2500, None), drift(&o, 0, cal, None));
        let peak = o.estimate_n[500..2500]
            .iter()
            .map(|e| e[0].hypot(e[1]))
            .fold(0.0, f64::max);
        println!(
            "admittance, seed {seed}: drift over 0.5-2.5 s {:.2} mm, during the calibration {:.2} mm; largest |F_E - m g| {peak:.2} N",
            assisting * 1e3,
            calibrating * 1e3
        );
        assert!(
            assisting <= 5e-3 && calibrating <= 5e-3,
            "seed {seed}: drift {assisting} / {calibrating} m, limit 5 mm"
        );
    }
}

/// The admittance assist with the operator pushing to the set point against the human alone,
/// seed by seed (1–12): the final error (mean distance over the last 0.5 s of 6 s) and the
/// time to leave saturation both beat the human alone's, the comparison `sim_comanip` makes on
/// the arm. Measured 1.9–3.2 mm and 36 ms against 7.08 mm and 42 ms. The final error is about
/// where the operator's force (250 N/m) has fallen to the deadband (1 N: 4 mm) while the leg
/// still moves; the human alone ends where it has fallen to the joints' friction (1.8 N).
/// Around the defaults (seeds 1–6, one parameter changed at a time; `force::admittance`,
/// "Sensitivity") every point but the heaviest damper beats the human alone.
#[test]
fn admittance_pushing_operator_beats_the_human_alone() {
    let p = admittance_params();
    for seed in 1..=12 {
        let h = run_seeded(&p, true, Mode::HumanAlone, 6.0, seed);
        let a = run_seeded(&p, true, Mode::Assist, 6.0, seed);
        let (eh, ea) = (final_error_m(&h), final_error_m(&a));
        let (sh, sa) = (first_desaturated_s(&h), first_desaturated_s(&a));
        println!(
            "admittance, seed {seed}: final error {:.2} mm, out of saturation after {:.3} s; human alone {:.2} mm, {:.3} s",
            ea * 1e3,
            sa,
            eh * 1e3,
            sh
        );
        assert!(
            h.saturated[(OPERATOR_START_S * 1000.0) as usize],
            "the step saturates the operator"
        );
        assert!(
            ea < eh,
            "seed {seed}: final error {ea} m, human alone {eh} m"
        );
        assert!(
            sa < sh,
            "seed {seed}: out of saturation after {sa} s, human alone {sh} s"
        );
    }
}

/// The admittance assist with the encoder velocity (the backward difference, σ ≈ 0.03 rad/s,
/// three times the friction model's smoothing velocity) instead of the accelerometer-aided one:
/// the bars hold as well, seeds 1–3 (measured: passive drift 0.15–0.84 mm over 2 s, final
/// error 2.9–3.2 mm, out of saturation after 36 ms; the human alone 7.08 mm and 42 ms): the
/// observer low-passes the friction term's noise, and the position loop holds the leg.
#[test]
fn admittance_with_the_encoder_velocity_meets_the_bars_too() {
    let mut c = load3_comanip();
    c.force.robust.velocity = VelocitySource::Encoder;
    let p = c
        .validate("load3-comanip, encoder velocity")
        .expect("valid")
        .params
        .clone();
    let h = run_seeded(&p, true, Mode::HumanAlone, 6.0, 1);
    for seed in 1..=3 {
        let o = run_seeded(&p, false, Mode::Assist, 2.5, seed);
        let a = run_seeded(&p, true, Mode::Assist, 6.0, seed);
        let (d, e, t) = (
            drift(&o, 500, 2500, None),
            final_error_m(&a),
            first_desaturated_s(&a),
        );
        println!(
            "encoder velocity, seed {seed}: passive drift {:.2} mm, final error {:.2} mm, out of saturation after {t:.3} s",
            d * 1e3,
            e * 1e3
        );
        assert!(d <= 5e-3, "seed {seed}: drift {d} m");
        assert!(
            e < final_error_m(&h) && t < first_desaturated_s(&h),
            "seed {seed}: {e} m, {t} s"
        );
    }
}
