//! The robust estimator of S. Lichiardopol, N. van de Wouw, H. Nijmeijer, "Robust disturbance
//! estimation for human–robotic comanipulation" (John Wiley & Sons, 2013) on the 3-link
//! rehabilitation robot at 1 kHz against vcan-sim's `load3` scenario (the same estimator that runs
//! on the 2-link arm also runs on the 3-link rehabilitation robot), closed loop and in-process: the
//! simulator's sensor frames go through the gateway core (`hodo_core::drive::feed_frame`, the same
//! path as live and replay), and the gateway's `AssistCommand` frames (`τ = τ_lin + Jᵀ F̂`,
//! Lichiardopol et al., eq. 9 + 13) go back to the simulator, whose drive is in joint-torque mode
//! (`DriveMode::Torque`: the command is the desired spring torque of stiff SEAs). The operator's
//! `AssistEnable` comes from the simulator (`operator_enable`).
//!
//! Load `m(t) = 40 e^(−t/2) + 10` kg at the end effector, `F = (10 cos 2πt, 10 sin 2πt)` N,
//! link friction of the rehabilitation robot (not modelled in the estimator), encoders with
//! the VLX-60 quantisation and noise, accelerometers, bus latency and jitter.
//!
//! Gains for the 10–50 kg load at 1 kHz: `K_0 = 4000`, `K_1 = −1` (checked by Theorem 2 and the
//! sampled-loop check of the gain report). The assist runs its estimation phase only
//! (`T_0 = T`, `Φ = 0`: `config/load3.toml`), so the loop is the plain estimation controller
//! over the whole run.
//!
//! Reference (default `LoadGravity::InEstimate`, as `force_rehab`): the estimate converges to
//! `u = F + m g_vec − J^{-T} τ_f` (the load's weight and the friction seen at the end effector
//! are part of the external force the loop balances). Bound after the transient: the ISS
//! bound `γ·sup|u̇|` of the gain report with `sup|u̇| ≤ 20π + 20 kg/s · g` N/s (`ṁ(0) = −20 kg/s`),
//! plus stated margins for the 1 kHz loop through the bus: 3 samples of `sup|u̇|` (the command
//! reaches the drive ≈ 0.5 ms after the sample, later than in the in-process loop of
//! `force_rehab`; ZOH; the numerical differentiation), and a quantisation/noise margin. Per
//! sample, `F̂_E = K_0 η` carries K_0 × the measured end-effector velocity noise (≈ 20 N rms from
//! the 2.4e-5 rad quantum and 1.85e-5 rad noise, differentiated at 1 kHz), so the bound is
//! checked on the 50 ms mean of the error, with the margin `K_0 · 2 · 3σ_p / 50 ms`,
//! `σ_p = ‖J‖_F √(Δ²/12 + σ_n²)` (the mean velocity errs by two position errors over the window).

use hodo_core::drive::feed_frame;
use hodo_core::Gateway;
use hodo_estimation::estimator::EstimatorConfig;
use hodo_force::lmi::{verify, GainCheckInput};
use hodo_force::robust::jacobian_inv_t;
use hodo_force::VelocitySource;
use hodo_gateway::config::GatewayConfig;
use hodo_model::{JointVector, STANDARD_GRAVITY};
use vcan_sim::{Scenario, SimOptions, Simulator};

/// The config: `config/load3.toml` (the demo's and vcan-sim's `load3` config), whose
/// velocity source each run sets.
const LOAD3_TOML: &str = include_str!("../../config/load3.toml");

/// K_0 of the config (`force.robust.gains[0]`, asserted in [`run`]).
const K0: f64 = 4000.0;
/// Window of the averaged error (samples of 1 ms).
const WINDOW: usize = 50;
/// Encoder quantum (rad) and noise σ (rad) of the simulated VLX-60.
const QUANTUM_RAD: f64 = std::f64::consts::TAU / 262_144.0;
const SIGMA_RAD: f64 = 2.618e-5 * std::f64::consts::FRAC_1_SQRT_2;

/// Transient excluded from the error (s).
const TRANSIENT_S: f64 = 0.5;

