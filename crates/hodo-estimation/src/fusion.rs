//! Complementary fusion of the model-based acceleration (HODO, before the output Butterworth) with
//! the gravity-compensated accelerometer acceleration, one joint. Not in either paper: the HODO
//! paper (J. Zhang, P. Nie, Y. Chen, B. Zhang, "A Joint Acceleration Estimation Method Based on a
//! High-Order Disturbance Observer") finds HODO best at 0–1 Hz and the accelerometers good above 1
//! Hz (Sec. V, Fig. 7); this combines the two, each where it is good, without the lag of the 50 Hz
//! output Butterworth.
//!
//! # Structure and difference equations (step `h`, all in rad/s²)
//! Inputs per cycle: `a_m` the HODO acceleration before the output low-pass
//! (`JointEstimate::hodo_raw`), `y` the accelerometer-derived joint acceleration before the
//! output low-pass (`JointEstimate::accelerometer_raw`, gravity-compensated).
//!
//! ```text
//! model path:   m = B₂(a_m)                           2nd-order Butterworth, f_m (noise of a_m)
//!               l[k] = l[k−1] + λ (m[k] − l[k−1])     1st-order low-pass L(z), crossover f_c
//! sensor path:  d[k] = (y[k] − α y[k−1]) / g          increment of the de-discharged accelerometer
//!               s[k] = (1 − λ)(s[k−1] + d[k])         complementary high-pass 1 − L(z)
//!               r[k] = r[k−1] + β (s[k] − r[k−1])     1st-order low-pass, f_a (sensor noise)
//! output:       fused[k] = l[k] + r[k]
//! λ = 1 − exp(−2π f_c h),   β = 1 − exp(−2π f_a h),   (α, g) = the discharge model's coefficients
//! ```
//!
//! `(α, g)` are those of [`crate::sensors::HighPassState::coefficients`]: the accelerometer
//! reading is the acceleration `x` through the 356A01's discharge high-pass
//! `y[k] = α y[k−1] + g (x[k] − x[k−1])` (τ_d = 0.5 s, corner 0.32 Hz), so `d[k] = x[k] − x[k−1]`
//! undoes it. Undoing it alone would integrate the sensor's drift; the complementary high-pass
//! `1 − L(z) = (1 − λ)(1 − z⁻¹)/(1 − (1 − λ) z⁻¹)` has the zero at `z = 1` that cancels that
//! integrator, so the sensor path is `x` through `1 − L(z)`: no drift, and no 0.32 Hz phase
//! lead (17.7° at 1 Hz) that the raw accelerometer channel carries. With `m = a_m = x`, `B₂ = 1`
//! and no sensor low-pass, `fused = x` exactly (`L + (1 − L) = 1`).
//!
//! # Defaults, lag and noise
//! `f_c = 6 Hz`, `f_m = 60 Hz`, `f_a = 50 Hz` ([`FusionConfig`]), chosen by minimizing the joint-2
//! RMS error against truth over `case1`, `case2`, `disturbance` (seeds 1–3, 20 s, window from
//! 1 s, simulator noise models of `vcan-sim`), subject to being no worse than the best other
//! estimate in each of the bands 0–1, 1–5, 5–8 Hz (`tests/integration/fusion_target.rs` measures it).
//! Below `f_c` the output follows the model path: group delay of `B₂` at `f_m = 60 Hz`
//! (`√2/(2π f_m)` = 3.8 ms at DC); above `f_c` the sensor path: the 1st-order low-pass at
//! `f_a = 50 Hz` (`1/(2π f_a)` = 3.2 ms at DC). The output Butterworth (5th order, 50 Hz) delays
//! the other channels by ≈ 10 ms. Noise: the raw HODO's quantization noise (≈ 11 rad/s² RMS on the
//! rehabilitation robot) is cut by `B₂` and `L` (3rd order above `f_c`); the accelerometer's
//! white noise passes `1 − L` at ≈ unit gain and then the `f_a` low-pass.
//!
//! # Validity
//! The fused value is valid when both inputs are valid this cycle and both paths have been
//! primed. When HODO is invalid, the model path holds (`l`, `B₂` coast on their own last
//! output) and the value is invalid; when the accelerometer is invalid, `d = 0` (the sensor path
//! decays towards 0 with `f_c`'s time constant) and the value is invalid; the first valid
//! accelerometer sample after an outage only re-primes `y[k−1]`, so no step crosses the gap.
//! No allocation, no panic; all state is a few `f64`.

