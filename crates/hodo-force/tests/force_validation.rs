//! Validation of the robust estimator against S. Lichiardopol, N. van de Wouw, H. Nijmeijer,
//! "Robust disturbance estimation for human–robotic comanipulation" (John Wiley & Sons, 2013), Sec.
//! 5.1.2 (Fig. 9–10) and Sec. 5.2 (friction, quantised sensors): 2-link horizontal arm at 10 kHz,
//! RK4 plant with load m(t), F = (10 cos 2πt, 10 sin 2πt) N, null initial estimates, accelerations
//! by numerical differentiation of the velocity (as in the paper).
//!
//! Bound used (from `force_gains`): ISS ultimate bound `0.001·sup|Ḟ| = 0.001·20π ≈ 0.063 N`
//! plus a stated discretisation margin of `3·dt·sup|Ḟ| ≈ 0.019 N` (the estimate at step k is
//! built from the acceleration over [k−1, k] and the applied torque is held for one period:
//! up to ~3 samples of lag of a signal changing at sup|Ḟ|).
#![allow(clippy::expect_used, clippy::unwrap_used, clippy::panic)]

use hodo_force::{
    NdobParams, NdobState, NumDiff, NumDiffParams, RobustInput, RobustParams, RobustState,
};
use hodo_model::{ChainModel, JointVector};
use hodo_testkit::plant::{
    mass_exponential, mass_sawtooth, quantise, rotating_force, Friction, Plant,
};

const DT: f64 = 1e-4;
const SUP_FDOT: f64 = 20.0 * std::f64::consts::PI;

fn q0() -> JointVector {
    JointVector::new(
        std::f64::consts::FRAC_PI_4,
        std::f64::consts::FRAC_PI_2,
        0.0,
    )
}

struct Run {
    t: Vec<f64>,
    err: Vec<[f64; 2]>,
    est: Vec<[f64; 2]>,
    mass: Vec<f64>,
}

/// Closed loop of the robust estimator: the robot applies its torque τ_lin + Jᵀ F̂.
fn run_robust(mass: &dyn Fn(f64) -> f64, secs: f64, friction: bool, quantised: bool) -> Run {
    let p = RobustParams::paper_2link(DT).expect("valid");
    let nd = NumDiffParams::new(DT, 0.0).expect("valid");
    let mut s = RobustState::new(&p);
    let mut diff = NumDiff::new();
    let mut plant = Plant::new(ChainModel::arm_2link_paper2(), q0());
    if friction {
        plant.friction = Some(Friction::paper());
    }
    let fr = Friction::paper();
    let steps = (secs / DT).round() as usize;
    let mut run = Run {
        t: vec![],
        err: vec![],
        est: vec![],
        mass: vec![],
    };
    for k in 0..steps {
        let t = k as f64 * DT;
        let (mut q, mut dq) = (plant.q, plant.dq);
        if quantised {
            for i in 0..2 {
                q[i] = quantise(q[i], 1e-4); // 10^4 pulses/rad
                dq[i] = quantise(dq[i], 4.0 / 65536.0); // 16-bit gyro, ±2 rad/s
            }
        }
        let ddq = diff.step(&nd, &dq);
        let out = s.step(&p, &RobustInput { q, dq, ddq }, false);
        assert!(out.valid, "estimator invalid at t = {t}");
        // Reference: the external force, plus (with friction) the friction seen at the end
        // effector, −J^{-T} τ_f (Lichiardopol et al., Sec. 5.2: the estimate converges to their
        // sum).
        let f = rotating_force(t);
        let mut reference = f;
        if friction {
            let tf = fr.torque(&plant.dq, 2);
            let jt = hodo_force::robust::jacobian_inv_t(
                &plant.model.jacobian(&plant.q),
                &tf,
                0.0,
                1e-12,
            )
            .expect("regular");
            reference = [f[0] - jt[0], f[1] - jt[1]];
        }
        run.t.push(t);
        run.est.push(out.force_n);
        run.err
            .push([out.force_n[0] - reference[0], out.force_n[1] - reference[1]]);
        run.mass.push(mass(t));
        plant.step(DT, &out.command_torque_nm, &rotating_force, mass);
    }
    run
}