struct Run {
    /// Per valid force frame after the transient: estimate − reference (N).
    errors: Vec<[f64; 2]>,
    max_err: f64,
    rms_err: f64,
    samples: usize,
    valid: usize,
    max_drift_m: f64,
    /// Creep bound ∫|u|/K_0 dt over the same interval (m).
    creep_m: f64,
    /// Largest Frobenius norm of J over the run (m).
    max_jacobian_m: f64,
    /// Per joint: RMS of the gateway's measured joint torque (`JointN_Estimates.Torque`,
    /// Hooke's law on the two encoders) less the simulator's elastic joint torque (N·m), and
    /// the number of samples compared.
    torque_rms_err_nm: [f64; 3],
    torque_samples: usize,
}

/// Velocity fed to the robust estimator.
#[derive(Clone, Copy, PartialEq)]
enum Velocity {
    /// The encoder velocity (backward difference of the VLX-60 link angles).
    Encoder,
    /// `force.robust.velocity = "accelerometer_aided"`, with the accelerometers' gravity
    /// compensation this vertical-plane robot needs.
    Aided,
}

fn run(scenario: &str, secs: f64, velocity: Velocity) -> (Run, hodo_force::GainReport) {
    let mut cfg = GatewayConfig::parse(LOAD3_TOML, "config/load3.toml").expect("parse");
    assert_eq!(cfg.force.robust.gains.first(), Some(&K0));
    assert!(
        cfg.force.assist.estimation_s == cfg.force.assist.cycle_s && cfg.force.assist.phi == 0.0
    );
    cfg.force.robust.velocity = VelocitySource::Encoder;
    if velocity == Velocity::Aided {
        cfg.force.robust.velocity = VelocitySource::AccelerometerAided;
        let mut est = cfg
            .estimator
            .clone()
            .unwrap_or_else(EstimatorConfig::rehab_default);
        est.accelerometer.gravity_compensation = true;
        cfg.estimator = Some(est);
    }
    let v = cfg.validate("load3.toml").expect("valid");
    let params = v.params.clone();
    let report = verify(&GainCheckInput::from_params(
        &params.force().robust,
        None,
        Some(params.force().assist.estimation_s()),
    ));
    let mut gw = Gateway::new(&params);
    let sc = Scenario::builtin(scenario).expect("scenario");
    let opts = SimOptions {
        operator_enable: true,
        assist: true,
        ..SimOptions::default()
    };
    let mut sim = Simulator::with_options(&sc, 7, opts).expect("sim");
    let force = v
        .gateway_db
        .message_by_name("InteractionForce")
        .expect("InteractionForce");
    let (fx, fy, fv) = (
        force.signal("Fx").unwrap(),
        force.signal("Fy").unwrap(),
        force.signal("ForceValid").unwrap(),
    );
    let torque_sig: Vec<_> = (1..=3)
        .map(|j| {
            let m = v
                .gateway_db
                .message_by_name(&format!("Joint{j}_Estimates"))
                .expect("JointN_Estimates");
            (
                m.id,
                m.signal("Torque").unwrap(),
                m.signal("TorqueValid").unwrap(),
                m,
            )
        })
        .collect();
    let (mut torque_sum2, mut torque_n) = ([0.0f64; 3], [0usize; 3]);
    let dyn_ = sim.engine().plant().dynamics;
    let x0 = {
        let tr = dyn_.trig(&sim.engine().state().q);
        end_effector(&dyn_.lengths(), &tr.theta)
    };
    let mut frames = Vec::new();
    let mut outs = Vec::new();
    let (mut max_err, mut sum2, mut samples, mut valid, mut max_drift) =
        (0.0f64, 0.0, 0, 0, 0.0f64);
    let mut errors = Vec::new();
    let (mut creep, mut max_jn) = (0.0f64, 0.0f64);
    for _ in 0..(secs * 1000.0) as usize {
        frames.clear();
        let truth = sim.step(&mut frames);
        for f in &frames {
            feed_frame(&mut gw, f, |o| outs.push(o));
        }
        // The reference at this sample: u = F + m g_vec − J^{-T} τ_f (true friction).
        let q = JointVector::new(truth.q[0], truth.q[1], truth.q[2]);
        let dq = JointVector::new(truth.dq[0], truth.dq[1], truth.dq[2]);
        let tr = dyn_.trig(&q);
        let tf = dyn_.friction(&dq);
        let fj =
            jacobian_inv_t(&dyn_.jacobian(&tr), &tf, 0.0, 1e-12).expect("regular configuration");
        let reference = [
            truth.force_n[0] - fj[0],
            truth.force_n[1] - truth.mass_kg * STANDARD_GRAVITY - fj[1],
        ];
        let x = end_effector(&dyn_.lengths(), &tr.theta);
        max_jn = max_jn.max(dyn_.jacobian(&tr).norm());
        // The loop holds the load up to the creep velocity |u|/K_0 (F̂_E = K_0 η, η the change
        // of the end-effector velocity), as in `force_rehab`.
        creep += (reference[0].powi(2) + reference[1].powi(2)).sqrt() / K0 * 1e-3;
        max_drift = max_drift.max(((x[0] - x0[0]).powi(2) + (x[1] - x0[1]).powi(2)).sqrt());
        for o in outs.drain(..) {
            for (j, (id, sig, valid, m)) in torque_sig.iter().enumerate() {
                if o.frame.id() == *id && m.decode_raw(&o.frame, *valid).unwrap() == Some(1) {
                    let t = m.decode_signal(&o.frame, *sig).unwrap().unwrap();
                    torque_sum2[j] += (t - truth.tau[j]).powi(2);
                    torque_n[j] += 1;
                }
            }
            sim.handle_frame(&o);
            if o.frame.id() == force.id && truth.t_s >= TRANSIENT_S {
                samples += 1;
                if force.decode_raw(&o.frame, fv).unwrap() == Some(1) {
                    valid += 1;
                    let e = [
                        force.decode_signal(&o.frame, fx).unwrap().unwrap() - reference[0],
                        force.decode_signal(&o.frame, fy).unwrap().unwrap() - reference[1],
                    ];
                    errors.push(e);
                    let err = e[0].abs().max(e[1].abs());
                    max_err = max_err.max(err);
                    sum2 += err * err;
                }
            }
        }
    }
    let rms_err = (sum2 / valid.max(1) as f64).sqrt();
    (
        Run {
            errors,
            max_err,
            rms_err,
            samples,
            valid,
            max_drift_m: max_drift,
            creep_m: creep,
            max_jacobian_m: max_jn,
            torque_rms_err_nm: std::array::from_fn(|j| {
                (torque_sum2[j] / torque_n[j].max(1) as f64).sqrt()
            }),
            torque_samples: torque_n.into_iter().min().unwrap_or(0),
        },
        report,
    )
}

