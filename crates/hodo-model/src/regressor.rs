//! The joint-torque regressor: the chain's inverse dynamics is linear in its dynamic parameters,
//! `M(q) q̈ + C(q, q̇) q̇ + g(q) + τ_f(q̇) = Y(q, q̇, q̈) π`.
//!
//! # Parameters
//! Per link `i` (0-based column block `5i..5i+5`):
//! `π_i = [m_i, m_i c_i, I_i + m_i c_i², b_i, f_c,i]` (kg, kg·m, kg·m², N·m·s/rad, N·m): the mass,
//! its first moment about joint `i` along the link, the inertia about joint `i`, the viscous and
//! the Coulomb friction. A payload `m_p` at the end effector is a point mass at distance `l_n` on
//! the last link, so it folds exactly into that link's block: `m_n + m_p`, `m_n c_n + m_p l_n`,
//! `I_n + m_n c_n² + m_p l_n²`.
//!
//! # Equations
//! A recursive Newton–Euler pass in the plane, with gravity as a base acceleration `a_1 = −g`
//! (m/s²). With the link frames of [`crate::kinematics::LinkFrames`], `ω_i = Σ_{k≤i} q̇_k`,
//! `α_i = Σ_{k≤i} q̈_k` and `t_i = α_i u⊥_i − ω_i² u_i`, the joint origins accelerate as
//! `a_{i+1} = a_i + l_i t_i`. Link `i`'s inertial force is `m_i a_i + (m_i c_i) t_i` and its
//! moment about joint `i` is `J_i α_i + (m_i c_i) (u_i × a_i)`; their moment about joint `k ≤ i`
//! (at `o_k`) adds `(o_i − o_k) × force`. So for `k ≤ i`:
//! - `Y[k, m_i] = (o_i − o_k) × a_i`,
//! - `Y[k, m_i c_i] = u_i × a_i + (o_i − o_k) × t_i`,
//! - `Y[k, J_i] = α_i`,
//!
//! and `Y[i, b_i] = q̇_i`, `Y[i, f_c,i] = sgn(q̇_i)` ([`crate::coulomb_sign`], the same sign as
//! [`ChainModel::friction_torque`]). `×` is the planar cross product `a_x b_y − a_y b_x`. Rows
//! and columns of joints `≥ n` are zero. O(n²) work on one `sin_cos` per link.

use nalgebra::{SMatrix, SVector, Vector2};

use crate::kinematics::{cross, LinkFrames};
use crate::{coulomb_sign, ChainModel, JointVector, LinkParams, ModelError, MAX_JOINTS};

/// Dynamic parameters per link: `[m_i, m_i·c_i, I_i + m_i·c_i², b_i, f_c,i]`.
pub const PARAMS_PER_LINK: usize = 5;
/// Length of [`ParamVector`]: [`PARAMS_PER_LINK`] per joint the gateway handles.
pub const MAX_PARAMS: usize = PARAMS_PER_LINK * MAX_JOINTS;
/// The dynamic parameters `π` (entries of links `≥ n` zero).
pub type ParamVector = SVector<f64, MAX_PARAMS>;
/// The regressor `Y` (rows of joints `≥ n` and columns of links `≥ n` zero).
pub type Regressor = SMatrix<f64, MAX_JOINTS, MAX_PARAMS>;

/// Column of link `i`'s mass in [`ParamVector`].
pub const fn col_mass(i: usize) -> usize {
    PARAMS_PER_LINK * i
}
/// Column of link `i`'s first moment `m_i c_i`.
pub const fn col_first_moment(i: usize) -> usize {
    PARAMS_PER_LINK * i + 1
}
/// Column of link `i`'s inertia about its joint `I_i + m_i c_i²`.
pub const fn col_joint_inertia(i: usize) -> usize {
    PARAMS_PER_LINK * i + 2
}
/// Column of joint `i`'s viscous friction.
pub const fn col_viscous(i: usize) -> usize {
    PARAMS_PER_LINK * i + 3
}
/// Column of joint `i`'s Coulomb friction.
pub const fn col_coulomb(i: usize) -> usize {
    PARAMS_PER_LINK * i + 4
}

/// Relative tolerance under which a negative inertia about the centre of mass,
/// `π_J − π_mc²/π_m`, counts as the rounding of a zero one (a point-mass link) and is set to 0.
const INERTIA_ROUNDING: f64 = 1e-12;

impl ChainModel {
    /// `π` of this model (an end-effector payload folded into the last link's parameters).
    pub fn dynamic_parameters(&self) -> ParamVector {
        let mut p = ParamVector::zeros();
        for (i, l) in self.links().iter().enumerate() {
            p[col_mass(i)] = l.mass_kg;
            p[col_first_moment(i)] = l.mass_kg * l.com_m;
            p[col_joint_inertia(i)] = l.inertia_kgm2 + l.mass_kg * l.com_m * l.com_m;
            p[col_viscous(i)] = l.viscous_nms;
            p[col_coulomb(i)] = l.coulomb_nm;
        }
        let last = self.n - 1;
        let len = self.links[last].length_m;
        let mp = self.payload_kg;
        p[col_mass(last)] += mp;
        p[col_first_moment(last)] += mp * len;
        p[col_joint_inertia(last)] += mp * len * len;
        p
    }

