//! The simulated plant: a planar chain (the same [`ChainModel`] parameters as the gateway's
//! core) with series-elastic joints, a joint-space trajectory controller, and a fixed-step RK4
//! integrator.
//!
//! # Continuous model (per joint `i`, SI units)
//! Link side (eq. 1 of paper 000, with the elastic torque as the joint torque):
//! ```text
//!   M(q) q̈ + C(q, q̇) q̇ + g(q) + τ_f(q̇) = τ_s + τ_ext            (q̈ then gets + d)
//!   τ_s   = k_s ⊙ (θ_m − q) − τ_0                                  (elastic torque, N·m)
//!   τ_ext = τ_h + Jᵀ(q) F                                          (human joint torques + end-effector force)
//!   q̈    ← q̈ + d(t)                                                (lumped disturbance, rad/s²)
//! ```
//! Motor side (reflected to the spring input, i.e. after the gear):
//! ```text
//!   B θ̈_m + D θ̇_m + F_c s(θ̇_m) = τ_m − τ_s
//! ```
//! `τ_f = b ⊙ q̇ + f_c ⊙ s(q̇)` uses the link friction of the true [`ChainModel`]; the
//! Coulomb sign is smoothed, `s(v) = v/(|v| + ε)` with `ε = 0.01 rad/s`, so that RK4 sees a
//! Lipschitz right-hand side.
//! Positive `τ_s` drives `q` positive. The disturbance `d` is added directly to the link
//! acceleration, as the paper adds it to the lumped disturbance `w` (eq. 6); it is *not* part of
//! the truth `tau_ext`.
//!
//! # Dynamics evaluation
//! `M` and the bias `h = C q̇ + g` are computed with a planar recursive Newton–Euler pass
//! ([`Dynamics::inverse`]) on the true [`ChainModel`]'s parameters: `h = RNEA(q, q̇, 0)` and
//! column `k` of `M` is `RNEA(q, 0, e_k)` without gravity. A unit test checks both against
//! [`ChainModel::mass_matrix`], [`ChainModel::coriolis`] and [`ChainModel::gravity_torque`].
//!
//! # Controller
//! Computed-torque outer loop on the nominal model (what the robot's own controller knows), run
//! once per 1 kHz sample and held; the inner motor loop runs at every internal step (the drive),
//! held over one RK4 step:
//! ```text
//!   τ_d = M̂(q) (q̈_d + K_p,q (q_d − q) + K_d,q (q̇_d − q̇)) + ĥ(q, q̇)        (desired elastic torque)
//!   θ_m,d = q + (τ_d + τ_0) / k_s                                          (spring deflection target)
//!   τ_m = τ_d + K_p,m (θ_m,d − θ_m) + K_d,m (q̇ − θ̇_m) + τ_assist
//! ```
//! with `K_p,q = ω_q²`, `K_d,q = 2 ζ_q ω_q` (per unit inertia) and motor gains
//! `K_p,m = B ω_m²`, `K_d,m = 2 ζ_m √((k_s + K_p,m) B)`.
//!
//! # Discretisation
//! Classic fixed-step RK4 at `internal_hz` (default 10 kHz, 10 sub-steps per 1 kHz sample); the
//! controller, external inputs and disturbance are held constant over each RK4 step (ZOH).

