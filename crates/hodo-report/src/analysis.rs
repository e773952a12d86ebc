//! From a [`Recording`] to a [`Report`]: the reference, the baseline and every comparison.
//!
//! # Reference `q̈_ref` (rad/s²)
//! 1. Angle: the link encoder counts of every row, in order, through the estimator's own
//!    [`EncoderUnwrap`] with the config's calibration (`q = direction·(unwrapped count −
//!    zero offset)·2π/resolution`); a missing frame, an error flag or a count out of range is no
//!    angle (and the unwrapper holds its last valid count, as in the gateway).
//! 2. Segments: the rows of the window (`--from`/`--to`, seconds since the first sample) are
//!    split into maximal runs of consecutive samples of one session with an angle (a sample
//!    with two different frames of one sensor has none). Nothing is compared across a
//!    gap: every difference, filter and statistic works inside one segment.
//! 3. Second difference, **central**: `d²q[i] = (q[i+1] − 2q[i] + q[i−1])·f_s²` for positions
//!    `1..len−1` of the segment. It is centred on `i`, so it has no half-sample lag (a backward
//!    difference is one sample late, which raises the floor against the truth).
//! 4. Zero-phase filter: `sosfiltfilt` (SciPy's defaults: odd padding of `3·ntaps` samples,
//!    steady-state start of both passes) with the configured `output_filter` Butterworth
//!    (order, cutoff, `fs_hz`). A segment needs more than `padlen + 2` samples and more than
//!    twice the margin; shorter ones are skipped (counted in `segments`).
//! 5. Margin: the first and last `m = max(2, round(margin_s·f_s))` positions of every segment
//!    are excluded from all statistics, where the padding of `sosfiltfilt` and the observers'
//!    restart after a gap show.
//!
//! # Baseline (rad/s²)
//! What a plain numerical differentiation gives live: the **backward** second difference
//! `(q[i] − 2q[i−1] + q[i−2])·f_s²` (positions `2..len`), through the same Butterworth run
//! causally (`sosfilt`, started at the steady state of its first input). It shows what the
//! observers add over differentiation.
//!
//! # Everything else
//! Estimates (value with its validity flag, see [`crate::collect`]) are compared with the
//! reference and, where truth is present, with the truth ([`crate::compare`]). The reference
//! itself is compared with the truth too (interior, and with the ends kept): that is the floor
//! below which no estimate can be judged against the reference. Torque, external torque and
//! force are summarized over the window rows where they are valid.

use crate::collect::{Column, Recording, COUNT_ERROR, NO_COUNT, VALID};
use crate::compare::{compare, stats_over, CompareSpec, Comparison, Seg};
use crate::ReportError;
use hodo_estimation::filter::{sosfiltfilt, SosCoeffs, SosFilter};
use hodo_estimation::sensors::{EncoderCalibration, EncoderSample, EncoderUnwrap};
use serde::Serialize;

/// The bands of the band errors `[lo, hi)` (Hz): the paper's 0–1, 1–5, 5–8 Hz, then the rest
/// up to Nyquist, so that they add up to the whole error.
pub const BANDS_HZ: [[f64; 2]; 6] = [
    [0.0, 1.0],
    [1.0, 5.0],
    [5.0, 8.0],
    [8.0, 20.0],
    [20.0, 50.0],
    [50.0, f64::INFINITY],
];

/// Report parameters.
#[derive(Debug, Clone, PartialEq)]
pub struct Params {
    /// Sample rate (Hz).
    pub fs_hz: f64,
    /// Butterworth order of the reference's zero-phase filter and the baseline's causal one.
    pub filter_order: usize,
    /// Its cutoff (Hz).
    pub cutoff_hz: f64,
    /// Margin at both ends of every segment (s).
    pub margin_s: f64,
    /// Link encoder calibration per joint (config order).
    pub link_encoders: Vec<EncoderCalibration>,
    /// Window start, seconds since the first sample (None = the start).
    pub from_s: Option<f64>,
    /// Window end, seconds since the first sample (None = the end).
    pub to_s: Option<f64>,
    /// Joints to report (0-based); None = all.
    pub joints: Option<Vec<usize>>,
    /// Lag search range (s).
    pub lag_min_s: f64,
    /// Lag search range (s).
    pub lag_max_s: f64,
    /// Shortest run used for band errors (s).
    pub min_run_s: f64,
    /// Length of the time-series figure's window (s).
    pub figure_window_s: f64,
    /// Longest stretch used for the spectra figures (s).
    pub spectrum_max_s: f64,
}

