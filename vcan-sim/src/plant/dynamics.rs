//! Planar rigid-body dynamics of the chain (module doc of [`super`]: "Dynamics evaluation"):
//! recursive Newton–Euler on a [`ChainModel`]'s parameters, the mass matrix, the bias, the
//! kinematics the accelerometers see, the Jacobian, and the `L D Lᵀ` solve of `M x = b`.

use hodo_model::{ChainModel, JointVector, MAX_JOINTS};
use nalgebra::{Matrix3, Vector2};

/// Smoothing velocity of the Coulomb sign (rad/s).
pub const COULOMB_EPS_RADPS: f64 = 0.01;

/// Smoothed sign `v / (|v| + ε)`: odd, continuous with a continuous derivative `ε/(|v|+ε)²`
/// (≤ 1/ε), within 1 % of sgn(v) for |v| > 100 ε; cheaper than `tanh`.
#[inline]
pub fn smooth_sign(v: f64) -> f64 {
    v / (v.abs() + COULOMB_EPS_RADPS)
}

#[inline]
fn u(theta: f64) -> Vector2<f64> {
    Vector2::new(theta.cos(), theta.sin())
}
#[inline]
fn u_perp(theta: f64) -> Vector2<f64> {
    Vector2::new(-theta.sin(), theta.cos())
}
#[inline]
fn cross(a: Vector2<f64>, b: Vector2<f64>) -> f64 {
    a.x * b.y - a.y * b.x
}

/// Planar recursive Newton–Euler on a [`ChainModel`]'s parameters (relative joint angles).
#[derive(Debug, Clone, Copy)]
pub struct Dynamics {
    n: usize,
    len: [f64; MAX_JOINTS],
    mass: [f64; MAX_JOINTS],
    com: [f64; MAX_JOINTS],
    inertia: [f64; MAX_JOINTS],
    /// Link viscous friction b (N·m·s/rad).
    pub(super) viscous: [f64; MAX_JOINTS],
    /// Link Coulomb friction f_c (N·m).
    pub(super) coulomb: [f64; MAX_JOINTS],
    gravity: Vector2<f64>,
    /// End-effector point mass (kg).
    pub payload_kg: f64,
}

/// Absolute link angles with their unit vectors `u(θ_i) = (cos θ_i, sin θ_i)`.
#[derive(Debug, Clone, Copy, Default)]
pub struct Trig {
    /// θ_i (rad).
    pub theta: [f64; MAX_JOINTS],
    /// u(θ_i).
    pub u: [Vector2<f64>; MAX_JOINTS],
}

/// Kinematics of one RNEA forward pass (absolute angles, rates and joint accelerations).
#[derive(Debug, Clone, Copy, Default)]
pub struct Kinematics {
    /// Absolute link angles θ_i (rad).
    pub theta: [f64; MAX_JOINTS],
    /// Absolute link angular velocities (rad/s).
    pub omega: [f64; MAX_JOINTS],
    /// Absolute link angular accelerations (rad/s²).
    pub alpha: [f64; MAX_JOINTS],
    /// Acceleration of joint i's origin minus gravity (proper acceleration, m/s²).
    pub joint_acc: [Vector2<f64>; MAX_JOINTS],
}

impl Kinematics {
    /// Proper acceleration (p̈ − g) of a point at distance `r_m` along link `i` (0-based),
    /// projected on the sensor axes: `[tangential u⊥(θ_i), radial u(θ_i)]` (m/s²).
    pub fn point_proper_accel(&self, i: usize, r_m: f64) -> [f64; 2] {
        let th = self.theta[i];
        let a = self.joint_acc[i] + self.alpha[i] * r_m * u_perp(th)
            - self.omega[i] * self.omega[i] * r_m * u(th);
        [a.dot(&u_perp(th)), a.dot(&u(th))]
    }
}

impl Dynamics {
    /// From a validated chain model.
    pub fn new(model: &ChainModel) -> Self {
        let mut d = Self {
            n: model.joints(),
            len: [0.0; MAX_JOINTS],
            mass: [0.0; MAX_JOINTS],
            com: [0.0; MAX_JOINTS],
            inertia: [0.0; MAX_JOINTS],
            viscous: [0.0; MAX_JOINTS],
            coulomb: [0.0; MAX_JOINTS],
            gravity: Vector2::new(model.gravity()[0], model.gravity()[1]),
            payload_kg: model.payload_kg(),
        };
        for (i, l) in model.links().iter().enumerate() {
            d.len[i] = l.length_m;
            d.mass[i] = l.mass_kg;
            d.com[i] = l.com_m;
            d.inertia[i] = l.inertia_kgm2;
            d.viscous[i] = l.viscous_nms;
            d.coulomb[i] = l.coulomb_nm;
        }
        d
    }

