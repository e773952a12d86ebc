//! Per-joint observers of the HODO paper (J. Zhang, P. Nie, Y. Chen, B. Zhang, "A Joint
//! Acceleration Estimation Method Based on a High-Order Disturbance Observer"): the
//! generalized-momentum external-torque observer ([`gm`], eq. 14–18), the SOSML acceleration
//! estimator ([`sosml`], eq. 7–11), the high-order disturbance observer ([`hodo`], eq. 19–23) and
//! the sliding-mode momentum observer baseline of ref. \[19\] ([`smo`]).
//!
//! Every observer here is **scalar** (one joint); the coupling between joints enters only through
//! the nominal-model terms (`f`, `f*`, `τ + Cᵀq̇ − g`) that the caller (the per-cycle estimator)
//! computes from `M̂, Ĉ, ĝ` once per cycle and passes in. Config and state are apart: each
//! observer has an immutable, validated `…Params` (gains and `dt_s`, with precomputed constants)
//! and a `Copy` `…State`; reset = a fresh state.
//!
//! # Discretization of the sliding-mode observers (shared by SOSML, HODO and the SMO)
//! All three are instances of the same 3-state super-twisting-like structure (with `k5 = k6 = 0`
//! for the second-order ones). With `x₁` the measured quantity, `e₁ = x₁ − x̂₁` and
//! `v = sgn(e₁)`:
//!
//! ```text
//! x̂₁' = f + x̂₂ + u₁,   u₁ = k₁|e₁|^½ v + k₂ e₁
//! x̂₂' = x̂₃ + u₂,       u₂ = k₃ v + k₄ e₁
//! x̂₃' = u₃,            u₃ = k₅ v + k₆ e₁
//! ```
//!
//! It is discretized by **implicit (backward) Euler with the set-valued sign**
//! `v ∈ Sgn(e₁⁺)` (`Sgn(0) = [−1, 1]`), step `h = dt_s`, all corrections evaluated at the new
//! error `e₁⁺ = x₁[k+1] − x̂₁[k+1]`:
//!
//! ```text
//! x̂₃⁺ = x̂₃ + h u₃⁺
//! x̂₂⁺ = x̂₂ + h (x̂₃⁺ + u₂⁺)
//! x̂₁⁺ = x̂₁ + h (f[k+1] + x̂₂⁺ + u₁⁺)
//! ```
//!
//! Substituting gives one scalar equation in `e₁⁺` with the known prediction error
//! `s = x₁[k+1] − (x̂₁ + h (f + x̂₂ + h x̂₃))`:
//!
//! ```text
//! s = a e₁⁺ + b |e₁⁺|^½ v + c v,   a = 1 + h k₂ + h² k₄ + h³ k₆,  b = h k₁,  c = h² k₃ + h³ k₅
//! ```
//!
//! solved in closed form ([`implicit_sign_step`]): if `|s| ≤ c` then `e₁⁺ = 0` and
//! `v = s / c` (the sign is the projection of `s / c` onto `[−1, 1]`); otherwise `v = sgn s`,
//! and `y = |e₁⁺|^½ ≥ 0` is the positive root of `a y² + b y − (|s| − c) = 0`. This is the
//! standard implicit discretization of super-twisting-type algorithms: it has no numerical
//! chattering (without noise the sliding variable reaches `e₁ = 0` exactly and stays there, and
//! `v` takes the equivalent-control value), its linear part is A-stable for any `h`, and it costs
//! one square root per step. Explicit Euler would chatter with amplitude `~ h k₃` on `x̂₂`.
//!
//! Gain errors are reported as [`GainError`]; the estimator maps them to dotted config paths.

pub mod gm;
pub mod hodo;
pub mod smo;
pub mod sosml;

/// A gain or step that violates its rule.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{name} must be {rule}, got {value}")]
pub struct GainError {
    /// Gain name (`k1`, `km`, `dt_s`, …).
    pub name: &'static str,
    /// The rule it breaks.
    pub rule: &'static str,
    /// The given value.
    pub value: f64,
}

/// Check that `value` is finite and strictly positive.
pub(crate) fn positive(name: &'static str, value: f64) -> Result<f64, GainError> {
    if value.is_finite() && value > 0.0 {
        Ok(value)
    } else {
        Err(GainError {
            name,
            rule: "finite and > 0",
            value,
        })
    }
}

