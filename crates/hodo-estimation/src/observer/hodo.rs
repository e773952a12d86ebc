//! HODO-based joint acceleration estimator (J. Zhang, P. Nie, Y. Chen, B. Zhang, "A Joint
//! Acceleration Estimation Method Based on a High-Order Disturbance Observer", eq. 19–23), one
//! joint.
//!
//! # Continuous equations
//! State `x₁ = q̇` (rad/s, measured by differentiating the link encoder), lumped disturbance
//! `x₂ = w*` (rad/s²) and its derivative `x₃ = ẇ*` (rad/s³). With `e₁ = x₁ − x̂₁`:
//!
//! ```text
//! x̂₁' = f* + x̂₂ + u₁          u₁ = K₁|e₁|^½ sgn e₁ + K₂ e₁
//! x̂₂' = x̂₃ + u₂               u₂ = K₃ sgn e₁ + K₄ e₁
//! x̂₃' = u₃                    u₃ = K₅ sgn e₁ + K₆ e₁
//! f*  = [M̂⁻¹ (τ + τ̂_ext − Ĉ q̇ − ĝ − τ̂_f)]_i            (eq. 19)
//! ```
//!
//! **Typo in the paper.** The first line of eq. 21 is printed as `x̂₁' = ẇ* + x̂₂ + u₁`; we
//! implement `x̂₁' = f* + x̂₂ + u₁`, which is what eq. 10 (SOSML), eq. 23 (the error dynamics,
//! obtained by subtracting from `ẋ₁ = f* + w*`), eq. 24 and Fig. 2 all require.
//!
//! With external-torque compensation (Sec. V-C) `τ̂_ext` is the GM observer's residual
//! ([`super::gm`]); without it the caller passes `f` (eq. 8) instead of `f*`. This observer only
//! sees the resulting scalar `f_star`; the switch lives in the estimator config
//! (`observer.external_torque_compensation`).
//!
//! The joint-acceleration estimate is `q̈̂ = x̂₁' = f* + x̂₂ + u₁` (eq. 24), returned as
//! [`HodoOutput::accel_rad_s2`]; `x̂₂` is the disturbance observation of Sec. IV-A.
//!
//! # Discrete form
//! Implicit Euler with the set-valued sign, solved in closed form: see [`super`] (module doc) for
//! the equations `x̂₃⁺ = x̂₃ + h u₃⁺`, `x̂₂⁺ = x̂₂ + h(x̂₃⁺ + u₂⁺)`, `x̂₁⁺ = x̂₁ + h(f* + x̂₂⁺ + u₁⁺)`.
//! There is no chattering from `sgn`: the sign value is the projection of the prediction error onto
//! `[−1, 1]` when it is inside the dead band `|s| ≤ h²K₃ + h³K₅`.
//!
//! # Stability check (Appendix, eq. 27–28)
//! With `ζ = (|e₁|^½ sgn e₁, e₂, e₃)`, `ζ' = A ζ / |ζ₁|`. [`hurwitz_report`] checks that `A` is
//! Hurwitz on `0 < |e₁| ≤ L₁` (Assumption 1). Its characteristic polynomial, with `σ = |e₁|^½`, is
//!
//! ```text
//! λ³ + ½(K₁ + K₂σ) λ² + ½(K₃ + K₄σ²) λ + ½σ(K₅ + K₆σ²)
//! ```
//!
//! All coefficients are positive for `σ > 0`, so by Routh–Hurwitz `A` is Hurwitz iff
//! `g(σ) = (K₁ + K₂σ)(K₃ + K₄σ²) − 2σ(K₅ + K₆σ²) > 0`. Expanded,
//! `g(σ) = K₁K₃ + (K₂K₃ − 2K₅)σ + K₁K₄σ² + (K₂K₄ − 2K₆)σ³`: `K₂K₄ > 2K₆` alone does not make
//! `A` Hurwitz for every `L₁`; with `K₂K₃ ≥ 2K₅` as well every coefficient is non-negative
//! (sufficient). The check is pointwise in `e₁`, so it is a *necessary* condition of the
//! Appendix's proof, not a sufficient one: `A` depends on the state, and the proof needs one
//! common Lyapunov matrix `P` for all `e₁`, which is not searched. The report samples `σ` densely on
//! `(0, √L₁]`, evaluates `g` and the eigenvalues, and gives the worst (largest) eigenvalue real part.
//! At `e₁ = 0` exactly, `A` has a zero eigenvalue (the paper treats that case separately).
//!
//! Units: gains `K₁` (rad^½ s^-3/2), `K₂` (1/s), `K₃` (rad/s³), `K₄` (1/s²), `K₅` (rad/s⁴), `K₆` (1/s³).

