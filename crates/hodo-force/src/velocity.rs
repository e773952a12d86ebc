//! Accelerometer-aided joint velocity for the robust estimator (`force.robust.velocity =
//! "accelerometer_aided"`).
//!
//! # Why
//! For `p = 1` the robust estimator's `η` is the end-effector velocity, so the held estimate
//! `K_0 η` carries the velocity noise `K_0 σ_v`, and the assist multiplies it by `Ψ` (see
//! [`super::assist`], "Choosing T, T_0 and K_0 at 1 kHz"). A backward difference of the VLX-60
//! link angles (noise 2.6e-5 rad) has `σ_v ≈ 0.03 rad/s` at 1 kHz: ≈ 0.5 kN after `Ψ K_0`. Paper
//! 002 measures velocity with gyroscopes; the rehabilitation robot has a PCB 356A01 on every
//! link instead. This observer fuses the two: the accelerometer-derived joint acceleration
//! drives the prediction (fast, no differentiation), the link encoder corrects it at low
//! frequency (no drift, and the 356A01's AC coupling below ≈ 0.3 Hz is irrelevant).
//!
//! # Difference equations (per joint, sample period `dt`)
//! With `a_k` the accelerometer-derived joint acceleration (rad/s²) and `q_k` the link angle
//! (rad):
//!
//! - predict (trapezoidal in the acceleration):
//!   `v⁻ = v̂_{k−1} + dt (a_{k−1} + a_k)/2`, `q⁻ = q̂_{k−1} + dt (v̂_{k−1} + v⁻)/2`;
//! - correct with the residual `r = q_k − q⁻`:
//!   `q̂_k = q⁻ + l_1 r`, `v̂_k = v⁻ + l_2 r`.
//!
//! For an exact acceleration the estimation error obeys `e_k = (I − L C) A e_{k−1}`,
//! `A = [[1, dt], [0, 1]]`, `C = [1, 0]`, with characteristic polynomial
//! `z² − (2 − l_1 − l_2 dt) z + (1 − l_1)`. The gains put both poles at `p = e^{−2π f_c dt}`
//! (critically damped, bandwidth `f_c`): `l_1 = 1 − p²`, `l_2 = (1 − p)²/dt`. A constant
//! accelerometer bias `b` leaves, in steady state, the velocity offset
//! `b (l_1/l_2 − dt/2)` ≈ `2b/(2π f_c)` (and an angle offset `(1 − l_1) dt b/l_2`). The robust
//! estimator does not see a constant offset: for p = 1 it uses velocity *differences*
//! (`η_k − η_0` is the change of the end-effector velocity); only the slow variation of the
//! accelerometer error (configuration-dependent gravity projection, the 356A01's AC
//! coupling) reaches it, as a slowly varying force error.
//!
//! Noise: the encoder noise reaches `v̂` through a band-pass of bandwidth `f_c`, the
//! accelerometer noise through its integral high-passed at `f_c`. With `f_c = 3 Hz` (the
//! default), the VLX-60 noise and the 356A01's 0.03 m/s² at 0.25 m, the velocity noise at
//! rest drops from 2.1e-2 rad/s (backward difference) to 9.7e-4 rad/s (unit test below).
//!
//! Gravity: on a robot with gravity in its plane (the rehabilitation robot) the 356A01's AC
//! coupling passes the *changing* gravity projection; the estimator's accelerometer gravity
//! compensation (`estimator.accelerometer.gravity_compensation = true`) removes it, and the
//! config validation requires it with this velocity source (without it `load3` shows biases
//! of 2–5 rad/s² and the loop diverges). With it, on `load3` (3-link, 10–50 kg, 1 kHz) the
//! per-sample force estimate drops from 20 N rms to 1.1 N rms (`tests/integration/force_load3.rs`).
//!
//! A missing accelerometer sample reuses the previous acceleration. Priming: the first step
//! takes `q̂ = q_k` and the encoder velocity as `v̂`. Allocation-free and panic-free; non-finite
//! inputs leave the state untouched and return the encoder velocity.

use super::ForceParamError;

/// Validated observer gains.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AidedVelocityParams {
    dt_s: f64,
    bandwidth_hz: f64,
    l1: f64,
    l2_per_s: f64,
}