impl Params {
    /// The defaults for a config's sample rate, filter and calibrations: margin 0.5 s, lags
    /// −20…100 ms, band runs of at least 1 s; figures: a 2 s time series, spectra over at most
    /// 60 s.
    pub fn new(fs_hz: f64, order: usize, cutoff_hz: f64, links: Vec<EncoderCalibration>) -> Self {
        Self {
            fs_hz,
            filter_order: order,
            cutoff_hz,
            margin_s: 0.5,
            link_encoders: links,
            from_s: None,
            to_s: None,
            joints: None,
            lag_min_s: -0.020,
            lag_max_s: 0.100,
            min_run_s: 1.0,
            figure_window_s: 2.0,
            spectrum_max_s: 60.0,
        }
    }
}

/// One segment as reported.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SegmentInfo {
    /// Start, seconds since the first sample.
    pub start_s: f64,
    /// Samples.
    pub samples: usize,
    /// Long enough to be used.
    pub used: bool,
}

/// One estimate's results.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct EstimateReport {
    /// Signal name (`HodoAccel`), or `Baseline` for the report's own.
    pub name: String,
    /// Its validity flag in the DBC, if any.
    pub valid_flag: Option<String>,
    /// Computed by the report (the baseline), not read from the log.
    pub computed: bool,
    /// Interior samples where the estimate is valid.
    pub valid_samples: usize,
    /// Interior samples where its frame is there but flagged invalid (excluded).
    pub invalid_samples: usize,
    /// Interior samples without its frame (excluded).
    pub missing_samples: usize,
    /// Against the reference; None when no interior sample is valid.
    pub vs_reference: Option<Comparison>,
    /// Against the truth, where present.
    pub vs_truth: Option<Comparison>,
}

/// Summary of a torque signal over the window.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Summary {
    /// Signal.
    pub name: String,
    /// Valid samples.
    pub samples: usize,
    /// Samples flagged invalid or missing.
    pub invalid_samples: usize,
    /// Mean.
    pub mean: f64,
    /// RMS.
    pub rms: f64,
    /// Minimum.
    pub min: f64,
    /// Maximum.
    pub max: f64,
    /// RMS error against the truth, where present.
    pub rms_vs_truth: Option<f64>,
    /// Largest |error| against the truth.
    pub max_abs_vs_truth: Option<f64>,
    /// Mean error against the truth.
    pub mean_vs_truth: Option<f64>,
}

/// The reference against the truth.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ReferenceFloor {
    /// Interior, as every estimate is judged.
    pub interior: Comparison,
    /// RMS with the ends kept (every position of every used segment).
    pub rms_ends_kept: f64,
    /// Samples with the ends kept.
    pub samples_ends_kept: usize,
}

/// Per-joint results.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct JointReport {
    /// Joint number (1-based).
    pub joint: usize,
    /// `ok`, or why there are no numbers (`no sensor frames`, `no link encoder frames (NAME)
    /// among the sensor frames`, `every link encoder sample is invalid`, `window shorter than
    /// the filter needs`).
    pub status: String,
    /// Rows in the window.
    pub samples: usize,
    /// Rows without a link encoder frame.
    pub link_missing: usize,
    /// Rows whose link encoder reading is flagged or out of range.
    pub link_invalid: usize,
    /// Segments (runs between gaps).
    pub segments: Vec<SegmentInfo>,
    /// Interior samples of the used segments.
    pub interior_samples: usize,
    /// Estimates, DBC order, then the baseline.
    pub estimates: Vec<EstimateReport>,
    /// The reference against the truth, where present.
    pub reference_vs_truth: Option<ReferenceFloor>,
    /// Elastic torque.
    pub torque: Option<Summary>,
    /// External torque.
    pub ext_torque: Option<Summary>,
}

/// Force against the truth, per estimate.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ForceReport {
    /// `robust`, `gm` or `ndob` ([`crate::collect::FORCE_SIGNALS`]).
    pub name: String,
    /// Fx.
    pub x: Summary,
    /// Fy.
    pub y: Summary,
}

