//! The per-cycle model workspace: every term of the chain's dynamics at one configuration,
//! computed once and read by every consumer of the cycle (the split of Pinocchio's `Model` /
//! `Data`: [`ChainModel`] is immutable, [`ModelData`] is the evaluation at one state).
//!
//! # What it holds
//! From `q` ([`ChainModel::data`]): the link frames (one `sin_cos` per link,
//! [`LinkFrames`]), `M(q)`, `g(q)`, `∂M/∂q_r` for every joint `r`, the end-effector Jacobian
//! `J(q)` and `∂J/∂q_r`. The velocity terms are contractions of these with `q̇`, with no
//! trigonometry, so consumers that use different velocities (the encoder's, an aided one) share
//! one evaluation:
//! - `C(q, q̇)_kj = Σ_r ½(∂M_kj/∂q_r + ∂M_kr/∂q_j − ∂M_rj/∂q_k) q̇_r` (Christoffel symbols of
//!   the first kind, so `Ṁ − 2C` is skew-symmetric),
//! - `Ṁ(q, q̇) = Σ_r ∂M/∂q_r q̇_r`, `J̇(q, q̇) = Σ_r ∂J/∂q_r q̇_r`.
//!
//! # How
//! With `J_P` the linear-velocity Jacobian of a point at distance `c` on link `i` (column `k ≤ i`:
//! `c u⊥_i + Σ_{k≤j<i} l_j u⊥_j`) and `∂J_P/∂q_r` (column `k`: `−c u_i − Σ_{max(k,r)≤j<i} l_j u_j`
//! for `r ≤ i`, zero otherwise), each mass point (every link's centre of mass, and the payload
//! at the tip) adds `m J_Pᵀ J_P` to `M`, `−m J_Pᵀ g_vec` to `g` and `m (∂J_Pᵀ J_P + J_Pᵀ ∂J_P)`
//! to `∂M/∂q_r`; every link adds `I_i` to `M_ab` for `a, b ≤ i`. The arithmetic is the same, in
//! the same order, as [`ChainModel::mass_matrix`] and the other single-term functions, which are
//! built on it: the values are equal bit for bit. Fixed size (no heap), `Copy`.

use nalgebra::Matrix2x3;

use crate::{ChainModel, JointMatrix, JointVector, LinkFrames, MAX_JOINTS};

/// The dynamics of a [`ChainModel`] at one configuration (see the module doc). Entries of
/// joints `≥ n` are zero, except `M`'s inactive diagonal (1).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ModelData {
    pub(crate) n: usize,
    pub(crate) frames: LinkFrames,
    pub(crate) m: JointMatrix,
    pub(crate) g: JointVector,
    pub(crate) dm: [JointMatrix; MAX_JOINTS],
    pub(crate) jacobian: Matrix2x3<f64>,
    pub(crate) djac: [Matrix2x3<f64>; MAX_JOINTS],
}

impl ModelData {
    /// Number of joints of the model.
    pub fn joints(&self) -> usize {
        self.n
    }
    /// The link frames (directions, normals, joint origins, tip).
    pub fn frames(&self) -> &LinkFrames {
        &self.frames
    }
    /// `M(q)` (kg·m²).
    pub fn mass_matrix(&self) -> &JointMatrix {
        &self.m
    }
    /// `g(q)` (N·m).
    pub fn gravity_torque(&self) -> &JointVector {
        &self.g
    }
    /// `∂M/∂q_r` (kg·m²/rad); zero for `r ≥ n`.
    pub fn mass_matrix_dq(&self, r: usize) -> &JointMatrix {
        &self.dm[r.min(MAX_JOINTS - 1)]
    }
    /// End-effector `J(q)` (m, 2×3).
    pub fn jacobian(&self) -> &Matrix2x3<f64> {
        &self.jacobian
    }
    /// End-effector position (m, base frame).
    pub fn end_effector(&self) -> [f64; 2] {
        [self.frames.tip.x, self.frames.tip.y]
    }

    /// `C(q, q̇)` (N·m·s/rad).
    pub fn coriolis(&self, dq: &JointVector) -> JointMatrix {
        let dm = &self.dm;
        let mut c = JointMatrix::zeros();
        for k in 0..self.n {
            for j in 0..self.n {
                let mut s = 0.0;
                for r in 0..self.n {
                    s += 0.5 * (dm[r][(k, j)] + dm[j][(k, r)] - dm[k][(r, j)]) * dq[r];
                }
                c[(k, j)] = s;
            }
        }
        c
    }

    /// `Ṁ(q, q̇)` (kg·m²/s).
    pub fn mass_matrix_dot(&self, dq: &JointVector) -> JointMatrix {
        let mut md = JointMatrix::zeros();
        for r in 0..self.n {
            md += self.dm[r] * dq[r];
        }
        md
    }

    /// `J̇(q, q̇)` (m/s).
    pub fn jacobian_dot(&self, dq: &JointVector) -> Matrix2x3<f64> {
        let mut jd = Matrix2x3::zeros();
        for r in 0..self.n {
            jd += self.djac[r] * dq[r];
        }
        jd
    }

    /// Solve `M(q) x = rhs` by Cholesky; `None` when `M` is not positive definite.
    pub fn solve_mass(&self, rhs: &JointVector) -> Option<JointVector> {
        self.m.cholesky().map(|ch| ch.solve(rhs))
    }
}

impl ChainModel {
    /// Whether `other` has the same link lengths, so that its [`LinkFrames`] at a `q` are this
    /// model's ([`ChainModel::data_with_frames`]).
    pub fn same_kinematics(&self, other: &ChainModel) -> bool {
        self.n == other.n
            && self
                .links()
                .iter()
                .zip(other.links())
                .all(|(a, b)| a.length_m == b.length_m)
    }
}
