#![allow(clippy::expect_used, clippy::unwrap_used)]
use super::*;

fn close(a: f64, b: f64, tol: f64) -> bool {
    (a - b).abs() <= tol * (1.0 + b.abs())
}

#[test]
fn load_terms_match_model_payload_difference() {
    // P_M must equal (M_with(1kg) − M_without) q̈ + (C_with − C_without) q̇ + (g_with − g_without).
    for model in [ChainModel::arm_2link_paper2(), ChainModel::rehab_3link()] {
        let q = JointVector::new(0.3, -0.7, 0.4);
        let dq = JointVector::new(1.1, -0.4, 2.0);
        let ddq = JointVector::new(-3.0, 5.0, 1.5);
        let m0 = model.with_payload_kg(0.0);
        let m1 = model.with_payload_kg(1.0);
        let lhs = |m: &ChainModel| {
            m.mass_matrix(&q) * ddq + m.coriolis(&q, &dq) * dq + m.gravity_torque(&q)
        };
        let diff = lhs(&m1) - lhs(&m0);
        let pm = load_terms(&model, &q, &dq, &ddq);
        for i in 0..model.joints() {
            assert!(
                close(pm[i], diff[i], 1e-9),
                "joint {i}: {} vs {}",
                pm[i],
                diff[i]
            );
        }
    }
}

#[test]
fn paper_pm_formula_in_absolute_angles() {
    // Sec. 5.1.2 writes P_M in absolute angles θ1 = q1, θ2 = q1 + q2; its first entry is the
    // θ1 row. Map: τ_θ = (τ_q1 − τ_q2, τ_q2).
    let l: f64 = 0.6;
    let (q1, q2, dq1, dq2, ddq1, ddq2): (f64, f64, f64, f64, f64, f64) =
        (0.4, 0.9, 0.7, -1.2, 2.0, -0.5);
    let (t1, t2, dt1, dt2, ddt1, ddt2) = (q1, q1 + q2, dq1, dq1 + dq2, ddq1, ddq1 + ddq2);
    let p1 = l * l * ddt1 + l * l * ddt2 * (t2 - t1).cos() - l * l * dt2 * dt2 * (t2 - t1).sin();
    let p2 = l * l * ddt1 * (t2 - t1).cos() + l * l * ddt2 + l * l * dt1 * dt1 * (t2 - t1).sin();
    let pm = load_terms(
        &ChainModel::arm_2link_paper2(),
        &JointVector::new(q1, q2, 0.0),
        &JointVector::new(dq1, dq2, 0.0),
        &JointVector::new(ddq1, ddq2, 0.0),
    );
    assert!(close(pm[0] - pm[1], p1, 1e-12), "{} vs {p1}", pm[0] - pm[1]);
    assert!(close(pm[1], p2, 1e-12), "{} vs {p2}", pm[1]);
}

#[test]
fn least_squares_inverse_recovers_cartesian_acceleration_on_3_links() {
    let model = ChainModel::rehab_3link();
    let q = JointVector::new(-0.8, 1.1, 0.5);
    let dq = JointVector::new(0.5, -0.3, 0.9);
    let ddq = JointVector::new(1.0, 2.0, -4.0);
    let pm = load_terms(&model, &q, &dq, &ddq);
    let x = jacobian_inv_t(&model.jacobian(&q), &pm, 0.0, 1e-12).expect("regular");
    let acc = model.jacobian(&q) * ddq + model.jacobian_dot(&q, &dq) * dq;
    let g = model.gravity();
    assert!(
        close(x[0], acc[0] - g[0], 1e-9) && close(x[1], acc[1] - g[1], 1e-9),
        "{x:?} vs {acc:?}"
    );
}

/// The least-squares damping `λ` is kept when positive and finite (else 0) and reported, and the
/// step's `η^(p)` input is then the damped solution `(J Jᵀ + λ² I)^{-1} J P_M`, computed here
/// with nalgebra (cargo-mutants: the getter `damping_m → 1.0` passed).
#[test]
fn least_squares_damping_is_kept_reported_and_used() {
    let p = RobustParams::rehab_default();
    assert_eq!(p.damping_m(), 0.0, "off by default");
    for bad in [-0.1, f64::NAN, f64::INFINITY] {
        assert_eq!(p.with_damping_m(bad).damping_m(), 0.0, "{bad}");
    }
    let lam = 0.05;
    let pd = p.with_damping_m(lam);
    assert_eq!(pd.damping_m(), lam);
    let (q, dq, ddq) = (
        JointVector::new(-0.8, 1.1, 0.5),
        JointVector::new(0.5, -0.3, 0.9),
        JointVector::new(1.0, 2.0, -4.0),
    );
    let out = RobustState::new(&pd).step(&pd, &RobustInput { q, dq, ddq }, false);
    assert!(out.valid);
    let j = pd.model().jacobian(&q);
    let pm = load_terms_with(pd.model(), &q, &dq, &ddq, LoadGravity::InEstimate);
    let a = j * j.transpose() + nalgebra::Matrix2::identity() * (lam * lam);
    let want = a.try_inverse().expect("regular") * (j * pm);
    assert!(
        close(out.eta_p[0], want[0], 1e-12) && close(out.eta_p[1], want[1], 1e-12),
        "{:?} vs {want:?}",
        out.eta_p
    );
    let undamped = RobustState::new(&p).step(&p, &RobustInput { q, dq, ddq }, false);
    assert!(
        (undamped.eta_p[0] - out.eta_p[0]).abs() > 1e-6,
        "λ changes the solution"
    );
}

