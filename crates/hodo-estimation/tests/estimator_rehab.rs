//! Estimator-level test on the 3-link rehabilitation robot (`EstimatorParams::rehab_default`).
//!
//! The rigid robot tracks a smooth periodic lifting motion of joint 2 (joints 1 and 3 held,
//! Sec. V's experiment) while a human-like external torque acts on joint 2. The trajectory is
//! prescribed analytically, so the true `q, q̇, q̈` are exact; the joint torques that produce it
//! follow from the model's inverse dynamics (`τ = M q̈ + C q̇ + g + τ_f − τ_ext`, friction with the
//! exact sign). Sensor values follow SENSORS.md: link/motor counts with the default offsets and
//! directions (the motor angle is `q + τ/k_s`, Hooke's law), and accelerometer volts of the
//! proper tangential acceleration through the piezo high-pass, computed by finite differences of
//! the sensor points' forward kinematics (independent of the estimator's triangular solve).
//!
//! Checks (after a 1 s start-up): the HODO tracks the true `q̈` of joint 2 within a stated bound
//! (filtered RMS error < 5 % of the peak acceleration) and beats numerical double
//! differentiation of the same encoder: filtered (both through the gateway's Butterworth, vs the
//! equally filtered truth; here the margin is small, because the torque term of the nominal model
//! carries the quantization of both encoders times `k_s`) and unfiltered (by ≥ 3×); the elastic
//! torque matches within two encoder quanta; all estimates are valid. The other channels against
//! the truth: the accelerometer error is the one the piezo high-pass predicts; SOSML, momentum,
//! the GM external torque (vs the truth through the GM's first-order response, eq. 18) and the GM
//! end-effector force (vs the least-squares force of that torque, from a finite-difference
//! Jacobian) stay within a stated margin of their measured errors.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use hodo_estimation::estimator::{EstimatorParams, EstimatorState};
use hodo_estimation::filter::{SosCoeffs, SosFilter};
use hodo_estimation::sensors::{AccelSample, CycleInput, EncoderSample, JointInput};
use hodo_model::{ChainModel, JointVector, STANDARD_GRAVITY};
use std::f64::consts::{PI, TAU};

use hodo_testkit::pinned;
use pinned::GM_KM;

const H: f64 = 1e-3;

/// Prescribed motion: joint 2 lifts by 0.6 rad and back at 0.5 Hz.
fn traj(t: f64) -> (JointVector, JointVector, JointVector) {
    let w = TAU * 0.5;
    let a = 0.3;
    let q = JointVector::new(-0.4, -0.9 + a * (1.0 - (w * t).cos()), 0.3);
    let dq = JointVector::new(0.0, a * w * (w * t).sin(), 0.0);
    let ddq = JointVector::new(0.0, a * w * w * (w * t).cos(), 0.0);
    (q, dq, ddq)
}

/// Human-like external torque on joint 2 (N·m).
fn tau_ext(t: f64) -> JointVector {
    JointVector::new(
        0.0,
        1.5 * (TAU * 1.3 * t).sin() + 0.8 * (TAU * 4.0 * t).sin(),
        0.0,
    )
}

/// Tangential proper acceleration `(p̈ − g)·u⊥(θ_i)` of the sensor on link `i` at radius `r`.
fn tangential(model: &ChainModel, i: usize, r: f64, t: f64) -> f64 {
    let pos = |t: f64| {
        let (q, _, _) = traj(t);
        let mut th = 0.0;
        let mut p = [0.0, 0.0];
        for j in 0..=i {
            th += q[j];
            let len = if j == i { r } else { model.links()[j].length_m };
            p[0] += len * th.cos();
            p[1] += len * th.sin();
        }
        (p, th)
    };
    let d = 1e-4;
    let (p1, _) = pos(t + d);
    let (p0, th) = pos(t);
    let (pm, _) = pos(t - d);
    let g = model.gravity();
    let acc = [
        (p1[0] - 2.0 * p0[0] + pm[0]) / (d * d) - g[0],
        (p1[1] - 2.0 * p0[1] + pm[1]) / (d * d) - g[1],
    ];
    -th.sin() * acc[0] + th.cos() * acc[1]
}

