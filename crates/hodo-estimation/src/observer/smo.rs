//! Sliding-mode momentum observer, the comparison method of ref. \[19\] (Garofalo et al., ICRA
//! 2019), one joint.
//!
//! # Continuous equations
//! Generalized momentum `p = M̂ q̇` (N·m·s, the joint's component), `e = p̂ − p`:
//!
//! ```text
//! p̂' = τ + Ĉᵀq̇ − ĝ − τ̂_f + σ − T₁|e|^½ sgn e − T₂ e
//! σ'  = −S₁ sgn e − S₂ e
//! τ̂_ext = σ                                       (N·m)
//! q̈̂ = M̂⁻¹ (τ + σ − Ĉ q̇ − ĝ − τ̂_f)             (computed by the estimator: it couples joints)
//! ```
//!
//! # Discrete form
//! With `E = −e = p − p̂` this is exactly the shared super-twisting core of [`super`] with
//! `x̂₁ = p̂`, `x̂₂ = σ`, `f = τ + Ĉᵀq̇ − ĝ − τ̂_f` and gains `(T₁, T₂, S₁, S₂)`; it is discretized
//! the same way (implicit Euler, set-valued sign, closed form, no numerical chattering).
//!
//! Units: `T₁` (√(N·m·s)/s), `T₂` (1/s), `S₁` (N·m/s), `S₂` (1/s²).

use super::{positive, GainError, StaCore, StaState};

/// Validated SMO gains and step for one joint.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SmoParams {
    core: StaCore,
}

impl SmoParams {
    /// Validate gains `[T1, T2, S1, S2]` (finite, > 0) and `dt_s`.
    pub fn new(t1: f64, t2: f64, s1: f64, s2: f64, dt_s: f64) -> Result<Self, GainError> {
        positive("t1", t1)?;
        positive("t2", t2)?;
        positive("s1", s1)?;
        positive("s2", s2)?;
        positive("dt_s", dt_s)?;
        Ok(Self {
            core: StaCore::new([t1, t2, s1, s2, 0.0, 0.0], dt_s),
        })
    }
    /// `[T1, T2, S1, S2]`.
    pub fn gains(&self) -> [f64; 4] {
        [
            self.core.k[0],
            self.core.k[1],
            self.core.k[2],
            self.core.k[3],
        ]
    }
}

/// SMO state of one joint. Reset = [`SmoState::new`].
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct SmoState {
    /// `x̂₁ = p̂`, `x̂₂ = σ`.
    pub x: StaState,
}

impl SmoState {
    /// A state with `p̂ = p_nms` and `σ = 0`.
    pub fn new(p_nms: f64) -> Self {
        Self {
            x: StaState {
                x1: p_nms,
                x2: 0.0,
                x3: 0.0,
            },
        }
    }
    /// One step with the measured momentum `p_nms` and `f_nm = τ + Ĉᵀq̇ − ĝ − τ̂_f`;
    /// returns `σ = τ̂_ext` (N·m).
    #[inline]
    pub fn step(&mut self, p: &SmoParams, p_nms: f64, f_nm: f64) -> f64 {
        self.x.step(&p.core, p_nms, f_nm);
        self.x.x2
    }
    /// Current external-torque estimate `σ` (N·m).
    pub fn ext_torque_nm(&self) -> f64 {
        self.x.x2
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A constant external torque on a free unit inertia (`ṗ = F + τ_ext`, `F = 1.5 N·m`,
    /// `τ_ext = 2 N·m`): `σ` locks onto `τ_ext` (the core's exact sliding, see the module doc),
    /// and `step` and `ext_torque_nm` report the same `σ`.
    #[test]
    fn sigma_converges_to_a_constant_external_torque() {
        let p = SmoParams::new(2.0, 450.0, 10.0, 1.0e5, 1e-3).unwrap();
        assert_eq!(p.gains(), [2.0, 450.0, 10.0, 1.0e5]);
        let mut st = SmoState::new(0.3);
        let mut sigma = 0.0;
        for k in 1..=2000 {
            let p_nms = 0.3 + 3.5 * k as f64 * 1e-3;
            sigma = st.step(&p, p_nms, 1.5);
            assert_eq!(sigma, st.ext_torque_nm());
        }
        assert!((sigma - 2.0).abs() < 1e-6, "σ {sigma}");
    }
}