/// One step from a fresh state is the module docs' difference equation: `η_1 = dt·w_1`,
/// `F̂_1 = −K_0 η_1 − K_1 w_1` (the control force, with its `−K_p w` term), `F̂_E = K_0 η_1`,
/// on the paper's 2-link arm with `p = 1` (cargo-mutants: the sign of the `K_p w` term passed:
/// it shifts the loop's effective mass `m + K_1` by `2 K_1`, which the closed-loop tests absorb).
#[test]
fn one_step_is_the_difference_equation() {
    let (k0, k1, dt) = (1e5, -5.0, 1e-4);
    let p = RobustParams::new(
        ChainModel::arm_2link_paper2(),
        EtaForm::Cartesian,
        &[k0, k1],
        dt,
        10.0,
        50.0,
    )
    .expect("valid");
    let input = RobustInput {
        q: JointVector::new(0.4, 1.2, 0.0),
        dq: JointVector::new(0.3, -0.2, 0.0),
        ddq: JointVector::new(2.0, 1.0, 0.0),
    };
    let mut st = RobustState::new(&p);
    let out = st.step(&p, &input, false);
    assert!(out.valid);
    // The gains as given, 0 beyond the order (cargo-mutants: `gain → 0.0` passed), and the
    // state's estimate is the output's (`estimate → K_0 + η` passed).
    assert_eq!((p.gain(0), p.gain(1), p.gain(2)), (k0, k1, 0.0));
    assert_eq!(st.estimate(&p)[..2], out.force_n);
    let w = out.eta_p;
    let jt = p.model().jacobian(&input.q).transpose();
    let fhat = nalgebra::Vector2::new(-k0 * dt * w[0] - k1 * w[0], -k0 * dt * w[1] - k1 * w[1]);
    let control = jt * fhat;
    for i in 0..2 {
        assert!(
            close(out.control_torque_nm[i], control[i], 1e-12),
            "{i}: {:?} vs {control:?}",
            out.control_torque_nm
        );
        assert!(close(out.force_n[i], k0 * dt * w[i], 1e-12), "{i}");
    }
}

#[test]
fn singular_jacobian_invalidates_force_form_but_not_torque_form() {
    let q = JointVector::new(0.3, 0.0, 0.0); // stretched arm: J singular
    let input = RobustInput {
        q,
        dq: JointVector::zeros(),
        ddq: JointVector::new(0.1, 0.0, 0.0),
    };
    let pf = RobustParams::paper_2link(1e-4).expect("valid");
    let mut sf = RobustState::new(&pf);
    assert!(!sf.step(&pf, &input, false).valid);
    let pt = RobustParams::new(
        ChainModel::arm_2link_paper2(),
        EtaForm::Torque,
        &[1e5, -5.0],
        1e-4,
        10.0,
        50.0,
    )
    .expect("valid");
    let mut st = RobustState::new(&pt);
    let o = st.step(&pt, &input, false);
    assert!(o.valid && !o.force_valid);
}

/// The singularity threshold on `det(J Jᵀ)`: at a pose where it is 1e-10 m⁴ (the paper's arm
/// with `q_2` = 2.8e-5 rad) the default 1e-8 refuses the force form, a threshold of 0
/// accepts it, and a negative or non-finite threshold is ignored (the default stays;
/// cargo-mutants: the guard's `finite && ≥ 0` as `||` took −1 and refused nothing).
#[test]
fn the_singularity_threshold_is_kept_only_when_valid() {
    let p = RobustParams::paper_2link(1e-4).expect("valid");
    let q = JointVector::new(0.3, 2.8e-5, 0.0);
    let j = p.model().jacobian(&q);
    let det = (j * j.transpose()).determinant();
    assert!(det > 0.0 && det < 1e-9, "det(J Jᵀ) = {det}");
    let input = RobustInput {
        q,
        dq: JointVector::zeros(),
        ddq: JointVector::new(0.1, 0.0, 0.0),
    };
    let valid = |p: &RobustParams| RobustState::new(p).step(p, &input, false).valid;
    assert!(!valid(&p), "the default 1e-8 refuses it");
    assert!(valid(&p.with_singular_det_m4(0.0)), "0 accepts it");
    for bad in [-1.0, f64::NAN, f64::INFINITY] {
        assert!(
            !valid(&p.with_singular_det_m4(bad)),
            "{bad}: the default stays"
        );
    }
}