use crate::filter::{FilterError, SosCoeffs, SosFilter};

/// The fusion's TOML section (`[estimator.fusion]`); every key optional.
#[derive(Debug, Clone, Copy, PartialEq, serde::Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct FusionConfig {
    /// Crossover `f_c` between the model path (below) and the accelerometer path (above) (Hz).
    pub crossover_hz: f64,
    /// Cutoff `f_m` of the 2nd-order Butterworth on the raw model-based estimate (Hz).
    pub model_lowpass_hz: f64,
    /// Cutoff `f_a` of the 1st-order low-pass on the accelerometer path (Hz).
    pub accelerometer_lowpass_hz: f64,
}

impl Default for FusionConfig {
    fn default() -> Self {
        Self {
            crossover_hz: 6.0,
            model_lowpass_hz: 60.0,
            accelerometer_lowpass_hz: 50.0,
        }
    }
}

/// Validated fusion coefficients (one set for all joints).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FusionParams {
    model: SosCoeffs,
    lambda: f64,
    beta: f64,
    alpha: f64,
    gain: f64,
}

/// Why a [`FusionConfig`] is invalid: the field and the rule.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum FusionError {
    /// A frequency out of range.
    #[error(
        "{name}: must be finite, > 0 and below the Nyquist frequency {nyquist_hz} Hz, got {value}"
    )]
    Frequency {
        /// Field name.
        name: &'static str,
        /// The value.
        value: f64,
        /// `fs/2`.
        nyquist_hz: f64,
    },
    /// The crossover is not below the two noise low-passes.
    #[error(
        "crossover_hz ({crossover_hz}) must be below model_lowpass_hz and accelerometer_lowpass_hz"
    )]
    Order {
        /// The crossover.
        crossover_hz: f64,
    },
    /// The model path's Butterworth could not be designed.
    #[error("model_lowpass_hz: {0}")]
    Filter(#[from] FilterError),
}

impl FusionParams {
    /// Validate `c` at step `dt_s`, with the discharge model's `(α, g)`
    /// ([`crate::sensors::HighPassState::coefficients`]).
    pub fn new(c: &FusionConfig, dt_s: f64, discharge: (f64, f64)) -> Result<Self, FusionError> {
        let fs = 1.0 / dt_s;
        let nyquist_hz = 0.5 * fs;
        for (name, value) in [
            ("crossover_hz", c.crossover_hz),
            ("model_lowpass_hz", c.model_lowpass_hz),
            ("accelerometer_lowpass_hz", c.accelerometer_lowpass_hz),
        ] {
            if !(value.is_finite() && value > 0.0 && value < nyquist_hz) {
                return Err(FusionError::Frequency {
                    name,
                    value,
                    nyquist_hz,
                });
            }
        }
        if !(c.crossover_hz < c.model_lowpass_hz && c.crossover_hz < c.accelerometer_lowpass_hz) {
            return Err(FusionError::Order {
                crossover_hz: c.crossover_hz,
            });
        }
        let model = SosCoeffs::butterworth_lowpass(2, c.model_lowpass_hz, fs)?;
        let pole = |f: f64| 1.0 - (-core::f64::consts::TAU * f * dt_s).exp();
        Ok(Self {
            model,
            lambda: pole(c.crossover_hz),
            beta: pole(c.accelerometer_lowpass_hz),
            alpha: discharge.0,
            gain: discharge.1,
        })
    }
}

/// Fusion state of one joint. Reset = `default()`.
#[derive(Debug, Clone, Copy, Default)]
pub struct FusionState {
    model: Option<SosFilter>,
    /// `m` of the latest step (the input `B₂` coasts on).
    m: f64,
    /// `l`.
    low: f64,
    /// `y[k−1]` while the accelerometer is valid.
    y_prev: Option<f64>,
    /// `s`.
    high: f64,
    /// `r`.
    high_lp: f64,
}