/// Everything the report computed.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Report {
    /// Sample rate (Hz).
    pub fs_hz: f64,
    /// Butterworth order.
    pub filter_order: usize,
    /// Butterworth cutoff (Hz).
    pub cutoff_hz: f64,
    /// Margin at both ends of every segment (s).
    pub margin_s: f64,
    /// Lag search range (ms).
    pub lag_range_ms: [f64; 2],
    /// Window start and end, seconds since the first sample.
    pub window_s: [f64; 2],
    /// Bands `[lo, hi)` in Hz of every `bands_rms` (the last one's `hi` is null: up to Nyquist).
    pub bands_hz: Vec<[Option<f64>; 2]>,
    /// Truth was present.
    pub truth: bool,
    /// Per joint.
    pub joints: Vec<JointReport>,
    /// Force estimates (with truth, when present).
    pub force: Vec<ForceReport>,
}

/// A stretch of one segment's interior, for a figure: the reference, every estimate (NaN where
/// invalid) and the truth (NaN where absent) over the same samples.
#[derive(Debug, Clone, Default)]
pub struct Window {
    /// Row of the first sample.
    pub row0: usize,
    /// Its time, seconds since the first sample (sample `i` is at `t0_s + i / fs`).
    pub t0_s: f64,
    /// q̈_ref.
    pub reference: Vec<f64>,
    /// Per estimate, same order as [`JointData::names`].
    pub estimates: Vec<Vec<f64>>,
    /// Truth.
    pub truth: Vec<f64>,
}

/// What the figures need besides the numbers: per reported joint, the used segments (their
/// reference and baseline) and two windows: the middle `figure_window_s` of the longest
/// segment's interior (time series) and its middle `spectrum_max_s` at most (spectra).
#[derive(Debug, Clone, Default)]
pub struct JointData {
    /// Joint number (1-based).
    pub joint: usize,
    /// Used segments.
    pub segs: Vec<Seg>,
    /// Names of the estimates, baseline last.
    pub names: Vec<String>,
    /// The time-series window.
    pub timeseries: Option<Window>,
    /// The spectra window.
    pub spectrum: Option<Window>,
}

/// The middle `len` positions (at most) of the interior of the longest segment.
fn middle(segs: &[Seg], margin: usize, len: usize) -> Option<(usize, std::ops::Range<usize>)> {
    let (k, s) = segs.iter().enumerate().max_by_key(|(_, s)| s.len)?;
    let (lo, hi) = (margin, s.len.saturating_sub(margin));
    if lo >= hi {
        return None;
    }
    let want = len.min(hi - lo);
    let start = lo + (hi - lo - want) / 2;
    Some((k, start..start + want))
}

fn window_of(
    fs: f64,
    segs: &[Seg],
    at: &Option<(usize, std::ops::Range<usize>)>,
    truth: &[Vec<f64>],
) -> Option<Window> {
    let (k, r) = at.clone()?;
    Some(Window {
        row0: segs[k].row0 + r.start,
        t0_s: segs[k].t0_s + r.start as f64 / fs,
        reference: segs[k].reference[r.clone()].to_vec(),
        estimates: Vec::new(),
        truth: truth[k][r].to_vec(),
    })
}

fn column_dense(c: &Column, segs: &[Seg]) -> Vec<Vec<f64>> {
    segs.iter()
        .map(|s| {
            (s.row0..s.row0 + s.len)
                .map(|r| c.get(r).unwrap_or(f64::NAN))
                .collect()
        })
        .collect()
}

fn truth_dense(t: &[f64], segs: &[Seg]) -> Vec<Vec<f64>> {
    segs.iter()
        .map(|s| {
            (s.row0..s.row0 + s.len)
                .map(|r| {
                    t.get(r)
                        .copied()
                        .filter(|v| v.is_finite())
                        .unwrap_or(f64::NAN)
                })
                .collect()
        })
        .collect()
}