use super::{positive, GainError, StaCore, StaState};

/// Validated HODO gains and step for one joint.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HodoParams {
    core: StaCore,
}

impl HodoParams {
    /// Validate gains `[K1..K6]` (all finite and > 0) and the step `dt_s` (s).
    pub fn new(k: [f64; 6], dt_s: f64) -> Result<Self, GainError> {
        const NAMES: [&str; 6] = ["k1", "k2", "k3", "k4", "k5", "k6"];
        for (name, &v) in NAMES.iter().zip(&k) {
            positive(name, v)?;
        }
        positive("dt_s", dt_s)?;
        Ok(Self {
            core: StaCore::new(k, dt_s),
        })
    }
    /// Gains from a bandwidth: the linear part of the error dynamics (the terms `K₂, K₄, K₆`;
    /// the sign terms vanish relative to them once `|e₁|` is past the dead band),
    /// `e₁' = −K₂e₁ + e₂`, `e₂' = −K₄e₁ + e₃`, `e₃' = −K₆e₁`, has the characteristic polynomial
    /// `s³ + K₂s² + K₄s + K₆`; this places its three poles at `s = −ω`, `ω = 2π·bandwidth_hz`
    /// (binomial: `K₂ = 3ω`, `K₄ = 3ω²`, `K₆ = ω³`, critically damped, no overshoot of the
    /// disturbance estimate). `sign_gains` are `[K₁, K₃, K₅]`. The Appendix condition holds for
    /// every `L₁` when also `K₂K₃ > 2K₅` (`g(σ)` of the module doc is then a cubic in `σ` with
    /// positive coefficients: `K₁K₃`, `K₂K₃ − 2K₅`, `K₁K₄`, `K₂K₄ − 2K₆ = 7ω³`).
    pub fn from_bandwidth(
        bandwidth_hz: f64,
        sign_gains: [f64; 3],
        dt_s: f64,
    ) -> Result<Self, GainError> {
        positive("bandwidth_hz", bandwidth_hz)?;
        let w = core::f64::consts::TAU * bandwidth_hz;
        Self::from_poles(w, bandwidth_hz, 1.0, sign_gains, dt_s)
    }
    /// Gains from the poles of the linear part: a real pole at `−real_pole_rad_s` and a pair
    /// of natural frequency `ω = 2π·pair_hz` and damping `pair_zeta`,
    /// `s³ + K₂s² + K₄s + K₆ = (s + p)(s² + 2ζωs + ω²)`: `K₂ = p + 2ζω`, `K₄ = ω² + 2ζωp`,
    /// `K₆ = pω²`. [`Self::from_bandwidth`] is `p = ω`, `ζ = 1`.
    pub fn from_poles(
        real_pole_rad_s: f64,
        pair_hz: f64,
        pair_zeta: f64,
        sign_gains: [f64; 3],
        dt_s: f64,
    ) -> Result<Self, GainError> {
        positive("real_pole_rad_s", real_pole_rad_s)?;
        positive("pair_hz", pair_hz)?;
        positive("pair_zeta", pair_zeta)?;
        let (p, w, z) = (real_pole_rad_s, core::f64::consts::TAU * pair_hz, pair_zeta);
        let [k1, k3, k5] = sign_gains;
        Self::new(
            [
                k1,
                p + 2.0 * z * w,
                k3,
                w * w + 2.0 * z * w * p,
                k5,
                p * w * w,
            ],
            dt_s,
        )
    }
    /// The bandwidth of the linear part (Hz): `K₆^⅓ / 2π`, the geometric mean of the magnitudes
    /// of the three poles of `s³ + K₂s² + K₄s + K₆` (exactly the pole of
    /// [`Self::from_bandwidth`]).
    pub fn linear_bandwidth_hz(&self) -> f64 {
        self.core.k[5].cbrt() / core::f64::consts::TAU
    }
    /// The gains `[K1..K6]`.
    pub fn gains(&self) -> [f64; 6] {
        self.core.k
    }
    /// Step (s).
    pub fn dt_s(&self) -> f64 {
        self.core.dt_s
    }
}