impl AidedVelocityParams {
    /// Gains for a critically damped error loop of bandwidth `bandwidth_hz` at period `dt_s`.
    /// The bandwidth must be positive and below a tenth of the sample rate.
    pub fn from_bandwidth(bandwidth_hz: f64, dt_s: f64) -> Result<Self, ForceParamError> {
        if !(dt_s.is_finite() && dt_s > 0.0) {
            return Err(ForceParamError::new(
                "force.robust.dt_s",
                format!("must be positive and finite, got {dt_s}"),
            ));
        }
        let max = 0.1 / dt_s;
        if !(bandwidth_hz.is_finite() && bandwidth_hz > 0.0 && bandwidth_hz <= max) {
            return Err(ForceParamError::new(
                "force.robust.velocity_bandwidth_hz",
                format!(
                    "must be in (0, {max}] Hz (a tenth of the sample rate), got {bandwidth_hz}"
                ),
            ));
        }
        let p = (-std::f64::consts::TAU * bandwidth_hz * dt_s).exp();
        Ok(Self {
            dt_s,
            bandwidth_hz,
            l1: 1.0 - p * p,
            l2_per_s: (1.0 - p) * (1.0 - p) / dt_s,
        })
    }

    /// `f_c` (Hz).
    pub fn bandwidth_hz(&self) -> f64 {
        self.bandwidth_hz
    }

    /// `(l_1, l_2)` (dimensionless, s⁻¹).
    pub fn gains(&self) -> (f64, f64) {
        (self.l1, self.l2_per_s)
    }
}

/// State of one joint. Reset = [`AidedVelocity::new`].
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct AidedVelocity {
    q: f64,
    v: f64,
    a: f64,
    primed: bool,
}

impl AidedVelocity {
    /// Fresh, unprimed state.
    pub fn new() -> Self {
        Self::default()
    }

    /// One sample: link angle `q_rad`, accelerometer-derived acceleration `accel_rad_s2`
    /// (`None` when the accelerometer is invalid this cycle), the encoder velocity
    /// `encoder_dq_rad_s` (used to prime). Returns the fused velocity (rad/s).
    #[inline]
    pub fn step(
        &mut self,
        p: &AidedVelocityParams,
        q_rad: f64,
        accel_rad_s2: Option<f64>,
        encoder_dq_rad_s: f64,
    ) -> f64 {
        let a = accel_rad_s2.filter(|a| a.is_finite()).unwrap_or(self.a);
        if !(q_rad.is_finite() && encoder_dq_rad_s.is_finite()) {
            return encoder_dq_rad_s;
        }
        if !self.primed {
            *self = Self {
                q: q_rad,
                v: encoder_dq_rad_s,
                a,
                primed: true,
            };
            return self.v;
        }
        let dt = p.dt_s;
        let v_pred = self.v + dt * 0.5 * (self.a + a);
        let q_pred = self.q + dt * 0.5 * (self.v + v_pred);
        let r = q_rad - q_pred;
        let (q, v) = (q_pred + p.l1 * r, v_pred + p.l2_per_s * r);
        if q.is_finite() && v.is_finite() {
            *self = Self {
                q,
                v,
                a,
                primed: true,
            };
        }
        self.v
    }

    /// The position estimate `q̂` (rad), for the loop model's replica test.
    #[cfg(test)]
    pub(crate) fn position_rad(&self) -> f64 {
        self.q
    }
}

#[cfg(test)]
#[allow(clippy::expect_used, clippy::unwrap_used)]
mod tests {
    use super::*;

    /// Deterministic uniform noise in [−1, 1] (xorshift64*), so the tests need no RNG crate.
    struct Noise(u64);
    impl Noise {
        fn next(&mut self) -> f64 {
            self.0 ^= self.0 >> 12;
            self.0 ^= self.0 << 25;
            self.0 ^= self.0 >> 27;
            let x = self.0.wrapping_mul(0x2545_F491_4F6C_DD1D) >> 11;
            x as f64 / (1u64 << 52) as f64 - 1.0
        }
    }

    #[test]
    fn error_poles_are_where_the_bandwidth_puts_them() {
        let dt = 1e-3;
        let p = AidedVelocityParams::from_bandwidth(5.0, dt).expect("valid");
        assert_eq!(
            p.bandwidth_hz(),
            5.0,
            "the getter (cargo-mutants: `→ 0.0` passed)"
        );
        let (l1, l2) = p.gains();
        let z = (-std::f64::consts::TAU * 5.0 * dt).exp();
        // z² − (2 − l1 − l2 dt) z + (1 − l1) = (z − p)².
        assert!((2.0 - l1 - l2 * dt - 2.0 * z).abs() < 1e-12 && (1.0 - l1 - z * z).abs() < 1e-12);
        assert!(AidedVelocityParams::from_bandwidth(0.0, dt).is_err());
        assert!(AidedVelocityParams::from_bandwidth(200.0, dt).is_err());
        assert!(AidedVelocityParams::from_bandwidth(f64::NAN, dt).is_err());
        // A bad period is named as such (cargo-mutants: its `finite && > 0` as `||` let −1 ms
        // and ∞ through, to fail as a bandwidth out of range).
        for bad in [-1e-3, 0.0, f64::INFINITY, f64::NAN] {
            let e = AidedVelocityParams::from_bandwidth(5.0, bad).expect_err("refused");
            assert!(e.to_string().contains("force.robust.dt_s"), "{bad}: {e}");
        }
    }

