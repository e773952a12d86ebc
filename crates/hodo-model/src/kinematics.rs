//! Link-frame kinematics of the planar chain, computed once per state and shared by the
//! regressor ([`crate::regressor`]) and the per-cycle workspace ([`crate::ModelData`]).
//!
//! For absolute link angles `θ_i = Σ_{k≤i} q_k`: the link direction `u_i = (cos θ_i, sin θ_i)`,
//! its normal `u⊥_i = (−sin θ_i, cos θ_i)`, and the joint origins `o_1 = 0`,
//! `o_{i+1} = o_i + l_i u_i` (m, base frame). One `sin_cos` per link.

use nalgebra::Vector2;

use crate::{ChainModel, JointVector, ModelData, MAX_JOINTS};

/// `u_i`, `u⊥_i` and `o_i` of every link at one configuration (entries of links `≥ n` zero).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LinkFrames {
    /// Link directions `u_i` (unit).
    pub u: [Vector2<f64>; MAX_JOINTS],
    /// Link normals `u⊥_i` (unit, `u_i` turned by +90°).
    pub u_perp: [Vector2<f64>; MAX_JOINTS],
    /// Joint origins `o_i` (m); `o_1 = 0`.
    pub origin: [Vector2<f64>; MAX_JOINTS],
    /// End-effector position `o_n + l_n u_n` (m).
    pub tip: Vector2<f64>,
    /// The configuration these frames are of (entries of joints `≥ n` zero).
    pub q: JointVector,
    /// The link lengths they were computed with (m; zero for links `≥ n`).
    pub lengths: [f64; MAX_JOINTS],
}

/// The planar cross product `a × b = a_x b_y − a_y b_x` (the z component of the 3-D one).
#[inline]
pub(crate) fn cross(a: &Vector2<f64>, b: &Vector2<f64>) -> f64 {
    a.x * b.y - a.y * b.x
}

impl LinkFrames {
    /// The frames of `model` at `q`.
    pub fn new(model: &ChainModel, q: &JointVector) -> Self {
        let mut f = Self {
            u: [Vector2::zeros(); MAX_JOINTS],
            u_perp: [Vector2::zeros(); MAX_JOINTS],
            origin: [Vector2::zeros(); MAX_JOINTS],
            tip: Vector2::zeros(),
            q: JointVector::zeros(),
            lengths: [0.0; MAX_JOINTS],
        };
        let mut theta = 0.0;
        let mut o = Vector2::zeros();
        for i in 0..model.n {
            theta += q[i];
            let (s, c) = theta.sin_cos();
            f.u[i] = Vector2::new(c, s);
            f.u_perp[i] = Vector2::new(-s, c);
            f.origin[i] = o;
            f.q[i] = q[i];
            f.lengths[i] = model.links[i].length_m;
            o += model.links[i].length_m * f.u[i];
        }
        f.tip = o;
        f
    }
}

/// The workspace of `model` at `q`, on `frames` when they are of this very `q` and of this
/// model's link lengths (computed once per cycle by another consumer), otherwise computed anew.
/// Equal bit for bit either way.
pub fn shared_data(model: &ChainModel, q: &JointVector, frames: Option<&LinkFrames>) -> ModelData {
    match frames {
        Some(f) if f.fits(model, q) => model.data_with_frames(*f),
        _ => model.data(q),
    }
}

impl LinkFrames {
    /// Whether these are the frames of `model` at `q` (the same joint angles and link lengths;
    /// entries of joints `≥ n` are not compared).
    pub fn fits(&self, model: &ChainModel, q: &JointVector) -> bool {
        (0..MAX_JOINTS).all(|i| {
            if i < model.n {
                self.q[i] == q[i] && self.lengths[i] == model.links[i].length_m
            } else {
                self.lengths[i] == 0.0
            }
        })
    }
}