/// HODO state of one joint. Reset = [`HodoState::new`].
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct HodoState {
    /// `x̂₁, x̂₂, x̂₃`.
    pub x: StaState,
}

/// Output of one HODO step.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct HodoOutput {
    /// `q̈̂ = f* + x̂₂ + u₁` (rad/s²).
    pub accel_rad_s2: f64,
    /// `x̂₂`: observed lumped disturbance (rad/s²).
    pub disturbance_rad_s2: f64,
    /// `x̂₃`: observed disturbance derivative (rad/s³).
    pub disturbance_rate_rad_s3: f64,
    /// `x̂₁`: observed velocity (rad/s).
    pub velocity_rad_s: f64,
}

impl HodoState {
    /// A state starting at velocity `dq_rad_s` with zero disturbance estimates.
    pub fn new(dq_rad_s: f64) -> Self {
        Self {
            x: StaState {
                x1: dq_rad_s,
                x2: 0.0,
                x3: 0.0,
            },
        }
    }
    /// One step with the measured velocity `dq_rad_s` and the nominal term `f_star` (rad/s²).
    #[inline]
    pub fn step(&mut self, p: &HodoParams, dq_rad_s: f64, f_star: f64) -> HodoOutput {
        let s = self.x.step(&p.core, dq_rad_s, f_star);
        HodoOutput {
            accel_rad_s2: s.dx1,
            disturbance_rad_s2: self.x.x2,
            disturbance_rate_rad_s3: self.x.x3,
            velocity_rad_s: self.x.x1,
        }
    }
}

/// Eq. 26: near `e₁ = 0` a velocity measurement noise `κ` enters the acceleration estimate as
/// `K₁|κ|^½ sgn κ + K₂κ`. For zero-mean Gaussian `κ` of standard deviation `sigma_rad_s`, the RMS
/// of that term (rad/s²) is `√(K₁² E|κ| + 2K₁K₂ E|κ|^{3/2} + K₂² σ²)`, with `E|κ| = σ√(2/π)` and
/// `E|κ|^{3/2} = σ^{3/2} 2^{3/4} Γ(5/4)/√π`. This is the raw (unfiltered) noise of the HODO and of
/// the SOSML (eq. 10 has the same first line) from the velocity alone; the nominal term `f*` adds
/// the torque's encoder noise, and the observer's higher states add their own part.
pub fn eq26_noise_rms(k1: f64, k2: f64, sigma_rad_s: f64) -> f64 {
    // Γ(5/4).
    const GAMMA_5_4: f64 = 0.906_402_477_055_477;
    let s = sigma_rad_s.abs();
    let e1 = s * (2.0 / core::f64::consts::PI).sqrt();
    let e32 = s.powf(1.5) * 2f64.powf(0.75) * GAMMA_5_4 / core::f64::consts::PI.sqrt();
    (k1 * k1 * e1 + 2.0 * k1 * k2 * e32 + k2 * k2 * s * s).sqrt()
}

/// Standard deviation (rad/s) of the backward-difference velocity `(q[k] − q[k−1])/h` of an
/// encoder of `resolution_counts` per turn with independent uniform quantization errors: two
/// errors of variance `Δ²/12`, `Δ = 2π/resolution_counts`, over `h = dt_s`.
pub fn quantized_velocity_sd_rad_s(resolution_counts: f64, dt_s: f64) -> f64 {
    let q = core::f64::consts::TAU / resolution_counts;
    (2.0 * q * q / 12.0).sqrt() / dt_s
}

