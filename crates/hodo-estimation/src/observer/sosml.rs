//! SOSML-based joint acceleration estimator (J. Zhang, P. Nie, Y. Chen, B. Zhang, "A Joint
//! Acceleration Estimation Method Based on a High-Order Disturbance Observer", eq. 7–12), one
//! joint. This is the HODO with `u₃ = 0` (Sec. IV-A) and without external-torque compensation.
//!
//! # Continuous equations
//! `x₁ = q̇` (rad/s), `x₂ = w` the lumped disturbance (rad/s²), `e₁ = x₁ − x̂₁`:
//!
//! ```text
//! x̂₁' = f + x̂₂ + u₁      u₁ = K₁|e₁|^½ sgn e₁ + K₂ e₁              (eq. 10–11)
//! x̂₂' = u₂               u₂ = K₃ sgn e₁ + K₄ e₁
//! f   = [M̂⁻¹ (τ − Ĉ q̇ − ĝ − τ̂_f)]_i                               (eq. 8)
//! ```
//!
//! The acceleration estimate is `q̈̂ = x̂₁' = f + x̂₂ + u₁`; `x̂₂` observes `w`.
//!
//! # Discrete form
//! Implicit Euler with the set-valued sign, closed form (see [`super`]): `x̂₂⁺ = x̂₂ + h u₂⁺`,
//! `x̂₁⁺ = x̂₁ + h (f + x̂₂⁺ + u₁⁺)`, no numerical chattering.
//!
//! Units: `K₁` (rad^½ s^-3/2), `K₂` (1/s), `K₃` (rad/s³), `K₄` (1/s²).

use super::{positive, GainError, StaCore, StaState};

/// Validated SOSML gains and step for one joint.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SosmlParams {
    core: StaCore,
}

impl SosmlParams {
    /// Validate gains `[K1..K4]` (all finite and > 0) and the step `dt_s` (s).
    pub fn new(k: [f64; 4], dt_s: f64) -> Result<Self, GainError> {
        const NAMES: [&str; 4] = ["k1", "k2", "k3", "k4"];
        for (name, &v) in NAMES.iter().zip(&k) {
            positive(name, v)?;
        }
        positive("dt_s", dt_s)?;
        Ok(Self {
            core: StaCore::new([k[0], k[1], k[2], k[3], 0.0, 0.0], dt_s),
        })
    }
    /// The gains `[K1..K4]`.
    pub fn gains(&self) -> [f64; 4] {
        [
            self.core.k[0],
            self.core.k[1],
            self.core.k[2],
            self.core.k[3],
        ]
    }
}

/// SOSML state of one joint. Reset = [`SosmlState::new`].
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct SosmlState {
    /// `x̂₁, x̂₂` (`x̂₃` stays 0).
    pub x: StaState,
}

/// Output of one SOSML step.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct SosmlOutput {
    /// `q̈̂ = f + x̂₂ + u₁` (rad/s²).
    pub accel_rad_s2: f64,
    /// `x̂₂`: observed lumped disturbance (rad/s²).
    pub disturbance_rad_s2: f64,
    /// `x̂₁` (rad/s).
    pub velocity_rad_s: f64,
}

impl SosmlState {
    /// A state starting at velocity `dq_rad_s` with a zero disturbance estimate.
    pub fn new(dq_rad_s: f64) -> Self {
        Self {
            x: StaState {
                x1: dq_rad_s,
                x2: 0.0,
                x3: 0.0,
            },
        }
    }
    /// One step with the measured velocity and the nominal term `f` (rad/s²).
    #[inline]
    pub fn step(&mut self, p: &SosmlParams, dq_rad_s: f64, f: f64) -> SosmlOutput {
        let s = self.x.step(&p.core, dq_rad_s, f);
        SosmlOutput {
            accel_rad_s2: s.dx1,
            disturbance_rad_s2: self.x.x2,
            velocity_rad_s: self.x.x1,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn gains_are_kept_and_validated() {
        let p = SosmlParams::new([1.0, 450.0, 5.0, 2.0e4], 1e-3).unwrap();
        assert_eq!(p.gains(), [1.0, 450.0, 5.0, 2.0e4]);
        assert_eq!(
            SosmlParams::new([1.0, 450.0, -5.0, 2.0e4], 1e-3)
                .unwrap_err()
                .name,
            "k3"
        );
    }

    /// A constant disturbance `w = 3 rad/s²` on top of the model term `f = 1 rad/s²`, velocity
    /// measured exactly: the acceleration estimate `f + x̂₂ + u₁` locks onto `f + w` and `x̂₂`
    /// onto `w` (exact sliding of the implicit discretization).
    #[test]
    fn acceleration_locks_onto_model_plus_disturbance() {
        let p = SosmlParams::new([1.0, 450.0, 5.0, 2.0e4], 1e-3).unwrap();
        let mut st = SosmlState::new(0.2);
        let mut out = SosmlOutput::default();
        for k in 1..=3000 {
            out = st.step(&p, 0.2 + 4.0 * k as f64 * 1e-3, 1.0);
        }
        assert!((out.accel_rad_s2 - 4.0).abs() < 1e-6, "{out:?}");
        assert!((st.x.x2 - 3.0).abs() < 1e-6, "{st:?}");
    }
}
