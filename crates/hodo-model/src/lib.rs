//! Rigid-body model of a planar serial chain of `n = 1..=3` revolute joints (eq. 1 of the HODO
//! paper): `M(q) q̈ + C(q, q̇) q̇ + g(q) + τ_f(q̇) = τ + τ_ext`.
//!
//! # Conventions
//! - All joints rotate about axes normal to the plane. `q_k` is the angle of link `k` relative to
//!   link `k−1` (relative angles); the absolute angle of link `i` is `θ_i = Σ_{k≤i} q_k`, measured
//!   from the base frame's x axis, counter-clockwise positive. Units: rad, rad/s, rad/s², N·m, kg,
//!   m, kg·m².
//! - Link `i` has length `l_i`, mass `m_i`, centre of mass at distance `c_i` along the link from
//!   joint `i`, and inertia `I_i` about its centre of mass. An optional point-mass payload
//!   `m_p` sits at the end effector (the load of the second paper).
//! - Gravity is a vector in the base frame (m/s²); `g(q) = ∂V/∂q` with `V = −Σ m_i gᵀ p_i`.
//! - Friction `τ_f = b ⊙ q̇ + f_c ⊙ sgn(q̇)` (viscous and Coulomb, per joint), returned separately
//!   so that users choose whether an estimator models it.
//! - Everything is computed in `f64` on fixed-size 3-vectors and 3×3 matrices (no heap). Entries
//!   of joints `≥ n` are zero, except that `M`'s inactive diagonal is 1 so that `M` is always
//!   invertible; callers only look at the first `n` entries.
//! - `C` is built from the Christoffel symbols of `M`, so `Ṁ − 2C` is skew-symmetric (eq. 2).
//!
//! # Modules
//! - [`ModelData`]: every term at one configuration, computed once per cycle and read by every
//!   consumer ([`ChainModel::data`]); the per-term functions are built on it.
//! - [`kinematics`]: the link frames (one `sin_cos` per link) the workspace and the regressor
//!   share.
//! - [`regressor`]: `Y(q, q̇, q̈)` with `M q̈ + C q̇ + g + τ_f = Y π`, for identification.
#![forbid(unsafe_code)]

use nalgebra::{Matrix2x3, Matrix3, Vector2, Vector3};

pub mod eigen;
pub mod kinematics;
mod model_data;
pub mod regressor;

pub use kinematics::{shared_data, LinkFrames};
pub use model_data::ModelData;

/// Maximum number of joints the gateway handles.
pub const MAX_JOINTS: usize = 3;

/// Standard gravity (m/s²), as in the 356A01 calibration (1 g).
pub const STANDARD_GRAVITY: f64 = 9.80665;

/// 3-vector used for joint quantities (entries `≥ n` are zero).
pub type JointVector = Vector3<f64>;
/// 3×3 matrix used for joint-space matrices.
pub type JointMatrix = Matrix3<f64>;

/// Parameters of one link.
#[derive(Debug, Clone, Copy, PartialEq, serde::Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields)]
pub struct LinkParams {
    /// Length from this joint to the next (m).
    pub length_m: f64,
    /// Mass (kg).
    pub mass_kg: f64,
    /// Distance of the centre of mass from this joint, along the link (m).
    pub com_m: f64,
    /// Inertia about the centre of mass, normal to the plane (kg·m²).
    pub inertia_kgm2: f64,
    /// Viscous friction coefficient at this joint (N·m·s/rad).
    #[serde(default)]
    pub viscous_nms: f64,
    /// Coulomb friction at this joint (N·m).
    #[serde(default)]
    pub coulomb_nm: f64,
}

/// Errors in a model description.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ModelError {
    /// Number of links not in `1..=MAX_JOINTS`.
    #[error("a chain needs 1 to {max} links, got {0}", max = MAX_JOINTS)]
    BadLinkCount(usize),
    /// A parameter is negative, zero where it must be positive, or not finite.
    #[error("link {link}: {what} must be {rule}, got {value}")]
    BadParam {
        /// 1-based link number (0 for chain-level parameters).
        link: usize,
        /// Parameter name.
        what: &'static str,
        /// What it must be.
        rule: &'static str,
        /// Given value.
        value: f64,
    },
}