    /// Number of joints.
    pub fn joints(&self) -> usize {
        self.n
    }

    /// Link lengths (m).
    pub fn lengths(&self) -> [f64; MAX_JOINTS] {
        self.len
    }

    /// Sines and cosines of the absolute link angles of `q` (computed once per evaluation).
    pub fn trig(&self, q: &JointVector) -> Trig {
        let mut t = Trig::default();
        let mut th = 0.0;
        for i in 0..self.n {
            th += q[i];
            let (s, c) = th.sin_cos();
            t.theta[i] = th;
            t.u[i] = Vector2::new(c, s);
        }
        t
    }

    /// Forward kinematics pass (with gravity as base acceleration `−g` when `with_gravity`).
    pub fn kinematics(
        &self,
        trig: &Trig,
        dq: &JointVector,
        ddq: &JointVector,
        with_gravity: bool,
    ) -> Kinematics {
        let mut k = Kinematics::default();
        let (mut om, mut al) = (0.0, 0.0);
        let mut a = if with_gravity {
            -self.gravity
        } else {
            Vector2::zeros()
        };
        for i in 0..self.n {
            om += dq[i];
            al += ddq[i];
            let ui = trig.u[i];
            let pi = Vector2::new(-ui.y, ui.x);
            k.theta[i] = trig.theta[i];
            k.omega[i] = om;
            k.alpha[i] = al;
            k.joint_acc[i] = a;
            a += al * self.len[i] * pi - om * om * self.len[i] * ui;
        }
        k
    }

    /// Inverse dynamics `τ = M q̈ + C q̇ + g` (no friction).
    pub fn inverse(
        &self,
        trig: &Trig,
        dq: &JointVector,
        ddq: &JointVector,
        with_gravity: bool,
    ) -> JointVector {
        let k = self.kinematics(trig, dq, ddq, with_gravity);
        let n = self.n;
        let mut tau = JointVector::zeros();
        // Force that link i+1 (or the payload) exerts back on link i, at joint i+1, and moment.
        let last = n - 1;
        let ul = trig.u[last];
        let pl = Vector2::new(-ul.y, ul.x);
        let a_end = k.joint_acc[last] + k.alpha[last] * self.len[last] * pl
            - k.omega[last] * k.omega[last] * self.len[last] * ul;
        let mut f_next = self.payload_kg * a_end;
        let mut n_next = 0.0;
        for i in (0..n).rev() {
            let ui = trig.u[i];
            let pi = Vector2::new(-ui.y, ui.x);
            let a_c = k.joint_acc[i] + k.alpha[i] * self.com[i] * pi
                - k.omega[i] * k.omega[i] * self.com[i] * ui;
            let f = f_next + self.mass[i] * a_c;
            let nm = n_next
                + self.inertia[i] * k.alpha[i]
                + cross(self.com[i] * ui, self.mass[i] * a_c)
                + cross(self.len[i] * ui, f_next);
            tau[i] = nm;
            f_next = f;
            n_next = nm;
        }
        tau
    }

    /// Mass matrix `M(q)` (inactive diagonal 1), in closed form:
    /// `M = Σ_i (m_i J_iᵀ J_i + I_i 1_{a,b ≤ i}) + m_p J_eᵀ J_e`, with column `k ≤ i` of the
    /// Jacobian of a point at distance `c` on link `i` equal to `Σ_{j=k}^{i−1} l_j u⊥(θ_j) + c u⊥(θ_i)`.
    pub fn mass_matrix(&self, trig: &Trig) -> Matrix3<f64> {
        let mut m = Matrix3::zeros();
        let perp = |i: usize| Vector2::new(-trig.u[i].y, trig.u[i].x);
        let add_point = |m: &mut Matrix3<f64>, mass: f64, i: usize, c: f64| {
            if mass == 0.0 {
                return;
            }
            let mut cols = [Vector2::zeros(); MAX_JOINTS];
            let mut v = c * perp(i);
            cols[i] = v;
            for k in (0..i).rev() {
                v += self.len[k] * perp(k);
                cols[k] = v;
            }
            for a in 0..=i {
                for b in 0..=a {
                    let d = mass * cols[a].dot(&cols[b]);
                    m[(a, b)] += d;
                    if a != b {
                        m[(b, a)] += d;
                    }
                }
            }
        };
        for i in 0..self.n {
            add_point(&mut m, self.mass[i], i, self.com[i]);
            for a in 0..=i {
                for b in 0..=i {
                    m[(a, b)] += self.inertia[i];
                }
            }
        }
        add_point(&mut m, self.payload_kg, self.n - 1, self.len[self.n - 1]);
        for k in self.n..MAX_JOINTS {
            m[(k, k)] = 1.0;
        }
        m
    }