fn max_abs_err_after(run: &Run, t0: f64) -> f64 {
    run.t
        .iter()
        .zip(&run.err)
        .filter(|(t, _)| **t >= t0)
        .map(|(_, e)| e[0].abs().max(e[1].abs()))
        .fold(0.0, f64::max)
}

#[test]
fn robust_tracks_force_with_exponential_load_within_iss_bound() {
    let run = run_robust(&mass_exponential, 2.0, false, false);
    let bound = 0.001 * SUP_FDOT + 3.0 * DT * SUP_FDOT;
    let early = max_abs_err_after(&run, 0.0);
    let settled = max_abs_err_after(&run, 0.01);
    println!("exp load: max |F̂−F| overall {early:.4} N (null initial estimate), after 10 ms {settled:.5} N; bound {bound:.5} N");
    assert!(early > 5.0, "null initial estimate must show a transient");
    assert!(settled <= bound, "{settled} > {bound}");
}

#[test]
fn robust_tracks_force_with_sawtooth_load_within_iss_bound() {
    let run = run_robust(&mass_sawtooth, 2.0, false, false);
    let bound = 0.001 * SUP_FDOT + 3.0 * DT * SUP_FDOT;
    let settled = max_abs_err_after(&run, 0.01);
    let m_lo = run.mass.iter().cloned().fold(f64::INFINITY, f64::min);
    let m_hi = run.mass.iter().cloned().fold(0.0, f64::max);
    println!("sawtooth load {m_lo:.2}..{m_hi:.2} kg: max |F̂−F| after 10 ms {settled:.5} N; bound {bound:.5} N");
    assert!(m_lo < 10.1 && m_hi > 49.9);
    assert!(settled <= bound, "{settled} > {bound}");
}

/// The NDOB of Chen et al. with the nominal 30 kg load and L = 500 I, on the same arm, load
/// and force. It is an observer only: the robot applies no torque (τ = 0), the load moves under
/// F. Its error is the mass-mismatch term −(m − m_nom)·p̈ (Fig. 9–10), while the robust
/// estimator stays within its bound.
#[test]
fn ndob_with_nominal_mass_shows_mass_dependent_error() {
    let p = NdobParams::paper_2link(DT).expect("valid");
    let mut s = NdobState::new(&p);
    let mut plant = Plant::new(ChainModel::arm_2link_paper2(), q0());
    let steps = (3.0 / DT) as usize;
    let (mut se, mut sp, mut sd) = (0.0, 0.0, 0.0);
    let mut max_err: f64 = 0.0;
    let tau = JointVector::zeros();
    // The NDOB is a first-order low-pass (rate c = 500/s) of the true lumped disturbance, so the
    // prediction is passed through the same low-pass (ZOH-exact, as the observer).
    let beta = 1.0 - (-p.gain_per_s() * DT).exp();
    let mut expected = [0.0f64; 2];
    for k in 0..steps {
        let t = k as f64 * DT;
        let out = s.step(&p, &plant.q, &plant.dq, &tau);
        let f = rotating_force(t);
        let m = mass_exponential(t);
        // predicted mass-mismatch error: −(m − m_nom) p̈
        let ddq = plant.accel(&plant.q, &plant.dq, &tau, f, m);
        let acc = plant.model.jacobian(&plant.q) * ddq
            + plant.model.jacobian_dot(&plant.q, &plant.dq) * plant.dq;
        // In joint space (where the observer filters): τ_d = Jᵀ(F − (m − 30) p̈).
        let jt = plant.model.jacobian(&plant.q).transpose();
        let pred_c = nalgebra::Vector2::new(-(m - 30.0) * acc[0], -(m - 30.0) * acc[1]);
        let tau_d = jt * (nalgebra::Vector2::new(f[0], f[1]) + pred_c);
        let pred_j = jt * pred_c;
        for i in 0..2 {
            expected[i] += beta * (tau_d[i] - expected[i]);
            if t >= 0.05 {
                let e = out.force_n[i] - f[i];
                se += e * e;
                max_err = max_err.max(e.abs());
                sp += pred_j[i] * pred_j[i];
                sd += (out.disturbance_nm[i] - expected[i]).powi(2);
            }
        }
        plant.step(DT, &tau, &rotating_force, &mass_exponential);
    }
    let rms = (se / (2.0 * steps as f64)).sqrt();
    let rel = (sd / sp).sqrt();
    println!("NDOB (30 kg nominal, L = 500 I): rms error {rms:.3} N, max {max_err:.3} N; residual of τ̂_d vs low-passed Jᵀ(F − (m−30)·p̈), relative to the mismatch term: {:.3} %", rel * 100.0);
    assert!(
        rms > 1.0,
        "NDOB error should be large with a wrong mass: {rms}"
    );
    assert!(
        rel < 0.01,
        "NDOB error is the mass-mismatch term: relative residual {rel}"
    );
    let robust = run_robust(&mass_exponential, 3.0, false, false);
    let robust_max = max_abs_err_after(&robust, 0.05);
    println!("robust estimator on the same load: max error {robust_max:.4} N");
    assert!(robust_max * 20.0 < max_err);
}