/// `M`, `C`, `g` and `J` at one state ([`ChainModel::dynamics_terms`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DynamicsTerms {
    /// `M(q)`.
    pub m: JointMatrix,
    /// `C(q, q̇)`.
    pub c: JointMatrix,
    /// `g(q)`.
    pub g: JointVector,
    /// End-effector `J(q)`.
    pub jacobian: Matrix2x3<f64>,
}

/// An immutable, validated planar chain. Build with [`ChainModel::new`] or a built-in config.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ChainModel {
    n: usize,
    links: [LinkParams; MAX_JOINTS],
    gravity: Vector2<f64>,
    payload_kg: f64,
}

const ZERO_LINK: LinkParams = LinkParams {
    length_m: 0.0,
    mass_kg: 0.0,
    com_m: 0.0,
    inertia_kgm2: 0.0,
    viscous_nms: 0.0,
    coulomb_nm: 0.0,
};

impl ChainModel {
    /// Validate and build a chain. `gravity_mps2` is the gravity vector in the base frame;
    /// `payload_kg` a point mass at the end effector.
    pub fn new(
        links: &[LinkParams],
        gravity_mps2: [f64; 2],
        payload_kg: f64,
    ) -> Result<Self, ModelError> {
        if links.is_empty() || links.len() > MAX_JOINTS {
            return Err(ModelError::BadLinkCount(links.len()));
        }
        for (i, l) in links.iter().enumerate() {
            let link = i + 1;
            let checks: [(&'static str, f64, bool, &'static str); 6] = [
                (
                    "length_m",
                    l.length_m,
                    l.length_m > 0.0,
                    "positive and finite",
                ),
                (
                    "mass_kg",
                    l.mass_kg,
                    l.mass_kg >= 0.0,
                    "non-negative and finite",
                ),
                ("com_m", l.com_m, true, "finite"),
                (
                    "inertia_kgm2",
                    l.inertia_kgm2,
                    l.inertia_kgm2 >= 0.0,
                    "non-negative and finite",
                ),
                (
                    "viscous_nms",
                    l.viscous_nms,
                    l.viscous_nms >= 0.0,
                    "non-negative and finite",
                ),
                (
                    "coulomb_nm",
                    l.coulomb_nm,
                    l.coulomb_nm >= 0.0,
                    "non-negative and finite",
                ),
            ];
            for (what, value, ok, rule) in checks {
                if !ok || !value.is_finite() {
                    return Err(ModelError::BadParam {
                        link,
                        what,
                        rule,
                        value,
                    });
                }
            }
        }
        for (what, value) in [
            ("gravity x", gravity_mps2[0]),
            ("gravity y", gravity_mps2[1]),
        ] {
            if !value.is_finite() {
                return Err(ModelError::BadParam {
                    link: 0,
                    what,
                    rule: "finite",
                    value,
                });
            }
        }
        if !(payload_kg >= 0.0 && payload_kg.is_finite()) {
            return Err(ModelError::BadParam {
                link: 0,
                what: "payload_kg",
                rule: "non-negative and finite",
                value: payload_kg,
            });
        }
        let mut arr = [ZERO_LINK; MAX_JOINTS];
        arr[..links.len()].copy_from_slice(links);
        let m = Self {
            n: links.len(),
            links: arr,
            gravity: Vector2::new(gravity_mps2[0], gravity_mps2[1]),
            payload_kg,
        };
        // Every link must contribute inertia, or M is singular.
        let probe = m.mass_matrix(&JointVector::zeros());
        if probe.cholesky().is_none() {
            return Err(ModelError::BadParam {
                link: 0,
                what: "inertia",
                rule: "such that M(q) is positive definite",
                value: 0.0,
            });
        }
        Ok(m)
    }