/// The 2-link arm at rest at `q = (0.5, 1.0)` rad with `q̈ = (1, 0)` rad/s².
fn accelerating_from_rest() -> RobustInput {
    RobustInput {
        q: JointVector::new(0.5, 1.0, 0.0),
        dq: JointVector::zeros(),
        ddq: JointVector::new(1.0, 0.0, 0.0),
    }
}

#[test]
fn the_chain_is_frozen_while_held_and_on_the_first_step_after() {
    let p = RobustParams::paper_2link(1e-3).expect("valid");
    let mut s = RobustState::new(&p);
    let input = accelerating_from_rest();
    let e1 = s.step(&p, &input, false).force_n;
    assert!(
        e1[0] != 0.0 || e1[1] != 0.0,
        "an estimation step integrates"
    );
    for _ in 0..3 {
        assert_eq!(s.step(&p, &input, true).force_n, e1, "held");
    }
    assert_eq!(
        s.step(&p, &input, false).force_n,
        e1,
        "w of the first step after the hold covers the amplification"
    );
    let e2 = s.step(&p, &input, false).force_n;
    assert!(
        close(e2[0], 2.0 * e1[0], 1e-9) && close(e2[1], 2.0 * e1[1], 1e-9),
        "{e2:?} vs 2 × {e1:?}"
    );
    // Every accepted step counts, held or not; a fresh state has none (cargo-mutants:
    // `steps()` as 0 or 1 passed, no test reading it).
    assert_eq!(s.steps(), 6);
    assert_eq!(RobustState::new(&p).steps(), 0);
}

#[test]
fn non_finite_input_is_rejected_without_touching_state() {
    let p = RobustParams::paper_2link(1e-4).expect("valid");
    let mut s = RobustState::new(&p);
    let good = accelerating_from_rest();
    s.step(&p, &good, false);
    let before = s;
    let bad = RobustInput {
        ddq: JointVector::new(f64::NAN, 0.0, 0.0),
        ..good
    };
    let o = s.step(&p, &bad, false);
    assert!(!o.valid && o.command_torque_nm == JointVector::zeros());
    assert_eq!(s, before);
}

/// Finite inputs whose torques overflow are refused too. While the chain is held the estimate
/// stays the finite frozen one, so the command (`τ_lin` with `C(q, q̇) q̇` of a velocity of
/// 1e200 rad/s) is the only non-finite output: it alone must invalidate the step
/// (cargo-mutants: `command finite && estimate finite` as `||` passed an infinite command).
#[test]
fn an_overflowing_command_is_refused_while_held() {
    let p = RobustParams::paper_2link(1e-3).expect("valid");
    let mut s = RobustState::new(&p);
    let good = accelerating_from_rest();
    assert!(s.step(&p, &good, false).valid);
    let before = s;
    let huge = RobustInput {
        dq: JointVector::new(1e200, -1e200, 0.0),
        ..good
    };
    let o = s.step(&p, &huge, true);
    assert!(
        !o.valid && o.command_torque_nm == JointVector::zeros(),
        "{o:?}"
    );
    assert_eq!(s, before);
}

#[test]
fn integrator_chain_is_exact_for_polynomials() {
    // p = 2 with a constant input w: η̇ = w t, η = w t²/2 exactly under ZOH.
    let p = RobustParams::new(
        ChainModel::arm_2link_paper2(),
        EtaForm::Torque,
        &[1.0, 1.0, 0.0],
        0.01,
        1.0,
        2.0,
    )
    .expect("valid");
    // The order is the gains' count less one (cargo-mutants: `order() → 1` passed; the LMI
    // and loop-model inputs take `K_0..=K_p` through it).
    assert_eq!(p.order(), 2);
    let mut s = RobustState::new(&p);
    let q = JointVector::new(0.5, 1.0, 0.0);
    // Choose ddq so that P_M is constant: dq = 0 always, ddq fixed (inputs are not integrated by us).
    let input = RobustInput {
        q,
        dq: JointVector::zeros(),
        ddq: JointVector::new(1.0, 0.5, 0.0),
    };
    let w = load_terms(p.model(), &q, &input.dq, &input.ddq);
    for _ in 0..100 {
        s.step(&p, &input, false);
    }
    let t = 1.0;
    assert!(close(s.eta[1][0], w[0] * t, 1e-9));
    assert!(
        close(s.eta[0][0], w[0] * t * t / 2.0, 1e-9),
        "{} vs {}",
        s.eta[0][0],
        w[0] / 2.0
    );
    // hold freezes
    let frozen = s;
    s.step(&p, &input, true);
    assert_eq!(s.eta, frozen.eta);
}