/// Result of one implicit sign step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SignStep {
    /// The new sliding error `e₁⁺`.
    pub e1: f64,
    /// `|e₁⁺|^½ · v` (the value of `|e₁|^½ sgn e₁` at the solution).
    pub sqrt_e1: f64,
    /// The selected sign value `v ∈ [−1, 1]`.
    pub v: f64,
}

/// Closed-form solution of `s = a e + b |e|^½ v + c v`, `v ∈ Sgn(e)`, for `a > 0`, `b, c ≥ 0`
/// (see the module doc). Never panics; non-finite `s` yields non-finite output (callers check
/// their inputs first).
#[inline]
pub fn implicit_sign_step(s: f64, a: f64, b: f64, c: f64) -> SignStep {
    let abs = s.abs();
    if abs <= c {
        let v = if c > 0.0 { s / c } else { 0.0 };
        return SignStep {
            e1: 0.0,
            sqrt_e1: 0.0,
            v,
        };
    }
    let v = if s > 0.0 { 1.0 } else { -1.0 };
    let d = abs - c;
    // Positive root of a y² + b y − d = 0 in the cancellation-free form.
    let y = 2.0 * d / (b + (b * b + 4.0 * a * d).sqrt());
    SignStep {
        e1: v * y * y,
        sqrt_e1: v * y,
        v,
    }
}

/// The shared implicit-Euler core of SOSML / HODO / SMO (see the module doc): immutable gains
/// with the precomputed constants `a, b, c`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StaCore {
    /// Gains `k1..k6` (`k5 = k6 = 0` for second-order observers).
    pub k: [f64; 6],
    /// Step (s).
    pub dt_s: f64,
    a: f64,
    b: f64,
    c: f64,
}

impl StaCore {
    /// Precompute the constants. The caller validates the gains.
    pub(crate) fn new(k: [f64; 6], dt_s: f64) -> Self {
        let h = dt_s;
        let a = 1.0 + h * k[1] + h * h * k[3] + h * h * h * k[5];
        let b = h * k[0];
        let c = h * h * k[2] + h * h * h * k[4];
        Self { k, dt_s, a, b, c }
    }
}

/// State of the shared core: `x̂₁, x̂₂, x̂₃`.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct StaState {
    /// Estimate of the measured quantity (velocity or momentum).
    pub x1: f64,
    /// Estimate of the lumped disturbance (or external torque for the SMO).
    pub x2: f64,
    /// Estimate of the disturbance's derivative (0 for second-order observers).
    pub x3: f64,
}

/// Output of one core step.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct StaStep {
    /// `x̂₁'` over the step: `f + x̂₂⁺ + u₁⁺`.
    pub dx1: f64,
    /// `u₁⁺`.
    pub u1: f64,
    /// `e₁⁺`.
    pub e1: f64,
}

impl StaState {
    /// One implicit-Euler step with measurement `x1_meas` and nominal model term `f`.
    #[inline]
    pub(crate) fn step(&mut self, p: &StaCore, x1_meas: f64, f: f64) -> StaStep {
        let h = p.dt_s;
        let k = &p.k;
        let pred = self.x1 + h * (f + self.x2 + h * self.x3);
        let sol = implicit_sign_step(x1_meas - pred, p.a, p.b, p.c);
        let u1 = k[0] * sol.sqrt_e1 + k[1] * sol.e1;
        let u2 = k[2] * sol.v + k[3] * sol.e1;
        let u3 = k[4] * sol.v + k[5] * sol.e1;
        self.x3 += h * u3;
        self.x2 += h * (self.x3 + u2);
        self.x1 = x1_meas - sol.e1;
        StaStep {
            dx1: f + self.x2 + u1,
            u1,
            e1: sol.e1,
        }
    }