    /// The single-joint robot of the HODO paper, Sec. IV: a 1 m, 10 kg uniform rod with joint
    /// inertia `M_r = 5 kg·m²` (so the rod's inertia about its centre is `5 − 10·0.5² = 2.5`).
    /// The base frame's x axis points down (gravity `(+9.80665, 0)`), so `q = 0` hangs along
    /// gravity as the paper's initial configuration.
    pub fn single_joint_sec4() -> Self {
        let link = LinkParams {
            length_m: 1.0,
            mass_kg: 10.0,
            com_m: 0.5,
            inertia_kgm2: 2.5,
            viscous_nms: 0.0,
            coulomb_nm: 0.0,
        };
        Self {
            n: 1,
            links: [link, ZERO_LINK, ZERO_LINK],
            gravity: Vector2::new(STANDARD_GRAVITY, 0.0),
            payload_kg: 0.0,
        }
    }

    /// The 3-link sitting lower-limb rehabilitation robot of the HODO paper, Sec. V.
    ///
    /// **Nominal, plausible parameters** — the paper takes its values from a CAD model it does
    /// not publish. Thigh-, shank- and foot-like links (0.40/0.38/0.20 m; 4.0/3.0/1.2 kg, centres
    /// of mass at 45 %, uniform-rod inertias plus a share for the joint housing), three parallel
    /// joints, gravity `(0, −9.80665)` in a base frame whose x axis is horizontal.
    pub fn rehab_3link() -> Self {
        let l = |length_m: f64, mass_kg: f64, viscous_nms: f64, coulomb_nm: f64| LinkParams {
            length_m,
            mass_kg,
            com_m: 0.45 * length_m,
            inertia_kgm2: mass_kg * length_m * length_m / 12.0 + 0.01,
            viscous_nms,
            coulomb_nm,
        };
        Self {
            n: MAX_JOINTS,
            links: [
                l(0.40, 4.0, 0.5, 0.3),
                l(0.38, 3.0, 0.4, 0.2),
                l(0.20, 1.2, 0.2, 0.1),
            ],
            gravity: Vector2::new(0.0, -STANDARD_GRAVITY),
            payload_kg: 0.0,
        }
    }

    /// The 2-link horizontal arm of the second paper, Sec. 5.1.2: `l = 0.6 m`, `m = 2 kg`,
    /// `J = m l²/12 = 0.06 kg·m²` per link, centres of mass at mid-link, no gravity in the plane.
    /// The load is the payload (set with [`ChainModel::with_payload_kg`]).
    pub fn arm_2link_paper2() -> Self {
        let link = LinkParams {
            length_m: 0.6,
            mass_kg: 2.0,
            com_m: 0.3,
            inertia_kgm2: 0.06,
            viscous_nms: 0.0,
            coulomb_nm: 0.0,
        };
        Self {
            n: 2,
            links: [link, link, ZERO_LINK],
            gravity: Vector2::zeros(),
            payload_kg: 0.0,
        }
    }

    /// A copy with another payload mass (kg). Negative or non-finite values are clamped to 0.
    pub fn with_payload_kg(mut self, payload_kg: f64) -> Self {
        self.payload_kg = if payload_kg.is_finite() && payload_kg > 0.0 {
            payload_kg
        } else {
            0.0
        };
        self
    }

    /// A copy with every link's mass and inertia scaled by `factor` (for model mismatch, eq. 5).
    pub fn scaled_inertia(mut self, factor: f64) -> Self {
        let f = if factor.is_finite() && factor > 0.0 {
            factor
        } else {
            1.0
        };
        for l in &mut self.links[..self.n] {
            l.mass_kg *= f;
            l.inertia_kgm2 *= f;
        }
        self
    }

    /// Number of joints.
    pub fn joints(&self) -> usize {
        self.n
    }
    /// Link parameters (first `n`).
    pub fn links(&self) -> &[LinkParams] {
        &self.links[..self.n]
    }
    /// Gravity vector in the base frame (m/s²).
    pub fn gravity(&self) -> [f64; 2] {
        [self.gravity.x, self.gravity.y]
    }
    /// Payload at the end effector (kg).
    pub fn payload_kg(&self) -> f64 {
        self.payload_kg
    }