    /// The bias `h = C(q, q̇) q̇ + g(q)` and the mass matrix `M(q)` of one right-hand-side
    /// evaluation, in one straight-line pass on plain scalars. Bit-identical to
    /// `(inverse(trig, dq, 0, true), mass_matrix(trig))`: the same IEEE operations in the same
    /// order (including the multiplications by the zero joint acceleration, which fix the signs
    /// of zeros), only without the generic `Kinematics` arrays, closures and per-entry symmetric
    /// writes (`M` is accumulated on its lower triangle and mirrored: both halves received the
    /// same terms). Checked bit for bit in the tests.
    #[inline]
    pub fn bias_and_mass(&self, trig: &Trig, dq: &JointVector) -> (JointVector, Matrix3<f64>) {
        // One monomorphised copy per chain length: the loops unroll, the indices are constants.
        match self.n {
            1 => self.bias_and_mass_n::<1>(trig, dq),
            2 => self.bias_and_mass_n::<2>(trig, dq),
            _ => self.bias_and_mass_n::<3>(trig, dq),
        }
    }

    // Index loops over several fixed-size arrays at once, in the order of the generic code.
    #[allow(clippy::needless_range_loop)]
    #[inline(always)]
    pub(super) fn bias_and_mass_n<const N: usize>(
        &self,
        trig: &Trig,
        dq: &JointVector,
    ) -> (JointVector, Matrix3<f64>) {
        let n = N;
        let (mut ux, mut uy) = ([0.0; MAX_JOINTS], [0.0; MAX_JOINTS]);
        for i in 0..n {
            ux[i] = trig.u[i].x;
            uy[i] = trig.u[i].y;
        }
        // Forward pass (kinematics with q̈ = 0): perp u⊥ = (−u_y, u_x).
        let (mut om_a, mut al_a) = ([0.0; MAX_JOINTS], [0.0; MAX_JOINTS]);
        let (mut jax, mut jay) = ([0.0; MAX_JOINTS], [0.0; MAX_JOINTS]);
        let (mut om, mut al) = (0.0f64, 0.0f64);
        let (mut ax, mut ay) = (-self.gravity.x, -self.gravity.y);
        for i in 0..n {
            om += dq[i];
            al += 0.0;
            om_a[i] = om;
            al_a[i] = al;
            jax[i] = ax;
            jay[i] = ay;
            let s1 = al * self.len[i];
            let s2 = om * om * self.len[i];
            ax += s1 * -uy[i] - s2 * ux[i];
            ay += s1 * ux[i] - s2 * uy[i];
        }
        // Backward pass (RNEA).
        let last = n - 1;
        let s1 = al_a[last] * self.len[last];
        let s2 = om_a[last] * om_a[last] * self.len[last];
        let (mut fx, mut fy) = (
            self.payload_kg * (jax[last] + s1 * -uy[last] - s2 * ux[last]),
            self.payload_kg * (jay[last] + s1 * ux[last] - s2 * uy[last]),
        );
        let mut n_next = 0.0f64;
        let mut h = JointVector::zeros();
        for i in (0..n).rev() {
            let s1 = al_a[i] * self.com[i];
            let s2 = om_a[i] * om_a[i] * self.com[i];
            let acx = jax[i] + s1 * -uy[i] - s2 * ux[i];
            let acy = jay[i] + s1 * ux[i] - s2 * uy[i];
            let (mx, my) = (self.mass[i] * acx, self.mass[i] * acy);
            let (rx, ry) = (self.com[i] * ux[i], self.com[i] * uy[i]);
            let (lx, ly) = (self.len[i] * ux[i], self.len[i] * uy[i]);
            let nm = n_next + self.inertia[i] * al_a[i] + (rx * my - ry * mx) + (lx * fy - ly * fx);
            h[i] = nm;
            fx += mx;
            fy += my;
            n_next = nm;
        }
        // Mass matrix, lower triangle m[a][b], b ≤ a.
        let mut m = [[0.0f64; MAX_JOINTS]; MAX_JOINTS];
        let add_point = |m: &mut [[f64; MAX_JOINTS]; MAX_JOINTS], mass: f64, i: usize, c: f64| {
            if mass == 0.0 {
                return;
            }
            let (mut cx, mut cy) = ([0.0; MAX_JOINTS], [0.0; MAX_JOINTS]);
            let (mut vx, mut vy) = (c * -uy[i], c * ux[i]);
            cx[i] = vx;
            cy[i] = vy;
            for k in (0..i).rev() {
                vx += self.len[k] * -uy[k];
                vy += self.len[k] * ux[k];
                cx[k] = vx;
                cy[k] = vy;
            }
            for a in 0..=i {
                for b in 0..=a {
                    m[a][b] += mass * (cx[a] * cx[b] + cy[a] * cy[b]);
                }
            }
        };
        for i in 0..n {
            add_point(&mut m, self.mass[i], i, self.com[i]);
            for a in 0..=i {
                for b in 0..=a {
                    m[a][b] += self.inertia[i];
                }
            }
        }
        add_point(&mut m, self.payload_kg, last, self.len[last]);
        for k in n..MAX_JOINTS {
            m[k][k] = 1.0;
        }
        let mm = Matrix3::new(
            m[0][0], m[1][0], m[2][0], //
            m[1][0], m[1][1], m[2][1], //
            m[2][0], m[2][1], m[2][2],
        );
        (h, mm)
    }

