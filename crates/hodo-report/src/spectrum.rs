//! Amplitude spectra and band errors (FFT by `rustfft`).
//!
//! For a run `x[0..K)` sampled at `f_s` with DFT `X_k = Σₙ x[n]·e^{−2πikn/K}` (no window, no
//! detrending, no zero padding):
//! - the one-sided **amplitude spectrum** at `f_k = k·f_s/K`, `k = 0..=K/2`, is `|X_0|/K` at DC,
//!   `2|X_k|/K` above (and `|X_{K/2}|/K` at Nyquist for even K): a sinusoid of amplitude A on a
//!   bin shows as A;
//! - the **band mean square** of `[lo, hi)` is `(1/K²)·Σ |X_k|²` over the two-sided bins whose
//!   frequency `min(k, K−k)·f_s/K` lies in `[lo, hi)`. Summed over bands that tile `[0, ∞)` it
//!   is the mean square of `x` (Parseval), so the band RMS is the RMS of `x` after an ideal
//!   band-pass. Because the DFT is linear, the band error of an estimate is the same whether
//!   computed from the difference of the spectra of estimate and reference or from the
//!   spectrum of the difference.

use rustfft::num_complex::Complex;
use rustfft::FftPlanner;

/// The DFT of a real sequence.
fn dft(x: &[f64]) -> Vec<Complex<f64>> {
    let mut buf: Vec<Complex<f64>> = x.iter().map(|&v| Complex::new(v, 0.0)).collect();
    if buf.is_empty() {
        return buf;
    }
    let mut planner = FftPlanner::new();
    planner.plan_fft_forward(buf.len()).process(&mut buf);
    buf
}

/// One-sided amplitude spectrum of `x` at `fs_hz`: (frequencies in Hz, amplitudes in the unit
/// of `x`), bins up to `max_hz` inclusive.
pub fn amplitude_spectrum(x: &[f64], fs_hz: f64, max_hz: f64) -> (Vec<f64>, Vec<f64>) {
    let n = x.len();
    let spec = dft(x);
    let mut f = Vec::new();
    let mut a = Vec::new();
    for (k, c) in spec.iter().enumerate().take(n / 2 + 1) {
        let fk = k as f64 * fs_hz / n as f64;
        if fk > max_hz {
            break;
        }
        let one_sided = if k == 0 || 2 * k == n { 1.0 } else { 2.0 };
        f.push(fk);
        a.push(one_sided * c.norm() / n as f64);
    }
    (f, a)
}

/// Band mean squares of `x` (see the module doc) for `bands` as `[lo, hi)` in Hz.
pub fn band_mean_squares(x: &[f64], fs_hz: f64, bands: &[[f64; 2]]) -> Vec<f64> {
    let n = x.len();
    let mut out = vec![0.0; bands.len()];
    if n == 0 {
        return out;
    }
    let spec = dft(x);
    let scale = 1.0 / (n as f64 * n as f64);
    for (k, c) in spec.iter().enumerate() {
        let f = k.min(n - k) as f64 * fs_hz / n as f64;
        if let Some(b) = bands.iter().position(|[lo, hi]| f >= *lo && f < *hi) {
            out[b] += c.norm_sqr() * scale;
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_sinusoid_on_a_bin_shows_its_amplitude_and_its_power_in_its_band() {
        // 2 s at 1 kHz: 7 Hz is bin 14. Amplitude 3 → band mean square 3²/2 = 4.5 (Parseval).
        let fs = 1000.0;
        let x: Vec<f64> = (0..2000)
            .map(|n| 0.5 + 3.0 * (2.0 * std::f64::consts::PI * 7.0 * n as f64 / fs).sin())
            .collect();
        let (f, a) = amplitude_spectrum(&x, fs, 8.0);
        assert_eq!(f.len(), 17);
        assert!((a[0] - 0.5).abs() < 1e-12);
        assert!((a[14] - 3.0).abs() < 1e-12, "{}", a[14]);
        assert!(a[13] < 1e-12 && a[15] < 1e-12);
        let ms = band_mean_squares(
            &x,
            fs,
            &[[0.0, 1.0], [1.0, 5.0], [5.0, 8.0], [8.0, f64::INFINITY]],
        );
        assert!((ms[0] - 0.25).abs() < 1e-12);
        assert!(ms[1] < 1e-20);
        assert!((ms[2] - 4.5).abs() < 1e-12);
        let mean_sq = x.iter().map(|v| v * v).sum::<f64>() / x.len() as f64;
        assert!((ms.iter().sum::<f64>() - mean_sq).abs() < 1e-12);
    }
}
