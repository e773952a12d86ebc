//! Planar chain kinematics and the linear-in-parameters form of its dynamics, for the fit.
//!
//! # Regressor
//! With relative angles `q`, absolute `θ_i = Σ_{k≤i} q_k`, `ω_i = Σ_{k≤i} q̇_k`,
//! `α_i = Σ_{k≤i} q̈_k`, `u_i = (cos θ_i, sin θ_i)`, `u⊥_i = (−sin θ_i, cos θ_i)`, the origin of
//! joint `i` at `o_i = Σ_{k<i} l_k u_k` and its proper acceleration (gravity as a base
//! acceleration) `a_i = −g + Σ_{k<i} l_k (α_k u⊥_k − ω_k² u_k)`, link `i` exerts on joint `j ≤ i`
//! the torque (moments about `o_j`, `r × f = r_x f_y − r_y f_x`)
//! ```text
//! τ_j ← m_i (o_i − o_j) × a_i
//!     + (m_i c_i) [ u_i × a_i + (o_i − o_j) × (α_i u⊥_i − ω_i² u_i) ]
//!     + (I_i + m_i c_i²) α_i
//! ```
//! which is linear in the link's `[m_i, m_i c_i, I_i + m_i c_i²]`; friction adds `b_j q̇_j` and
//! `f_c,j s(q̇_j)`, `s(v) = v/(|v| + ε)` (the gateway's smoothed sign). So
//! `M q̈ + C q̇ + g + τ_f = Y(q, q̇, q̈) π` with 5 columns per link
//! `π_i = [m_i, m_i c_i, I_i + m_i c_i², b_i, f_c,i]`: `hodo_model::regressor`, with the
//! Coulomb column smoothed ([`Chain::regressor`]). A unit test checks `Y π` against
//! [`ChainModel`]'s `M`, `C`, `g`.
//!
//! A point mass `m_p` at `(x, y)` in the last link's frame (`x` along the link from the last
//! joint) adds `τ_j = (p − o_j) × m_p a_p`, `a_p = a_n + α_n r⊥ − ω_n² r`, `r = x u_n + y u⊥_n`:
//! the known payload.

use hodo_model::regressor::col_coulomb;
pub use hodo_model::regressor::{MAX_PARAMS, PARAMS_PER_LINK};
use hodo_model::{ChainModel, JointVector, MAX_JOINTS};

/// One state's regressor: `rows[j][c]` (joint `j`, parameter `c`).
pub type RegressorRows = [[f64; MAX_PARAMS]; MAX_JOINTS];

#[inline]
fn cross(a: [f64; 2], b: [f64; 2]) -> f64 {
    a[0] * b[1] - a[1] * b[0]
}

/// The kinematic data of a chain (lengths, gravity) and its model for the regressor.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Chain {
    /// The model whose lengths and gravity the regressor uses (its masses do not matter).
    pub model: ChainModel,
    /// Joints.
    pub n: usize,
    /// Link lengths (m).
    pub len: [f64; MAX_JOINTS],
    /// Gravity in the base frame (m/s²).
    pub gravity: [f64; 2],
}

/// Absolute angles, rates, accelerations and the joints' proper accelerations.
#[derive(Debug, Clone, Copy, Default)]
pub struct Kin {
    /// θ_i.
    pub theta: [f64; MAX_JOINTS],
    /// ω_i.
    pub omega: [f64; MAX_JOINTS],
    /// α_i.
    pub alpha: [f64; MAX_JOINTS],
    /// u_i.
    pub u: [[f64; 2]; MAX_JOINTS],
    /// o_i.
    pub origin: [[f64; 2]; MAX_JOINTS],
    /// a_i (proper, m/s²).
    pub acc: [[f64; 2]; MAX_JOINTS],
}

impl Kin {
    /// u⊥_i.
    pub fn perp(&self, i: usize) -> [f64; 2] {
        [-self.u[i][1], self.u[i][0]]
    }
    /// Proper acceleration of the point at distance `r` along link `i` on `[u⊥_i, u_i]`: what
    /// an accelerometer's X (tangential) and Y (radial) axes see.
    pub fn point_tangential_radial(&self, i: usize, r: f64) -> [f64; 2] {
        let (u, p) = (self.u[i], self.perp(i));
        let a = [
            self.acc[i][0] + self.alpha[i] * r * p[0] - self.omega[i].powi(2) * r * u[0],
            self.acc[i][1] + self.alpha[i] * r * p[1] - self.omega[i].powi(2) * r * u[1],
        ];
        [a[0] * p[0] + a[1] * p[1], a[0] * u[0] + a[1] * u[1]]
    }
}

impl Chain {
    /// The lengths and gravity of a model.
    pub fn of(model: &ChainModel) -> Self {
        let mut len = [0.0; MAX_JOINTS];
        for (i, l) in model.links().iter().enumerate() {
            len[i] = l.length_m;
        }
        Self {
            model: model.with_payload_kg(0.0),
            n: model.joints(),
            len,
            gravity: model.gravity(),
        }
    }