    /// Linear-velocity Jacobian of a point at distance `c` along link `i` (0-based).
    fn point_jacobian(&self, f: &LinkFrames, i: usize, c: f64) -> Matrix2x3<f64> {
        let mut jac = Matrix2x3::zeros();
        for k in 0..=i {
            let mut col = c * f.u_perp[i];
            for j in k..i {
                col += self.links[j].length_m * f.u_perp[j];
            }
            jac.set_column(k, &col);
        }
        jac
    }

    /// `∂J/∂q_r` of the point Jacobian above.
    fn point_jacobian_dq(&self, f: &LinkFrames, i: usize, c: f64, r: usize) -> Matrix2x3<f64> {
        let mut d = Matrix2x3::zeros();
        if r > i {
            return d;
        }
        for k in 0..=i {
            let mut col = -c * f.u[i];
            for j in k.max(r)..i {
                col -= self.links[j].length_m * f.u[j];
            }
            d.set_column(k, &col);
        }
        d
    }

    /// Every configuration-dependent term at `q` in one pass ([`ModelData`]): one `sin_cos` per
    /// link, each point Jacobian once.
    pub fn data(&self, q: &JointVector) -> ModelData {
        self.data_with_frames(LinkFrames::new(self, q))
    }

    /// [`Self::data`] on link frames already computed for this model's lengths at `q` (frames
    /// depend on the lengths only, so models that differ in masses or payload share them).
    pub fn data_with_frames(&self, frames: LinkFrames) -> ModelData {
        self.fill_data(frames, true)
    }

    /// The workspace; `∂M/∂q` and `∂J/∂q` (the velocity terms) left zero unless `derivatives`.
    fn fill_data(&self, frames: LinkFrames, derivatives: bool) -> ModelData {
        let mut d = ModelData {
            n: self.n,
            frames,
            m: JointMatrix::zeros(),
            g: JointVector::zeros(),
            dm: [JointMatrix::zeros(); MAX_JOINTS],
            jacobian: Matrix2x3::zeros(),
            djac: [Matrix2x3::zeros(); MAX_JOINTS],
        };
        let add_point = |mass: f64, i: usize, c: f64, d: &mut ModelData| {
            let jv = self.point_jacobian(&d.frames, i, c);
            d.m += mass * jv.transpose() * jv;
            d.g -= mass * jv.transpose() * self.gravity;
            if derivatives {
                for r in 0..self.n {
                    let t = self.point_jacobian_dq(&d.frames, i, c, r).transpose() * jv;
                    d.dm[r] += mass * (t + t.transpose());
                }
            }
        };
        for i in 0..self.n {
            let l = &self.links[i];
            add_point(l.mass_kg, i, l.com_m, &mut d);
            for a in 0..=i {
                for b in 0..=i {
                    d.m[(a, b)] += l.inertia_kgm2;
                }
            }
        }
        let last = self.n - 1;
        let tip = self.links[last].length_m;
        if self.payload_kg > 0.0 {
            add_point(self.payload_kg, last, tip, &mut d);
        }
        for k in self.n..MAX_JOINTS {
            d.m[(k, k)] = 1.0;
        }
        d.jacobian = self.point_jacobian(&d.frames, last, tip);
        for r in 0..self.n * usize::from(derivatives) {
            d.djac[r] = self.point_jacobian_dq(&d.frames, last, tip, r);
        }
        d
    }

    /// `M(q)`, `C(q, q̇)`, `g(q)` and the end-effector `J(q)` in one pass ([`ModelData`]).
    /// Equal to [`Self::mass_matrix`], [`Self::coriolis`], [`Self::gravity_torque`],
    /// [`Self::jacobian`] bit for bit (tested).
    pub fn dynamics_terms(&self, q: &JointVector, dq: &JointVector) -> DynamicsTerms {
        let d = self.data(q);
        DynamicsTerms {
            m: d.m,
            c: d.coriolis(dq),
            g: d.g,
            jacobian: d.jacobian,
        }
    }

