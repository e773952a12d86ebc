//! Sensor models of the simulated robot: Netzer VLX-60 absolute encoders and PCB 356A01 piezo
//! accelerometers (with their conditioner), and the seeded random streams that drive noise and
//! faults. Pure numerics; frames are built in [`super::Simulator`].
//!
//! # Netzer VLX-60 (SENSORS.md)
//! `count = (zero_offset + direction · round((angle + n) / 2π · resolution)) mod resolution`
//! with `n ~ A·√0.5·N(0, 1)`: Sec. IV of the HODO paper (J. Zhang, P. Nie, Y. Chen, B. Zhang, "A
//! Joint Acceleration Estimation Method Based on a High-Order Disturbance Observer") describes the
//! position noise as "a gaussian random signal, whose variance is 0.5 and the amplitude is 2.618e-5
//! rad", read here as a unit-amplitude Gaussian of variance 0.5 scaled by `A = 2.618e-5 rad` (σ =
//! 1.851e-5 rad). The quantum of the default 18-bit encoder is 2π/262144 = 2.397e-5 rad.
//!
//! # PCB 356A01 + conditioner
//! The sensor measures the proper acceleration `a = p̈ − g` of its mounting point projected on its
//! axes (X tangential u⊥(θ_i), Y radial u(θ_i), Z normal), plus the link's structural vibration,
//! through the piezo discharge high-pass `H(s) = τ_d s / (τ_d s + 1)` (τ_d = 0.5 s, corner
//! 1/(2π τ_d) = 0.32 Hz), plus white noise; volts `V = y / 9.80665 · S[mV/g] · 1e-3 · gain`.
//! Discretisation of the high-pass at the internal step `h`, exact for a piecewise-linear input:
//! `y_{k+1} = α y_k + (τ_d/h)(1 − α)(a_{k+1} − a_k)`, `α = e^{−h/τ_d}`. The filter starts in its
//! steady state for the initial (static) acceleration, `y_0 = 0`: a piezo sensor shows no
//! gravity.
//!
//! Structural vibration: one lightly damped mode per link (default 55/65/75 Hz, ζ = 0.02) driven
//! by the tangential acceleration of the mounting point plus a small white excitation `w`:
//! `ẍ + 2ζω ẋ + ω² x = ω² u`, `u = κ a_t + w`, and the sensor adds the mode's relative response
//! `a_v = u − x` (m/s²; transfer `−(s² + 2ζωs)/(s² + 2ζωs + ω²)`: zero at DC, ≈ `u/(2ζ)` at
//! resonance) on X and `a_v/2` on Y. Integrated with semi-implicit (symplectic) Euler at the
//! internal step (`ωh ≈ 0.05` at 80 Hz and 10 kHz).

use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// A seeded random stream with Gaussian samples (Box–Muller).
#[derive(Debug, Clone)]
pub struct Stream {
    rng: ChaCha8Rng,
    spare: Option<f64>,
}

impl Stream {
    /// Stream number `stream` of `seed` (independent streams per purpose, so that enabling faults
    /// does not change the noise).
    pub fn new(seed: u64, stream: u64) -> Self {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        rng.set_stream(stream);
        Self { rng, spare: None }
    }
    /// Uniform in `[0, 1)`.
    #[inline]
    pub fn uniform(&mut self) -> f64 {
        self.rng.random::<f64>()
    }
    /// Uniform in `[lo, hi)`.
    #[inline]
    pub fn range(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.uniform()
    }
    /// True with probability `p` (`p ≤ 0` never draws a number: fault-free runs consume nothing).
    #[inline]
    pub fn chance(&mut self, p: f64) -> bool {
        p > 0.0 && self.uniform() < p
    }
    /// Standard normal.
    pub fn normal(&mut self) -> f64 {
        if let Some(s) = self.spare.take() {
            return s;
        }
        let u1 = 1.0 - self.uniform(); // (0, 1]
        let u2 = self.uniform();
        let r = (-2.0 * u1.ln()).sqrt();
        let (s, c) = (core::f64::consts::TAU * u2).sin_cos();
        self.spare = Some(r * s);
        r * c
    }
    /// A random integer in `0..n` (`n > 0`).
    pub fn below(&mut self, n: u32) -> u32 {
        ((self.uniform() * n as f64) as u32).min(n.saturating_sub(1))
    }
}

/// Encoder calibration (one encoder).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EncoderParams {
    /// Counts per turn.
    pub resolution: u32,
    /// Count at angle zero.
    pub zero_offset: u32,
    /// +1 or −1.
    pub direction: i8,
}

