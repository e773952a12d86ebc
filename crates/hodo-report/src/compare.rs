//! Comparing one series with another over the segments: error statistics, the lag that
//! minimizes the error, band errors.
//!
//! A [`Seg`] is a run of consecutive samples with a valid link encoder angle (gaps and invalid
//! readings end it). Every statistic uses only the segment's **interior**, positions
//! `[m, len − m)` with `m` the margin in samples, and only samples where both series are valid.
//! For an estimate `a` and a reference `b`, the error is `e = a − b` (rad/s²; positive = the
//! estimate is above the reference).
//!
//! - `rms = √(Σe²/n)`, `max_abs = max|e|`, `mean = Σe/n` (the bias), over the `n` samples.
//! - **Lag** (none when `a` or `b` is constant over the compared samples): `a` shifted by `L` samples, `a[i + L]` against `b[i]` for interior `i` with `i + L`
//!   inside the same segment (a positive lag means the estimate is late). `L` runs over
//!   `[lag_min, lag_max]` first in steps of [`LAG_COARSE_STEP`], then over ±(step − 1) around
//!   the best coarse one; the first `L` (in increasing order) with the smallest RMS wins. The
//!   coarse-to-fine search finds the global minimum when the RMS is unimodal over a step, as it
//!   is for a low-pass-filtered estimate (its error grows steadily away from its group delay).
//! - **Bands**: over maximal runs of interior samples where both are valid, of at least
//!   `min_run` samples (the 1 Hz resolution of the lowest band needs 1 s), the band mean squares
//!   of `e` ([`crate::spectrum::band_mean_squares`]) pooled by run length:
//!   `MS = Σ_r K_r·MS_r / Σ_r K_r`; band RMS = `√MS`.

use crate::spectrum::band_mean_squares;
use serde::Serialize;

/// Coarse step of the lag search, samples.
pub const LAG_COARSE_STEP: i64 = 5;

/// One segment: its first row in the recording, its length and its zero-phase reference
/// (NaN at the first and last position, where the central difference is not defined).
#[derive(Debug, Clone)]
pub struct Seg {
    /// First row.
    pub row0: usize,
    /// Time of the first row, seconds since the first sample.
    pub t0_s: f64,
    /// Number of samples.
    pub len: usize,
    /// q̈_ref per position (rad/s²).
    pub reference: Vec<f64>,
    /// The report's own baseline estimate per position (rad/s²; NaN for the first two).
    pub baseline: Vec<f64>,
}

/// What a comparison needs besides the two series.
#[derive(Debug, Clone, Copy)]
pub struct CompareSpec<'a> {
    /// Sample rate (Hz).
    pub fs_hz: f64,
    /// Margin at both ends of every segment (samples).
    pub margin: usize,
    /// Lag search range (samples).
    pub lag_min: i64,
    /// Lag search range (samples).
    pub lag_max: i64,
    /// Bands `[lo, hi)` (Hz).
    pub bands: &'a [[f64; 2]],
    /// Shortest run used for band errors (samples).
    pub min_run: usize,
}

/// Error of one series against another.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Comparison {
    /// Samples compared.
    pub samples: usize,
    /// RMS error.
    pub rms: f64,
    /// Largest |error|.
    pub max_abs: f64,
    /// Mean error (bias).
    pub mean: f64,
    /// The lag that minimizes the RMS error (ms; positive = the estimate is late); None when
    /// not searched (`lag_min > lag_max`) or not defined (either series is constant over the
    /// compared samples: shifting it changes nothing but which samples are compared).
    pub lag_ms: Option<f64>,
    /// RMS error after shifting by that lag.
    pub rms_aligned: Option<f64>,
    /// Band RMS errors, one per band; empty when no run is long enough.
    pub bands_rms: Vec<f64>,
    /// Samples in the runs used for the band errors.
    pub band_samples: usize,
}

/// Moments of an error.
#[derive(Debug, Clone, Copy, Default)]
struct Acc {
    n: usize,
    sum: f64,
    sum_sq: f64,
    max_abs: f64,
}

impl Acc {
    fn add(&mut self, e: f64) {
        self.n += 1;
        self.sum += e;
        self.sum_sq += e * e;
        self.max_abs = self.max_abs.max(e.abs());
    }
    fn rms(&self) -> f64 {
        (self.sum_sq / self.n as f64).sqrt()
    }
}

/// A series over the segments: one `Vec` per segment, as long as it, NaN where not valid.
pub type Series = [Vec<f64>];

fn at(x: &[f64], i: usize) -> Option<f64> {
    x.get(i).copied().filter(|v| !v.is_nan())
}

fn interior(s: &Seg, m: usize) -> std::ops::Range<usize> {
    m..s.len.saturating_sub(m).max(m)
}

/// Mean square of `a[i + lag] − b[i]` over the interiors (None when no pair).
fn lagged_rms(segs: &[Seg], m: usize, lag: i64, a: &Series, b: &Series) -> Option<f64> {
    let mut n = 0usize;
    let mut sum_sq = 0.0;
    for ((s, av), bv) in segs.iter().zip(a).zip(b) {
        let r = interior(s, m);
        // Positions i with i + lag inside the segment.
        let lo = (r.start as i64).max(-lag).max(0) as usize;
        let hi = (r.end as i64).min(s.len as i64 - lag).max(0) as usize;
        if lo >= hi {
            continue;
        }
        let shifted = &av[(lo as i64 + lag) as usize..(hi as i64 + lag) as usize];
        for (x, y) in shifted.iter().zip(&bv[lo..hi]) {
            let e = x - y;
            // NaN (either side invalid) fails the comparison and is skipped.
            if !e.is_nan() {
                n += 1;
                sum_sq += e * e;
            }
        }
    }
    (n > 0).then(|| (sum_sq / n as f64).sqrt())
}