    /// The inertial regressor of link `i` (0-based), without friction or payload: the columns
    /// `[∂τ/∂m_i, ∂τ/∂(m_i c_i), ∂τ/∂(I_i + m_i c_i²)]` of `τ = M q̈ + C q̇ + g`, which is linear
    /// in these three parameters. Evaluated by [`Dynamics::inverse`] on unit links:
    /// `(m, c, I) = (1, 0, 0)` gives the `m` column, `(1, 0, 1)` minus it the `J` column and
    /// `(1, 1, 0)` (so `m c = 1`, `J = 1`) minus `(1, 0, 1)` the `m c` column.
    pub fn link_regressor(
        &self,
        i: usize,
        trig: &Trig,
        dq: &JointVector,
        ddq: &JointVector,
    ) -> [JointVector; 3] {
        let unit = |c: f64, inertia: f64| {
            let mut d = *self;
            d.payload_kg = 0.0;
            d.mass = [0.0; MAX_JOINTS];
            d.com = [0.0; MAX_JOINTS];
            d.inertia = [0.0; MAX_JOINTS];
            d.mass[i] = 1.0;
            d.com[i] = c;
            d.inertia[i] = inertia;
            d.inverse(trig, dq, ddq, true)
        };
        let a = unit(0.0, 0.0);
        let b = unit(0.0, 1.0);
        let c = unit(1.0, 0.0);
        [a, c - b, b - a]
    }

    /// Link friction `b q̇ + f_c s(q̇)` ([`smooth_sign`]).
    pub fn friction(&self, dq: &JointVector) -> JointVector {
        let mut f = JointVector::zeros();
        for i in 0..self.n {
            f[i] = self.viscous[i] * dq[i] + self.coulomb[i] * smooth_sign(dq[i]);
        }
        f
    }

    /// End-effector Jacobian `J` (2×n in a 2×3).
    pub fn jacobian(&self, trig: &Trig) -> nalgebra::Matrix2x3<f64> {
        let mut j = nalgebra::Matrix2x3::zeros();
        for k in 0..self.n {
            let mut col = Vector2::zeros();
            for jj in k..self.n {
                let ui = trig.u[jj];
                col += self.len[jj] * Vector2::new(-ui.y, ui.x);
            }
            j.set_column(k, &col);
        }
        j
    }
}