/// Result of the Appendix stability check of one joint's HODO gains.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HurwitzReport {
    /// The bound `L₁` on `|e₁|` (rad/s) of Assumption 1.
    pub l1_rad_s: f64,
    /// Whether `A(e₁)` is Hurwitz at every sample of `0 < |e₁| ≤ L₁`.
    pub hurwitz: bool,
    /// Largest real part of the eigenvalues of `A` over the samples (1/s-like; < 0 when Hurwitz).
    pub worst_real_part: f64,
    /// The `|e₁|` (rad/s) where the largest real part occurs.
    pub worst_at_e1: f64,
    /// Smallest value of the Routh–Hurwitz margin `g(σ)` over the samples (> 0 when Hurwitz).
    pub min_routh_margin: f64,
    /// Number of samples of `|e₁|^½` (uniform on `[√L₁/n, √L₁]`).
    pub samples: usize,
}

/// Number of samples used by [`hurwitz_report`].
pub const HURWITZ_SAMPLES: usize = 4000;

/// Matrix `A(e₁)` of eq. 28 for a scalar joint, with `σ = |e₁|^½`.
pub fn appendix_matrix(k: [f64; 6], sigma: f64) -> nalgebra::Matrix3<f64> {
    let [k1, k2, k3, k4, k5, k6] = k;
    let e = sigma * sigma;
    nalgebra::Matrix3::new(
        -0.5 * (k1 + k2 * sigma),
        0.5,
        0.0, //
        -(k3 + e * k4),
        0.0,
        sigma, //
        -(k5 + e * k6),
        0.0,
        0.0,
    )
}