impl EncoderParams {
    /// The count for an angle (rad), after noise.
    pub fn count(&self, angle_rad: f64) -> u32 {
        let res = self.resolution as i64;
        let steps = (angle_rad / core::f64::consts::TAU * self.resolution as f64).round();
        let steps = if steps.is_finite() {
            (steps as i64).rem_euclid(res)
        } else {
            0
        };
        (self.zero_offset as i64 + self.direction as i64 * steps).rem_euclid(res) as u32
    }
    /// The angle an ideal decoder reads from a count (within (−π, π]... modulo one turn).
    pub fn angle(&self, count: u32) -> f64 {
        let res = self.resolution as i64;
        let raw = (count as i64 - self.zero_offset as i64).rem_euclid(res) * self.direction as i64;
        let mut a = raw.rem_euclid(res) as f64 / self.resolution as f64 * core::f64::consts::TAU;
        if a > core::f64::consts::PI {
            a -= core::f64::consts::TAU;
        }
        a
    }
}

/// Piezo high-pass, one axis.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct HighPass {
    alpha: f64,
    gain: f64,
    y: f64,
    prev_in: f64,
}

impl HighPass {
    /// For discharge time constant `tau_d_s` and step `h_s`, starting at steady state for input `a0`.
    pub fn new(tau_d_s: f64, h_s: f64, a0: f64) -> Self {
        let alpha = (-h_s / tau_d_s).exp();
        Self {
            alpha,
            gain: tau_d_s / h_s * (1.0 - alpha),
            y: 0.0,
            prev_in: a0,
        }
    }
    /// Feed the next input sample, return the output.
    #[inline]
    pub fn step(&mut self, a: f64) -> f64 {
        self.y = self.alpha * self.y + self.gain * (a - self.prev_in);
        self.prev_in = a;
        self.y
    }
    /// Current output.
    pub fn output(&self) -> f64 {
        self.y
    }
}

/// One lightly damped structural mode driven by the mount's tangential acceleration.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct VibrationMode {
    omega: f64,
    zeta: f64,
    coupling: f64,
    x: f64,
    v: f64,
}

impl VibrationMode {
    /// Mode at `freq_hz` with damping ratio `zeta` and coupling `κ`.
    pub fn new(freq_hz: f64, zeta: f64, coupling: f64, a0: f64) -> Self {
        Self {
            omega: core::f64::consts::TAU * freq_hz,
            zeta,
            coupling,
            x: coupling * a0,
            v: 0.0,
        }
    }
    /// Advance by `h` with forcing `a_t` (+ white excitation `w`); returns the vibration
    /// acceleration the sensor sees (m/s²).
    #[inline]
    pub fn step(&mut self, h: f64, a_t: f64, w: f64) -> f64 {
        if self.omega <= 0.0 || self.coupling == 0.0 {
            return 0.0;
        }
        let drive = self.coupling * a_t + w;
        let acc =
            self.omega * self.omega * (drive - self.x) - 2.0 * self.zeta * self.omega * self.v;
        self.v += h * acc;
        self.x += h * self.v;
        drive - self.x
    }
}

/// Accelerometer calibration and model parameters (one triaxial sensor).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AccelParams {
    /// Distance from joint i along link i (m).
    pub radius_m: f64,
    /// Sensitivity per axis X, Y, Z (mV/g).
    pub sensitivity_mv_per_g: [f64; 3],
    /// Conditioner gain.
    pub gain: f64,
}

