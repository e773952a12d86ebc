//! The robust estimator on the 3-link rehabilitation robot (`ChainModel::rehab_3link()`, gravity
//! in the plane, 2×3 Jacobian) at the gateway rate of 1 kHz with its default gains
//! (`RobustParams::rehab_default()`: K_0 = 4000, K_1 = −1, load bounds 3–15 kg), in closed loop
//! with an RK4 plant carrying a load m(t) = 6 e^{−t/2} + 4 kg and the force
//! F = (10 cos 2πt, 10 sin 2πt) N; joint viscous friction 0.5 N·m·s (not modelled);
//! accelerations by numerical differentiation (HODO is the estimation core's; the estimator
//! takes q̈ as an input either way).
//!
//! Default `LoadGravity::InEstimate`: the robot holds the load and the estimate converges to
//! `F + m g_vec` (minus the friction seen at the end effector). ISS bound from the gain check:
//! `γ·sup|u̇|` with `u = F + m g_vec`, `sup|u̇| ≤ 20π + 3·9.81` N/s, plus a discretisation margin
//! of 3 samples of `sup|u̇|` (as in `force_validation`).
#![allow(clippy::expect_used, clippy::unwrap_used, clippy::panic)]

use hodo_force::lmi::{verify, GainCheckInput};
use hodo_force::robust::jacobian_inv_t;
use hodo_force::{NumDiff, NumDiffParams, RobustInput, RobustParams, RobustState};
use hodo_model::{ChainModel, JointVector, STANDARD_GRAVITY};
use hodo_testkit::plant::{rotating_force, Friction, Plant};

const DT: f64 = 1e-3;

fn mass(t: f64) -> f64 {
    6.0 * (-t / 2.0).exp() + 4.0
}

fn run(p: &RobustParams, secs: f64) -> (f64, f64, f64, f64) {
    let nd = NumDiffParams::new(DT, 0.0).expect("valid");
    let mut s = RobustState::new(p);
    let mut diff = NumDiff::new();
    let q0 = JointVector::new(-0.9, -0.8, 0.7);
    let mut plant = Plant::new(ChainModel::rehab_3link(), q0);
    let fr = Friction {
        viscous_nms: 0.5,
        coulomb_nm: 0.0,
        eps_rad_s: 1e-3,
    };
    plant.friction = Some(Friction { ..fr });
    let mut max_err: f64 = 0.0;
    let mut max_drift: f64 = 0.0;
    let mut max_f: f64 = 0.0;
    let mut creep = 0.0;
    for k in 0..(secs / DT) as usize {
        let t = k as f64 * DT;
        let ddq = diff.step(&nd, &plant.dq);
        let out = s.step(
            p,
            &RobustInput {
                q: plant.q,
                dq: plant.dq,
                ddq,
            },
            false,
        );
        assert!(out.valid && out.force_valid, "t = {t}");
        let f = rotating_force(t);
        let tf = fr.torque(&plant.dq, 3);
        let fj = jacobian_inv_t(&plant.model.jacobian(&plant.q), &tf, 0.0, 1e-12).expect("regular");
        let reference = [f[0] - fj[0], f[1] - mass(t) * STANDARD_GRAVITY - fj[1]];
        if t >= 0.2 {
            max_err = max_err.max(
                (out.force_n[0] - reference[0])
                    .abs()
                    .max((out.force_n[1] - reference[1]).abs()),
            );
        }
        max_f = max_f.max(out.force_n[0].abs().max(out.force_n[1].abs()));
        // The loop holds the load at the creep velocity ṗ = F̂_E/K_0 (η = ∫p̈ = ṗ − ṗ_0).
        creep += (reference[0].powi(2) + reference[1].powi(2)).sqrt() / p.gain(0) * DT;
        let x = plant.end_effector();
        let x0 = plant.model.end_effector(&q0);
        max_drift = max_drift.max(((x[0] - x0[0]).powi(2) + (x[1] - x0[1]).powi(2)).sqrt());
        plant.step(DT, &out.command_torque_nm, &rotating_force, &mass);
    }
    (max_err, max_drift, max_f, creep)
}

#[test]
fn rehab_3link_1khz_force_form_tracks_force_plus_load_weight() {
    let p = RobustParams::rehab_default();
    let rep = verify(&GainCheckInput::from_params(&p, None, Some(0.025)));
    println!("{rep}");
    assert!(rep.all_ok());
    let (err, drift, fmax, creep) = run(&p, 3.0);
    let sup_udot = 20.0 * std::f64::consts::PI + 3.0 * STANDARD_GRAVITY;
    let bound = rep.iss_gain_s * sup_udot + 3.0 * DT * sup_udot;
    println!("3-link @1 kHz, force form: max |F̂_E − (F + m g − J^-T τ_f)| after 0.2 s = {err:.3} N (bound {bound:.3} N); end-effector drift {:.2} mm (creep bound ∫|u|/K_0 = {:.2} mm); max |F̂_E| {fmax:.1} N", drift * 1e3, creep * 1e3);
    assert!(err <= bound, "{err} > {bound}");
    // The estimation controller holds the load up to the creep velocity |u|/K_0 (Lichiardopol et
    // al.'s loop is a velocity loop: F̂_E = K_0 η with η the load velocity change).
    assert!(drift <= 1.2 * creep, "drift {drift} vs creep {creep}");
}

/// Remark 3's torque form near a singularity: the paper's 2-link arm at 10 kHz with the
/// elbow almost stretched (q2 = 0.05 rad, det(J Jᵀ) ≈ 3e-4 m⁴), constant load 20 kg, constant
/// joint torque disturbance τ_E = Jᵀ F. The joint-space estimate converges to τ_E without any
/// Jacobian inverse. (On the redundant 3-link chain the torque form leaves the null-space
/// direction of Jᵀ without feedback; use the force form there.)
#[test]
fn torque_form_estimates_joint_torque_near_singularity() {
    let dt = 1e-4;
    let p = RobustParams::new(
        ChainModel::arm_2link_paper2(),
        hodo_force::EtaForm::Torque,
        &[1e5, -5.0],
        dt,
        10.0,
        50.0,
    )
    .expect("valid");
    let nd = NumDiffParams::new(dt, 0.0).expect("valid");
    let mut s = RobustState::new(&p);
    let mut diff = NumDiff::new();
    let mut plant = Plant::new(
        ChainModel::arm_2link_paper2(),
        JointVector::new(0.3, 0.05, 0.0),
    );
    let f = [4.0, -6.0];
    let tau_e = plant.model.jacobian(&plant.q).transpose() * nalgebra::Vector2::new(f[0], f[1]);
    let mut last = None;
    for _ in 0..2000 {
        let ddq = diff.step(&nd, &plant.dq);
        let out = s.step(
            &p,
            &RobustInput {
                q: plant.q,
                dq: plant.dq,
                ddq,
            },
            false,
        );
        assert!(out.valid);
        last = Some(out);
        plant.step(dt, &out.command_torque_nm, &move |_| f, &|_| 20.0);
    }
    let out = last.expect("ran");
    let tau_e_now = plant.model.jacobian(&plant.q).transpose() * nalgebra::Vector2::new(f[0], f[1]);
    let err = (out.estimate_torque_nm - tau_e_now).abs().max();
    println!("torque form near singularity: τ̂_E = {:?} N·m, τ_E = {:?} N·m (initial {:?}), max error {err:.2e} N·m", out.estimate_torque_nm.as_slice(), tau_e_now.as_slice(), tau_e.as_slice());
    assert!(err < 1e-3 * tau_e.abs().max(), "{err}");
}