use hodo_estimation::model::{ChainModel, JointVector, MAX_JOINTS};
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
    viscous: [f64; MAX_JOINTS],
    coulomb: [f64; MAX_JOINTS],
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
        let a = self.joint_acc[i] + self.alpha[i] * r_m * u_perp(th) - self.omega[i] * self.omega[i] * r_m * u(th);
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
    pub fn kinematics(&self, trig: &Trig, dq: &JointVector, ddq: &JointVector, with_gravity: bool) -> Kinematics {
        let mut k = Kinematics::default();
        let (mut om, mut al) = (0.0, 0.0);
        let mut a = if with_gravity { -self.gravity } else { Vector2::zeros() };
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
    pub fn inverse(&self, trig: &Trig, dq: &JointVector, ddq: &JointVector, with_gravity: bool) -> JointVector {
        let k = self.kinematics(trig, dq, ddq, with_gravity);
        let n = self.n;
        let mut tau = JointVector::zeros();
        // Force that link i+1 (or the payload) exerts back on link i, at joint i+1, and moment.
        let last = n - 1;
        let ul = trig.u[last];
        let pl = Vector2::new(-ul.y, ul.x);
        let a_end = k.joint_acc[last] + k.alpha[last] * self.len[last] * pl - k.omega[last] * k.omega[last] * self.len[last] * ul;
        let mut f_next = self.payload_kg * a_end;
        let mut n_next = 0.0;
        for i in (0..n).rev() {
            let ui = trig.u[i];
            let pi = Vector2::new(-ui.y, ui.x);
            let a_c = k.joint_acc[i] + k.alpha[i] * self.com[i] * pi - k.omega[i] * k.omega[i] * self.com[i] * ui;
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
    fn bias_and_mass_n<const N: usize>(&self, trig: &Trig, dq: &JointVector) -> (JointVector, Matrix3<f64>) {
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

/// Series-elastic actuator and controller parameters (per joint; entries `≥ n` ignored).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SeaParams {
    /// Spring stiffness k_s (N·m/rad).
    pub stiffness_nm_per_rad: [f64; MAX_JOINTS],
    /// Zero-torque offset τ_0 (N·m).
    pub torque_offset_nm: [f64; MAX_JOINTS],
    /// Motor inertia reflected to the spring input B (kg·m²).
    pub motor_inertia_kgm2: [f64; MAX_JOINTS],
    /// Motor viscous damping D (N·m·s/rad).
    pub motor_damping_nms: [f64; MAX_JOINTS],
    /// Motor Coulomb friction F_c (N·m).
    pub motor_coulomb_nm: [f64; MAX_JOINTS],
    /// Gear ratio N (motor encoder angle = N θ_m).
    pub gear_ratio: [f64; MAX_JOINTS],
}

/// Controller gains.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ControllerParams {
    /// Whether the drive is on (false: τ_m = assist torque only).
    pub enabled: bool,
    /// Link loop natural frequency ω_q (rad/s).
    pub link_omega_radps: f64,
    /// Link loop damping ratio.
    pub link_zeta: f64,
    /// Motor loop natural frequency ω_m (rad/s).
    pub motor_omega_radps: f64,
    /// Motor loop damping ratio.
    pub motor_zeta: f64,
}

/// Plant state: link and motor angles and rates.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct PlantState {
    /// Link angles q (rad).
    pub q: JointVector,
    /// Link rates (rad/s).
    pub dq: JointVector,
    /// Motor-side (spring input) angles θ_m (rad).
    pub theta_m: JointVector,
    /// Motor rates (rad/s).
    pub dtheta_m: JointVector,
}

impl PlantState {
    fn axpy(&self, h: f64, d: &PlantState) -> PlantState {
        PlantState {
            q: self.q + h * d.q,
            dq: self.dq + h * d.dq,
            theta_m: self.theta_m + h * d.theta_m,
            dtheta_m: self.dtheta_m + h * d.dtheta_m,
        }
    }
}

/// Inputs held over one integration step.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct PlantInputs {
    /// Motor torque τ_m (N·m).
    pub motor_torque_nm: JointVector,
    /// External joint torque τ_ext (N·m), including Jᵀ F.
    pub tau_ext_nm: JointVector,
    /// Lumped disturbance d added to q̈ (rad/s²).
    pub disturbance_radps2: JointVector,
}

/// The plant: true dynamics plus SEA.
#[derive(Debug, Clone, Copy)]
pub struct Plant {
    /// True rigid-body dynamics (payload updated by the scenario each sample).
    pub dynamics: Dynamics,
    /// SEA parameters.
    pub sea: SeaParams,
}

impl Plant {
    /// Elastic joint torque τ_s = k_s (θ_m − q) − τ_0.
    pub fn elastic_torque(&self, s: &PlantState) -> JointVector {
        let mut t = JointVector::zeros();
        for i in 0..self.dynamics.joints() {
            t[i] = self.sea.stiffness_nm_per_rad[i] * (s.theta_m[i] - s.q[i]) - self.sea.torque_offset_nm[i];
        }
        t
    }

    /// Link acceleration q̈ (including d) for state and inputs.
    pub fn link_accel(&self, s: &PlantState, inp: &PlantInputs) -> JointVector {
        self.link_accel_trig(&self.dynamics.trig(&s.q), s, inp)
    }

    /// As [`Plant::link_accel`] with the trig of `s.q` precomputed.
    pub fn link_accel_trig(&self, trig: &Trig, s: &PlantState, inp: &PlantInputs) -> JointVector {
        match self.dynamics.joints() {
            1 => self.link_accel_n::<1>(trig, s, inp, &self.elastic_torque_n::<1>(s)),
            2 => self.link_accel_n::<2>(trig, s, inp, &self.elastic_torque_n::<2>(s)),
            _ => self.link_accel_n::<3>(trig, s, inp, &self.elastic_torque_n::<3>(s)),
        }
    }