/// The joint torques that produce the motion `(q, q̇, q̈)` against the external torque `ext`:
/// the model's inverse dynamics, friction with its exact sign (N·m).
fn driving_torque(
    model: &ChainModel,
    q: &JointVector,
    dq: &JointVector,
    ddq: &JointVector,
    ext: &JointVector,
) -> JointVector {
    model.mass_matrix(q) * ddq
        + model.coriolis(q, dq) * dq
        + model.gravity_torque(q)
        + model.friction_torque(dq)
        - ext
}

/// End-effector (tip of link 3) position of the prescribed motion, from the link lengths.
fn tip(model: &ChainModel, q: &JointVector) -> [f64; 2] {
    let mut th = 0.0;
    let mut p = [0.0, 0.0];
    for j in 0..3 {
        th += q[j];
        p[0] += model.links()[j].length_m * th.cos();
        p[1] += model.links()[j].length_m * th.sin();
    }
    p
}

/// The end-effector force `F` that best explains `τ` (least squares of `Jᵀ F = τ`), with the
/// Jacobian taken by central differences of [`tip`] (independent of the model's analytic one)
/// and the normal equations solved by Cramer's rule.
fn ls_force(model: &ChainModel, q: &JointVector, tau: &JointVector) -> [f64; 2] {
    let d = 1e-6;
    let mut jac = [[0.0; 3]; 2];
    for k in 0..3 {
        let (mut qp, mut qm) = (*q, *q);
        qp[k] += d;
        qm[k] -= d;
        let (a, b) = (tip(model, &qp), tip(model, &qm));
        jac[0][k] = (a[0] - b[0]) / (2.0 * d);
        jac[1][k] = (a[1] - b[1]) / (2.0 * d);
    }
    let dot = |x: &[f64; 3], y: &[f64; 3]| x[0] * y[0] + x[1] * y[1] + x[2] * y[2];
    let t = [tau[0], tau[1], tau[2]];
    let (a11, a12, a22) = (
        dot(&jac[0], &jac[0]),
        dot(&jac[0], &jac[1]),
        dot(&jac[1], &jac[1]),
    );
    let (b1, b2) = (dot(&jac[0], &t), dot(&jac[1], &t));
    let det = a11 * a22 - a12 * a12;
    [(a22 * b1 - a12 * b2) / det, (a11 * b2 - a12 * b1) / det]
}