fn summary(
    name: &str,
    c: &Column,
    truth: Option<&[f64]>,
    rows: std::ops::Range<usize>,
) -> Option<Summary> {
    let (mut n, mut bad, mut sum, mut sq, mut lo, mut hi) =
        (0usize, 0usize, 0.0, 0.0, f64::INFINITY, f64::NEG_INFINITY);
    let (mut tn, mut tsum, mut tsq, mut tmax) = (0usize, 0.0, 0.0, 0.0f64);
    for r in rows {
        let Some(v) = c.get(r) else {
            bad += 1;
            continue;
        };
        n += 1;
        sum += v;
        sq += v * v;
        lo = lo.min(v);
        hi = hi.max(v);
        if let Some(t) = truth.and_then(|t| t.get(r)).filter(|t| t.is_finite()) {
            let e = v - t;
            tn += 1;
            tsum += e;
            tsq += e * e;
            tmax = tmax.max(e.abs());
        }
    }
    if n == 0 {
        return None;
    }
    Some(Summary {
        name: name.to_string(),
        samples: n,
        invalid_samples: bad,
        mean: sum / n as f64,
        rms: (sq / n as f64).sqrt(),
        min: lo,
        max: hi,
        rms_vs_truth: (tn > 0).then(|| (tsq / tn as f64).sqrt()),
        max_abs_vs_truth: (tn > 0).then_some(tmax),
        mean_vs_truth: (tn > 0).then(|| tsum / tn as f64),
    })
}