#[test]
fn rejects_bad_gains_with_paths() {
    let m = ChainModel::arm_2link_paper2();
    let e = RobustParams::new(m, EtaForm::Cartesian, &[1e5], 1e-4, 10.0, 50.0).unwrap_err();
    assert_eq!(e.path, "force.robust.gains");
    let e = RobustParams::new(m, EtaForm::Cartesian, &[1e5, -20.0], 1e-4, 10.0, 50.0).unwrap_err();
    assert_eq!(e.path, "force.robust.gains[1]");
    let e =
        RobustParams::new(m, EtaForm::Cartesian, &[1e5, -1.0, 2.0], 1e-4, 10.0, 50.0).unwrap_err();
    assert_eq!(e.path, "force.robust.gains[1]");
    let e = RobustParams::new(m, EtaForm::Cartesian, &[1e5, -1.0], 1e-4, 60.0, 50.0).unwrap_err();
    assert_eq!(e.path, "force.robust.mass_max_kg");
}

#[test]
fn numdiff_differentiates_and_filters() {
    let p = NumDiffParams::new(0.001, 0.0).expect("valid");
    let mut d = NumDiff::new();
    assert_eq!(
        d.step(&p, &JointVector::new(1.0, 0.0, 0.0)),
        JointVector::zeros()
    );
    let a = d.step(&p, &JointVector::new(1.002, -0.001, 0.0));
    assert!(close(a[0], 2.0, 1e-9) && close(a[1], -1.0, 1e-9));
    let pf = NumDiffParams::new(0.001, 0.01).expect("valid");
    let mut f = NumDiff::new();
    f.step(&pf, &JointVector::zeros());
    let y = f.step(&pf, &JointVector::new(0.001, 0.0, 0.0));
    assert!(close(y[0], 1.0 - (-0.1f64).exp(), 1e-9));
    // The reported β is the factor the step applies (the loop model takes it from there;
    // cargo-mutants: the getter as 1.0 passed, every assist test running unfiltered).
    assert!(close(pf.beta(), y[0], 1e-12), "{} vs {}", pf.beta(), y[0]);
    assert_eq!(p.beta(), 1.0);
}

/// `τ_lin = M̂(q) q̈ + Ĉ(q, q̇) q̇ + ĝ(q)` is the model's inverse dynamics: the model's forward
/// dynamics under `τ_lin` give back the measured `q̈`, with every joint moving on the vertical
/// robot (cargo-mutants: `M q̈ + C q̇` as `M q̈ − C q̇` passed, no test checking `τ_lin` with
/// the chain moving).
#[test]
fn tau_lin_is_the_models_inverse_dynamics() {
    let p = RobustParams::rehab_default();
    let mut s = RobustState::new(&p);
    let input = RobustInput {
        q: JointVector::new(-0.6, 0.9, 0.4),
        dq: JointVector::new(1.2, -0.8, 1.5),
        ddq: JointVector::new(0.7, 2.0, -1.1),
    };
    let out = s.step(&p, &input, false);
    assert!(out.valid, "{out:?}");
    let back = p
        .model
        .forward_dynamics(&input.q, &input.dq, &out.tau_lin_nm, false)
        .expect("finite");
    assert!(
        (back - input.ddq).norm() < 1e-9,
        "{back:?} vs {:?}",
        input.ddq
    );
    assert!(
        (p.model.coriolis(&input.q, &input.dq) * input.dq).norm() > 0.1,
        "the velocity terms matter here"
    );
}

/// The configured treatment of the load's weight reaches the parameters and is reported by
/// `load_gravity()` (the demo picks the reference of the robust row from it: `F + m g` for
/// `in_estimate`, `F` for `in_model`; cargo-mutants: the getter as `Default::default()`
/// always said `in_estimate`).
#[test]
fn load_gravity_is_the_configured_one() {
    let model = ChainModel::rehab_3link();
    for g in [LoadGravity::InEstimate, LoadGravity::InModel] {
        let mut cfg = super::super::ForceConfig::default();
        cfg.robust.load_gravity = g;
        let p = super::super::ForceParams::from_config(&cfg, &model, 1e-3).expect("valid");
        assert_eq!(p.robust.load_gravity(), g);
    }
}