#[test]
fn hodo_tracks_joint2_acceleration_on_the_3link_robot() {
    // Every value the bounds below depend on is set explicitly (gravity-compensated
    // accelerometers, the gains of `support/pinned.rs`), not taken from the defaults.
    let cfg = pinned::pinned_estimator(true);
    let p = EstimatorParams::from_config(&cfg).unwrap();
    let model = p.model;
    let mut st = EstimatorState::new(&p);
    let bw = SosCoeffs::butterworth_lowpass(5, 50.0, 1000.0).unwrap();
    let (mut f_truth, mut f_num) = (SosFilter::new(bw), SosFilter::new(bw));
    let alpha = (-H / 0.5f64).exp();
    let hp_gain = 0.5 / H * (1.0 - alpha);
    // Sensor high-pass state per link (the simulator's discretization, `sim::sensors::HighPass`,
    // started at rest: the constant gravity reading has decayed before t = 0).
    let mut hp_prev = [0.0; 3];
    let mut hp_y = [0.0; 3];
    let mut q2_hist = [0.0f64; 3];
    let (mut sq_hodo_raw, mut sq_num_raw) = (0.0, 0.0);
    let (mut sq_hodo, mut sq_num, mut sq_acc, mut sq_sosml, mut sq_mom, mut n) =
        (0.0, 0.0, 0.0, 0.0, 0.0, 0usize);
    let mut max_tau_err = 0.0f64;
    let mut peak = 0.0f64;
    let mut force_valid = 0usize;
    // GM reference: the true external torque through the observer's ideal first-order response
    // `ṙ = K_m (τ_ext − r)` (eq. 18), discretized like the observer (backward Euler).
    let mut ext_ref = JointVector::zeros();
    let (mut sq_ext, mut sq_ext_truth, mut sq_fx, mut sq_fy, mut sq_f_truth) =
        (0.0, 0.0, 0.0, 0.0, 0.0);
    for k in 0..5000 {
        let t = k as f64 * H;
        let (q, dq, ddq) = traj(t);
        let ext = tau_ext(t);
        let tau = driving_torque(&model, &q, &dq, &ddq, &ext);
        let mut input = CycleInput::default();
        for i in 0..3 {
            let jp = &p.joint[i];
            let theta_m = q[i] + tau[i] / jp.stiffness_nm_per_rad;
            let link = jp.link_encoder.count_for_angle(q[i]);
            let motor = jp.motor_encoder.count_for_angle(theta_m);
            let at = tangential(&model, i, jp.accel.mounting_radius_m, t);
            if k == 0 {
                hp_prev[i] = at;
            }
            hp_y[i] = if k == 0 {
                0.0
            } else {
                alpha * hp_y[i] + hp_gain * (at - hp_prev[i])
            };
            hp_prev[i] = at;
            input.joints[i] = JointInput {
                motor: Some(EncoderSample {
                    count: motor,
                    error: false,
                }),
                link: Some(EncoderSample {
                    count: link,
                    error: false,
                }),
                accel: Some(AccelSample {
                    volts: [jp.accel.mps2_to_volts(0, hp_y[i]), 0.0, 0.0],
                    overload: false,
                    fault: false,
                }),
            };
        }
        let out = st.step(&p, &input);
        ext_ref = (ext_ref + H * GM_KM * ext) / (1.0 + H * GM_KM);
        // Numerical double differentiation of the measured joint-2 angle.
        q2_hist = [q2_hist[1], q2_hist[2], out.joints[1].q_rad];
        let num = if k >= 2 {
            (q2_hist[2] - 2.0 * q2_hist[1] + q2_hist[0]) / (H * H)
        } else {
            0.0
        };
        let num_f = f_num.step(num);
        let truth_f = f_truth.step(if k == 0 { 0.0 } else { ddq[1] });
        if t >= 1.0 {
            let j = out.joints[1];
            assert!(
                j.valid.hodo
                    && j.valid.sosml
                    && j.valid.momentum
                    && j.valid.accelerometer
                    && j.valid.torque
                    && j.valid.ext_torque,
                "{:?}",
                j.valid
            );
            sq_hodo += (j.hodo - truth_f).powi(2);
            sq_hodo_raw += (j.hodo_raw - ddq[1]).powi(2);
            // The second difference is centred one sample back.
            sq_num_raw += (num - traj(t - H).2[1]).powi(2);
            sq_num += (num_f - truth_f).powi(2);
            sq_acc += (j.accelerometer - truth_f).powi(2);
            sq_sosml += (j.sosml - truth_f).powi(2);
            sq_mom += (j.momentum - truth_f).powi(2);
            n += 1;
            peak = peak.max(truth_f.abs());
            for i in 0..3 {
                max_tau_err = max_tau_err.max((out.joints[i].torque_nm - tau[i]).abs());
            }
            force_valid += out.gm_force_valid as usize;
            sq_ext += (j.ext_torque_nm - ext_ref[1]).powi(2);
            sq_ext_truth += ext_ref[1].powi(2);
            let f_ref = ls_force(&model, &q, &ext_ref);
            sq_fx += (out.gm_force_n[0] - f_ref[0]).powi(2);
            sq_fy += (out.gm_force_n[1] - f_ref[1]).powi(2);
            sq_f_truth += f_ref[0].powi(2) + f_ref[1].powi(2);
        }
    }
    let r = |s: f64| (s / n as f64).sqrt();
    let (hodo, num, acc, sosml, mom) = (r(sq_hodo), r(sq_num), r(sq_acc), r(sq_sosml), r(sq_mom));
    println!("joint 2, filtered, vs filtered truth (peak {peak:.2} rad/s²), RMS errors: HODO {hodo:.4}, SOSML {sosml:.4}, momentum {mom:.4}, accelerometer {acc:.4}, numerical 2nd difference {num:.4} rad/s²");
    let (hodo_raw, num_raw) = (r(sq_hodo_raw), r(sq_num_raw));
    println!("unfiltered: HODO {hodo_raw:.3}, numerical 2nd difference {num_raw:.3} rad/s² RMS");
    println!(
        "max elastic-torque error {max_tau_err:.4} N·m; gm_force valid in {force_valid}/{n} cycles"
    );
    // Stated bound: HODO RMS error below 5 % of the peak joint-2 acceleration (≈ 1.18 rad/s²).
    assert!(hodo < 0.05 * peak, "HODO RMS {hodo} vs peak {peak}");
    // The paper's claim that the HODO beats numerical differentiation, checked as an ordering.
    // The margin is small (measured 0.1164 vs 0.1183, 1.6 %) because after the same 50 Hz
    // Butterworth both are limited by encoder quantization (the HODO through the torque term,
    // the 2nd difference directly); the run is deterministic, so the ordering is reproducible.
    // The unfiltered comparison below carries the margin (measured 4.2×).
    assert!(
        hodo < num,
        "HODO {hodo} must beat numerical differentiation {num} (filtered)"
    );
    assert!(
        3.0 * hodo_raw < num_raw,
        "HODO {hodo_raw} must beat numerical differentiation {num_raw} (unfiltered) by 3×"
    );
    let ks_max = p
        .joint
        .iter()
        .map(|j| j.stiffness_nm_per_rad)
        .fold(0.0, f64::max);
    assert!(
        max_tau_err <= 2.0 * ks_max * TAU / 262_144.0,
        "torque error {max_tau_err}"
    );
    assert_eq!(force_valid, n);
    let (ext_err, ext_rms) = (r(sq_ext), r(sq_ext_truth));
    let (fx_err, fy_err, f_rms) = (r(sq_fx), r(sq_fy), r(sq_f_truth));
    println!("joint 2 external torque: RMS error {ext_err:.4} N·m vs the lagged truth (RMS {ext_rms:.3} N·m); GM force RMS error x {fx_err:.3}, y {fy_err:.3} N (truth RMS {f_rms:.3} N)");

    // The accelerometer channel cannot follow the 0.5 Hz lift: the piezo's discharge high-pass
    // H(s) = sτ/(1 + sτ), τ = 0.5 s, passes it with |1 − H(jω)| = 1/√(1 + (ωτ)²) = 0.537 of the
    // acceleration left out, i.e. an RMS error of 0.537·peak/√2 for a sinusoid (≈ 1.12 rad/s²).
    // The estimator does not undo the high-pass, so that is the expected error; 5 % margin.
    let wt = TAU * 0.5 * 0.5;
    let acc_model = peak / (1.0 + wt * wt).sqrt() / 2f64.sqrt();
    assert!(
        acc < 1.05 * acc_model,
        "accelerometer RMS error {acc} vs the high-pass model's {acc_model}"
    );
    // HODO (eq. 24, with GM compensation) beats the SOSML it extends (the HODO paper, Sec. V).
    assert!(hodo < sosml, "HODO {hodo} vs SOSML {sosml}");
    // Bounds measured on this deterministic run (encoder quantization is the only noise, no
    // random seed, so a value moves only when the code does), with a 30 % margin: room for a
    // numerically different but equivalent implementation, while a wrong term fails by far
    // (a dropped −ĝ puts the joint-2 gravity torque, ~10 N·m, into the GM estimate and
    // ~40 rad/s² into the momentum acceleration; a flipped force component errs by 2|F|).
    let measured = [
        ("SOSML RMS error (rad/s²)", sosml, 0.2266),
        ("momentum RMS error (rad/s²)", mom, 0.9915),
        ("GM external torque RMS error (N·m)", ext_err, 0.1975),
        ("GM force x RMS error (N)", fx_err, 0.181),
        ("GM force y RMS error (N)", fy_err, 0.359),
    ];
    for (what, v, m) in measured {
        assert!(v <= 1.3 * m, "{what}: {v} above 1.3 × the measured {m}");
    }
    // The references are not degenerate: the external torque and force are far above the
    // errors allowed.
    assert!(ext_rms > 4.0 * 1.3 * 0.1975 && f_rms > 20.0 * 1.3 * 0.359);
    let _ = (PI, STANDARD_GRAVITY);
}