impl AccelParams {
    /// Volts for an acceleration (m/s²) on `axis`.
    pub fn volts(&self, axis: usize, a_mps2: f64) -> f64 {
        a_mps2 / hodo_model::STANDARD_GRAVITY * self.sensitivity_mv_per_g[axis] * 1e-3 * self.gain
    }
    /// Acceleration (m/s²) for volts on `axis`.
    pub fn accel(&self, axis: usize, v: f64) -> f64 {
        v / (self.sensitivity_mv_per_g[axis] * 1e-3 * self.gain) * hodo_model::STANDARD_GRAVITY
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn encoder_round_trip_and_direction() {
        let e = EncoderParams {
            resolution: 262_144,
            zero_offset: 250_000,
            direction: -1,
        };
        for &a in &[0.0, 0.1, -0.1, 1.5, -3.0, 3.1] {
            let c = e.count(a);
            assert!(c < 262_144);
            let back = e.angle(c);
            assert!(
                (back - a).abs() <= core::f64::consts::TAU / 262_144.0 * 0.5 + 1e-12,
                "{a} -> {c} -> {back}"
            );
        }
        // Reversed: a positive angle lowers the count.
        assert_eq!(e.count(core::f64::consts::TAU / 262_144.0 * 10.0), 249_990);
        let f = EncoderParams {
            resolution: 262_144,
            zero_offset: 1200,
            direction: 1,
        };
        assert_eq!(
            f.count(-core::f64::consts::TAU / 262_144.0 * 1201.0),
            262_143
        );
    }

    #[test]
    fn high_pass_has_no_dc_response_and_decays_with_tau() {
        let (tau, h) = (0.5, 1e-4);
        let mut hp = HighPass::new(tau, h, 0.0);
        // Step of 1 m/s² at t = 0: output jumps to 1 then decays as e^{−t/τ}.
        let y0 = hp.step(1.0);
        assert!((y0 - (tau / h) * (1.0 - (-h / tau).exp())).abs() < 1e-12);
        let mut y = y0;
        for _ in 1..5000 {
            y = hp.step(1.0);
        }
        // After 0.5 s (= τ): e^{-1} of the initial.
        assert!(
            (y / y0 - (-(4999.0 * h) / tau).exp()).abs() < 1e-9,
            "{}",
            y / y0
        );
        for _ in 0..50_000 {
            y = hp.step(1.0);
        }
        assert!(y.abs() < 1e-4);
    }

    #[test]
    fn high_pass_matches_scipy_lsim() {
        // tests/data/sim/piezo_highpass.csv from scripts/gen_sim_fixtures.py (scipy.signal.lsim).
        let text = include_str!("../../tests/data/sim/piezo_highpass.csv");
        let rows: Vec<[f64; 3]> = text
            .lines()
            .filter(|l| !l.starts_with('#') && !l.starts_with('t'))
            .map(|l| {
                let v: Vec<f64> = l
                    .split(',')
                    .map(|x| x.parse().unwrap_or(f64::NAN))
                    .collect();
                [v[0], v[1], v[2]]
            })
            .collect();
        assert_eq!(rows.len(), 4000);
        let mut hp = HighPass::new(0.5, 1e-3, rows[0][1]);
        let mut worst: f64 = 0.0;
        for (k, r) in rows.iter().enumerate() {
            let y = if k == 0 { hp.output() } else { hp.step(r[1]) };
            worst = worst.max((y - r[2]).abs());
        }
        // The gravity (9.8 m/s²) never shows; the step decays; agreement to rounding.
        assert!(worst < 1e-9, "max |rust − scipy| = {worst}");
    }

    #[test]
    fn high_pass_corner_gain() {
        // At the corner f_c = 1/(2π τ) the gain is 1/√2; at 10 Hz ≈ 1; at 0.032 Hz ≈ 0.1.
        let tau = 0.5;
        let h = 1e-4;
        for (f, expect) in [
            (
                1.0 / (core::f64::consts::TAU * tau),
                core::f64::consts::FRAC_1_SQRT_2,
            ),
            (10.0, 0.9988),
            (0.0318, 0.0995),
        ] {
            let mut hp = HighPass::new(tau, h, 0.0);
            let w = core::f64::consts::TAU * f;
            let n_settle = (10.0 * tau / h) as usize;
            let n_period = (1.0 / f / h) as usize;
            let mut peak: f64 = 0.0;
            for k in 0..(n_settle + 2 * n_period) {
                let y = hp.step((w * k as f64 * h).sin());
                if k > n_settle {
                    peak = peak.max(y.abs());
                }
            }
            assert!(
                (peak - expect).abs() < 0.01 * expect + 1e-3,
                "f {f}: {peak} vs {expect}"
            );
        }
    }

    #[test]
    fn gaussian_statistics() {
        let mut s = Stream::new(42, 3);
        let n = 200_000;
        let (mut m, mut v) = (0.0, 0.0);
        for _ in 0..n {
            let x = s.normal();
            m += x;
            v += x * x;
        }
        m /= n as f64;
        v = v / n as f64 - m * m;
        assert!(m.abs() < 0.01, "{m}");
        assert!((v - 1.0).abs() < 0.01, "{v}");
    }

    #[test]
    fn vibration_mode_resonates_and_ignores_dc() {
        let mut v = VibrationMode::new(60.0, 0.02, 0.05, 0.0);
        let h = 1e-4;
        let mut last = 0.0;
        for _ in 0..100_000 {
            last = v.step(h, 3.0, 0.0);
        }
        assert!(last.abs() < 1e-6, "DC leaks: {last}");
        let mut v = VibrationMode::new(60.0, 0.02, 0.05, 0.0);
        let mut peak: f64 = 0.0;
        for k in 0..100_000 {
            let t = k as f64 * h;
            let y = v.step(h, (core::f64::consts::TAU * 60.0 * t).sin(), 0.0);
            if t > 5.0 {
                peak = peak.max(y.abs());
            }
        }
        // Relative response at resonance ≈ κ/(2ζ) = 1.25.
        assert!(peak > 0.8 && peak < 1.7, "{peak}");
    }
}