/// Largest |mean error| over any window of `w` consecutive samples (per axis, max of the two).
fn max_window_mean(e: &[[f64; 2]], w: usize) -> f64 {
    let mut worst: f64 = 0.0;
    let mut sum = [0.0; 2];
    for (k, x) in e.iter().enumerate() {
        sum[0] += x[0];
        sum[1] += x[1];
        if k >= w {
            sum[0] -= e[k - w][0];
            sum[1] -= e[k - w][1];
        }
        if k + 1 >= w {
            worst = worst
                .max((sum[0] / w as f64).abs())
                .max((sum[1] / w as f64).abs());
        }
    }
    worst
}

fn end_effector(len: &[f64; 3], theta: &[f64; 3]) -> [f64; 2] {
    let mut p = [0.0; 2];
    for i in 0..3 {
        p[0] += len[i] * theta[i].cos();
        p[1] += len[i] * theta[i].sin();
    }
    p
}

#[test]
fn load3_closed_loop_force_error_within_the_iss_bound() {
    let (r, rep) = run("load3", 4.0, Velocity::Encoder);
    println!("{rep}");
    assert!(
        rep.all_ok(),
        "gains must pass the check for 10–50 kg at 1 kHz"
    );
    let sup_udot = 20.0 * std::f64::consts::PI + 20.0 * STANDARD_GRAVITY;
    let iss = rep.iss_gain_s * sup_udot;
    // 1 kHz margin: 3 samples of sup|u̇| (bus delay, backward difference, ZOH).
    let m_rate = 3.0 * 1e-3 * sup_udot;
    // Quantisation/noise margin of the WINDOW-mean estimate: F̂_E = K_0 η with η the measured
    // end-effector velocity, whose WINDOW mean errs by the difference of two position errors
    // over the window; per axis 3σ of ‖J‖_F √(Δ²/12 + σ_n²), twice, over WINDOW ms.
    let sigma_p =
        r.max_jacobian_m * (QUANTUM_RAD * QUANTUM_RAD / 12.0 + SIGMA_RAD * SIGMA_RAD).sqrt();
    let m_quant = K0 * 2.0 * 3.0 * sigma_p / (WINDOW as f64 * 1e-3);
    let bound = iss + m_rate + m_quant;
    let mean_err = max_window_mean(&r.errors, WINDOW);
    println!(
        "load3 (3-link @1 kHz through the gateway core, closed loop), after {TRANSIENT_S} s: \
         max |{WINDOW} ms mean of F̂_E − (F + m g − J^-T τ_f)| = {mean_err:.3} N ≤ ISS {iss:.3} N + 1 kHz {m_rate:.3} N + quantisation {m_quant:.3} N = {bound:.3} N; \
         per sample max {:.2} N, rms {:.2} N; {} of {} force frames valid; end-effector drift {:.0} mm (creep bound {:.0} mm)",
        r.max_err,
        r.rms_err,
        r.valid,
        r.samples,
        r.max_drift_m * 1e3,
        r.creep_m * 1e3
    );
    for w in [1, 10, 20, 100, 200] {
        println!(
            "  window {w:3} ms: max |mean error| {:.3} N",
            max_window_mean(&r.errors, w)
        );
    }
    // One InteractionForce per 1 ms cycle after the transient: (4 s − 0.5 s) × 1 kHz.
    assert_eq!(
        r.samples,
        ((4.0 - TRANSIENT_S) * 1e3).round() as usize,
        "one InteractionForce per cycle"
    );
    assert_eq!(
        r.valid, r.samples,
        "the force is valid while the loop is closed"
    );
    assert!(mean_err <= bound, "{mean_err} > {bound}");
    // Per sample the estimate carries the measured-velocity noise × K_0 (rms ≈ 20 N); it stays
    // below the smallest load weight (10 kg · g) the loop balances.
    assert!(
        r.max_err < 10.0 * STANDARD_GRAVITY,
        "per-sample error {}",
        r.max_err
    );
    // The creep bound integrates |u|/K_0, the end-effector velocity at which F̂_E = K_0 η lets
    // the load's weight and force through; the estimation error adds |e|/K_0 on top. With |e|
    // within the ISS bound above (≈ 16 N) and |u| at least the lightest load's weight
    // (10 kg · g = 98 N), that is at most 16 % more: 1.2× (measured 1.01×).
    assert!(
        r.max_drift_m <= 1.2 * r.creep_m,
        "drift {} m vs creep {} m",
        r.max_drift_m,
        r.creep_m
    );
}