/// Every joint moving: 0.4 rad at 1.1, 0.8 and 1.4 Hz about the pose of [`traj`].
fn traj_all(t: f64) -> (JointVector, JointVector, JointVector) {
    let (a, f, q0) = ([0.4, 0.4, 0.4], [1.1, 0.8, 1.4], [-0.4, -0.6, 0.3]);
    let (mut q, mut dq, mut ddq) = (
        JointVector::zeros(),
        JointVector::zeros(),
        JointVector::zeros(),
    );
    for i in 0..3 {
        let w = TAU * f[i];
        q[i] = q0[i] + a[i] * (w * t).sin();
        dq[i] = a[i] * w * (w * t).cos();
        ddq[i] = -a[i] * w * w * (w * t).sin();
    }
    (q, dq, ddq)
}

/// The GM external torque of every joint with every joint moving ([`traj_all`], peak joint
/// speeds 2.0–3.5 rad/s) under a human-like torque on each joint: the observer's input
/// `τ + Cᵀ q̇ − ĝ` (eq. 17) then carries a Coriolis part `Cᵀ q̇` (1.24 N·m RMS at joint 2,
/// 0.18 at joint 3, none at joint 1), where the single-joint lift of the test above has almost
/// none (cargo-mutants: that term's sign flipped
/// passed it). Checked per joint against the true torque through the observer's first-order
/// response (eq. 18), within 30 % of the measured error (deterministic run, encoder
/// quantization the only noise), and that error far below the Coriolis term's RMS.
#[test]
fn gm_external_torque_with_every_joint_moving() {
    let cfg = pinned::pinned_estimator(true);
    let p = EstimatorParams::from_config(&cfg).unwrap();
    let model = p.model;
    let mut st = EstimatorState::new(&p);
    let ext_of = |t: f64| {
        JointVector::new(
            2.0 * (TAU * 0.7 * t).sin(),
            1.5 * (TAU * 1.3 * t).sin(),
            0.8 * (TAU * 1.9 * t).cos(),
        )
    };
    let mut ext_ref = JointVector::zeros();
    let (mut sq_err, mut sq_cor, mut n) = ([0.0; 3], [0.0; 3], 0usize);
    for k in 0..5000 {
        let t = k as f64 * H;
        let (q, dq, ddq) = traj_all(t);
        let ext = ext_of(t);
        let tau = driving_torque(&model, &q, &dq, &ddq, &ext);
        let mut input = CycleInput::default();
        for i in 0..3 {
            let jp = &p.joint[i];
            let enc = |count| {
                Some(EncoderSample {
                    count,
                    error: false,
                })
            };
            input.joints[i] = JointInput {
                motor: enc(jp
                    .motor_encoder
                    .count_for_angle(q[i] + tau[i] / jp.stiffness_nm_per_rad)),
                link: enc(jp.link_encoder.count_for_angle(q[i])),
                accel: None,
            };
        }
        let out = st.step(&p, &input);
        ext_ref = (ext_ref + H * GM_KM * ext) / (1.0 + H * GM_KM);
        if t >= 1.0 {
            let cor = model.coriolis(&q, &dq).transpose() * dq;
            for i in 0..3 {
                assert!(out.joints[i].valid.ext_torque, "cycle {k}");
                sq_err[i] += (out.joints[i].ext_torque_nm - ext_ref[i]).powi(2);
                sq_cor[i] += cor[i].powi(2);
            }
            n += 1;
        }
    }
    let r = |s: f64| (s / n as f64).sqrt();
    let (err, cor) = (sq_err.map(r), sq_cor.map(r));
    println!(
        "every joint moving: GM external torque RMS error {:.4} / {:.4} / {:.4} N·m; RMS of Cᵀq̇ {:.3} / {:.3} / {:.3} N·m",
        err[0], err[1], err[2], cor[0], cor[1], cor[2]
    );
    // Joint 1's error is the largest: its momentum is the largest, and the observer's
    // velocity (a backward difference, half a sample late) errs by `M q̈ dt/2`, times `K_m`.
    let measured = [1.0186, 0.4144, 0.0580];
    for i in 0..3 {
        assert!(
            err[i] <= 1.3 * measured[i],
            "joint {}: {} above 1.3 × the measured {}",
            i + 1,
            err[i],
            measured[i]
        );
    }
    // The Coriolis part is large where it is checked: a sign error in it (2 Cᵀq̇) exceeds the
    // bound several times on joint 2.
    assert!(2.0 * cor[1] > 3.0 * 1.3 * measured[1], "{cor:?}");
}
