use super::*;
use rand::{RngExt, SeedableRng};

fn models() -> [ChainModel; 4] {
    [
        ChainModel::single_joint_sec4(),
        ChainModel::rehab_3link(),
        ChainModel::arm_2link_paper2().with_payload_kg(25.0),
        ChainModel::rehab_3link().with_payload_kg(3.0),
    ]
}

fn random_state(rng: &mut rand_chacha::ChaCha8Rng, n: usize) -> (JointVector, JointVector) {
    let mut q = JointVector::zeros();
    let mut dq = JointVector::zeros();
    for i in 0..n {
        q[i] = rng.random_range(-3.0..3.0);
        dq[i] = rng.random_range(-5.0..5.0);
    }
    (q, dq)
}

#[test]
fn mass_matrix_is_spd() {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
    for m in models() {
        for _ in 0..200 {
            let (q, _) = random_state(&mut rng, m.joints());
            let mm = m.mass_matrix(&q);
            assert!((mm - mm.transpose()).abs().max() < 1e-12);
            let eig = mm.symmetric_eigenvalues();
            assert!(eig.iter().all(|&e| e > 1e-6), "eigenvalues {eig:?}");
        }
    }
}

#[test]
fn mdot_minus_2c_is_skew() {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(2);
    for m in models() {
        for _ in 0..200 {
            let (q, dq) = random_state(&mut rng, m.joints());
            let s = m.mass_matrix_dot(&q, &dq) - 2.0 * m.coriolis(&q, &dq);
            assert!((s + s.transpose()).abs().max() < 1e-9, "not skew: {s}");
            // Also check Ṁ against a finite difference of M along q̇.
            let h = 1e-6;
            let fd = (m.mass_matrix(&(q + h * dq)) - m.mass_matrix(&(q - h * dq))) / (2.0 * h);
            let md = m.mass_matrix_dot(&q, &dq);
            assert!(
                (fd - md).abs().max() < 1e-6 * (1.0 + md.abs().max()),
                "Ṁ {md} vs fd {fd}"
            );
        }
    }
}

#[test]
fn dynamics_terms_match_the_separate_functions() {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(9);
    for m in models() {
        for _ in 0..50 {
            let (q, dq) = random_state(&mut rng, m.joints());
            let d = m.dynamics_terms(&q, &dq);
            assert!((d.m - m.mass_matrix(&q)).abs().max() < 1e-12);
            assert!((d.c - m.coriolis(&q, &dq)).abs().max() < 1e-12);
            assert!((d.g - m.gravity_torque(&q)).abs().max() < 1e-12);
            assert!((d.jacobian - m.jacobian(&q)).abs().max() < 1e-12);
        }
    }
}

#[test]
fn single_joint_matches_closed_form() {
    // M = 5, g(q) = m g c sin(q) with gravity along +x and q = 0 hanging.
    let m = ChainModel::single_joint_sec4();
    for q0 in [-1.0, 0.0, 0.3, 2.0] {
        let q = JointVector::new(q0, 0.0, 0.0);
        assert!((m.mass_matrix(&q)[(0, 0)] - 5.0).abs() < 1e-12);
        let g = m.gravity_torque(&q)[0];
        assert!((g - 10.0 * STANDARD_GRAVITY * 0.5 * f64::sin(q0)).abs() < 1e-12);
    }
}

#[test]
fn jacobian_matches_finite_difference() {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
    for m in models() {
        let (q, dq) = random_state(&mut rng, m.joints());
        let h = 1e-6;
        let p1 = m.end_effector(&(q + h * dq));
        let p0 = m.end_effector(&(q - h * dq));
        let v = m.jacobian(&q) * dq;
        assert!(((p1[0] - p0[0]) / (2.0 * h) - v.x).abs() < 1e-6);
        assert!(((p1[1] - p0[1]) / (2.0 * h) - v.y).abs() < 1e-6);
        let jd_fd = (m.jacobian(&(q + h * dq)) - m.jacobian(&(q - h * dq))) / (2.0 * h);
        assert!((jd_fd - m.jacobian_dot(&q, &dq)).abs().max() < 1e-6);
    }
}