    /// Inertia matrix `M(q)` (kg·m²), symmetric positive definite.
    pub fn mass_matrix(&self, q: &JointVector) -> JointMatrix {
        self.fill_data(LinkFrames::new(self, q), false).m
    }

    /// `Ṁ(q, q̇) = Σ_r ∂M/∂q_r · q̇_r`.
    pub fn mass_matrix_dot(&self, q: &JointVector, dq: &JointVector) -> JointMatrix {
        self.data(q).mass_matrix_dot(dq)
    }

    /// [`Self::coriolis`] and [`Self::mass_matrix_dot`] together, with `∂M/∂q_r` computed once
    /// for both (the NDOB's per-cycle path); bit for bit the same values as the two calls.
    pub fn coriolis_and_mass_matrix_dot(
        &self,
        q: &JointVector,
        dq: &JointVector,
    ) -> (JointMatrix, JointMatrix) {
        let d = self.data(q);
        (d.coriolis(dq), d.mass_matrix_dot(dq))
    }

    /// Coriolis/centripetal matrix `C(q, q̇)` from the Christoffel symbols of the first kind:
    /// `C_kj = Σ_r ½(∂M_kj/∂q_r + ∂M_kr/∂q_j − ∂M_rj/∂q_k) q̇_r`.
    pub fn coriolis(&self, q: &JointVector, dq: &JointVector) -> JointMatrix {
        self.data(q).coriolis(dq)
    }

    /// Gravity torque `g(q)` (N·m): `M q̈ + C q̇ + g = τ`.
    pub fn gravity_torque(&self, q: &JointVector) -> JointVector {
        self.fill_data(LinkFrames::new(self, q), false).g
    }

    /// Friction torque `τ_f = b ⊙ q̇ + f_c ⊙ sgn(q̇)` (N·m), with `sgn(0) = 0`.
    pub fn friction_torque(&self, dq: &JointVector) -> JointVector {
        let mut f = JointVector::zeros();
        for i in 0..self.n {
            let l = &self.links[i];
            f[i] = l.viscous_nms * dq[i] + l.coulomb_nm * coulomb_sign(dq[i]);
        }
        f
    }

    /// End-effector position in the base frame (m).
    pub fn end_effector(&self, q: &JointVector) -> [f64; 2] {
        let p = LinkFrames::new(self, q).tip;
        [p.x, p.y]
    }

    /// End-effector linear Jacobian `J(q)` (2×3, columns `≥ n` zero): `ṗ = J q̇`.
    pub fn jacobian(&self, q: &JointVector) -> Matrix2x3<f64> {
        let f = LinkFrames::new(self, q);
        self.point_jacobian(&f, self.n - 1, self.links[self.n - 1].length_m)
    }

    /// `J̇(q, q̇)`: `p̈ = J q̈ + J̇ q̇`.
    pub fn jacobian_dot(&self, q: &JointVector, dq: &JointVector) -> Matrix2x3<f64> {
        let f = LinkFrames::new(self, q);
        let i = self.n - 1;
        let c = self.links[i].length_m;
        let mut jd = Matrix2x3::zeros();
        for r in 0..self.n {
            jd += self.point_jacobian_dq(&f, i, c, r) * dq[r];
        }
        jd
    }

    /// Solve `M(q) x = rhs` by Cholesky. `None` when `M` is not positive definite (only with
    /// non-finite `q`).
    pub fn solve_mass(&self, q: &JointVector, rhs: &JointVector) -> Option<JointVector> {
        self.mass_matrix(q).cholesky().map(|ch| ch.solve(rhs))
    }