#[test]
fn load3_sawtooth_stays_bounded() {
    // Sawtooth mass (Fig. 10): each 40 kg jump is a new transient; the estimate stays bounded
    // and the robot keeps the load.
    let (r, _) = run("load3-sawtooth", 3.0, Velocity::Encoder);
    println!(
        "load3-sawtooth: max |F̂_E − (F + m g − J^-T τ_f)| = {:.1} N (jumps of 392 N in the weight), rms {:.2} N, drift {:.0} mm (creep bound {:.0} mm)",
        r.max_err,
        r.rms_err,
        r.max_drift_m * 1e3,
        r.creep_m * 1e3
    );
    assert_eq!(r.valid, r.samples);
    // Each jump of the weight (40 kg · g = 392 N) is a step in u: the error jumps by it and
    // settles (no overshoot beyond the step plus the noise). The per-sample noise of the
    // encoder-velocity estimate peaks at 74 N in the steady run above, so step + noise is
    // 466 N = 1.19 jumps; bound 1.25 jumps (measured 442 N = 1.13).
    let jump = 40.0 * STANDARD_GRAVITY;
    assert!(
        r.max_err.is_finite() && r.max_err < 1.25 * jump,
        "{}",
        r.max_err
    );
    // Same creep argument as the steady load (measured 1.00×).
    assert!(
        r.max_drift_m <= 1.2 * r.creep_m,
        "drift {} m vs creep {} m",
        r.max_drift_m,
        r.creep_m
    );
}