/// Sec. 5.2 conditions: friction a = 5 N·m·s, b = 2 N·m (not modelled), encoders 10⁴ pulses/rad,
/// 16-bit gyros: the estimate stays bounded and converges, on average, to force + friction.
#[test]
fn robust_with_friction_and_quantisation_is_bounded_and_converges_to_force_plus_friction() {
    let run = run_robust(&mass_exponential, 2.0, true, true);
    let max_est = run
        .est
        .iter()
        .map(|e| e[0].abs().max(e[1].abs()))
        .fold(0.0, f64::max);
    // 10 ms moving average (one assist cycle) of the error after the transient.
    let w = 100;
    let mut worst_avg: f64 = 0.0;
    let mut sq = 0.0;
    let mut cnt = 0.0;
    let start = (0.05 / DT) as usize;
    for k in start..run.err.len() - w {
        for i in 0..2 {
            let avg: f64 = run.err[k..k + w].iter().map(|e| e[i]).sum::<f64>() / w as f64;
            worst_avg = worst_avg.max(avg.abs());
            sq += run.err[k][i] * run.err[k][i];
            cnt += 1.0;
        }
    }
    let rms = (sq / cnt).sqrt();
    // The reference the estimate converges to, F − J^-T τ_f = F̂_E − error, at its peak.
    let max_ref = run
        .est
        .iter()
        .zip(&run.err)
        .skip(start)
        .map(|(e, r)| (e[0] - r[0]).abs().max((e[1] - r[1]).abs()))
        .fold(0.0, f64::max);
    println!("friction + quantisation: max |F̂_E| {max_est:.2} N (reference F − J^-T τ_f peaks at {max_ref:.2} N), rms error vs F − J^-T τ_f {rms:.3} N, worst 10 ms-average error {worst_avg:.4} N");
    // Bounded: never above the reference's peak by more than 5 standard deviations of the
    // per-sample error (the noise of the differentiated quantised velocity; measured 15.5 N vs
    // 9.8 + 5·1.78 = 18.7 N).
    assert!(
        max_est < max_ref + 5.0 * rms,
        "bounded: {max_est} vs {max_ref} + 5 × {rms}"
    );
    // Converges on average: the 10 ms average removes most of that noise (1.78 N per sample is
    // ≈ 0.18 N over 100 samples if white); what is left must stay under 10 % of the 10 N force
    // amplitude, 1 N (measured 0.24 N).
    assert!(
        worst_avg < 0.1 * 10.0,
        "converges on average to force + friction: {worst_avg}"
    );
}