/// Solve `M x = rhs` for a symmetric positive definite 3×3 `M` by an unrolled `L D Lᵀ`
/// factorisation (no square roots); `None` if a pivot is not positive or not finite.
#[inline]
pub fn solve_spd(m: &Matrix3<f64>, rhs: &JointVector) -> Option<JointVector> {
    let d0 = m[(0, 0)];
    if !(d0 > 0.0) {
        return None;
    }
    let l10 = m[(1, 0)] / d0;
    let l20 = m[(2, 0)] / d0;
    let d1 = m[(1, 1)] - l10 * l10 * d0;
    if !(d1 > 0.0) {
        return None;
    }
    let l21 = (m[(2, 1)] - l20 * l10 * d0) / d1;
    let d2 = m[(2, 2)] - l20 * l20 * d0 - l21 * l21 * d1;
    if !(d2 > 0.0) {
        return None;
    }
    let y0 = rhs[0];
    let y1 = rhs[1] - l10 * y0;
    let y2 = rhs[2] - l20 * y0 - l21 * y1;
    let x2 = y2 / d2;
    let x1 = y1 / d1 - l21 * x2;
    let x0 = y0 / d0 - l10 * x1 - l20 * x2;
    let x = JointVector::new(x0, x1, x2);
    if x.iter().all(|v| v.is_finite()) {
        Some(x)
    } else {
        None
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{RngExt, SeedableRng};

    #[test]
    fn rnea_matches_chain_model() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
        let models = [
            ChainModel::rehab_3link(),
            ChainModel::single_joint_sec4(),
            ChainModel::arm_2link_paper2().with_payload_kg(30.0),
            ChainModel::rehab_3link().with_payload_kg(2.0),
        ];
        for model in models {
            let d = Dynamics::new(&model);
            let n = model.joints();
            for _ in 0..100 {
                let mut q = JointVector::zeros();
                let mut dq = JointVector::zeros();
                let mut ddq = JointVector::zeros();
                for i in 0..n {
                    q[i] = rng.random_range(-3.0..3.0);
                    dq[i] = rng.random_range(-4.0..4.0);
                    ddq[i] = rng.random_range(-10.0..10.0);
                }
                let reference = model.mass_matrix(&q) * ddq
                    + model.coriolis(&q, &dq) * dq
                    + model.gravity_torque(&q);
                let tr = d.trig(&q);
                let ours = d.inverse(&tr, &dq, &ddq, true);
                assert!(
                    (reference - ours).abs().max() < 1e-9 * (1.0 + reference.abs().max()),
                    "{reference} vs {ours}"
                );
                let mm = d.mass_matrix(&tr);
                assert!((mm - model.mass_matrix(&q)).abs().max() < 1e-10);
                // The L D Lᵀ solve agrees with nalgebra's Cholesky.
                let x = solve_spd(&mm, &reference).expect("spd");
                let x_ref = mm.cholesky().expect("spd").solve(&reference);
                assert!(
                    (x - x_ref).abs().max() < 1e-9 * (1.0 + x_ref.abs().max()),
                    "{x} vs {x_ref}"
                );
                let j = d.jacobian(&tr);
                assert!((j - model.jacobian(&q)).abs().max() < 1e-12);
            }
        }
    }

    #[test]
    fn bias_and_mass_is_bit_identical_to_rnea_and_mass_matrix() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(11);
        let models = [
            ChainModel::rehab_3link(),
            ChainModel::single_joint_sec4(),
            ChainModel::arm_2link_paper2().with_payload_kg(30.0),
            ChainModel::rehab_3link().with_payload_kg(2.0),
        ];
        let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
        for model in models {
            let d = Dynamics::new(&model);
            let n = model.joints();
            for trial in 0..300 {
                let mut q = JointVector::zeros();
                let mut dq = JointVector::zeros();
                for i in 0..n {
                    q[i] = rng.random_range(-3.0..3.0);
                    // Exact zeros and signed zeros too (rest, equilibrium starts).
                    dq[i] = match trial % 3 {
                        0 => 0.0,
                        1 => -0.0,
                        _ => rng.random_range(-4.0..4.0),
                    };
                }
                let tr = d.trig(&q);
                let (h, m) = d.bias_and_mass(&tr, &dq);
                let h_ref = d.inverse(&tr, &dq, &JointVector::zeros(), true);
                let m_ref = d.mass_matrix(&tr);
                assert_eq!(
                    bits(h.as_slice()),
                    bits(h_ref.as_slice()),
                    "h {h} vs {h_ref}"
                );
                assert_eq!(
                    bits(m.as_slice()),
                    bits(m_ref.as_slice()),
                    "M {m} vs {m_ref}"
                );
            }
        }
    }

    #[test]
    fn proper_accel_at_rest_is_minus_gravity() {
        let model = ChainModel::rehab_3link();
        let d = Dynamics::new(&model);
        let q = JointVector::new(0.3, -1.0, 0.5);
        let k = d.kinematics(
            &d.trig(&q),
            &JointVector::zeros(),
            &JointVector::zeros(),
            true,
        );
        // Link 1 at θ = 0.3: proper acceleration +g upward, projected on u⊥ and u.
        let a = k.point_proper_accel(0, 0.25);
        let g = hodo_model::STANDARD_GRAVITY;
        assert!((a[0] - g * 0.3f64.cos()).abs() < 1e-12);
        assert!((a[1] - g * 0.3f64.sin()).abs() < 1e-12);
    }
}