/// Compute the report. Errors (never a table of NaN): no sensor frame of the reported joints
/// in the window, or no reported joint with a usable segment (every link sample invalid, or
/// the window shorter than the filter needs). Joints without numbers next to joints with them
/// are reported with their `status`.
pub fn analyze(rec: &Recording, p: &Params) -> Result<(Report, Vec<JointData>), ReportError> {
    let coeffs = SosCoeffs::butterworth_lowpass(p.filter_order, p.cutoff_hz, p.fs_hz)
        .map_err(|e| ReportError::Filter(e.to_string()))?;
    let padlen = coeffs.padlen();
    let fs = p.fs_hz;
    let margin = ((p.margin_s * fs).round().max(0.0) as usize).max(2);
    let min_len = (padlen + 3).max(2 * margin + 1);
    let n_rows = rec.len();
    let from = p.from_s.map_or(0, |s| rec.row_at_time(s));
    let to = p.to_s.map_or(n_rows, |s| rec.row_at_time(s)).max(from);
    let spec = CompareSpec {
        fs_hz: fs,
        margin,
        lag_min: (p.lag_min_s * fs).round() as i64,
        lag_max: (p.lag_max_s * fs).round() as i64,
        bands: &BANDS_HZ,
        min_run: (p.min_run_s * fs).round().max(1.0) as usize,
    };
    let joints: Vec<usize> = match &p.joints {
        Some(j) => j.clone(),
        None => (0..rec.joints.len()).collect(),
    };
    let mut reports = Vec::new();
    let mut data = Vec::new();
    for &j in &joints {
        let Some(js) = rec.joints.get(j) else {
            return Err(ReportError::NoJoint(j + 1, rec.joints.len()));
        };
        let cal = p
            .link_encoders
            .get(j)
            .copied()
            .unwrap_or_else(|| EncoderCalibration::vlx60(0, 1));
        // 1. Angles of every row (the unwrapper runs from the first row of every session); a
        // sample with two different frames of one sensor has no angle.
        let mut unwrap = EncoderUnwrap::default();
        let q: Vec<Option<f64>> = js
            .link_count
            .iter()
            .enumerate()
            .map(|(r, &c)| {
                if r > 0 && rec.session[r] != rec.session[r - 1] {
                    unwrap = EncoderUnwrap::default();
                }
                let s = (c != NO_COUNT).then_some(EncoderSample {
                    count: c & !COUNT_ERROR,
                    error: c & COUNT_ERROR != 0,
                });
                let a = unwrap.angle_rad(&cal, s);
                a.filter(|_| !rec.conflict[r])
            })
            .collect();
        let win = from..to;
        // Samples of the window's sessions without any sensor frame count as missing.
        let gaps: usize = (from + 1..to).map(|r| rec.gap_before(r)).sum();
        let link_missing = win
            .clone()
            .filter(|&r| js.link_count[r] == NO_COUNT)
            .count()
            + gaps;
        let link_frames = win.clone().any(|r| js.link_count[r] != NO_COUNT);
        let link_invalid = win
            .clone()
            .filter(|&r| js.link_count[r] != NO_COUNT && q[r].is_none())
            .count();
        let n_samples = to - from + gaps;
        // 2. Segments.
        let mut segs = Vec::new();
        let mut infos = Vec::new();
        let mut r = from;
        while r < to {
            if q[r].is_none() {
                r += 1;
                continue;
            }
            let start = r;
            r += 1;
            while r < to && q[r].is_some() && rec.follows(r) {
                r += 1;
            }
            let len = r - start;
            let used = len >= min_len;
            infos.push(SegmentInfo {
                start_s: rec.time_s(start),
                samples: len,
                used,
            });
            if used {
                let qs: Vec<f64> = q[start..r].iter().map(|v| v.unwrap_or(0.0)).collect();
                segs.push(make_segment(start, rec.time_s(start), &qs, fs, &coeffs)?);
            }
        }
        let status = if to == from {
            "no sensor frames".to_string()
        } else if !link_frames {
            format!(
                "no link encoder frames ({}) among the sensor frames",
                rec.link_encoders.get(j).map_or("?", String::as_str)
            )
        } else if link_missing + link_invalid == n_samples {
            "every link encoder sample is invalid".to_string()
        } else if segs.is_empty() {
            "window shorter than the filter needs".to_string()
        } else {
            "ok".to_string()
        };
        let interior_samples: usize = segs.iter().map(|s| s.len - 2 * margin).sum();
        let reference: Vec<Vec<f64>> = segs.iter().map(|s| s.reference.clone()).collect();
        let truth = truth_dense(&js.truth_ddq, &segs);
        let has_truth = truth.iter().flatten().any(|v| !v.is_nan());
        let mut names = Vec::new();
        let mut estimates = Vec::new();
        let ts_at = middle(&segs, margin, (p.figure_window_s * fs) as usize);
        let sp_at = middle(&segs, margin, (p.spectrum_max_s * fs) as usize);
        let mut timeseries = window_of(fs, &segs, &ts_at, &truth);
        let mut spectrum = window_of(fs, &segs, &sp_at, &truth);
        let mut est_cols: Vec<(&str, Option<&Column>)> = js
            .estimates
            .iter()
            .map(|c| (c.name.as_str(), Some(c)))
            .collect();
        est_cols.push(("Baseline", None));
        for (name, col) in est_cols {
            let d = match col {
                Some(c) => column_dense(c, &segs),
                None => segs.iter().map(|s| s.baseline.clone()).collect(),
            };
            let (mut valid, mut invalid, mut missing) = (0, 0, 0);
            for (s, v) in segs.iter().zip(&d) {
                for i in margin..s.len - margin {
                    match col {
                        Some(c) => match c.state[s.row0 + i] {
                            VALID => valid += 1,
                            crate::collect::INVALID => invalid += 1,
                            _ => missing += 1,
                        },
                        None if v[i].is_nan() => missing += 1,
                        None => valid += 1,
                    }
                }
            }
            let vs_reference = compare(&segs, &spec, &d, &reference);
            let vs_truth = has_truth
                .then(|| compare(&segs, &spec, &d, &truth))
                .flatten();
            estimates.push(EstimateReport {
                name: name.to_string(),
                valid_flag: col.and_then(|c| c.valid_flag.clone()),
                computed: col.is_none(),
                valid_samples: valid,
                invalid_samples: invalid,
                missing_samples: missing,
                vs_reference,
                vs_truth,
            });
            names.push(name.to_string());
            for (w, at) in [(&mut timeseries, &ts_at), (&mut spectrum, &sp_at)] {
                if let (Some(w), Some((k, r))) = (w.as_mut(), at) {
                    w.estimates.push(d[*k][r.clone()].to_vec());
                }
            }
        }
        let reference_vs_truth = if has_truth {
            let interior = compare(&segs, &spec, &reference, &truth);
            let kept = stats_over(&segs, |s| 0..s.len, &reference, &truth);
            interior
                .zip(kept)
                .map(|(interior, (n, rms, _, _))| ReferenceFloor {
                    interior,
                    rms_ends_kept: rms,
                    samples_ends_kept: n,
                })
        } else {
            None
        };
        let tt = js.truth_tau.iter().any(|v| v.is_finite());
        reports.push(JointReport {
            joint: j + 1,
            status,
            samples: n_samples,
            link_missing,
            link_invalid,
            segments: infos,
            interior_samples,
            estimates: if segs.is_empty() {
                Vec::new()
            } else {
                estimates
            },
            reference_vs_truth,
            torque: summary(
                "Torque",
                &js.torque,
                tt.then_some(&js.truth_tau[..]),
                from..to,
            ),
            ext_torque: summary(
                "ExtTorque",
                &js.ext_torque,
                tt.then_some(&js.truth_tau_ext[..]),
                from..to,
            ),
        });
        data.push(JointData {
            joint: j + 1,
            segs,
            names,
            timeseries,
            spectrum,
        });
    }
    if reports.iter().all(|r| r.status == "no sensor frames") {
        return Err(ReportError::NoSensorFrames);
    }
    if let Some(r) = reports
        .iter()
        .find(|r| r.status.starts_with("no link encoder frames"))
        .filter(|_| reports.iter().all(|r| r.status != "ok"))
    {
        return Err(ReportError::NoLinkFrames(
            r.joint,
            rec.link_encoders
                .get(r.joint - 1)
                .cloned()
                .unwrap_or_default(),
        ));
    }
    if let Some(bad) = reports
        .iter()
        .find(|r| r.status != "ok")
        .filter(|_| reports.iter().all(|r| r.status != "ok"))
    {
        return Err(match bad.status.as_str() {
            "every link encoder sample is invalid" => ReportError::AllInvalid(bad.joint),
            _ => ReportError::TooShort {
                longest: reports
                    .iter()
                    .flat_map(|r| r.segments.iter().map(|s| s.samples))
                    .max()
                    .unwrap_or(0),
                needed: min_len,
                padlen,
                margin,
            },
        });
    }
    let ft = rec.force.truth_fx.iter().any(|v| v.is_finite());
    let force = rec
        .force
        .estimates
        .iter()
        .filter_map(|(name, x, y)| {
            let sx = summary(&x.name, x, ft.then_some(&rec.force.truth_fx[..]), from..to)?;
            let sy = summary(&y.name, y, ft.then_some(&rec.force.truth_fy[..]), from..to)?;
            Some(ForceReport {
                name: name.clone(),
                x: sx,
                y: sy,
            })
        })
        .collect();
    Ok((
        Report {
            fs_hz: fs,
            filter_order: p.filter_order,
            cutoff_hz: p.cutoff_hz,
            margin_s: margin as f64 / fs,
            lag_range_ms: [
                spec.lag_min as f64 * 1000.0 / fs,
                spec.lag_max as f64 * 1000.0 / fs,
            ],
            window_s: [rec.time_s(from), rec.time_s(to)],
            bands_hz: BANDS_HZ
                .iter()
                .map(|[lo, hi]| [Some(*lo), hi.is_finite().then_some(*hi)])
                .collect(),
            truth: rec.has_truth(),
            joints: reports,
            force,
        },
        data,
    ))
}