/// The accelerometer-aided velocity (`force::velocity`) takes the encoder noise out of the
/// per-sample estimate: `K_0 η` no longer carries `K_0 σ_v`. Measured: per sample max 3.4 N,
/// rms 1.1 N (encoder velocity: 74 N, 20 N); the 50 ms mean stays within the same bound.
#[test]
fn load3_aided_velocity_takes_the_encoder_noise_out_of_the_estimate() {
    let (enc, _) = run("load3", 4.0, Velocity::Encoder);
    let (r, rep) = run("load3", 4.0, Velocity::Aided);
    println!(
        "load3, aided velocity: per sample max {:.2} N, rms {:.2} N (encoder velocity: max {:.2} N, rms {:.2} N); 50 ms mean max {:.3} N; drift {:.0} mm (creep bound {:.0} mm)",
        r.max_err,
        r.rms_err,
        enc.max_err,
        enc.rms_err,
        max_window_mean(&r.errors, WINDOW),
        r.max_drift_m * 1e3,
        r.creep_m * 1e3
    );
    assert!(rep.all_ok());
    assert_eq!(
        r.valid, r.samples,
        "the force is valid while the loop is closed"
    );
    // The encoder run's per-sample error is K_0 times its velocity noise; with that noise taken
    // out, at least 5× less is required (measured 19× in RMS, 22× at the peak: what remains is
    // the accelerometer noise integrated by the complementary filter).
    assert!(
        r.rms_err < 0.2 * enc.rms_err && r.max_err < 0.2 * enc.max_err,
        "{} / {} vs {} / {}",
        r.rms_err,
        r.max_err,
        enc.rms_err,
        enc.max_err
    );
    let sup_udot = 20.0 * std::f64::consts::PI + 20.0 * STANDARD_GRAVITY;
    let bound = rep.iss_gain_s * sup_udot + 3.0 * 1e-3 * sup_udot;
    // Without the velocity noise the 50 ms mean meets the ISS bound plus the 1 kHz margin
    // alone (no quantisation margin).
    assert!(
        max_window_mean(&r.errors, WINDOW) <= bound,
        "{} > {bound}",
        max_window_mean(&r.errors, WINDOW)
    );
    // Same creep argument as the encoder-velocity run (measured 1.04×).
    assert!(
        r.max_drift_m <= 1.2 * r.creep_m,
        "drift {} m vs creep {} m",
        r.max_drift_m,
        r.creep_m
    );
}

/// The config's SEA stiffness is the scenario's (10⁵ N·m/rad; `config/load3.toml`'s
/// `[estimator]` table): the gateway's measured joint torque is the plant's elastic torque up
/// to the encoders' quantisation and noise. Hooke's law `τ = k (θ_m − q)` on two independent
/// angles errs by `k √(2 (Δ²/12 + σ_n²))` RMS (2.8 N·m: one 18-bit count is 2.4 N·m here);
/// asserted within 0.5–1.5 times that. With the built-in 800/600/300 N·m/rad the torque was
/// 125–333 times too small (an error of the whole holding torque, tens of N·m).
#[test]
fn load3_measured_joint_torque_is_the_plants_within_the_encoder_quantum() {
    let (r, _) = run("load3", 1.0, Velocity::Encoder);
    let k = 1e5;
    let predicted = k * (2.0 * (QUANTUM_RAD.powi(2) / 12.0 + SIGMA_RAD.powi(2))).sqrt();
    println!(
        "load3: measured joint torque − plant's, RMS per joint {:.2?} N·m over {} samples (predicted {predicted:.2} N·m)",
        r.torque_rms_err_nm, r.torque_samples
    );
    assert!(r.torque_samples >= 900, "{}", r.torque_samples);
    for (j, e) in r.torque_rms_err_nm.iter().enumerate() {
        assert!(
            (0.5 * predicted..=1.5 * predicted).contains(e),
            "joint {}: {e} N·m, predicted {predicted} N·m",
            j + 1
        );
    }
}

/// `config/load3.toml`'s `[estimator]` table is the built-in rehabilitation robot with the
/// scenario's stiffness and nothing else: an `[estimator]` table replaces the built-in one as a
/// whole, so the file carries a full copy, which must not drift from the built-in.
#[test]
fn load3_estimator_table_is_the_builtin_with_the_scenarios_stiffness() {
    let cfg = GatewayConfig::parse(LOAD3_TOML, "config/load3.toml").expect("parse");
    let mut est = cfg.estimator.expect("an [estimator] table");
    let builtin = EstimatorConfig::rehab_default();
    for (j, b) in est.joints.iter_mut().zip(&builtin.joints) {
        assert_eq!(j.stiffness_nm_per_rad, 1e5);
        j.stiffness_nm_per_rad = b.stiffness_nm_per_rad;
    }
    assert_eq!(est, builtin);
}
