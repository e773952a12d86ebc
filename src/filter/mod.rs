//! Butterworth low-pass filters as second-order sections, matching `scipy.signal`.
//!
//! API CONTRACT (stubs; the estimation-core issue fills the bodies — keep these signatures):
//! - [`SosCoeffs::butterworth_lowpass`] designs like `butter(N, fc, fs=fs, output='sos')`.
//! - [`SosFilter`] is the per-channel causal state (`sosfilt`), allocation-free per sample.
//! - [`sosfiltfilt`] is the zero-phase offline filter (default `padtype='odd'`).

/// Maximum number of second-order sections (order ≤ 16).
pub const MAX_SECTIONS: usize = 8;

/// Errors designing or applying a filter.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum FilterError {
    /// Order outside 1..=16.
    #[error("order {0} not in 1..=16")]
    BadOrder(usize),
    /// Cutoff not in (0, fs/2).
    #[error("cutoff {cutoff_hz} Hz must be in (0, {nyquist_hz}) for fs = {fs_hz} Hz")]
    BadCutoff {
        /// Given cutoff.
        cutoff_hz: f64,
        /// Given sample rate.
        fs_hz: f64,
        /// fs/2.
        nyquist_hz: f64,
    },
    /// Signal too short for the zero-phase padding (or empty).
    #[error("signal of {len} samples is too short for zero-phase filtering (needs more than {padlen})")]
    TooShort {
        /// Given length.
        len: usize,
        /// Padding length.
        padlen: usize,
    },
}

/// Immutable SOS coefficients: rows `[b0, b1, b2, 1, a1, a2]`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SosCoeffs {
    /// Sections (first `n_sections` are used).
    pub sections: [[f64; 6]; MAX_SECTIONS],
    /// Number of sections in use.
    pub n_sections: usize,
}

impl SosCoeffs {
    /// Butterworth low-pass of `order` with cutoff `cutoff_hz` at sample rate `fs_hz`.
    pub fn butterworth_lowpass(_order: usize, _cutoff_hz: f64, _fs_hz: f64) -> Result<Self, FilterError> {
        todo!("estimation-core issue")
    }
}

/// Per-channel causal filter state (direct form II transposed, as `sosfilt`).
#[derive(Debug, Clone, Copy)]
pub struct SosFilter {
    /// Coefficients (copied; they are small).
    pub coeffs: SosCoeffs,
    /// State, two values per section.
    pub state: [[f64; 2]; MAX_SECTIONS],
}

impl SosFilter {
    /// Fresh (zero) state.
    pub fn new(coeffs: SosCoeffs) -> Self {
        Self { coeffs, state: [[0.0; 2]; MAX_SECTIONS] }
    }
    /// Filter one sample.
    pub fn step(&mut self, _x: f64) -> f64 {
        todo!("estimation-core issue")
    }
}

/// Zero-phase forward–backward filtering with SciPy's default odd padding.
pub fn sosfiltfilt(_coeffs: &SosCoeffs, _x: &[f64]) -> Result<Vec<f64>, FilterError> {
    todo!("estimation-core issue")
}