    /// The model with these parameters (lengths and gravity kept; payload 0); errors when the
    /// result is not physical (m ≤ 0, I < 0 about the centre of mass, …).
    ///
    /// Per link: `m = π_m`, `c = π_mc / π_m`, `I = π_J − π_mc²/π_m`, `b`, `f_c` as given. A link
    /// of zero mass is accepted only with a zero first moment (its centre of mass is then put at
    /// the joint). A negative `I` within `10⁻¹²·π_J` of zero is rounding and becomes 0. Entries of
    /// links `≥ n` are ignored. The result goes through [`ChainModel::new`]'s checks.
    pub fn with_dynamic_parameters(&self, p: &ParamVector) -> Result<ChainModel, ModelError> {
        let bad = |link: usize, what: &'static str, rule: &'static str, value: f64| {
            Err(ModelError::BadParam {
                link,
                what,
                rule,
                value,
            })
        };
        let mut links = [self.links[0]; MAX_JOINTS];
        for (i, out) in links.iter_mut().enumerate().take(self.n) {
            let link = i + 1;
            let (m, mc, jj) = (
                p[col_mass(i)],
                p[col_first_moment(i)],
                p[col_joint_inertia(i)],
            );
            for (what, v) in [
                ("mass (π_m)", m),
                ("first moment (π_mc)", mc),
                ("inertia about the joint (π_J)", jj),
            ] {
                if !v.is_finite() {
                    return bad(link, what, "finite", v);
                }
            }
            let com = if m > 0.0 {
                mc / m
            } else if m == 0.0 && mc == 0.0 {
                0.0
            } else {
                return bad(
                    link,
                    "mass (π_m)",
                    "positive (or zero with a zero first moment)",
                    m,
                );
            };
            let mut inertia = jj - com * mc;
            if inertia < 0.0 && inertia >= -INERTIA_ROUNDING * jj.abs() {
                inertia = 0.0;
            }
            if !(inertia >= 0.0) {
                return bad(
                    link,
                    "inertia about the centre of mass (π_J − π_mc²/π_m)",
                    "non-negative",
                    inertia,
                );
            }
            *out = LinkParams {
                length_m: self.links[i].length_m,
                mass_kg: m,
                com_m: com,
                inertia_kgm2: inertia,
                viscous_nms: p[col_viscous(i)],
                coulomb_nm: p[col_coulomb(i)],
            };
        }
        ChainModel::new(&links[..self.n], self.gravity(), 0.0)
    }

    /// Y(q, q̇, q̈) with M(q)q̈ + C(q,q̇)q̇ + g(q) + τ_f(q̇) = Y π (columns of joints ≥ n zero).
    pub fn regressor(&self, q: &JointVector, dq: &JointVector, ddq: &JointVector) -> Regressor {
        self.regressor_with_frames(&LinkFrames::new(self, q), dq, ddq)
    }

    /// [`Self::regressor`] on link frames already computed for `q`.
    pub fn regressor_with_frames(
        &self,
        f: &LinkFrames,
        dq: &JointVector,
        ddq: &JointVector,
    ) -> Regressor {
        let mut y = Regressor::zeros();
        let mut a = -self.gravity;
        let (mut omega, mut alpha) = (0.0, 0.0);
        for i in 0..self.n {
            omega += dq[i];
            alpha += ddq[i];
            let t: Vector2<f64> = alpha * f.u_perp[i] - omega * omega * f.u[i];
            let u_cross_a = cross(&f.u[i], &a);
            for k in 0..=i {
                let r = f.origin[i] - f.origin[k];
                y[(k, col_mass(i))] = cross(&r, &a);
                y[(k, col_first_moment(i))] = u_cross_a + cross(&r, &t);
                y[(k, col_joint_inertia(i))] = alpha;
            }
            y[(i, col_viscous(i))] = dq[i];
            y[(i, col_coulomb(i))] = coulomb_sign(dq[i]);
            a += self.links[i].length_m * t;
        }
        y
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{RngExt, SeedableRng};

    fn models() -> [ChainModel; 5] {
        [
            ChainModel::single_joint_sec4(),
            ChainModel::rehab_3link(),
            ChainModel::arm_2link_paper2(),
            ChainModel::arm_2link_paper2().with_payload_kg(25.0),
            ChainModel::rehab_3link().with_payload_kg(3.0),
        ]
    }

    fn random(rng: &mut rand_chacha::ChaCha8Rng, n: usize, r: f64) -> JointVector {
        let mut v = JointVector::zeros();
        for i in 0..n {
            v[i] = rng.random_range(-r..r);
        }
        v
    }

    /// The inverse dynamics from the model's separate functions.
    fn reference_torque(
        m: &ChainModel,
        q: &JointVector,
        dq: &JointVector,
        ddq: &JointVector,
    ) -> JointVector {
        let mut tau = m.mass_matrix(q) * ddq
            + m.coriolis(q, dq) * dq
            + m.gravity_torque(q)
            + m.friction_torque(dq);
        for k in m.joints()..MAX_JOINTS {
            tau[k] = 0.0;
        }
        tau
    }

    #[test]
    fn y_pi_equals_the_inverse_dynamics() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(31);
        for m in models() {
            let p = m.dynamic_parameters();
            for _ in 0..300 {
                let n = m.joints();
                let (q, dq, ddq) = (
                    random(&mut rng, n, 3.0),
                    random(&mut rng, n, 5.0),
                    random(&mut rng, n, 20.0),
                );
                let want = reference_torque(&m, &q, &dq, &ddq);
                let got = m.regressor(&q, &dq, &ddq) * p;
                let scale = 1.0 + want.abs().max();
                assert!(
                    (got - want).abs().max() < 1e-11 * scale,
                    "Yπ {got} vs {want} at q {q} dq {dq} ddq {ddq}"
                );
            }
        }
    }