/// One segment from its angles `q` (rad): reference and baseline.
fn make_segment(
    row0: usize,
    t0_s: f64,
    q: &[f64],
    fs: f64,
    coeffs: &SosCoeffs,
) -> Result<Seg, ReportError> {
    let n = q.len();
    let fs2 = fs * fs;
    let d2: Vec<f64> = (1..n - 1)
        .map(|i| (q[i + 1] - 2.0 * q[i] + q[i - 1]) * fs2)
        .collect();
    let filtered = sosfiltfilt(coeffs, &d2).map_err(|e| ReportError::Filter(e.to_string()))?;
    let mut reference = vec![f64::NAN; n];
    reference[1..n - 1].copy_from_slice(&filtered);
    let mut baseline = vec![f64::NAN; n];
    let mut f: Option<SosFilter> = None;
    for i in 2..n {
        let x = (q[i] - 2.0 * q[i - 1] + q[i - 2]) * fs2;
        let filt = f.get_or_insert_with(|| SosFilter::new_steady_state(*coeffs, x));
        baseline[i] = filt.step(x);
    }
    Ok(Seg {
        row0,
        t0_s,
        len: n,
        reference,
        baseline,
    })
}

/// The link encoder against the truth's link angle `q`, one joint.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct AngleCheck {
    /// Joint number (1-based).
    pub joint: usize,
    /// Samples with both a valid encoder angle and a truth angle.
    pub samples: usize,
    /// Median |encoder angle − truth angle| after removing each session's median offset (rad).
    pub median_abs_rad: f64,
    /// The encoder's own error scale: `σ = √(LSB²/12 + σ_n²)`, LSB = 2π/resolution, `σ_n` its
    /// noise estimated from the data (rad).
    pub sigma_rad: f64,
}