    /// Whether every state is finite.
    pub fn is_finite(&self) -> bool {
        self.x1.is_finite() && self.x2.is_finite() && self.x3.is_finite()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn implicit_sign_solves_its_equation() {
        for &(a, b, c) in &[(1.2, 0.03, 1e-4), (1.0, 0.0, 0.0), (3.0, 0.5, 0.2)] {
            for i in -200..=200 {
                let s = i as f64 * 0.0137;
                let r = implicit_sign_step(s, a, b, c);
                let back = a * r.e1 + b * r.sqrt_e1 + c * r.v;
                assert!(
                    (back - s).abs() <= 1e-12 * (1.0 + s.abs()),
                    "s {s} -> {r:?} gives {back}"
                );
                assert!((-1.0..=1.0).contains(&r.v));
                assert!(r.e1 == 0.0 || r.e1.signum() == r.v);
                assert!((r.sqrt_e1 * r.sqrt_e1 - r.e1.abs()).abs() < 1e-12);
            }
        }
    }

    /// One step satisfies the implicit-Euler equations of the module doc, checked term by term
    /// from the state before and after: `x̂₃⁺ = x̂₃ + h u₃⁺`, `x̂₂⁺ = x̂₂ + h(x̂₃⁺ + u₂⁺)`,
    /// `x̂₁⁺ = x̂₁ + h(f + x̂₂⁺ + u₁⁺)`, `e₁⁺ = x₁ − x̂₁⁺`, with `u₁ = K₁|e₁|^½ sgn e₁ + K₂e₁`,
    /// `u₂ = K₃ v + K₄e₁`, `u₃ = K₅ v + K₆e₁` and `v = sgn e₁` (or, inside the dead band where
    /// `e₁⁺ = 0`, the `v ∈ [−1, 1]` the `x̂₃` update implies). Nonzero `x̂₂, x̂₃` so that every
    /// term of the prediction counts.
    #[test]
    fn one_step_satisfies_the_implicit_euler_equations() {
        let k = [3.0, 40.0, 50.0, 900.0, 700.0, 8000.0];
        let h = 1e-3;
        let p = StaCore::new(k, h);
        // (measured x1, f): far outside the dead band either way, and inside it (the prediction
        // is 0.50448 for f = 3, the band half-width h²K₃ + h³K₅ = 5.07e-5).
        for &(x1_meas, f, outside) in &[(0.9, 2.0, true), (-0.4, -1.0, true), (0.5045, 3.0, false)]
        {
            let before = StaState {
                x1: 0.5,
                x2: 1.5,
                x3: -20.0,
            };
            let mut st = before;
            let out = st.step(&p, x1_meas, f);
            let e1 = out.e1;
            assert_eq!(e1 != 0.0, outside, "{out:?}");
            let v = if outside {
                e1.signum()
            } else {
                (st.x3 - before.x3) / (h * k[4])
            };
            assert!((-1.0..=1.0).contains(&v), "v {v}");
            let tol = 1e-12;
            let u1 = k[0] * e1.abs().sqrt() * e1.signum() + k[1] * e1;
            let u2 = k[2] * v + k[3] * e1;
            let u3 = k[4] * v + k[5] * e1;
            assert!((out.u1 - u1).abs() < tol, "u1 {} vs {u1}", out.u1);
            assert!((st.x3 - (before.x3 + h * u3)).abs() < tol, "x3 {st:?}");
            assert!(
                (st.x2 - (before.x2 + h * (st.x3 + u2))).abs() < tol,
                "x2 {st:?}"
            );
            assert!(
                (st.x1 - (before.x1 + h * (f + st.x2 + u1))).abs() < tol,
                "x1 {st:?}"
            );
            assert!((st.x1 - (x1_meas - e1)).abs() < tol, "e1 {st:?}");
            assert!((out.dx1 - (f + st.x2 + u1)).abs() < tol, "dx1 {out:?}");
        }
    }

    #[test]
    fn state_is_finite_only_when_every_state_is() {
        let ok = StaState {
            x1: 1.0,
            x2: -2.0,
            x3: 3.0,
        };
        assert!(ok.is_finite());
        for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
            for i in 0..3 {
                let mut s = ok;
                *[&mut s.x1, &mut s.x2, &mut s.x3][i] = bad;
                assert!(!s.is_finite(), "{s:?}");
            }
        }
    }

    #[test]
    fn core_reaches_exact_sliding_without_noise() {
        // Constant disturbance 3 on a pure integrator: the observer must lock exactly.
        let p = StaCore::new([20.0, 60.0, 400.0, 900.0, 0.0, 0.0], 1e-3);
        let mut st = StaState::default();
        let mut x = 0.0;
        let mut last = StaStep::default();
        for _ in 0..3000 {
            x += 1e-3 * 3.0;
            last = st.step(&p, x, 0.0);
        }
        assert!((st.x2 - 3.0).abs() < 1e-9, "x2 {}", st.x2);
        assert!(last.e1.abs() < 1e-12);
        assert!((last.dx1 - 3.0).abs() < 1e-9);
    }
}
