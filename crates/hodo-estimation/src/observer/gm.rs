//! Generalized-momentum external-torque observer (J. Zhang, P. Nie, Y. Chen, B. Zhang, "A Joint
//! Acceleration Estimation Method Based on a High-Order Disturbance Observer", eq. 14–18; De Luca &
//! Mattone), one joint.
//!
//! # Continuous equations
//! `p = M̂ q̇` (N·m·s, this joint's component), `ṗ = τ + τ_ext + Ĉᵀq̇ − ĝ` (eq. 16, with the
//! nominal friction `τ̂_f` subtracted when the estimator models it):
//!
//! ```text
//! r = K_m (p − ∫₀ᵗ (τ + Ĉᵀq̇ − ĝ − τ̂_f + r) ds − p(0))        (eq. 17)
//! ṙ = K_m (τ_ext − r)                                         (eq. 18)
//! τ̂_ext = r                                                   (N·m)
//! ```
//!
//! so `r` is `τ_ext` through a first-order low-pass of corner `K_m / 2π` Hz. Sign: `τ_ext` acts
//! like `τ` (positive drives `q` positive).
//!
//! # Discrete form (backward Euler in `r`, unconditionally stable)
//! With `F = τ + Ĉᵀq̇ − ĝ − τ̂_f` and `I` the integral:
//!
//! ```text
//! r[k] = K_m (p[k] − p(0) − I[k−1] − h F[k]) / (1 + h K_m)
//! I[k] = I[k−1] + h (F[k] + r[k])
//! ```
//!
//! which is `r[k] = K_m (p[k] − p(0) − I[k])`, eq. 17 with the integral's last rectangle taken at
//! the new sample. Units: `K_m` (1/s).

use super::{positive, GainError};

/// Validated GM gain and step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GmParams {
    /// `K_m` (1/s).
    pub km_per_s: f64,
    /// Step (s).
    pub dt_s: f64,
}

impl GmParams {
    /// Validate `K_m > 0` and `dt_s > 0`.
    pub fn new(km_per_s: f64, dt_s: f64) -> Result<Self, GainError> {
        Ok(Self {
            km_per_s: positive("km", km_per_s)?,
            dt_s: positive("dt_s", dt_s)?,
        })
    }
}

/// GM state of one joint. Reset = [`GmState::default`]; the first step sets `p(0)`.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct GmState {
    started: bool,
    p0: f64,
    integral: f64,
    r: f64,
}

impl GmState {
    /// One step with the measured momentum `p_nms` and `f_nm = τ + Ĉᵀq̇ − ĝ − τ̂_f`; returns
    /// `r = τ̂_ext` (N·m).
    #[inline]
    pub fn step(&mut self, p: &GmParams, p_nms: f64, f_nm: f64) -> f64 {
        if !self.started {
            self.started = true;
            self.p0 = p_nms;
            self.integral = 0.0;
            self.r = 0.0;
            return 0.0;
        }
        let h = p.dt_s;
        let km = p.km_per_s;
        self.r = km * (p_nms - self.p0 - self.integral - h * f_nm) / (1.0 + h * km);
        self.integral += h * (f_nm + self.r);
        self.r
    }
    /// Restart the integral at momentum `p_nms` keeping the current estimate `r` (used after an
    /// input outage, when the momentum changed while the integral was frozen): `p(0)` is moved so
    /// that `r = K_m (p − p(0) − I)` holds with the held `r`.
    pub fn restart_keep_estimate(&mut self, p: &GmParams, p_nms: f64) {
        if self.started {
            self.p0 = p_nms - self.integral - self.r / p.km_per_s;
        }
    }
    /// Current estimate (N·m).
    pub fn ext_torque_nm(&self) -> f64 {
        self.r
    }
    /// Whether the state is finite.
    pub fn is_finite(&self) -> bool {
        self.p0.is_finite() && self.integral.is_finite() && self.r.is_finite()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn step_response_is_first_order() {
        // Constant external torque 2 N·m on a free unit inertia: p = 2 t, F = 0.
        let p = GmParams::new(50.0, 1e-3).unwrap();
        let mut st = GmState::default();
        let mut r = 0.0;
        for k in 0..=100 {
            r = st.step(&p, 2.0 * k as f64 * 1e-3, 0.0);
        }
        // After 0.1 s = 5 time constants: 2 (1 − e^-5) within the backward-Euler error.
        assert!((r - 2.0 * (1.0 - (-5.0f64).exp())).abs() < 0.02, "r {r}");
        assert!(GmParams::new(0.0, 1e-3).is_err());
    }

    /// With `ṗ = F + τ_ext` sampled exactly (`p[k] = p(0) + k h (F + τ_ext)`), the discrete
    /// observer of the module doc is the backward-Euler first-order lag
    /// `r[k] = (r[k−1] + h K_m τ_ext) / (1 + h K_m)`, to rounding; the first step only sets
    /// `p(0)` and returns 0.
    #[test]
    fn discrete_observer_is_the_backward_euler_lag() {
        let (km, h) = (50.0, 1e-3);
        let p = GmParams::new(km, h).unwrap();
        let (p0, f, ext) = (0.7, 1.5, 2.0);
        let mut st = GmState::default();
        assert_eq!(st.step(&p, p0, f), 0.0);
        let mut want = 0.0;
        for k in 1..=300 {
            let r = st.step(&p, p0 + k as f64 * h * (f + ext), f);
            want = (want + h * km * ext) / (1.0 + h * km);
            assert!((r - want).abs() < 1e-12, "step {k}: r {r} vs {want}");
            assert_eq!(r, st.ext_torque_nm());
        }
        assert!(st.is_finite());
        for i in 0..3 {
            let mut bad = st;
            *[&mut bad.p0, &mut bad.integral, &mut bad.r][i] = f64::NAN;
            assert!(!bad.is_finite(), "{bad:?}");
        }
    }
}