impl AngleCheck {
    /// The truth agrees with the encoder: the median error is within 10 σ (a Gaussian error of
    /// scale σ has a median |e| of 0.67 σ).
    pub fn agrees(&self) -> bool {
        self.median_abs_rad <= 10.0 * self.sigma_rad
    }
}

fn median(v: &mut [f64]) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    let k = v.len() / 2;
    let (_, m, _) = v.select_nth_unstable_by(k, f64::total_cmp);
    *m
}

fn wrap_pi(a: f64) -> f64 {
    let t = std::f64::consts::TAU;
    a - t * (a / t).round()
}

/// Compare every reported joint's link encoder angle with the truth's `q` (rows where both
/// are there). The encoder reads `q` quantized to its LSB plus its noise, so a truth of the same
/// run differs by about `σ = √(LSB²/12 + σ_n²)`; the noise `σ_n` is estimated from the fourth
/// difference of the encoder angle (`Δ⁴q` of white noise has variance `70 σ_n²`, the motion's
/// contribution `q⁗·T⁴` is negligible at the sample rate), robustly: `σ_n = median|Δ⁴q| /
/// (0.6745·√70)`. The offset between the two (zero offset, whole turns) is removed per session
/// as the median difference. Joints with fewer than 100 common samples are not checked.
pub fn truth_angle_check(rec: &Recording, p: &Params) -> Vec<AngleCheck> {
    let joints: Vec<usize> = match &p.joints {
        Some(j) => j.clone(),
        None => (0..rec.joints.len()).collect(),
    };
    let mut out = Vec::new();
    for j in joints {
        let Some(js) = rec.joints.get(j) else {
            continue;
        };
        if js.truth_q.len() != rec.len() {
            continue;
        }
        let cal = p
            .link_encoders
            .get(j)
            .copied()
            .unwrap_or_else(|| EncoderCalibration::vlx60(0, 1));
        let mut unwrap = EncoderUnwrap::default();
        let q: Vec<Option<f64>> = js
            .link_count
            .iter()
            .enumerate()
            .map(|(r, &c)| {
                if r > 0 && rec.session[r] != rec.session[r - 1] {
                    unwrap = EncoderUnwrap::default();
                }
                let s = (c != NO_COUNT).then_some(EncoderSample {
                    count: c & !COUNT_ERROR,
                    error: c & COUNT_ERROR != 0,
                });
                unwrap.angle_rad(&cal, s).filter(|_| !rec.conflict[r])
            })
            .collect();
        let mut resid = Vec::new();
        let mut r = 0;
        while r < rec.len() {
            let sess = rec.session[r];
            let mut d = Vec::new();
            while r < rec.len() && rec.session[r] == sess {
                if let (Some(a), t) = (q[r], js.truth_q[r]) {
                    if t.is_finite() {
                        d.push(wrap_pi(a - t));
                    }
                }
                r += 1;
            }
            let mut dd = d.clone();
            let off = median(&mut dd);
            resid.extend(d.iter().map(|v| wrap_pi(v - off).abs()));
        }
        if resid.len() < 100 {
            continue;
        }
        let mut d4 = Vec::new();
        for r in 4..rec.len() {
            if (r - 3..=r).all(|k| rec.follows(k)) {
                if let (Some(a), Some(b), Some(c), Some(d), Some(e)) =
                    (q[r - 4], q[r - 3], q[r - 2], q[r - 1], q[r])
                {
                    d4.push((a - 4.0 * b + 6.0 * c - 4.0 * d + e).abs());
                }
            }
        }
        let sigma_n = if d4.is_empty() {
            0.0
        } else {
            median(&mut d4) / (0.6745 * 70f64.sqrt())
        };
        let lsb = std::f64::consts::TAU / f64::from(cal.resolution_counts.max(1));
        out.push(AngleCheck {
            joint: j + 1,
            samples: resid.len(),
            median_abs_rad: median(&mut resid),
            sigma_rad: (lsb * lsb / 12.0 + sigma_n * sigma_n).sqrt(),
        });
    }
    out
}
