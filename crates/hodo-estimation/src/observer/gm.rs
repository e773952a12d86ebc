//! Generalized-momentum external-torque observer (J. Zhang, P. Nie, Y. Chen, B. Zhang, "A Joint
//! Acceleration Estimation Method Based on a High-Order Disturbance Observer", eq. 14–18; De Luca &
//! Mattone), one joint, in two forms: the paper's first-order observer and a residual low-pass of
//! higher order (the gateway's default).
//!
//! # Continuous equations
//! `p = M̂ q̇` (N·m·s, this joint's component), `ṗ = τ + τ_ext + Ĉᵀq̇ − ĝ` (eq. 16, with the
//! nominal friction `τ̂_f` subtracted when the estimator models it). With
//! `F = τ + Ĉᵀq̇ − ĝ − τ̂_f`, the momentum residual `ρ = ṗ − F` is the external torque itself:
//! every estimate here is `τ̂_ext = L(s)·ρ` for a low-pass `L` of unit DC gain. The paper's
//! observer is `L(s) = K_m / (s + K_m)`:
//!
//! ```text
//! r = K_m (p − ∫₀ᵗ (τ + Ĉᵀq̇ − ĝ − τ̂_f + r) ds − p(0))        (eq. 17)
//! ṙ = K_m (τ_ext − r)                                         (eq. 18)
//! τ̂_ext = r                                                   (N·m)
//! ```
//!
//! Sign: `τ_ext` acts like `τ` (positive drives `q` positive).
//!
//! # Why a higher order, and the default
//! The measured momentum carries the velocity estimate's noise, and `ρ` contains its derivative:
//! the encoder quantization through a second difference over `h²`, noise whose spectrum rises at
//! +40 dB/decade (+20 in `ρ` per differentiation of the velocity). A first-order `L` leaves
//! `s·L(s)` flat at high frequency: `τ̂_ext`'s noise is `K_m · (M̂ δq̇)` at every frequency
//! above `K_m / 2π`. With `K_m = 50 /s` on the rehab robot the error of joint 1's estimate is
//! about twice the true external torque's RMS, 99 % of its power above 50 Hz, where the human's
//! effort has none (joint 1's momentum carries the velocity noise of all three joints through
//! the first row of `M̂`). An order-`N` Butterworth `L` has `s·L(s)` falling at
//! −20·(N − 1) dB/decade; `N = 3` leaves −40 dB/decade on the velocity's noise.
//!
//! The cutoff trades lag in the human's band against noise out of it, and the balance differs
//! per joint: joint 1 is noise-bound (largest inertia row), joint 3 lag-bound. The default,
//! order 3 at 25 Hz on every joint (2.5 × the ~10 Hz upper bound of voluntary human effort; a
//! group delay of `2/ω_c` ≈ 13 ms at DC, against 20 ms for the first order at 50 /s), is the
//! best common setting of a sweep over orders 2–4 and cutoffs 15–40 Hz on six 20 s `case2` runs
//! with the plant exactly the model: worst error 0.27 × the true torque's RMS (joint 1; joint 2
//! 0.19, joint 3 0.26). A robot with other encoders or inertias sets `cutoff_hz` per joint:
//! lower where the noise dominates, higher where the lag does. `tests/integration/estimator_ext_torque.rs`
//! prints the error of each joint per band (0–10 Hz: lag; above: noise).
//!
//! # Discrete forms
//! Both see the residual through the momentum's backward difference, `ρ[k] = (p[k] − p[k−1])/h −
//! F[k]`, which is the form eq. 17 takes once discretized; the first step only records `p(0)` and
//! returns 0.
//!
//! - **First order** ([`GmParams::first_order`], backward Euler in `r`, unconditionally stable),
//!   with `I` the integral:
//!
//!   ```text
//!   r[k] = K_m (p[k] − p(0) − I[k−1] − h F[k]) / (1 + h K_m)
//!   I[k] = I[k−1] + h (F[k] + r[k])
//!   ```
//!
//!   which is `r[k] = K_m (p[k] − p(0) − I[k])`, eq. 17 with the integral's last rectangle taken
//!   at the new sample, and `r[k] = (r[k−1] + h K_m ρ[k]) / (1 + h K_m)`. Units: `K_m` (1/s).
//! - **Butterworth** ([`GmParams::butterworth`]): `τ̂_ext[k] = L(z)·ρ[k]` with `L(z)` the
//!   digital Butterworth low-pass of order `N` and cutoff `f_c` (Hz), designed and run as
//!   `scipy.signal.butter(N, f_c, fs=1/h, output='sos')` and `sosfilt` ([`crate::filter`]), from a
//!   zero state.

use super::{positive, GainError};
use crate::filter::{sos_step, SosCoeffs, MAX_SECTIONS};

/// Validated GM observer: its low-pass and step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GmParams {
    lowpass: Lowpass,
    dt_s: f64,
}

/// The residual's low-pass `L`. Validated once per joint and read in place each cycle, so the
/// size of the first-order variant's padding costs nothing; boxing would cost an indirection.
#[allow(clippy::large_enum_variant)]
#[derive(Debug, Clone, Copy, PartialEq)]
enum Lowpass {
    /// `K_m / (s + K_m)`, backward Euler (eq. 17).
    FirstOrder { km_per_s: f64 },
    /// Digital Butterworth.
    Butterworth(SosCoeffs),
}