#[test]
fn gravity_is_gradient_of_potential() {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(4);
    for m in models() {
        let (q, _) = random_state(&mut rng, m.joints());
        let g = m.gravity_torque(&q);
        let z = JointVector::zeros();
        for k in 0..m.joints() {
            let mut e = JointVector::zeros();
            e[k] = 1e-6;
            let fd = (m.energy(&(q + e), &z) - m.energy(&(q - e), &z)) / 2e-6;
            assert!((fd - g[k]).abs() < 1e-6, "joint {k}: {fd} vs {}", g[k]);
        }
    }
}

#[test]
fn unforced_model_conserves_energy() {
    // RK4 at 10 kHz for 2 s, no torque, no friction.
    for m in models() {
        let mut q = JointVector::zeros();
        let mut dq = JointVector::zeros();
        for i in 0..m.joints() {
            q[i] = 0.7 - 0.4 * i as f64;
            dq[i] = 1.0;
        }
        let e0 = m.energy(&q, &dq);
        let f = |q: &JointVector, dq: &JointVector| {
            m.forward_dynamics(q, dq, &JointVector::zeros(), false)
                .unwrap_or_default()
        };
        let h = 1e-4;
        for _ in 0..20_000 {
            let k1q = dq;
            let k1v = f(&q, &dq);
            let k2q = dq + 0.5 * h * k1v;
            let k2v = f(&(q + 0.5 * h * k1q), &k2q);
            let k3q = dq + 0.5 * h * k2v;
            let k3v = f(&(q + 0.5 * h * k2q), &k3q);
            let k4q = dq + h * k3v;
            let k4v = f(&(q + h * k3q), &k4q);
            q += h / 6.0 * (k1q + 2.0 * k2q + 2.0 * k3q + k4q);
            dq += h / 6.0 * (k1v + 2.0 * k2v + 2.0 * k3v + k4v);
        }
        let e1 = m.energy(&q, &dq);
        assert!(
            (e1 - e0).abs() < 1e-6 * (1.0 + e0.abs()),
            "energy drift {e0} -> {e1}"
        );
    }
}

#[test]
fn invalid_params_are_rejected() {
    let good = ChainModel::rehab_3link().links()[0];
    assert!(ChainModel::new(&[], [0.0, -9.8], 0.0).is_err());
    assert!(ChainModel::new(&[good; 4], [0.0, -9.8], 0.0).is_err());
    let bad = LinkParams {
        length_m: f64::NAN,
        ..good
    };
    assert!(matches!(
        ChainModel::new(&[bad], [0.0, -9.8], 0.0),
        Err(ModelError::BadParam {
            what: "length_m",
            ..
        })
    ));
    let massless = LinkParams {
        mass_kg: 0.0,
        inertia_kgm2: 0.0,
        ..good
    };
    assert!(ChainModel::new(&[massless], [0.0, -9.8], 0.0).is_err());
    assert!(ChainModel::new(&[good, good], [0.0, -9.8], 0.0).is_ok());
}

/// The NDOB's combined call gives bit for bit what `coriolis` and `mass_matrix_dot` give
/// (the logged `NdobFx`/`NdobFy` of earlier versions stay byte-identical).
#[test]
fn coriolis_and_mass_matrix_dot_equal_the_two_calls_exactly() {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
    for m in models() {
        for _ in 0..100 {
            let (q, dq) = random_state(&mut rng, m.joints());
            let (c, md) = m.coriolis_and_mass_matrix_dot(&q, &dq);
            assert_eq!(c, m.coriolis(&q, &dq));
            assert_eq!(md, m.mass_matrix_dot(&q, &dq));
        }
    }
}