/// Check the Appendix condition (see the module doc) over `0 < |e₁| ≤ l1_rad_s`.
pub fn hurwitz_report(p: &HodoParams, l1_rad_s: f64) -> HurwitzReport {
    let k = p.gains();
    let [k1, k2, k3, k4, k5, k6] = k;
    let smax = if l1_rad_s.is_finite() && l1_rad_s > 0.0 {
        l1_rad_s.sqrt()
    } else {
        0.0
    };
    let mut worst = f64::NEG_INFINITY;
    let mut worst_at = 0.0;
    let mut min_margin = f64::INFINITY;
    let mut ok = smax > 0.0;
    for i in 1..=HURWITZ_SAMPLES {
        let sigma = smax * i as f64 / HURWITZ_SAMPLES as f64;
        let margin =
            (k1 + k2 * sigma) * (k3 + k4 * sigma * sigma) - 2.0 * sigma * (k5 + k6 * sigma * sigma);
        min_margin = min_margin.min(margin);
        // No eigenvalues (an entry not finite, or no convergence: hodo_model::eigen) certify
        // nothing: an infinite real part.
        let re = hodo_model::eigen::eigenvalues(appendix_matrix(k, sigma))
            .map_or(f64::INFINITY, |e| {
                e.iter().map(|c| c.re).fold(f64::NEG_INFINITY, f64::max)
            });
        if re > worst {
            worst = re;
            worst_at = sigma * sigma;
        }
        if !(re < 0.0) || !(margin > 0.0) {
            ok = false;
        }
    }
    HurwitzReport {
        l1_rad_s,
        hurwitz: ok,
        worst_real_part: worst,
        worst_at_e1: worst_at,
        min_routh_margin: min_margin,
        samples: HURWITZ_SAMPLES,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn gains_are_validated() {
        assert!(HodoParams::new([1.0; 6], 1e-3).is_ok());
        let p = HodoParams::new([1.0, 2.0, 3.0, 4.0, 5.0, 6.0], 2e-3).unwrap();
        assert_eq!(
            (p.gains(), p.dt_s()),
            ([1.0, 2.0, 3.0, 4.0, 5.0, 6.0], 2e-3)
        );
        let e = HodoParams::new([1.0, 1.0, 0.0, 1.0, 1.0, 1.0], 1e-3).unwrap_err();
        assert_eq!(e.name, "k3");
        assert!(HodoParams::new([1.0, f64::NAN, 1.0, 1.0, 1.0, 1.0], 1e-3).is_err());
        assert!(HodoParams::new([1.0; 6], 0.0).is_err());
    }

    #[test]
    fn hurwitz_check_matches_routh_criterion() {
        let good = HodoParams::new([30.0, 300.0, 3000.0, 3.0e4, 1.0e4, 1.0e5], 1e-3).unwrap();
        let r = hurwitz_report(&good, 1.0);
        assert!(r.hurwitz, "{r:?}");
        assert!(r.worst_real_part < 0.0);
        // Huge K5, K6 break the Routh condition g(σ) > 0 away from σ = 0.
        let bad = HodoParams::new([1.0, 1.0, 1.0, 1.0, 1.0e3, 1.0e3], 1e-3).unwrap();
        let r = hurwitz_report(&bad, 1.0);
        assert!(
            !r.hurwitz && r.worst_real_part > 0.0 && r.min_routh_margin < 0.0,
            "{r:?}"
        );
        // The worst real part is reported with the |e₁| where A has it (a sample of the grid).
        let r = hurwitz_report(&bad, 0.5);
        let sigma = r.worst_at_e1.sqrt();
        assert!(sigma > 0.0 && sigma <= 0.5f64.sqrt() + 1e-12, "{r:?}");
        let re = appendix_matrix(bad.gains(), sigma)
            .complex_eigenvalues()
            .iter()
            .map(|c| c.re)
            .fold(f64::NEG_INFINITY, f64::max);
        assert!((re - r.worst_real_part).abs() < 1e-9, "{re} vs {r:?}");
        // No range to check (`L₁` zero, negative or not finite) certifies nothing, also for
        // gains that pass on every range: every sample is then `σ = 0`, where `A` has an
        // eigenvalue 0 (so cargo-mutants' start `ok = smax > 0` as `>=` is equivalent).
        for l1 in [0.0, -1.0, f64::NAN, f64::INFINITY] {
            assert!(!hurwitz_report(&good, l1).hurwitz, "L₁ = {l1}");
        }
    }

    /// Routh–Hurwitz margin of `A(σ)` from the matrix invariants, not from the closed form:
    /// `det(λI − A) = λ³ + a₂λ² + a₁λ + a₀` with `a₂ = −tr A`, `a₁` = sum of the principal 2×2
    /// minors, `a₀ = −det A`; a cubic with positive coefficients is Hurwitz iff `a₂a₁ > a₀`, and
    /// `g = 4(a₂a₁ − a₀)` is the module doc's `g(σ)` when the matrix is eq. 28's.
    fn routh_from_invariants(a: &nalgebra::Matrix3<f64>) -> f64 {
        let a2 = -a.trace();
        let minor = |i: usize, j: usize| a[(i, i)] * a[(j, j)] - a[(i, j)] * a[(j, i)];
        let a1 = minor(0, 1) + minor(0, 2) + minor(1, 2);
        let a0 = -a.determinant();
        4.0 * (a2 * a1 - a0)
    }

    /// Gains `[1, 1, 1, 1, 1, K₆]` put the boundary `g(σ) = 0` at `σ = 1` for `K₆ = 1`:
    /// `g = (1 + σ)(1 + σ²) − 2σ(1 + K₆σ²)`, which is `(1 − σ)(1 + σ²)` at `K₆ = 1`. With
    /// `L₁ = 1` (σ up to 1, the last sample exactly at 1), `K₆` just below 1 is Hurwitz by a thin
    /// margin and just above is not.
    #[test]
    fn routh_margin_flips_just_across_the_boundary() {
        for (k6, hurwitz) in [(1.0 - 1e-3, true), (1.0 + 1e-3, false)] {
            let k = [1.0, 1.0, 1.0, 1.0, 1.0, k6];
            let r = hurwitz_report(&HodoParams::new(k, 1e-3).unwrap(), 1.0);
            let mut min_g = f64::INFINITY;
            for i in 1..=HURWITZ_SAMPLES {
                let sigma = i as f64 / HURWITZ_SAMPLES as f64;
                min_g = min_g.min(routh_from_invariants(&appendix_matrix(k, sigma)));
            }
            // g(1) = 2 − 2K₆ = ∓2e-3 is the minimum; rounding of the invariants is ~1e-15.
            assert!((min_g - (2.0 - 2.0 * k6)).abs() < 1e-12, "{min_g}");
            assert!(
                (r.min_routh_margin - min_g).abs() < 1e-12,
                "report {} vs independent {min_g}",
                r.min_routh_margin
            );
            assert_eq!(r.hurwitz, hurwitz, "K6 = {k6}: {r:?}");
            assert_eq!(r.min_routh_margin > 0.0, hurwitz, "{r:?}");
            assert_eq!(r.worst_real_part < 0.0, hurwitz, "{r:?}");
        }
        // Exactly on the boundary, K₆ = 1: g(1) = 2·2 − 2·2 = 0 in floating point too (small
        // integers), A has a pair on the imaginary axis there, and the report must not call it
        // Hurwitz (whatever sign the eigenvalue solver's rounding gives that pair).
        let r = hurwitz_report(&HodoParams::new([1.0; 6], 1e-3).unwrap(), 1.0);
        assert_eq!(r.min_routh_margin, 0.0, "{r:?}");
        assert!(!r.hurwitz, "{r:?}");
    }

    #[test]
    fn from_bandwidth_places_a_triple_pole() {
        let p = HodoParams::from_bandwidth(20.0, [1.0, 5.0, 50.0], 1e-3).unwrap();
        let [_, k2, _, k4, _, k6] = p.gains();
        let w = core::f64::consts::TAU * 20.0;
        // The companion matrix of s³ + K2 s² + K4 s + K6: every eigenvalue at −ω (a triple
        // root is only resolved to ~ε^⅓ relative, hence the 1e-4 tolerance).
        let c = nalgebra::Matrix3::new(-k2, -k4, -k6, 1.0, 0.0, 0.0, 0.0, 1.0, 0.0);
        for e in c.complex_eigenvalues().iter() {
            assert!((e.re + w).abs() < 1e-4 * w && e.im.abs() < 1e-4 * w, "{e}");
        }
        assert!((p.linear_bandwidth_hz() - 20.0).abs() < 1e-9);
        assert!(hurwitz_report(&p, 10.0).hurwitz);
        assert!(HodoParams::from_bandwidth(0.0, [1.0; 3], 1e-3).is_err());
        // from_poles: (s + 2)(s² + 2·0.5·ω s + ω²) with ω = 2π·1 Hz.
        let w = core::f64::consts::TAU;
        let g = HodoParams::from_poles(2.0, 1.0, 0.5, [1.0; 3], 1e-3)
            .unwrap()
            .gains();
        for (a, b) in [
            (g[1], 2.0 + w),
            (g[3], w * w + 2.0 * w),
            (g[5], 2.0 * w * w),
        ] {
            assert!((a - b).abs() < 1e-12 * b, "{g:?}");
        }
    }

    #[test]
    fn eq26_noise_matches_a_monte_carlo_estimate() {
        // E over a Gaussian κ by a fine midpoint quadrature of the density (not the closed form).
        let (k1, k2, sd) = (3.0, 300.0, 0.01);
        let n = 200_000;
        let lim = 10.0 * sd;
        let dx = 2.0 * lim / n as f64;
        let mut m2 = 0.0;
        for i in 0..n {
            let x = -lim + (i as f64 + 0.5) * dx;
            let pdf = (-0.5 * (x / sd).powi(2)).exp() / (sd * (core::f64::consts::TAU).sqrt());
            let v = k1 * x.abs().sqrt() * x.signum() + k2 * x;
            m2 += v * v * pdf * dx;
        }
        let r = eq26_noise_rms(k1, k2, sd);
        assert!((r - m2.sqrt()).abs() < 1e-6 * r, "{r} vs {}", m2.sqrt());
        // 18-bit encoder at 1 kHz: Δ = 2.4e-5 rad, σ = Δ/√6 / h.
        let s = quantized_velocity_sd_rad_s(262_144.0, 1e-3);
        assert!((s - 9.786e-3).abs() < 1e-5, "{s}");
    }

    #[test]
    fn characteristic_polynomial_matches_matrix() {
        let k = [3.0, 5.0, 7.0, 11.0, 13.0, 17.0];
        let sigma: f64 = 0.7;
        let a = appendix_matrix(k, sigma);
        // det(λI − A) at a few λ vs the closed form.
        for lam in [-2.0, 0.3, 1.5] {
            let det = (nalgebra::Matrix3::identity() * lam - a).determinant();
            let poly = lam * lam * lam
                + 0.5 * (k[0] + k[1] * sigma) * lam * lam
                + 0.5 * (k[2] + k[3] * sigma * sigma) * lam
                + 0.5 * sigma * (k[4] + k[5] * sigma * sigma);
            assert!((det - poly).abs() < 1e-9, "{det} vs {poly}");
        }
    }
}