/// Compare `a` (an estimate) with `b` (a reference) over `segs`; None when no interior sample
/// has both.
pub fn compare(segs: &[Seg], spec: &CompareSpec<'_>, a: &Series, b: &Series) -> Option<Comparison> {
    let m = spec.margin;
    let mut acc = Acc::default();
    let mut band_ms = vec![0.0; spec.bands.len()];
    let mut band_samples = 0usize;
    let mut run: Vec<f64> = Vec::new();
    // Ranges of both series over the compared samples: a constant one has no lag.
    let (mut xr, mut yr) = (
        [f64::INFINITY, f64::NEG_INFINITY],
        [f64::INFINITY, f64::NEG_INFINITY],
    );
    let flush = |run: &mut Vec<f64>, band_ms: &mut Vec<f64>, band_samples: &mut usize| {
        if run.len() >= spec.min_run.max(1) {
            let ms = band_mean_squares(run, spec.fs_hz, spec.bands);
            for (t, v) in band_ms.iter_mut().zip(ms) {
                *t += v * run.len() as f64;
            }
            *band_samples += run.len();
        }
        run.clear();
    };
    for ((s, av), bv) in segs.iter().zip(a).zip(b) {
        for i in interior(s, m) {
            match (at(av, i), at(bv, i)) {
                (Some(x), Some(y)) => {
                    xr = [xr[0].min(x), xr[1].max(x)];
                    yr = [yr[0].min(y), yr[1].max(y)];
                    acc.add(x - y);
                    run.push(x - y);
                }
                _ => flush(&mut run, &mut band_ms, &mut band_samples),
            }
        }
        flush(&mut run, &mut band_ms, &mut band_samples);
    }
    if acc.n == 0 {
        return None;
    }
    let varies = xr[1] > xr[0] && yr[1] > yr[0];
    let (lag, rms_aligned) = best_lag(segs, spec, a, b).filter(|_| varies).unzip();
    Some(Comparison {
        samples: acc.n,
        rms: acc.rms(),
        max_abs: acc.max_abs,
        mean: acc.sum / acc.n as f64,
        lag_ms: lag.map(|l| l as f64 * 1000.0 / spec.fs_hz),
        rms_aligned,
        bands_rms: if band_samples > 0 {
            band_ms
                .iter()
                .map(|v| (v / band_samples as f64).sqrt())
                .collect()
        } else {
            Vec::new()
        },
        band_samples,
    })
}

/// The lag (samples) with the smallest RMS and that RMS (see the module doc).
fn best_lag(segs: &[Seg], spec: &CompareSpec<'_>, a: &Series, b: &Series) -> Option<(i64, f64)> {
    if spec.lag_min > spec.lag_max {
        return None;
    }
    let mut best: Option<(i64, f64)> = None;
    let consider = |l: i64, best: &mut Option<(i64, f64)>| {
        if let Some(r) = lagged_rms(segs, spec.margin, l, a, b) {
            if best.is_none_or(|(bl, br)| r < br || (r == br && l < bl)) {
                *best = Some((l, r));
            }
        }
    };
    let mut l = spec.lag_min;
    while l <= spec.lag_max {
        consider(l, &mut best);
        l += LAG_COARSE_STEP;
    }
    let (c, _) = best?;
    let lo = (c - (LAG_COARSE_STEP - 1)).max(spec.lag_min);
    let hi = (c + (LAG_COARSE_STEP - 1)).min(spec.lag_max);
    for l in lo..=hi {
        consider(l, &mut best);
    }
    best
}

/// Plain error statistics of `a − b` at the positions `range(seg)` (for the reference with its
/// ends kept); None when no sample.
pub fn stats_over(
    segs: &[Seg],
    range: impl Fn(&Seg) -> std::ops::Range<usize>,
    a: &Series,
    b: &Series,
) -> Option<(usize, f64, f64, f64)> {
    let mut acc = Acc::default();
    for ((s, av), bv) in segs.iter().zip(a).zip(b) {
        for i in range(s) {
            if let (Some(x), Some(y)) = (at(av, i), at(bv, i)) {
                acc.add(x - y);
            }
        }
    }
    (acc.n > 0).then(|| (acc.n, acc.rms(), acc.max_abs, acc.sum / acc.n as f64))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn seg(len: usize) -> Seg {
        Seg {
            row0: 0,
            t0_s: 0.0,
            len,
            reference: Vec::new(),
            baseline: Vec::new(),
        }
    }

    #[test]
    fn a_constant_series_has_no_lag_a_shifted_one_has_its_shift() {
        let n = 2000;
        let segs = [seg(n)];
        let spec = CompareSpec {
            fs_hz: 1000.0,
            margin: 200,
            lag_min: -20,
            lag_max: 100,
            bands: &[[0.0, 1.0]],
            min_run: 1000,
        };
        let b: Vec<f64> = (0..n).map(|i| (i as f64 * 0.02).sin()).collect();
        let constant = [vec![3.0; n]];
        let c = compare(&segs, &spec, &constant, std::slice::from_ref(&b)).unwrap();
        assert_eq!((c.lag_ms, c.rms_aligned), (None, None));
        let late: Vec<f64> = (0..n).map(|i| ((i as f64 - 7.0) * 0.02).sin()).collect();
        let c = compare(&segs, &spec, &[late], &[b]).unwrap();
        assert_eq!(c.lag_ms, Some(7.0));
    }
}