    /// Forward dynamics: `q̈ = M⁻¹(τ − C q̇ − g − τ_f)` for total applied torque `tau` (including
    /// external torque). `None` only for non-finite inputs.
    pub fn forward_dynamics(
        &self,
        q: &JointVector,
        dq: &JointVector,
        tau: &JointVector,
        with_friction: bool,
    ) -> Option<JointVector> {
        let d = self.data(q);
        let mut rhs = tau - d.coriolis(dq) * dq - d.gravity_torque();
        if with_friction {
            rhs -= self.friction_torque(dq);
        }
        d.solve_mass(&rhs)
    }

    /// Kinetic plus potential energy (J), potential zero at the base.
    pub fn energy(&self, q: &JointVector, dq: &JointVector) -> f64 {
        let kinetic = 0.5 * dq.dot(&(self.mass_matrix(q) * dq));
        let f = LinkFrames::new(self, q);
        let mut potential = 0.0;
        let mut base = Vector2::zeros();
        for i in 0..self.n {
            let l = &self.links[i];
            let p = base + l.com_m * f.u[i];
            potential -= l.mass_kg * self.gravity.dot(&p);
            base += l.length_m * f.u[i];
        }
        potential -= self.payload_kg * self.gravity.dot(&base);
        kinetic + potential
    }
}

/// The Coulomb friction's sign of a joint velocity (rad/s): `sgn(v)` with `sgn(0) = 0` (also for
/// NaN). [`ChainModel::friction_torque`] and the regressor's Coulomb column use it.
#[inline]
pub fn coulomb_sign(v: f64) -> f64 {
    if v > 0.0 {
        1.0
    } else if v < 0.0 {
        -1.0
    } else {
        0.0
    }
}

/// Whether the smallest singular value of the 2×3 Jacobian `j`, `σ_min = √λ_min(J Jᵀ)` (m),
/// is positive and at least `min_singular_value_m`: away enough from a singular pose for
/// `J^{-T}` (which amplifies by `1/σ_min`) to give a usable force.
pub fn well_conditioned(j: &Matrix2x3<f64>, min_singular_value_m: f64) -> bool {
    let a = j * j.transpose();
    jjt_well_conditioned(a[(0, 0)], a[(0, 1)], a[(1, 1)], min_singular_value_m)
}

/// [`well_conditioned`] from the entries `a11, a12, a22` of the symmetric `J Jᵀ`.
fn jjt_well_conditioned(a11: f64, a12: f64, a22: f64, min_singular_value_m: f64) -> bool {
    let tr = a11 + a22;
    let det = a11 * a22 - a12 * a12;
    let disc = (0.25 * tr * tr - det).max(0.0).sqrt();
    let lam_min = 0.5 * tr - disc;
    lam_min.is_finite() && lam_min > 0.0 && lam_min.sqrt() >= min_singular_value_m
}

/// The end-effector force `F` whose joint torques are `τ = Jᵀ F`, by least squares:
/// `F = (J Jᵀ)⁻¹ J τ` (N, base frame, for `τ` in N·m and a 2×3 `J` in m); `None` when the
/// smallest singular value of `J`, `σ_min = √λ_min(J Jᵀ)`, is below `min_singular_value_m`
/// (m; near a singular pose `1/σ_min` amplifies the torque's noise without bound) or the result
/// is not finite. Used by the GM force and the NDOB force.
pub fn force_from_joint_torque(
    j: &Matrix2x3<f64>,
    tau_nm: &JointVector,
    min_singular_value_m: f64,
) -> Option<[f64; 2]> {
    let a = j * j.transpose();
    let (a11, a12, a22) = (a[(0, 0)], a[(0, 1)], a[(1, 1)]);
    let det = a11 * a22 - a12 * a12;
    if !jjt_well_conditioned(a11, a12, a22, min_singular_value_m) || det <= 0.0 {
        return None;
    }
    let b = j * tau_nm;
    let fx = (a22 * b[0] - a12 * b[1]) / det;
    let fy = (a11 * b[1] - a12 * b[0]) / det;
    (fx.is_finite() && fy.is_finite()).then_some([fx, fy])
}

#[cfg(test)]
mod reference_tests;
#[cfg(test)]
mod tests;