    #[test]
    fn each_column_is_the_torque_of_its_parameter_alone() {
        // Linearity per column: perturbing one parameter changes Yπ by exactly Y's column times
        // the step, checked against the separate functions of the perturbed model.
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(32);
        let m = ChainModel::rehab_3link();
        let p = m.dynamic_parameters();
        for col in 0..MAX_PARAMS {
            let mut p2 = p;
            p2[col] += 0.05;
            let m2 = m.with_dynamic_parameters(&p2).expect("still physical");
            let (q, dq, ddq) = (
                random(&mut rng, 3, 3.0),
                random(&mut rng, 3, 5.0),
                random(&mut rng, 3, 20.0),
            );
            let y = m.regressor(&q, &dq, &ddq);
            let diff = reference_torque(&m2, &q, &dq, &ddq) - reference_torque(&m, &q, &dq, &ddq);
            let want = y.column(col) * 0.05;
            assert!(
                (diff - want).abs().max() < 1e-10,
                "column {col}: {diff} vs {want}"
            );
        }
    }

    #[test]
    fn unused_rows_and_columns_are_zero() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(33);
        let m = ChainModel::arm_2link_paper2();
        let y = m.regressor(
            &random(&mut rng, 2, 3.0),
            &random(&mut rng, 2, 5.0),
            &random(&mut rng, 2, 20.0),
        );
        assert!(y.row(2).iter().all(|&v| v == 0.0));
        for col in 2 * PARAMS_PER_LINK..MAX_PARAMS {
            assert!(y.column(col).iter().all(|&v| v == 0.0));
        }
    }

    #[test]
    fn with_dynamic_parameters_inverts_dynamic_parameters() {
        for m in [
            ChainModel::single_joint_sec4(),
            ChainModel::rehab_3link(),
            ChainModel::arm_2link_paper2(),
        ] {
            let back = m
                .with_dynamic_parameters(&m.dynamic_parameters())
                .expect("physical");
            assert_eq!(back.joints(), m.joints());
            assert_eq!(back.gravity(), m.gravity());
            for (a, b) in back.links().iter().zip(m.links()) {
                for (x, y) in [
                    (a.length_m, b.length_m),
                    (a.mass_kg, b.mass_kg),
                    (a.com_m, b.com_m),
                    (a.inertia_kgm2, b.inertia_kgm2),
                    (a.viscous_nms, b.viscous_nms),
                    (a.coulomb_nm, b.coulomb_nm),
                ] {
                    assert!((x - y).abs() <= 1e-14 * (1.0 + y.abs()), "{a:?} vs {b:?}");
                }
            }
        }
    }

    #[test]
    fn a_payload_folds_into_the_last_link() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(34);
        for m in [
            ChainModel::arm_2link_paper2().with_payload_kg(25.0),
            ChainModel::rehab_3link().with_payload_kg(3.0),
        ] {
            let folded = m
                .with_dynamic_parameters(&m.dynamic_parameters())
                .expect("physical");
            assert_eq!(folded.payload_kg(), 0.0);
            for _ in 0..50 {
                let n = m.joints();
                let (q, dq, ddq) = (
                    random(&mut rng, n, 3.0),
                    random(&mut rng, n, 5.0),
                    random(&mut rng, n, 20.0),
                );
                let a = reference_torque(&m, &q, &dq, &ddq);
                let b = reference_torque(&folded, &q, &dq, &ddq);
                assert!((a - b).abs().max() < 1e-11 * (1.0 + a.abs().max()));
            }
        }
    }

    #[test]
    fn unphysical_parameters_are_refused() {
        let m = ChainModel::rehab_3link();
        let p = m.dynamic_parameters();
        let cases: [(usize, f64); 6] = [
            (col_mass(0), -1.0),
            (col_mass(1), 0.0),
            (col_joint_inertia(2), 0.0),
            (col_viscous(1), -0.1),
            (col_coulomb(0), -0.1),
            (col_first_moment(0), f64::NAN),
        ];
        for (col, v) in cases {
            let mut p2 = p;
            p2[col] = v;
            assert!(
                matches!(
                    m.with_dynamic_parameters(&p2),
                    Err(ModelError::BadParam { .. })
                ),
                "column {col} = {v} accepted"
            );
        }
    }
}