    /// Forward kinematics.
    pub fn kin(&self, q: &JointVector, dq: &JointVector, ddq: &JointVector) -> Kin {
        let mut k = Kin::default();
        let (mut th, mut om, mut al) = (0.0, 0.0, 0.0);
        let mut o = [0.0, 0.0];
        let mut a = [-self.gravity[0], -self.gravity[1]];
        for i in 0..self.n {
            th += q[i];
            om += dq[i];
            al += ddq[i];
            let u = [th.cos(), th.sin()];
            let p = [-u[1], u[0]];
            k.theta[i] = th;
            k.omega[i] = om;
            k.alpha[i] = al;
            k.u[i] = u;
            k.origin[i] = o;
            k.acc[i] = a;
            let l = self.len[i];
            o = [o[0] + l * u[0], o[1] + l * u[1]];
            a = [
                a[0] + l * (al * p[0] - om * om * u[0]),
                a[1] + l * (al * p[1] - om * om * u[1]),
            ];
        }
        k
    }

    /// `Y(q, q̇, q̈)` (module doc): [`ChainModel::regressor`] with its Coulomb columns
    /// `sgn(q̇_i)` replaced by the gateway's smoothed sign `q̇_i/(|q̇_i| + eps)` (at the static
    /// poses the filtered velocity is noise around 0, where the plain sign would put the whole
    /// Coulomb friction into every row).
    pub fn regressor(
        &self,
        q: &JointVector,
        dq: &JointVector,
        ddq: &JointVector,
        eps: f64,
    ) -> RegressorRows {
        let y = self.model.regressor(q, dq, ddq);
        let mut out = [[0.0; MAX_PARAMS]; MAX_JOINTS];
        for (j, row) in out.iter_mut().enumerate().take(self.n) {
            for (c, v) in row.iter_mut().enumerate() {
                *v = y[(j, c)];
            }
        }
        for i in 0..self.n {
            out[i][col_coulomb(i)] = dq[i] / (dq[i].abs() + eps);
        }
        out
    }

    /// Joint torques of a point mass `mass` at `at = (x, y)` in the last link's frame.
    pub fn point_mass_torque(
        &self,
        q: &JointVector,
        dq: &JointVector,
        ddq: &JointVector,
        mass: f64,
        at: [f64; 2],
    ) -> JointVector {
        let mut tau = JointVector::zeros();
        if mass == 0.0 {
            return tau;
        }
        let k = self.kin(q, dq, ddq);
        let n = self.n - 1;
        let (u, p) = (k.u[n], k.perp(n));
        let r = [at[0] * u[0] + at[1] * p[0], at[0] * u[1] + at[1] * p[1]];
        let rp = [-r[1], r[0]];
        let a = [
            k.acc[n][0] + k.alpha[n] * rp[0] - k.omega[n].powi(2) * r[0],
            k.acc[n][1] + k.alpha[n] * rp[1] - k.omega[n].powi(2) * r[1],
        ];
        let pos = [k.origin[n][0] + r[0], k.origin[n][1] + r[1]];
        for j in 0..self.n {
            let d = [pos[0] - k.origin[j][0], pos[1] - k.origin[j][1]];
            tau[j] = cross(d, [mass * a[0], mass * a[1]]);
        }
        tau
    }
}

/// A model's parameter vector `π` (module doc; entries of absent links are zero).
pub fn parameters_of(model: &ChainModel) -> [f64; MAX_PARAMS] {
    let mut p = [0.0; MAX_PARAMS];
    for (c, v) in model.dynamic_parameters().iter().enumerate() {
        p[c] = *v;
    }
    p
}

#[cfg(test)]
#[allow(clippy::expect_used, clippy::unwrap_used, clippy::panic)]
mod tests {
    use super::*;

    #[test]
    fn regressor_matches_the_model() {
        for model in [
            ChainModel::rehab_3link(),
            ChainModel::arm_2link_paper2(),
            ChainModel::single_joint_sec4(),
        ] {
            let ch = Chain::of(&model);
            let pi = parameters_of(&model);
            let n = model.joints();
            for s in 0..20 {
                let f = s as f64;
                let mut q = JointVector::zeros();
                let mut dq = JointVector::zeros();
                let mut ddq = JointVector::zeros();
                for i in 0..n {
                    q[i] = (0.7 * f + i as f64).sin() * 2.0;
                    dq[i] = (1.3 * f - i as f64).cos() * 1.5;
                    ddq[i] = (0.4 * f + 2.0 * i as f64).sin() * 4.0;
                }
                let y = ch.regressor(&q, &dq, &ddq, 1e-12);
                let t = model.terms_torque(&q, &dq, &ddq);
                for j in 0..n {
                    let yp: f64 = (0..PARAMS_PER_LINK * n).map(|c| y[j][c] * pi[c]).sum();
                    assert!(
                        (yp - t[j]).abs() < 1e-9 * (1.0 + t[j].abs()),
                        "{yp} {}",
                        t[j]
                    );
                }
                // The payload as a point mass at the end effector.
                let mp = 3.0;
                let with = model.with_payload_kg(mp).terms_torque(&q, &dq, &ddq);
                let l = model.links()[n - 1].length_m;
                let tp = ch.point_mass_torque(&q, &dq, &ddq, mp, [l, 0.0]);
                for j in 0..n {
                    assert!((t[j] + tp[j] - with[j]).abs() < 1e-9 * (1.0 + with[j].abs()));
                }
            }
        }
    }

    trait Terms {
        fn terms_torque(&self, q: &JointVector, dq: &JointVector, ddq: &JointVector)
            -> JointVector;
    }
    impl Terms for ChainModel {
        fn terms_torque(
            &self,
            q: &JointVector,
            dq: &JointVector,
            ddq: &JointVector,
        ) -> JointVector {
            self.mass_matrix(q) * ddq
                + self.coriolis(q, dq) * dq
                + self.gravity_torque(q)
                + self.friction_torque(dq)
        }
    }
}
