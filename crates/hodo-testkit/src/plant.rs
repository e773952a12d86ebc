//! Plant simulation shared by the force and assist tests: the planar chain of `hodo-model`
//! with a time-varying point-mass payload `m(t)` at the end effector, an external Cartesian
//! force `F(t)` on the load, optional joint friction (not known to the estimators), integrated
//! with classical RK4 at the control period with the torque held (zero-order hold).
//!
//! Friction: `τ_f = a q̇ + b·tanh(q̇/ε)` per joint: the paper's set-valued `a q̇ + b Sign(q̇)`
//! (eq. 53–54) regularised with `ε = 1e-3 rad/s` so that a fixed-step integrator can handle the
//! stick phase (the regularisation time constant, inertia/(b/ε) ≥ 1 ms, is ≥ 10 steps).
//!
//! With it, the glue of the tests' closed loops: [`assist_torques`].

use hodo_force::{AssistTorques, RobustOutput};
use hodo_model::{ChainModel, JointVector};
use nalgebra::Vector2;

/// Joint friction `τ_f = a q̇ + b·tanh(q̇/ε)` (module doc).
#[derive(Debug)]
pub struct Friction {
    pub viscous_nms: f64,
    pub coulomb_nm: f64,
    pub eps_rad_s: f64,
}

impl Friction {
    pub fn paper() -> Self {
        Self {
            viscous_nms: 5.0,
            coulomb_nm: 2.0,
            eps_rad_s: 1e-3,
        }
    }
    pub fn torque(&self, dq: &JointVector, n: usize) -> JointVector {
        let mut f = JointVector::zeros();
        for i in 0..n {
            f[i] = self.viscous_nms * dq[i] + self.coulomb_nm * (dq[i] / self.eps_rad_s).tanh();
        }
        f
    }
}

/// The simulated chain with its state and optional friction.
#[derive(Debug)]
pub struct Plant {
    pub model: ChainModel,
    pub q: JointVector,
    pub dq: JointVector,
    pub t_s: f64,
    pub friction: Option<Friction>,
}

impl Plant {
    pub fn new(model: ChainModel, q0: JointVector) -> Self {
        Self {
            model: model.with_payload_kg(0.0),
            q: q0,
            dq: JointVector::zeros(),
            t_s: 0.0,
            friction: None,
        }
    }

    pub fn accel(
        &self,
        q: &JointVector,
        dq: &JointVector,
        tau: &JointVector,
        f: [f64; 2],
        m: f64,
    ) -> JointVector {
        let mm = self.model.with_payload_kg(m);
        let mut total = tau + mm.jacobian(q).transpose() * Vector2::new(f[0], f[1]);
        if let Some(fr) = &self.friction {
            total -= fr.torque(dq, mm.joints());
        }
        mm.forward_dynamics(q, dq, &total, false)
            .expect("finite plant state")
    }

    /// Advance one step of `dt` with torque `tau` held; `force(t)` and `mass(t)` are sampled at
    /// the RK4 stages.
    pub fn step(
        &mut self,
        dt: f64,
        tau: &JointVector,
        force: &dyn Fn(f64) -> [f64; 2],
        mass: &dyn Fn(f64) -> f64,
    ) {
        let t = self.t_s;
        let (q, v) = (self.q, self.dq);
        let k1v = self.accel(&q, &v, tau, force(t), mass(t));
        let k1q = v;
        let (q2, v2) = (q + k1q * (dt / 2.0), v + k1v * (dt / 2.0));
        let k2v = self.accel(&q2, &v2, tau, force(t + dt / 2.0), mass(t + dt / 2.0));
        let k2q = v2;
        let (q3, v3) = (q + k2q * (dt / 2.0), v + k2v * (dt / 2.0));
        let k3v = self.accel(&q3, &v3, tau, force(t + dt / 2.0), mass(t + dt / 2.0));
        let k3q = v3;
        let (q4, v4) = (q + k3q * dt, v + k3v * dt);
        let k4v = self.accel(&q4, &v4, tau, force(t + dt), mass(t + dt));
        let k4q = v4;
        self.q = q + (k1q + k2q * 2.0 + k3q * 2.0 + k4q) * (dt / 6.0);
        self.dq = v + (k1v + k2v * 2.0 + k3v * 2.0 + k4v) * (dt / 6.0);
        self.t_s = t + dt;
    }

    pub fn end_effector(&self) -> [f64; 2] {
        self.model.end_effector(&self.q)
    }
}

/// `F = (10 cos 2πt, 10 sin 2πt)` N (Lichiardopol et al., Sec. 5.1.2); `sup|Ḟ| = 20π` N/s per axis.
pub fn rotating_force(t: f64) -> [f64; 2] {
    let w = 2.0 * std::f64::consts::PI;
    [10.0 * (w * t).cos(), 10.0 * (w * t).sin()]
}

/// `m(t) = 40 e^{−t/2} + 10` kg (Fig. 9).
pub fn mass_exponential(t: f64) -> f64 {
    40.0 * (-t / 2.0).exp() + 10.0
}

/// The sawtooth of Fig. 10 between 10 and 50 kg with period 0.5 s. The printed formula,
/// `20(2(t/0.5 − ⌊t/0.5 − 0.5⌋) + 1) + 10`, evaluates outside [10, 50] (70 kg at t = 0), so it
/// is read as the standard sawtooth `30 + 40 (t/0.5 − ⌊t/0.5 + 0.5⌋)` that matches the stated
/// bounds `[M_min, M_max] = [10, 50]` kg and the 0.5 s period.
pub fn mass_sawtooth(t: f64) -> f64 {
    let x = t / 0.5;
    30.0 + 40.0 * (x - (x + 0.5).floor())
}

/// The assist's torques from every torque of the robust estimator's output of the same cycle.
pub fn assist_torques(out: &RobustOutput) -> AssistTorques {
    AssistTorques {
        valid: out.valid,
        tau_lin_nm: out.tau_lin_nm,
        control_nm: out.control_torque_nm,
        estimate_nm: out.estimate_torque_nm,
    }
}

/// Uniform quantiser with step `quantum`.
pub fn quantise(x: f64, quantum: f64) -> f64 {
    (x / quantum).round() * quantum
}