    /// [`Plant::elastic_torque`] for a chain of `N` joints (loops unrolled).
    #[inline(always)]
    fn elastic_torque_n<const N: usize>(&self, s: &PlantState) -> JointVector {
        let mut t = JointVector::zeros();
        for i in 0..N {
            t[i] = self.sea.stiffness_nm_per_rad[i] * (s.theta_m[i] - s.q[i]) - self.sea.torque_offset_nm[i];
        }
        t
    }

    /// [`Plant::link_accel_trig`] for `N` joints given `τ_s`: the same operations in the same
    /// order, monomorphised so the per-joint loops unroll.
    #[inline(always)]
    fn link_accel_n<const N: usize>(&self, trig: &Trig, s: &PlantState, inp: &PlantInputs, tau_s: &JointVector) -> JointVector {
        let d = &self.dynamics;
        let (h, m) = d.bias_and_mass_n::<N>(trig, &s.dq);
        let mut fric = JointVector::zeros();
        for i in 0..N {
            fric[i] = d.viscous[i] * s.dq[i] + d.coulomb[i] * smooth_sign(s.dq[i]);
        }
        let rhs = tau_s + inp.tau_ext_nm - h - fric;
        let mut a = solve_spd(&m, &rhs).unwrap_or_else(JointVector::zeros);
        for i in 0..N {
            a[i] += inp.disturbance_radps2[i];
        }
        for i in N..MAX_JOINTS {
            a[i] = 0.0;
        }
        a
    }

    /// State derivative.
    pub fn derivative(&self, s: &PlantState, inp: &PlantInputs) -> PlantState {
        self.derivative_trig(&self.dynamics.trig(&s.q), s, inp)
    }

    /// State derivative with the trig of `s.q` precomputed.
    pub fn derivative_trig(&self, trig: &Trig, s: &PlantState, inp: &PlantInputs) -> PlantState {
        match self.dynamics.joints() {
            1 => self.derivative_n::<1>(trig, s, inp),
            2 => self.derivative_n::<2>(trig, s, inp),
            _ => self.derivative_n::<3>(trig, s, inp),
        }
    }

    #[inline(always)]
    fn derivative_n<const N: usize>(&self, trig: &Trig, s: &PlantState, inp: &PlantInputs) -> PlantState {
        let tau_s = self.elastic_torque_n::<N>(s);
        let ddq = self.link_accel_n::<N>(trig, s, inp, &tau_s);
        let mut ddm = JointVector::zeros();
        for i in 0..N {
            let fr = self.sea.motor_damping_nms[i] * s.dtheta_m[i]
                + self.sea.motor_coulomb_nm[i] * smooth_sign(s.dtheta_m[i]);
            ddm[i] = (inp.motor_torque_nm[i] - tau_s[i] - fr) / self.sea.motor_inertia_kgm2[i];
        }
        PlantState { q: s.dq, dq: ddq, theta_m: s.dtheta_m, dtheta_m: ddm }
    }

    /// One classic RK4 step of `h` seconds with inputs held.
    pub fn rk4(&self, s: &PlantState, inp: &PlantInputs, h: f64) -> PlantState {
        let k1 = self.derivative(s, inp);
        self.rk4_with_k1(s, &k1, inp, h)
    }

    /// RK4 step given the derivative at the start of the step.
    pub fn rk4_with_k1(&self, s: &PlantState, k1: &PlantState, inp: &PlantInputs, h: f64) -> PlantState {
        let k1 = *k1;
        let k2 = self.derivative(&s.axpy(0.5 * h, &k1), inp);
        let k3 = self.derivative(&s.axpy(0.5 * h, &k2), inp);
        let k4 = self.derivative(&s.axpy(h, &k3), inp);
        PlantState {
            q: s.q + h / 6.0 * (k1.q + 2.0 * k2.q + 2.0 * k3.q + k4.q),
            dq: s.dq + h / 6.0 * (k1.dq + 2.0 * k2.dq + 2.0 * k3.dq + k4.dq),
            theta_m: s.theta_m + h / 6.0 * (k1.theta_m + 2.0 * k2.theta_m + 2.0 * k3.theta_m + k4.theta_m),
            dtheta_m: s.dtheta_m + h / 6.0 * (k1.dtheta_m + 2.0 * k2.dtheta_m + 2.0 * k3.dtheta_m + k4.dtheta_m),
        }
    }

    /// Static equilibrium state at `q` with zero velocity: motor angle so that the spring holds
    /// gravity plus the given external torque.
    pub fn equilibrium(&self, q: &JointVector, tau_ext: &JointVector) -> PlantState {
        let g = self.dynamics.inverse(&self.dynamics.trig(q), &JointVector::zeros(), &JointVector::zeros(), true);
        let mut th = *q;
        for i in 0..self.dynamics.joints() {
            th[i] = q[i] + (g[i] - tau_ext[i] + self.sea.torque_offset_nm[i]) / self.sea.stiffness_nm_per_rad[i];
        }
        PlantState { q: *q, dq: JointVector::zeros(), theta_m: th, dtheta_m: JointVector::zeros() }
    }
}

