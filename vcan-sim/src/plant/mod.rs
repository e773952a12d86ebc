//! The simulated plant: a planar chain (the same [`ChainModel`](hodo_model::ChainModel) parameters as the gateway's
//! core) with series-elastic joints, a joint-space trajectory controller, and a fixed-step RK4
//! integrator.
//!
//! # Continuous model (per joint `i`, SI units)
//! Link side (eq. 1 of the HODO paper (J. Zhang, P. Nie, Y. Chen, B. Zhang, "A Joint Acceleration
//! Estimation Method Based on a High-Order Disturbance Observer"), with the elastic torque as the
//! joint torque):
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
//! `τ_f = b ⊙ q̇ + f_c ⊙ s(q̇)` uses the link friction of the true [`ChainModel`](hodo_model::ChainModel); the
//! Coulomb sign is smoothed, `s(v) = v/(|v| + ε)` with `ε = 0.01 rad/s`, so that RK4 sees a
//! Lipschitz right-hand side.
//! Positive `τ_s` drives `q` positive. The disturbance `d` is added directly to the link
//! acceleration, as the paper adds it to the lumped disturbance `w` (eq. 6); it is *not* part of
//! the truth `tau_ext`.
//!
//! # Dynamics evaluation
//! `M` and the bias `h = C q̇ + g` are computed with a planar recursive Newton–Euler pass
//! ([`Dynamics::inverse`]) on the true [`ChainModel`](hodo_model::ChainModel)'s parameters: `h = RNEA(q, q̇, 0)` and
//! column `k` of `M` is `RNEA(q, 0, e_k)` without gravity. A unit test checks both against
//! [`ChainModel::mass_matrix`](hodo_model::ChainModel::mass_matrix), [`ChainModel::coriolis`](hodo_model::ChainModel::coriolis) and [`ChainModel::gravity_torque`](hodo_model::ChainModel::gravity_torque).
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

mod dynamics;

pub use dynamics::{smooth_sign, solve_spd, Dynamics, Kinematics, Trig, COULOMB_EPS_RADPS};

use hodo_model::{JointVector, MAX_JOINTS};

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
            t[i] = self.sea.stiffness_nm_per_rad[i] * (s.theta_m[i] - s.q[i])
                - self.sea.torque_offset_nm[i];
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
            t[i] = self.sea.stiffness_nm_per_rad[i] * (s.theta_m[i] - s.q[i])
                - self.sea.torque_offset_nm[i];
        }
        t
    }

    /// [`Plant::link_accel_trig`] for `N` joints given `τ_s`: the same operations in the same
    /// order, monomorphised so the per-joint loops unroll.
    #[inline(always)]
    fn link_accel_n<const N: usize>(
        &self,
        trig: &Trig,
        s: &PlantState,
        inp: &PlantInputs,
        tau_s: &JointVector,
    ) -> JointVector {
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
    fn derivative_n<const N: usize>(
        &self,
        trig: &Trig,
        s: &PlantState,
        inp: &PlantInputs,
    ) -> PlantState {
        let tau_s = self.elastic_torque_n::<N>(s);
        let ddq = self.link_accel_n::<N>(trig, s, inp, &tau_s);
        let mut ddm = JointVector::zeros();
        for i in 0..N {
            let fr = self.sea.motor_damping_nms[i] * s.dtheta_m[i]
                + self.sea.motor_coulomb_nm[i] * smooth_sign(s.dtheta_m[i]);
            ddm[i] = (inp.motor_torque_nm[i] - tau_s[i] - fr) / self.sea.motor_inertia_kgm2[i];
        }
        PlantState {
            q: s.dq,
            dq: ddq,
            theta_m: s.dtheta_m,
            dtheta_m: ddm,
        }
    }

    /// One classic RK4 step of `h` seconds with inputs held.
    pub fn rk4(&self, s: &PlantState, inp: &PlantInputs, h: f64) -> PlantState {
        let k1 = self.derivative(s, inp);
        self.rk4_with_k1(s, &k1, inp, h)
    }

    /// RK4 step given the derivative at the start of the step.
    pub fn rk4_with_k1(
        &self,
        s: &PlantState,
        k1: &PlantState,
        inp: &PlantInputs,
        h: f64,
    ) -> PlantState {
        let k1 = *k1;
        let k2 = self.derivative(&s.axpy(0.5 * h, &k1), inp);
        let k3 = self.derivative(&s.axpy(0.5 * h, &k2), inp);
        let k4 = self.derivative(&s.axpy(h, &k3), inp);
        PlantState {
            q: s.q + h / 6.0 * (k1.q + 2.0 * k2.q + 2.0 * k3.q + k4.q),
            dq: s.dq + h / 6.0 * (k1.dq + 2.0 * k2.dq + 2.0 * k3.dq + k4.dq),
            theta_m: s.theta_m
                + h / 6.0 * (k1.theta_m + 2.0 * k2.theta_m + 2.0 * k3.theta_m + k4.theta_m),
            dtheta_m: s.dtheta_m
                + h / 6.0 * (k1.dtheta_m + 2.0 * k2.dtheta_m + 2.0 * k3.dtheta_m + k4.dtheta_m),
        }
    }

    /// Static equilibrium state at `q` with zero velocity: motor angle so that the spring holds
    /// gravity plus the given external torque.
    pub fn equilibrium(&self, q: &JointVector, tau_ext: &JointVector) -> PlantState {
        let g = self.dynamics.inverse(
            &self.dynamics.trig(q),
            &JointVector::zeros(),
            &JointVector::zeros(),
            true,
        );
        let mut th = *q;
        for i in 0..self.dynamics.joints() {
            th[i] = q[i]
                + (g[i] - tau_ext[i] + self.sea.torque_offset_nm[i])
                    / self.sea.stiffness_nm_per_rad[i];
        }
        PlantState {
            q: *q,
            dq: JointVector::zeros(),
            theta_m: th,
            dtheta_m: JointVector::zeros(),
        }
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
    pub fn desired_torque(
        &self,
        trig: &Trig,
        s: &PlantState,
        qd: &JointVector,
        dqd: &JointVector,
        ddqd: &JointVector,
    ) -> JointVector {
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
        let h = self
            .nominal
            .inverse(trig, &s.dq, &JointVector::zeros(), true);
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
            tau_m[i] = tau_d[i]
                + kpm * (th_d - s.theta_m[i])
                + kdm * (s.dq[i] - s.dtheta_m[i])
                + self.sea.motor_damping_nms[i] * s.dtheta_m[i];
        }
        tau_m
    }
}