    #[test]
    fn exact_inputs_give_the_exact_velocity_and_a_bias_the_predicted_offset() {
        let dt = 1e-3;
        let p = AidedVelocityParams::from_bandwidth(3.0, dt).expect("valid");
        let (l1, l2) = p.gains();
        // q = sin(2π t) rad with its exact acceleration, then with a 0.5 rad/s² accelerometer
        // bias: after the transient the error is the steady-state offset b (l1/l2 − dt/2).
        for bias in [0.0, 0.5] {
            let mut s = AidedVelocity::new();
            let w = std::f64::consts::TAU;
            let offset = bias * (l1 / l2 - dt / 2.0);
            let mut worst_late: f64 = 0.0;
            for k in 0..5000 {
                let t = k as f64 * dt;
                let v = s.step(
                    &p,
                    (w * t).sin(),
                    Some(-w * w * (w * t).sin() + bias),
                    w * (w * t).cos(),
                );
                if t > 2.0 {
                    worst_late = worst_late.max((v - w * (w * t).cos() - offset).abs());
                }
            }
            // What remains is the trapezoidal prediction error, O(dt²).
            assert!(
                worst_late < 2e-4,
                "bias {bias}: offset {offset}, residual {worst_late}"
            );
        }
        assert!(
            (0.5 * (l1 / l2 - dt / 2.0) - 2.0 * 0.5 / (std::f64::consts::TAU * 3.0)).abs() < 2e-3
        );
    }

    #[test]
    fn vlx60_noise_drops_twentyfold_against_the_backward_difference() {
        let dt = 1e-3;
        let p = AidedVelocityParams::from_bandwidth(3.0, dt).expect("valid");
        let mut s = AidedVelocity::new();
        let mut n = Noise(0x9E37_79B9_7F4A_7C15);
        // At rest: encoder noise amplitude 2.6e-5 rad (uniform, as in vcan-sim) and the
        // 356A01's 0.03 m/s² rms at a 0.25 m radius (uniform with the same rms).
        let (qa, aa) = (2.6e-5, 0.03 / 0.25 * 3f64.sqrt());
        let (mut prev, mut sum_fd, mut sum_fused, mut count) = (0.0, 0.0, 0.0, 0.0);
        for k in 0..20_000 {
            let q = qa * n.next();
            let fd = (q - prev) / dt;
            prev = q;
            let v = s.step(&p, q, Some(aa * n.next()), fd);
            if k > 2000 {
                sum_fd += fd * fd;
                sum_fused += v * v;
                count += 1.0;
            }
        }
        let (rms_fd, rms_fused) = ((sum_fd / count).sqrt(), (sum_fused / count).sqrt());
        println!("backward difference {rms_fd:.3e} rad/s rms, fused {rms_fused:.3e} rad/s rms");
        assert!(
            rms_fd > 0.02 && rms_fused < rms_fd / 20.0,
            "backward difference {rms_fd} rad/s, fused {rms_fused} rad/s"
        );
    }

    #[test]
    fn missing_accelerometer_reuses_the_last_acceleration_and_bad_input_keeps_the_state() {
        let dt = 1e-3;
        let p = AidedVelocityParams::from_bandwidth(5.0, dt).expect("valid");
        let mut s = AidedVelocity::new();
        s.step(&p, 0.0, Some(2.0), 0.0);
        let mut t = s;
        let a = s.step(&p, 1e-6, None, 0.0);
        let b = t.step(&p, 1e-6, Some(2.0), 0.0);
        assert_eq!(a, b);
        let before = s;
        assert_eq!(s.step(&p, f64::NAN, Some(1.0), 0.25), 0.25);
        assert_eq!(s, before);
        // An update that overflows in one of the two states only (here the velocity: primed
        // at 0.8e308 rad/s, then a residual of 1.5e308 rad) is not taken either; the last finite
        // state stays (cargo-mutants: the guard's `&&` as `||` took it).
        let mut s = AidedVelocity::new();
        s.step(&p, 0.0, Some(0.0), 0.8e308);
        let before = s;
        assert_eq!(s.step(&p, 1.5e308, Some(0.0), 0.0), 0.8e308);
        assert_eq!(s, before);
    }
}