/// The drive's controller (nominal model, immutable gains).
#[derive(Debug, Clone, Copy)]
pub struct Controller {
    /// Nominal dynamics the controller uses.
    pub nominal: Dynamics,
    /// Gains.
    pub params: ControllerParams,
    /// SEA parameters the controller assumes (equal to the plant's).
    pub sea: SeaParams,
}

impl Controller {
    /// Outer (link) loop: the desired elastic torque `τ_d` for the state and the desired
    /// trajectory point. Run once per 1 kHz sample, as the robot's joint controller.
    pub fn desired_torque(&self, trig: &Trig, s: &PlantState, qd: &JointVector, dqd: &JointVector, ddqd: &JointVector) -> JointVector {
        let n = self.nominal.joints();
        if !self.params.enabled {
            return JointVector::zeros();
        }
        let p = &self.params;
        let kp = p.link_omega_radps * p.link_omega_radps;
        let kd = 2.0 * p.link_zeta * p.link_omega_radps;
        let mut a_ref = JointVector::zeros();
        for i in 0..n {
            a_ref[i] = ddqd[i] + kp * (qd[i] - s.q[i]) + kd * (dqd[i] - s.dq[i]);
        }
        let m = self.nominal.mass_matrix(trig);
        let h = self.nominal.inverse(trig, &s.dq, &JointVector::zeros(), true);
        m * a_ref + h + self.nominal.friction(&s.dq)
    }

    /// Inner (motor) loop: the motor torque that makes the spring deliver `tau_d`. Run at the
    /// drive rate (every internal step).
    pub fn motor_torque(&self, s: &PlantState, tau_d: &JointVector) -> JointVector {
        let mut tau_m = JointVector::zeros();
        if !self.params.enabled {
            return tau_m;
        }
        let p = &self.params;
        for i in 0..self.nominal.joints() {
            let k_s = self.sea.stiffness_nm_per_rad[i];
            let b = self.sea.motor_inertia_kgm2[i];
            let kpm = b * p.motor_omega_radps * p.motor_omega_radps;
            let kdm = 2.0 * p.motor_zeta * ((k_s + kpm) * b).sqrt();
            let th_d = s.q[i] + (tau_d[i] + self.sea.torque_offset_nm[i]) / k_s;
            tau_m[i] = tau_d[i] + kpm * (th_d - s.theta_m[i]) + kdm * (s.dq[i] - s.dtheta_m[i])
                + self.sea.motor_damping_nms[i] * s.dtheta_m[i];
        }
        tau_m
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
                let reference = model.mass_matrix(&q) * ddq + model.coriolis(&q, &dq) * dq + model.gravity_torque(&q);
                let tr = d.trig(&q);
                let ours = d.inverse(&tr, &dq, &ddq, true);
                assert!((reference - ours).abs().max() < 1e-9 * (1.0 + reference.abs().max()), "{reference} vs {ours}");
                let mm = d.mass_matrix(&tr);
                assert!((mm - model.mass_matrix(&q)).abs().max() < 1e-10);
                // The L D Lᵀ solve agrees with nalgebra's Cholesky.
                let x = solve_spd(&mm, &reference).expect("spd");
                let x_ref = mm.cholesky().expect("spd").solve(&reference);
                assert!((x - x_ref).abs().max() < 1e-9 * (1.0 + x_ref.abs().max()), "{x} vs {x_ref}");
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
                assert_eq!(bits(h.as_slice()), bits(h_ref.as_slice()), "h {h} vs {h_ref}");
                assert_eq!(bits(m.as_slice()), bits(m_ref.as_slice()), "M {m} vs {m_ref}");
            }
        }
    }

    #[test]
    fn proper_accel_at_rest_is_minus_gravity() {
        let model = ChainModel::rehab_3link();
        let d = Dynamics::new(&model);
        let q = JointVector::new(0.3, -1.0, 0.5);
        let k = d.kinematics(&d.trig(&q), &JointVector::zeros(), &JointVector::zeros(), true);
        // Link 1 at θ = 0.3: proper acceleration +g upward, projected on u⊥ and u.
        let a = k.point_proper_accel(0, 0.25);
        let g = hodo_estimation::model::STANDARD_GRAVITY;
        assert!((a[0] - g * 0.3f64.cos()).abs() < 1e-12);
        assert!((a[1] - g * 0.3f64.sin()).abs() < 1e-12);
    }
}
