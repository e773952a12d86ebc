//! Decoding and zero-phase differentiation (crate doc, "Signals").

use hodo_estimation::estimator::EstimatorConfig;
use hodo_estimation::filter::{sosfiltfilt, SosCoeffs};
use hodo_estimation::sensors::{CycleInput, EncoderUnwrap};
use hodo_model::MAX_JOINTS;

/// One run of consecutive samples with every encoder valid, filtered.
#[derive(Debug, Clone, Default)]
pub struct Run {
    /// Which log.
    pub log: usize,
    /// Sample index of the run's first sample in its log.
    pub first: usize,
    /// Filtered link angles with the base calibration `q̃` (rad), per sample.
    pub q: Vec<[f64; MAX_JOINTS]>,
    /// Zero-phase `q̇` (rad/s).
    pub dq: Vec<[f64; MAX_JOINTS]>,
    /// Zero-phase `q̈` (rad/s²).
    pub ddq: Vec<[f64; MAX_JOINTS]>,
    /// Filtered deflection `d̃ = θ̃/N − q̃` (rad).
    pub d: Vec<[f64; MAX_JOINTS]>,
    /// Filtered accelerometer volts per link `[X, Y]`; `None` for a link with a missing or
    /// flagged reading anywhere in the run.
    pub accel: [Option<Vec<[f64; 2]>>; MAX_JOINTS],
    /// Samples excluded at each end (filter transients).
    pub margin: usize,
}

impl Run {
    /// Number of samples.
    pub fn len(&self) -> usize {
        self.q.len()
    }
    /// No samples.
    pub fn is_empty(&self) -> bool {
        self.q.is_empty()
    }
}

/// Raw decoded samples of one run before filtering.
#[derive(Default)]
struct RawRun {
    first: usize,
    q: Vec<[f64; MAX_JOINTS]>,
    d: Vec<[f64; MAX_JOINTS]>,
    accel: [Vec<[f64; 2]>; MAX_JOINTS],
    accel_ok: [bool; MAX_JOINTS],
}

fn filter_columns(
    coeffs: &SosCoeffs,
    rows: &[[f64; MAX_JOINTS]],
    n: usize,
) -> Option<Vec<[f64; MAX_JOINTS]>> {
    let mut out = vec![[0.0; MAX_JOINTS]; rows.len()];
    for j in 0..n {
        let col: Vec<f64> = rows.iter().map(|r| r[j]).collect();
        let f = sosfiltfilt(coeffs, &col).ok()?;
        for (o, v) in out.iter_mut().zip(f) {
            o[j] = v;
        }
    }
    Some(out)
}

/// Decode `logs` with `base`'s calibration and filter every run of valid samples with the
/// zero-phase Butterworth `coeffs`; runs shorter than the filter's padding plus margins are
/// dropped. `progress` is called with the number of samples done.
pub fn runs(
    logs: &[Vec<CycleInput>],
    base: &EstimatorConfig,
    coeffs: &SosCoeffs,
    fs_hz: f64,
    mut progress: impl FnMut(usize),
) -> Vec<Run> {
    let n = base.joints.len().min(MAX_JOINTS);
    let margin = coeffs.padlen().max((0.2 * fs_hz).round() as usize);
    let mut out = Vec::new();
    let mut done = 0;
    for (li, log) in logs.iter().enumerate() {
        let mut unwrap_m = [EncoderUnwrap::default(); MAX_JOINTS];
        let mut unwrap_l = [EncoderUnwrap::default(); MAX_JOINTS];
        let mut raw: Option<RawRun> = None;
        let finish = |r: Option<RawRun>, out: &mut Vec<Run>| {
            if let Some(r) = r {
                if r.q.len() > 2 * margin + coeffs.padlen() + 3 {
                    if let Some(run) = filter_run(li, r, coeffs, fs_hz, n, margin) {
                        out.push(run);
                    }
                }
            }
        };
        for (k, input) in log.iter().enumerate() {
            let mut q = [0.0; MAX_JOINTS];
            let mut d = [0.0; MAX_JOINTS];
            let mut ok = true;
            for j in 0..n {
                let jc = &base.joints[j];
                let jin = &input.joints[j];
                let l = unwrap_l[j].angle_rad(&jc.link_encoder, jin.link);
                let m = unwrap_m[j].angle_rad(&jc.motor_encoder, jin.motor);
                match (l, m) {
                    (Some(l), Some(m)) => {
                        q[j] = l;
                        d[j] = m / jc.gear_ratio - l;
                    }
                    _ => ok = false,
                }
            }
            if !ok {
                finish(raw.take(), &mut out);
                continue;
            }
            let r = raw.get_or_insert_with(|| RawRun {
                first: k,
                accel_ok: [true; MAX_JOINTS],
                ..RawRun::default()
            });
            r.q.push(q);
            r.d.push(d);
            for j in 0..n {
                match input.joints[j].accel {
                    Some(a) if !a.overload && !a.fault && a.volts.iter().all(|v| v.is_finite()) => {
                        r.accel[j].push([a.volts[0], a.volts[1]]);
                    }
                    _ => {
                        r.accel_ok[j] = false;
                        r.accel[j].push([f64::NAN; 2]);
                    }
                }
            }
            done += 1;
            if done % 65_536 == 0 {
                progress(done);
            }
        }
        finish(raw.take(), &mut out);
    }
    progress(done);
    out
}

fn filter_run(
    log: usize,
    r: RawRun,
    coeffs: &SosCoeffs,
    fs: f64,
    n: usize,
    margin: usize,
) -> Option<Run> {
    let len = r.q.len();
    let mut d1 = vec![[0.0; MAX_JOINTS]; len];
    let mut d2 = vec![[0.0; MAX_JOINTS]; len];
    for i in 1..len - 1 {
        for j in 0..n {
            d1[i][j] = (r.q[i + 1][j] - r.q[i - 1][j]) * 0.5 * fs;
            d2[i][j] = (r.q[i + 1][j] - 2.0 * r.q[i][j] + r.q[i - 1][j]) * fs * fs;
        }
    }
    d1[0] = d1[1];
    d1[len - 1] = d1[len - 2];
    d2[0] = d2[1];
    d2[len - 1] = d2[len - 2];
    let mut accel: [Option<Vec<[f64; 2]>>; MAX_JOINTS] = Default::default();
    for j in 0..n {
        if r.accel_ok[j] {
            let x: Vec<f64> = r.accel[j].iter().map(|a| a[0]).collect();
            let y: Vec<f64> = r.accel[j].iter().map(|a| a[1]).collect();
            let fx = sosfiltfilt(coeffs, &x).ok()?;
            let fy = sosfiltfilt(coeffs, &y).ok()?;
            accel[j] = Some(fx.into_iter().zip(fy).map(|(a, b)| [a, b]).collect());
        }
    }
    Some(Run {
        log,
        first: r.first,
        q: filter_columns(coeffs, &r.q, n)?,
        dq: filter_columns(coeffs, &d1, n)?,
        ddq: filter_columns(coeffs, &d2, n)?,
        d: filter_columns(coeffs, &r.d, n)?,
        accel,
        margin,
    })
}