impl GmParams {
    /// The paper's first-order observer (eq. 17): validate `K_m > 0` (1/s) and `dt_s > 0`.
    pub fn first_order(km_per_s: f64, dt_s: f64) -> Result<Self, GainError> {
        Ok(Self {
            lowpass: Lowpass::FirstOrder {
                km_per_s: positive("km_per_s", km_per_s)?,
            },
            dt_s: positive("dt_s", dt_s)?,
        })
    }

    /// The residual through a Butterworth low-pass of `order` (1..=16) and cutoff `cutoff_hz`
    /// (`0 < f_c < 1/(2 dt_s)`).
    pub fn butterworth(order: usize, cutoff_hz: f64, dt_s: f64) -> Result<Self, GainError> {
        let dt_s = positive("dt_s", dt_s)?;
        let cutoff_hz = positive("cutoff_hz", cutoff_hz)?;
        let coeffs =
            SosCoeffs::butterworth_lowpass(order, cutoff_hz, 1.0 / dt_s).map_err(|e| match e {
                crate::filter::FilterError::BadOrder(_) => GainError {
                    name: "order",
                    rule: "in 1..=16",
                    value: order as f64,
                },
                _ => GainError {
                    name: "cutoff_hz",
                    rule: "below half the sample rate",
                    value: cutoff_hz,
                },
            })?;
        Ok(Self {
            lowpass: Lowpass::Butterworth(coeffs),
            dt_s,
        })
    }

    /// Step (s).
    pub fn dt_s(&self) -> f64 {
        self.dt_s
    }

    /// `K_m` (1/s) of the first-order observer; `None` for the Butterworth form.
    pub fn km_per_s(&self) -> Option<f64> {
        match self.lowpass {
            Lowpass::FirstOrder { km_per_s } => Some(km_per_s),
            Lowpass::Butterworth(_) => None,
        }
    }
}

/// GM state of one joint. Reset = [`GmState::default`]; the first step sets `p(0)`.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct GmState {
    started: bool,
    /// First order: `p(0)`; Butterworth: the previous momentum `p[k−1]`.
    p0: f64,
    integral: f64,
    lowpass: [[f64; 2]; MAX_SECTIONS],
    r: f64,
}

impl GmState {
    /// One step with the measured momentum `p_nms` and `f_nm = τ + Ĉᵀq̇ − ĝ − τ̂_f`; returns
    /// `τ̂_ext` (N·m).
    #[inline]
    pub fn step(&mut self, p: &GmParams, p_nms: f64, f_nm: f64) -> f64 {
        if !self.started {
            *self = Self {
                started: true,
                p0: p_nms,
                ..Self::default()
            };
            return 0.0;
        }
        let h = p.dt_s;
        match &p.lowpass {
            Lowpass::FirstOrder { km_per_s: km } => {
                self.r = km * (p_nms - self.p0 - self.integral - h * f_nm) / (1.0 + h * km);
                self.integral += h * (f_nm + self.r);
            }
            Lowpass::Butterworth(c) => {
                let rho = (p_nms - self.p0) / h - f_nm;
                self.p0 = p_nms;
                self.r = sos_step(c, &mut self.lowpass, rho);
            }
        }
        self.r
    }

    /// Restart at momentum `p_nms` keeping the current estimate (used after an input outage,
    /// when the momentum changed while the observer was frozen): the first order moves `p(0)` so
    /// that `r = K_m (p − p(0) − I)` holds with the held `r`; the Butterworth form takes `p_nms`
    /// as the previous momentum, so the outage's momentum change is not read as a residual.
    pub fn restart_keep_estimate(&mut self, p: &GmParams, p_nms: f64) {
        if self.started {
            self.p0 = match p.lowpass {
                Lowpass::FirstOrder { km_per_s } => p_nms - self.integral - self.r / km_per_s,
                Lowpass::Butterworth(_) => p_nms,
            };
        }
    }

    /// Current estimate (N·m).
    pub fn ext_torque_nm(&self) -> f64 {
        self.r
    }

    /// Whether the state is finite.
    pub fn is_finite(&self) -> bool {
        self.p0.is_finite()
            && self.integral.is_finite()
            && self.r.is_finite()
            && self.lowpass.iter().flatten().all(|v| v.is_finite())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn step_response_is_first_order() {
        // Constant external torque 2 N·m on a free unit inertia: p = 2 t, F = 0.
        let p = GmParams::first_order(50.0, 1e-3).unwrap();
        let mut st = GmState::default();
        let mut r = 0.0;
        for k in 0..=100 {
            r = st.step(&p, 2.0 * k as f64 * 1e-3, 0.0);
        }
        // After 0.1 s = 5 time constants: 2 (1 − e^-5) within the backward-Euler error.
        assert!((r - 2.0 * (1.0 - (-5.0f64).exp())).abs() < 0.02, "r {r}");
        assert!(GmParams::first_order(0.0, 1e-3).is_err());
    }

    /// With `ṗ = F + τ_ext` sampled exactly (`p[k] = p(0) + k h (F + τ_ext)`), the discrete
    /// observer of the module doc is the backward-Euler first-order lag
    /// `r[k] = (r[k−1] + h K_m τ_ext) / (1 + h K_m)`, to rounding; the first step only sets
    /// `p(0)` and returns 0.
    #[test]
    fn discrete_observer_is_the_backward_euler_lag() {
        let (km, h) = (50.0, 1e-3);
        let p = GmParams::first_order(km, h).unwrap();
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