impl FusionState {
    /// One step with the raw HODO `model_rad_s2` and accelerometer `accel_rad_s2` estimates
    /// (`None` when invalid this cycle). Returns the fused acceleration (rad/s²) when valid.
    #[inline]
    pub fn step(
        &mut self,
        p: &FusionParams,
        model_rad_s2: Option<f64>,
        accel_rad_s2: Option<f64>,
    ) -> Option<f64> {
        let model_ok = match (model_rad_s2.filter(|x| x.is_finite()), &mut self.model) {
            (Some(x), Some(f)) => {
                self.m = f.step(x);
                true
            }
            (Some(x), None) => {
                self.model = Some(SosFilter::new_steady_state(p.model, x));
                self.m = x;
                self.low = x;
                true
            }
            (None, Some(f)) => {
                // Coast on the own last output: a held raw sample would be a kick.
                self.m = f.step(self.m);
                false
            }
            (None, None) => false,
        };
        if self.model.is_some() {
            self.low += p.lambda * (self.m - self.low);
        }
        let accel = accel_rad_s2.filter(|x| x.is_finite());
        let d = match (accel, self.y_prev) {
            (Some(y), Some(prev)) => (y - p.alpha * prev) / p.gain,
            _ => 0.0,
        };
        let accel_ok = accel.is_some() && self.y_prev.is_some();
        self.y_prev = accel;
        self.high = (1.0 - p.lambda) * (self.high + d);
        self.high_lp += p.beta * (self.high - self.high_lp);
        let fused = self.low + self.high_lp;
        (model_ok && accel_ok && fused.is_finite()).then_some(fused)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sensors::HighPassState;

    const DT: f64 = 1e-3;

    fn params() -> FusionParams {
        FusionParams::new(
            &FusionConfig::default(),
            DT,
            HighPassState::coefficients(0.5, DT),
        )
        .unwrap()
    }

    /// A sine seen by the accelerometer through its discharge high-pass (the same discrete
    /// model the simulator uses for a piecewise-linear input) and by the model path exactly:
    /// the fused output follows the sine within the two noise low-passes' lag, at every frequency.
    #[test]
    fn recovers_a_sine_through_the_discharge_high_pass() {
        let p = params();
        let (alpha, gain) = HighPassState::coefficients(0.5, DT);
        for f_hz in [0.2, 1.0, 6.0, 20.0] {
            let mut s = FusionState::default();
            let mut hp = HighPassState::default();
            let w = core::f64::consts::TAU * f_hz;
            let mut sq = 0.0;
            let mut n = 0.0;
            for k in 0..20_000 {
                let t = k as f64 * DT;
                let x = (w * t).sin();
                // The sensor sees the acceleration from rest at t = 0 (steady state: 0).
                let y = hp.step(alpha, gain, x);
                let out = s.step(&p, Some(x), Some(y)).unwrap_or(0.0);
                if t > 10.0 {
                    // Against the input delayed by the paths' DC group delay (≤ 3.8 ms).
                    let lagged = (w * (t - 0.0035)).sin();
                    sq += (out - lagged).powi(2);
                    n += 1.0;
                }
            }
            let rms = (sq / n).sqrt();
            // Bound: a residual lag error of ≤ 1.5 ms at 20 Hz (≈ 0.19 of the amplitude) plus
            // the low-passes' gain droop (≤ 8 % at 20 Hz); the sub-Hz sines must be near exact.
            let bound = if f_hz <= 1.0 { 0.02 } else { 0.2 };
            assert!(rms < bound, "{f_hz} Hz: rms {rms}");
        }
    }

    #[test]
    fn validity_follows_both_inputs() {
        let p = params();
        let mut s = FusionState::default();
        // First accelerometer sample only primes y[k-1].
        assert_eq!(s.step(&p, Some(1.0), Some(0.0)), None);
        assert!(s.step(&p, Some(1.0), Some(0.0)).is_some());
        assert_eq!(s.step(&p, None, Some(0.0)), None);
        assert_eq!(s.step(&p, Some(1.0), None), None);
        assert_eq!(s.step(&p, Some(1.0), Some(0.0)), None);
        assert!(s.step(&p, Some(1.0), Some(0.0)).is_some());
        assert_eq!(s.step(&p, Some(f64::NAN), Some(0.0)), None);
        let v = s.step(&p, Some(1.0), Some(0.0)).unwrap();
        assert!(v.is_finite());
    }

    #[test]
    fn config_is_validated() {
        let hp = HighPassState::coefficients(0.5, DT);
        let mut c = FusionConfig {
            crossover_hz: 0.0,
            ..FusionConfig::default()
        };
        assert!(matches!(
            FusionParams::new(&c, DT, hp),
            Err(FusionError::Frequency {
                name: "crossover_hz",
                ..
            })
        ));
        c.crossover_hz = 80.0;
        assert!(matches!(
            FusionParams::new(&c, DT, hp),
            Err(FusionError::Order { .. })
        ));
        c.crossover_hz = 6.0;
        c.accelerometer_lowpass_hz = 600.0;
        assert!(FusionParams::new(&c, DT, hp).is_err());
    }
}
