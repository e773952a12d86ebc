//! The three stages of the crate doc and the result.

use crate::chain::{parameters_of, Chain, MAX_PARAMS, PARAMS_PER_LINK};
use crate::signals::{runs, Run};
use crate::IdentifyError;
use hodo_estimation::estimator::EstimatorConfig;
use hodo_estimation::filter::SosCoeffs;
use hodo_estimation::sensors::{CycleInput, HighPassState};
use hodo_model::{ChainModel, JointVector, LinkParams, MAX_JOINTS, STANDARD_GRAVITY};
use nalgebra::{DMatrix, DVector};

/// A known payload attached during a time window of the logs.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Payload {
    /// Mass (kg).
    pub mass_kg: f64,
    /// Position in the last link's frame (m): along the link from the last joint, and normal.
    pub at_m: [f64; 2],
    /// Attached from … to (s since each log's first sample).
    pub window_s: (f64, f64),
}

/// Tuning of the method (defaults documented in the crate doc).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Options {
    /// Zero-phase low-pass cutoff (Hz).
    pub cutoff_hz: f64,
    /// Its Butterworth order.
    pub filter_order: usize,
    /// Every how many samples a dynamics row is taken.
    pub decimate: usize,
    /// Largest accepted condition number of the equilibrated regressor.
    pub max_condition: f64,
}

impl Default for Options {
    fn default() -> Self {
        Self {
            cutoff_hz: 10.0,
            filter_order: 4,
            decimate: 10,
            max_condition: 1000.0,
        }
    }
}

/// Where a parameter's value comes from.
#[derive(Debug, Clone, PartialEq)]
pub enum Source {
    /// Identified, with its standard error.
    Identified {
        /// Standard error (same unit).
        sigma: f64,
    },
    /// Kept from the base config, and why.
    Kept(String),
}

/// One parameter of the output.
#[derive(Debug, Clone, PartialEq)]
pub struct Param {
    /// Dotted TOML table of the config (`estimator.joints.2.link_encoder`: 1-based array index).
    pub table: String,
    /// Key in that table.
    pub key: String,
    /// The value written.
    pub value: f64,
    /// The base config's value.
    pub base: f64,
    /// Where it comes from.
    pub source: Source,
}

/// Everything `identify` found.
#[derive(Debug, Clone)]
pub struct Identified {
    /// The base `[estimator]` with the identified values.
    pub config: EstimatorConfig,
    /// Every parameter written, with its source.
    pub params: Vec<Param>,
    /// Static poses found (and with the payload).
    pub poses: (usize, usize),
    /// Condition number of the equilibrated dynamics regressor.
    pub condition: f64,
    /// Condition number of the static (gravity) fit, when there is one.
    pub static_condition: Option<f64>,
    /// Rows of the dynamics fit / held out.
    pub rows: (usize, usize),
    /// Residual torque RMS per joint over the fitted rows (N·m).
    pub residual_rms_nm: Vec<f64>,
    /// Residual torque RMS per joint over the held-out rows (N·m).
    pub validation_rms_nm: Vec<f64>,
    /// The spring stiffness was identified (a payload segment was there).
    pub stiffness_identified: bool,
    /// Held-out rows for figures: time (s), measured and predicted torque per joint.
    pub validation: Vec<(f64, Vec<f64>, Vec<f64>)>,
    /// Accelerometer X fit for figures, per link: time (s), measured and fitted volts.
    pub accel_fit: Vec<AccelTrace>,
    /// Notes for the user (what was kept and why).
    pub notes: Vec<String>,
    /// The identified `π` (`hodo_model::regressor` layout; the kept masses at the base's).
    pub dynamic_parameters: [f64; MAX_PARAMS],
}

fn not_excited(what: impl Into<String>) -> IdentifyError {
    IdentifyError::NotExcited(what.into())
}

/// Static pose: averaged angles (base calibration) and deflections.
#[derive(Debug, Clone, Copy)]
struct Pose {
    q: JointVector,
    d: JointVector,
    /// Mean velocity over the window (rad/s).
    v: JointVector,
    payload: bool,
}

/// Weighted least squares by the SVD of the column-equilibrated matrix.
struct Lsq {
    x: DVector<f64>,
    cov: DMatrix<f64>,
    condition: f64,
    /// Column with the largest share of the weakest singular vector.
    weakest: usize,
    residual: DVector<f64>,
}

fn lsq(a: &DMatrix<f64>, b: &DVector<f64>) -> Option<Lsq> {
    let (rows, cols) = a.shape();
    if rows <= cols {
        return None;
    }
    let scale: Vec<f64> = (0..cols)
        .map(|c| {
            let n = a.column(c).norm();
            if n > 0.0 {
                1.0 / n
            } else {
                1.0
            }
        })
        .collect();
    let mut ad = a.clone();
    for (c, s) in scale.iter().enumerate() {
        ad.column_mut(c).scale_mut(*s);
    }
    let svd = ad.svd(true, true);
    let (u, vt) = (svd.u.as_ref()?, svd.v_t.as_ref()?);
    let sv = &svd.singular_values;
    let smax = sv.max();
    let (imin, smin) =
        sv.iter().enumerate().fold(
            (0, f64::INFINITY),
            |acc, (i, &s)| if s < acc.1 { (i, s) } else { acc },
        );
    let condition = if smin > 0.0 {
        smax / smin
    } else {
        f64::INFINITY
    };
    let weakest = (0..cols)
        .max_by(|&i, &j| vt[(imin, i)].abs().total_cmp(&vt[(imin, j)].abs()))
        .unwrap_or(0);
    if !(smin > 0.0) {
        return Some(Lsq {
            x: DVector::zeros(cols),
            cov: DMatrix::zeros(cols, cols),
            condition,
            weakest,
            residual: b.clone(),
        });
    }
    let utb = u.transpose() * b;
    let mut y = DVector::<f64>::zeros(cols);
    for k in 0..cols {
        let coef = utb[k] / sv[k];
        for c in 0..cols {
            y[c] += vt[(k, c)] * coef;
        }
    }
    let x = DVector::from_iterator(cols, (0..cols).map(|c| y[c] * scale[c]));
    let residual = b - a * &x;
    let s2 = residual.norm_squared() / (rows - cols) as f64;
    let mut cov = DMatrix::zeros(cols, cols);
    for i in 0..cols {
        for j in 0..cols {
            let mut s = 0.0;
            for k in 0..cols {
                s += vt[(k, i)] * vt[(k, j)] / (sv[k] * sv[k]);
            }
            cov[(i, j)] = s2 * s * scale[i] * scale[j];
        }
    }
    Some(Lsq {
        x,
        cov,
        condition,
        weakest,
        residual,
    })
}

/// Integrated autocorrelation time of a residual series (≥ 1): the variance inflation of a mean
/// of correlated samples, `1 + 2 Σ_k ρ_k` summed while `ρ_k > 0.05`.
fn correlation_time(r: &[f64]) -> f64 {
    let n = r.len();
    if n < 8 {
        return 1.0;
    }
    let mean = r.iter().sum::<f64>() / n as f64;
    let var = r.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / n as f64;
    if !(var > 0.0) {
        return 1.0;
    }
    let mut t = 1.0;
    for lag in 1..n.min(500) {
        let c = (0..n - lag)
            .map(|i| (r[i] - mean) * (r[i + lag] - mean))
            .sum::<f64>()
            / (n as f64 * var);
        if c < 0.05 {
            break;
        }
        t += 2.0 * c;
    }
    t
}

fn phi(g: [f64; 2], th: f64) -> (f64, f64) {
    let (s, c) = th.sin_cos();
    (g[0] * s - g[1] * c, g[0] * c + g[1] * s)
}

/// A static pose: every joint slower than this (rad/s) …
const STILL_RADPS: f64 = 0.02;
/// … and accelerating less than this (rad/s²), for at least 0.5 s.
const STILL_RADPS2: f64 = 0.2;

/// Static poses of the runs (crate doc, stage A).
fn static_poses(runs: &[Run], n: usize, fs: f64, payload: Option<&Payload>) -> Vec<Pose> {
    let min_len = (0.5 * fs) as usize;
    let mut poses = Vec::new();
    for r in runs {
        let still = |k: usize| {
            (0..n).all(|j| r.dq[k][j].abs() < STILL_RADPS && r.ddq[k][j].abs() < STILL_RADPS2)
        };
        let mut k = r.margin;
        let end = r.len() - r.margin;
        while k < end {
            if !still(k) {
                k += 1;
                continue;
            }
            let start = k;
            while k < end && still(k) {
                k += 1;
            }
            if k - start >= min_len {
                // The last half: the most settled.
                let (a, b) = (start + (k - start) / 2, k - (k - start) / 10);
                let mut q = JointVector::zeros();
                let mut d = JointVector::zeros();
                let mut v = JointVector::zeros();
                for s in a..b {
                    for j in 0..n {
                        q[j] += r.q[s][j];
                        d[j] += r.d[s][j];
                        v[j] += r.dq[s][j];
                    }
                }
                q /= (b - a) as f64;
                d /= (b - a) as f64;
                v /= (b - a) as f64;
                let t0 = (r.first + a) as f64 / fs;
                let t1 = (r.first + b) as f64 / fs;
                let with = payload.is_some_and(|p| t0 >= p.window_s.0 && t1 <= p.window_s.1);
                let partly =
                    payload.is_some_and(|p| !with && t1 > p.window_s.0 && t0 < p.window_s.1);
                if !partly {
                    poses.push(Pose {
                        q,
                        d,
                        v,
                        payload: with,
                    });
                }
            }
        }
    }
    poses
}

/// Stage A result.
struct StaticFit {
    /// Absolute zero errors Δ_i and their covariance.
    delta: Vec<f64>,
    delta_cov: DMatrix<f64>,
    /// Identified stiffness (with the payload) and its σ.
    k: Option<(Vec<f64>, Vec<f64>)>,
    condition: f64,
}

fn fit_static(
    poses: &[Pose],
    chain: &Chain,
    base_k: &[f64],
    payload: Option<&Payload>,
    opts: &Options,
) -> Result<StaticFit, IdentifyError> {
    let n = chain.n;
    let with_k = payload.is_some() && poses.iter().any(|p| p.payload);
    let cols = 3 * n + if with_k { n } else { 0 };
    let plain = poses.iter().filter(|p| !p.payload).count();
    if plain < 2 * n + 1 {
        return Err(not_excited(format!(
            "{plain} static poses found, {} needed: hold the robot still for at least 0.5 s at poses spanning each joint's range (the commissioning scenario's first segment)",
            2 * n + 1
        )));
    }
    let mut delta = vec![0.0; n];
    let mut result = None;
    for _pass in 0..1 {
        let rows = poses.len() * n;
        let mut a = DMatrix::zeros(rows, cols);
        let mut b = DVector::zeros(rows);
        for (p, pose) in poses.iter().enumerate() {
            let mut th = 0.0;
            let mut thetas = [0.0; MAX_JOINTS];
            for i in 0..n {
                th += pose.q[i];
                thetas[i] = th;
            }
            let mut q_true = pose.q;
            let mut prev = 0.0;
            for i in 0..n {
                q_true[i] -= delta[i] - prev;
                prev = delta[i];
            }
            let tau_p = match payload {
                Some(pl) if pose.payload => chain.point_mass_torque(
                    &q_true,
                    &JointVector::zeros(),
                    &JointVector::zeros(),
                    pl.mass_kg,
                    pl.at_m,
                ),
                _ => JointVector::zeros(),
            };
            for j in 0..n {
                let row = p * n + j;
                a[(row, j)] = 1.0;
                for i in j..n {
                    let (f, fp) = phi(chain.gravity, thetas[i]);
                    a[(row, n + i)] = f;
                    a[(row, 2 * n + i)] = fp;
                }
                if with_k {
                    a[(row, 3 * n + j)] = -pose.d[j];
                    b[row] = -tau_p[j];
                } else {
                    b[row] = base_k[j] * pose.d[j] - tau_p[j];
                }
            }
        }
        let fit = lsq(&a, &b).ok_or_else(|| not_excited("too few static poses"))?;
        if !(fit.condition <= opts.max_condition) {
            let what = match fit.weakest {
                c if c < n => format!("the torque offset of joint {}", c + 1),
                c if c < 3 * n => format!(
                    "the gravity moment of link {} (pose it over more of its range)",
                    (c - n) % n + 1
                ),
                c => format!("the stiffness of joint {} (payload poses)", c - 3 * n + 1),
            };
            return Err(not_excited(format!(
                "the static poses' condition number {:.3e} exceeds {:.0}: {what} is not determined",
                fit.condition, opts.max_condition
            )));
        }
        for i in 0..n {
            let (ai, bi) = (fit.x[n + i], fit.x[2 * n + i]);
            delta[i] = (-bi / ai).atan();
        }
        result = Some(fit);
    }
    let Some(fit) = result else {
        return Err(not_excited("no static fit"));
    };
    // Gauss–Newton on the nonlinear form (the payload's torque rotates with Δ too), from the
    // linear solution: unknowns [c, G, Δ, k].
    let mut x = DVector::zeros(cols);
    for j in 0..n {
        x[j] = fit.x[j];
        let (ai, bi) = (fit.x[n + j], fit.x[2 * n + j]);
        x[2 * n + j] = (-bi / ai).atan();
        x[n + j] = ai / x[2 * n + j].cos();
        if with_k {
            x[3 * n + j] = fit.x[3 * n + j];
        }
    }
    let payload_torque = |pose: &Pose, dlt: &[f64]| -> JointVector {
        match payload {
            Some(pl) if pose.payload => {
                let mut q = pose.q;
                let mut prev = 0.0;
                for i in 0..n {
                    q[i] -= dlt[i] - prev;
                    prev = dlt[i];
                }
                let z = JointVector::zeros();
                chain.point_mass_torque(&q, &z, &z, pl.mass_kg, pl.at_m)
            }
            _ => JointVector::zeros(),
        }
    };
    let mut last = None;
    for _iter in 0..8 {
        let rows = poses.len() * n;
        let mut jac = DMatrix::zeros(rows, cols);
        let mut r = DVector::zeros(rows);
        let dlt: Vec<f64> = (0..n).map(|i| x[2 * n + i]).collect();
        for (p, pose) in poses.iter().enumerate() {
            let mut th = 0.0;
            let mut thetas = [0.0; MAX_JOINTS];
            for i in 0..n {
                th += pose.q[i];
                thetas[i] = th;
            }
            let tp = payload_torque(pose, &dlt);
            let mut dtp = [[0.0; MAX_JOINTS]; MAX_JOINTS];
            if pose.payload {
                for i in 0..n {
                    let h = 1e-6;
                    let mut up = dlt.clone();
                    let mut dn = dlt.clone();
                    up[i] += h;
                    dn[i] -= h;
                    let (a, b) = (payload_torque(pose, &up), payload_torque(pose, &dn));
                    for j in 0..n {
                        dtp[j][i] = (a[j] - b[j]) / (2.0 * h);
                    }
                }
            }
            for j in 0..n {
                let row = p * n + j;
                let mut pred = x[j] + tp[j];
                jac[(row, j)] = 1.0;
                for i in j..n {
                    let (f, fp) = phi(chain.gravity, thetas[i] - x[2 * n + i]);
                    pred += x[n + i] * f;
                    jac[(row, n + i)] = f;
                    jac[(row, 2 * n + i)] = -x[n + i] * fp;
                }
                for i in 0..n {
                    jac[(row, 2 * n + i)] += dtp[j][i];
                }
                let meas = if with_k {
                    jac[(row, 3 * n + j)] = -pose.d[j];
                    x[3 * n + j] * pose.d[j]
                } else {
                    base_k[j] * pose.d[j]
                };
                r[row] = pred - meas;
            }
        }
        let step = lsq(&jac, &(-&r)).ok_or_else(|| not_excited("too few static poses"))?;
        x += &step.x;
        let done = step.x.rows(2 * n, n).amax() < 1e-9;
        last = Some(step);
        if done {
            break;
        }
    }
    let Some(gn) = last else {
        return Err(not_excited("no static fit"));
    };
    let delta: Vec<f64> = (0..n).map(|i| x[2 * n + i]).collect();
    let delta_cov = gn.cov.view((2 * n, 2 * n), (n, n)).into_owned();
    let k = with_k.then(|| {
        (
            (0..n).map(|j| x[3 * n + j]).collect(),
            (0..n)
                .map(|j| gn.cov[(3 * n + j, 3 * n + j)].max(0.0).sqrt())
                .collect(),
        )
    });
    Ok(StaticFit {
        delta,
        delta_cov,
        k,
        condition: fit.condition,
    })
}

/// One dynamics row set (per sample, all joints).
struct DynRow {
    /// `∂(Y π_prev + τ_p)_j/∂q_i` (pass 2 with gravity: the link zero refinement).
    dtau_dq: [[f64; MAX_JOINTS]; MAX_JOINTS],
    t: f64,
    y: crate::chain::RegressorRows,
    d: JointVector,
    tau_p: JointVector,
    held_out: bool,
}

/// The base-parameter columns (crate doc, stage B), in a fixed preference order.
fn base_columns(chain: &Chain, eps: f64) -> Vec<usize> {
    let n = chain.n;
    let mut order = Vec::new();
    for i in 0..n {
        let c = PARAMS_PER_LINK * i;
        order.extend_from_slice(&[c + 2, c + 1, c + 3, c + 4]);
    }
    for i in 0..n {
        order.push(PARAMS_PER_LINK * i);
    }
    // Generic states: a deterministic quasi-random sequence.
    let states = 12 * PARAMS_PER_LINK * n;
    let mut w = DMatrix::zeros(states * n, PARAMS_PER_LINK * n);
    for s in 0..states {
        let mut q = JointVector::zeros();
        let mut dq = JointVector::zeros();
        let mut ddq = JointVector::zeros();
        for i in 0..n {
            let x = (s * (2 * i + 3)) as f64;
            q[i] = 3.0 * (0.618_034 * x + 0.1 * i as f64).fract() * 2.0 - 3.0;
            dq[i] = 2.0 * (1.0 - 2.0 * (0.754_878 * x + 0.3).fract());
            ddq[i] = 5.0 * (1.0 - 2.0 * (0.569_840 * x + 0.7).fract());
        }
        let y = chain.regressor(&q, &dq, &ddq, eps);
        for j in 0..n {
            for c in 0..PARAMS_PER_LINK * n {
                w[(s * n + j, c)] = y[j][c];
            }
        }
    }
    let mut chosen: Vec<usize> = Vec::new();
    let mut rank = 0;
    for c in order {
        let mut trial = chosen.clone();
        trial.push(c);
        let sub = DMatrix::from_fn(w.nrows(), trial.len(), |r, k| w[(r, trial[k])]);
        let sv = sub.singular_values();
        let smax = sv.max();
        let r = sv.iter().filter(|&&s| s > 1e-9 * smax).count();
        if r > rank {
            rank = r;
            chosen = trial;
        }
    }
    chosen
}

fn param_name(c: usize) -> String {
    let link = c / PARAMS_PER_LINK + 1;
    match c % PARAMS_PER_LINK {
        0 => format!("the mass of link {link}"),
        1 => format!("the first moment m·c of link {link}"),
        2 => format!("the inertia about joint {link}"),
        3 => format!("the viscous friction of joint {link}"),
        _ => format!("the Coulomb friction of joint {link}"),
    }
}

/// Identify the robot from `logs` (crate doc). `progress(done, total)` reports the decoding.
pub fn identify(
    logs: &[Vec<CycleInput>],
    base: &EstimatorConfig,
    payload: Option<Payload>,
    opts: &Options,
    mut progress: impl FnMut(usize, usize),
) -> Result<Identified, IdentifyError> {
    let n = base.joints.len();
    if n == 0 || n > MAX_JOINTS || base.robot.links.len() != n {
        return Err(IdentifyError::Base(format!(
            "{} links and {} joints in the base [estimator]; they must match (1 to {MAX_JOINTS})",
            base.robot.links.len(),
            n
        )));
    }
    let model = ChainModel::new(
        &base.robot.links,
        base.robot.gravity_mps2,
        base.robot.payload_kg,
    )
    .map_err(|e| IdentifyError::Base(e.to_string()))?;
    let fs = base.fs_hz;
    let coeffs = SosCoeffs::butterworth_lowpass(opts.filter_order, opts.cutoff_hz, fs)
        .map_err(|e| IdentifyError::Base(format!("identification filter: {e}")))?;
    let total: usize = logs.iter().map(Vec::len).sum();
    let runs = runs(logs, base, &coeffs, fs, |d| progress(d, total));
    if runs.is_empty() {
        return Err(not_excited(
            "no run of samples with every encoder valid long enough to filter: record both encoders of every joint",
        ));
    }
    // Pass 1 without friction at the static poses; pass 2 subtracts pass 1's friction there
    // (the joints creep into their poses, held by friction).
    let first = identify_runs(&runs, &model, base, payload, opts, None, false)?;
    identify_runs(&runs, &model, base, payload, opts, Some(&first), true)
}

/// One pass of stages A, B (and C with `with_accel`) over decoded runs.
fn identify_runs(
    runs: &[Run],
    model: &ChainModel,
    base: &EstimatorConfig,
    payload: Option<Payload>,
    opts: &Options,
    prev: Option<&Identified>,
    with_accel: bool,
) -> Result<Identified, IdentifyError> {
    let n = base.joints.len();
    let fs = base.fs_hz;
    let dt = 1.0 / fs;
    let eps = base.observer.coulomb_smoothing_rad_s;
    let model = *model;
    let friction: Option<Vec<(f64, f64)>> = prev.map(|p| {
        (0..n)
            .map(|i| {
                let c = PARAMS_PER_LINK * i;
                (p.dynamic_parameters[c + 3], p.dynamic_parameters[c + 4])
            })
            .collect()
    });
    let friction = friction.as_deref();
    let chain = Chain::of(&model);
    let base_k: Vec<f64> = base.joints.iter().map(|j| j.stiffness_nm_per_rad).collect();
    let gravity = chain.gravity[0].hypot(chain.gravity[1]) > 0.0;
    let mut notes = Vec::new();
    let payload_ref = payload.as_ref();

    // Stage A.
    let mut poses = static_poses(runs, n, fs, payload_ref);
    if let Some(f) = friction {
        // τ = k d − c − friction(v̄): move the friction at the mean creep velocity onto d.
        for p in &mut poses {
            for j in 0..n {
                let v = p.v[j];
                p.d[j] -= (f[j].0 * v + f[j].1 * v / (v.abs() + eps)) / base_k[j];
            }
        }
    }
    let n_payload_poses = poses.iter().filter(|p| p.payload).count();
    let (delta, delta_cov, static_k, static_condition) = if gravity {
        let f = fit_static(&poses, &chain, &base_k, payload_ref, opts)?;
        (f.delta, f.delta_cov, f.k, Some(f.condition))
    } else {
        notes.push("the link encoder zeros are kept from the base: without gravity in the robot's plane they are not observable".into());
        (vec![0.0; n], DMatrix::zeros(n, n), None, None)
    };
    if payload.is_some() && n_payload_poses == 0 && gravity {
        return Err(not_excited(
            "a payload was given but no static pose lies inside its window (--payload-window-s)",
        ));
    }
    // Link zero corrections δ_l,i = Δ_i − Δ_{i−1}, rounded to whole counts.
    let mut dl = vec![0.0; n];
    let mut dl_sigma = vec![0.0; n];
    let mut link_zero = vec![0u32; n];
    for i in 0..n {
        let raw = delta[i] - if i > 0 { delta[i - 1] } else { 0.0 };
        let var = delta_cov[(i, i)]
            + if i > 0 {
                delta_cov[(i - 1, i - 1)] - 2.0 * delta_cov[(i, i - 1)]
            } else {
                0.0
            };
        let cal = &base.joints[i].link_encoder;
        let (zero, applied) = shifted_zero(cal, raw);
        link_zero[i] = zero;
        dl[i] = applied;
        dl_sigma[i] = var.max(0.0).sqrt();
    }

    // Stage B rows. Pass 2 on a robot with gravity also refines the link zeros: with
    // q = q̃ − δ_l − ε, `Y(q)π ≈ Y(q̃ − δ_l)π − Σ_i ∂(Yπ)/∂q_i ε_i` (π of pass 1), so ε enters
    // linearly as n more columns (one Gauss–Newton step on the whole motion).
    let refine = gravity && prev.is_some();
    let pi_prev: Option<[f64; MAX_PARAMS]> = prev.and_then(|p| {
        ChainModel::new(
            &p.config.robot.links,
            base.robot.gravity_mps2,
            base.robot.payload_kg,
        )
        .ok()
        .map(|m| parameters_of(&m))
    });
    let mut rows = Vec::new();
    for r in runs {
        let mut k = r.margin;
        while k + r.margin < r.len() {
            let t = (r.first + k) as f64 * dt;
            let mut q = JointVector::zeros();
            let mut dq = JointVector::zeros();
            let mut ddq = JointVector::zeros();
            let mut d = JointVector::zeros();
            for j in 0..n {
                q[j] = r.q[k][j] - dl[j];
                dq[j] = r.dq[k][j];
                ddq[j] = r.ddq[k][j];
                d[j] = r.d[k][j];
            }
            let attached = payload.filter(|p| t >= p.window_s.0 && t < p.window_s.1);
            // The low-pass smears the step of attaching or removing the payload over a few
            // filter lengths, where the filtered torque and the instant payload disagree.
            let guard = 3.0 / opts.cutoff_hz;
            if payload.is_some_and(|p| {
                (t - p.window_s.0).abs() < guard || (t - p.window_s.1).abs() < guard
            }) {
                k += opts.decimate.max(1);
                continue;
            }
            let tau_p = attached.map_or(JointVector::zeros(), |p| {
                chain.point_mass_torque(&q, &dq, &ddq, p.mass_kg, p.at_m)
            });
            let block = ((r.first + k) as f64 * dt / 2.0) as usize;
            let mut dtau_dq = [[0.0; MAX_JOINTS]; MAX_JOINTS];
            if let (Some(pp), true) = (&pi_prev, refine) {
                let h = 1e-6;
                let eval = |q: &JointVector| -> JointVector {
                    let y = chain.regressor(q, &dq, &ddq, eps);
                    let mut t = attached.map_or(JointVector::zeros(), |p| {
                        chain.point_mass_torque(q, &dq, &ddq, p.mass_kg, p.at_m)
                    });
                    for j in 0..n {
                        t[j] += (0..PARAMS_PER_LINK * n)
                            .map(|c| y[j][c] * pp[c])
                            .sum::<f64>();
                    }
                    t
                };
                for i in 0..n {
                    let mut qp = q;
                    let mut qm = q;
                    qp[i] += h;
                    qm[i] -= h;
                    let (tp, tm) = (eval(&qp), eval(&qm));
                    for j in 0..n {
                        dtau_dq[j][i] = (tp[j] - tm[j]) / (2.0 * h);
                    }
                }
            }
            rows.push(DynRow {
                dtau_dq,
                t,
                y: chain.regressor(&q, &dq, &ddq, eps),
                d,
                tau_p,
                held_out: block % 5 == 4,
            });
            k += opts.decimate.max(1);
        }
    }
    // Friction excitation.
    for j in 0..n {
        let fast = |s: f64| {
            rows.iter()
                .filter(|r| s * r.y[j][PARAMS_PER_LINK * j + 3] > 0.05)
                .count()
        };
        let need = rows.len() / 50;
        if fast(1.0) < need.max(1) || fast(-1.0) < need.max(1) {
            return Err(not_excited(format!(
                "joint {} does not move both ways faster than 0.05 rad/s for 2 % of the time: its viscous and Coulomb friction are not excited (play the commissioning excitation trajectory)",
                j + 1
            )));
        }
    }
    let stiffness_identified = payload.is_some() && rows.iter().any(|r| r.tau_p.norm() > 0.0);
    let sel = base_columns(&chain, eps);
    let pi_base = parameters_of(&model);
    let fixed: Vec<usize> = (0..PARAMS_PER_LINK * n)
        .filter(|c| !sel.contains(c))
        .collect();
    let col_eps = sel.len() + n + if stiffness_identified { n } else { 0 };
    let ncols = col_eps + if refine { n } else { 0 };
    let fit_rows: Vec<&DynRow> = rows.iter().filter(|r| !r.held_out).collect();
    let held: Vec<&DynRow> = rows.iter().filter(|r| r.held_out).collect();
    if fit_rows.len() * n <= 2 * ncols {
        return Err(not_excited(format!(
            "{} samples of motion; the dynamics fit needs more: record the whole commissioning run",
            fit_rows.len()
        )));
    }
    let k_known: Vec<f64> = static_k.as_ref().map_or(base_k.clone(), |(k, _)| k.clone());
    let build = |set: &[&DynRow], w: &[f64]| {
        let mut a = DMatrix::zeros(set.len() * n, ncols);
        let mut b = DVector::zeros(set.len() * n);
        for (s, r) in set.iter().enumerate() {
            for j in 0..n {
                let row = s * n + j;
                for (c, &col) in sel.iter().enumerate() {
                    a[(row, c)] = r.y[j][col] * w[j];
                }
                a[(row, sel.len() + j)] = w[j];
                if refine {
                    for i in 0..n {
                        a[(row, col_eps + i)] = -r.dtau_dq[j][i] * w[j];
                    }
                }
                let fixed_part: f64 = fixed.iter().map(|&c| r.y[j][c] * pi_base[c]).sum();
                if stiffness_identified {
                    a[(row, sel.len() + n + j)] = -r.d[j] * w[j];
                    b[row] = (-r.tau_p[j] - fixed_part) * w[j];
                } else {
                    b[row] = (k_known[j] * r.d[j] - r.tau_p[j] - fixed_part) * w[j];
                }
            }
        }
        (a, b)
    };
    let mut weights = vec![1.0; n];
    let mut fit = None;
    for _pass in 0..2 {
        let (a, b) = build(&fit_rows, &weights);
        let f = lsq(&a, &b).ok_or_else(|| not_excited("too few samples of motion"))?;
        let mut next = vec![0.0; n];
        for j in 0..n {
            let ss: f64 = (0..fit_rows.len())
                .map(|s| (f.residual[s * n + j] / weights[j]).powi(2))
                .sum();
            next[j] = 1.0 / (ss / fit_rows.len() as f64).sqrt().max(1e-6);
        }
        weights = next;
        fit = Some(f);
    }
    let Some(mut fit) = fit else {
        return Err(not_excited("no dynamics fit"));
    };
    if !(fit.condition <= opts.max_condition) {
        let what = if fit.weakest < sel.len() {
            param_name(sel[fit.weakest])
        } else if fit.weakest < sel.len() + n {
            format!("the torque offset of joint {}", fit.weakest - sel.len() + 1)
        } else if fit.weakest < col_eps {
            format!("the stiffness of joint {}", fit.weakest - sel.len() - n + 1)
        } else {
            format!(
                "the link encoder zero of joint {} (gravity over the motion)",
                fit.weakest - col_eps + 1
            )
        };
        return Err(not_excited(format!(
            "the regressor's condition number {:.3e} exceeds {:.0}: {what} is not excited (play the commissioning excitation trajectory)",
            fit.condition, opts.max_condition
        )));
    }
    // Correlated rows: inflate the covariance by the residuals' correlation time.
    let mut inflate: f64 = 1.0;
    for j in 0..n {
        let r: Vec<f64> = (0..fit_rows.len())
            .map(|s| fit.residual[s * n + j])
            .collect();
        inflate = inflate.max(correlation_time(&r));
    }
    fit.cov *= inflate;
    let sigma = |c: usize| fit.cov[(c, c)].max(0.0).sqrt();
    let mut pi = pi_base;
    let mut pi_sigma = [f64::NAN; MAX_PARAMS];
    for (c, &col) in sel.iter().enumerate() {
        pi[col] = fit.x[c];
        pi_sigma[col] = sigma(c);
    }
    if refine {
        for i in 0..n {
            let cal = &base.joints[i].link_encoder;
            let (zero, applied) = shifted_zero(cal, dl[i] + fit.x[col_eps + i]);
            link_zero[i] = zero;
            dl[i] = applied;
            dl_sigma[i] = sigma(col_eps + i);
        }
    }
    let c_off: Vec<f64> = (0..n).map(|j| fit.x[sel.len() + j]).collect();
    let c_sigma: Vec<f64> = (0..n).map(|j| sigma(sel.len() + j)).collect();
    let (k, k_sigma): (Vec<f64>, Vec<f64>) = if stiffness_identified {
        (
            (0..n).map(|j| fit.x[sel.len() + n + j]).collect(),
            (0..n).map(|j| sigma(sel.len() + n + j)).collect(),
        )
    } else {
        (k_known.clone(), vec![f64::NAN; n])
    };
    // Residuals in N·m (fitted and held out).
    let predict = |r: &DynRow, j: usize| -> (f64, f64) {
        let model_tau: f64 = (0..PARAMS_PER_LINK * n)
            .map(|c| r.y[j][c] * pi[c])
            .sum::<f64>()
            + r.tau_p[j];
        (k[j] * r.d[j] - c_off[j], model_tau)
    };
    let rms = |set: &[&DynRow], j: usize| {
        let ss: f64 = set
            .iter()
            .map(|r| {
                let (m, p) = predict(r, j);
                (m - p).powi(2)
            })
            .sum();
        (ss / set.len().max(1) as f64).sqrt()
    };
    let residual_rms_nm: Vec<f64> = (0..n).map(|j| rms(&fit_rows, j)).collect();
    let validation_rms_nm: Vec<f64> = (0..n).map(|j| rms(&held, j)).collect();
    let validation = held
        .iter()
        .map(|r| {
            let (m, p): (Vec<f64>, Vec<f64>) = (0..n).map(|j| predict(r, j)).unzip();
            (r.t, m, p)
        })
        .collect();

    // Physical link parameters.
    let mut links: Vec<LinkParams> = base.robot.links.clone();
    for i in 0..n {
        let c = PARAMS_PER_LINK * i;
        let m = pi[c];
        let com = if m > 0.0 { pi[c + 1] / m } else { 0.0 };
        let inertia = pi[c + 2] - m * com * com;
        links[i] = LinkParams {
            mass_kg: m,
            com_m: com,
            inertia_kgm2: inertia,
            viscous_nms: pi[c + 3],
            coulomb_nm: pi[c + 4],
            ..links[i]
        };
        for (what, v) in [
            ("mass", m),
            ("inertia about the centre of mass", inertia),
            ("viscous friction", pi[c + 3]),
            ("Coulomb friction", pi[c + 4]),
        ] {
            if with_accel && !(v.is_finite() && v >= 0.0) {
                return Err(IdentifyError::NotPhysical(format!(
                    "link {}: {what} {v:.4} < 0 (the logs do not determine it well: check the base model's masses and the excitation)",
                    i + 1
                )));
            }
        }
    }
    if !with_accel {
        // Pass 1 only hands its π and friction to pass 2.
        for l in &mut links {
            l.inertia_kgm2 = l.inertia_kgm2.max(1e-6);
            l.viscous_nms = l.viscous_nms.max(0.0);
            l.coulomb_nm = l.coulomb_nm.max(0.0);
        }
    }
    let new_model = ChainModel::new(&links, base.robot.gravity_mps2, base.robot.payload_kg)
        .map_err(|e| IdentifyError::NotPhysical(e.to_string()))?;

    // Motor zeros from the torque offsets (torque offset kept up to the sub-count rest).
    let mut config = base.clone();
    config.robot.links = new_model.links().to_vec();
    let mut params = Vec::new();
    for i in 0..n {
        let jc = base.joints[i];
        let nr = jc.gear_ratio;
        let dm = nr * (dl[i] + (c_off[i] - jc.zero_torque_offset_nm) / k[i]);
        let var = nr
            * nr
            * (dl_sigma[i].powi(2)
                + (c_sigma[i] / k[i]).powi(2)
                + if stiffness_identified {
                    ((c_off[i] - jc.zero_torque_offset_nm) * k_sigma[i] / (k[i] * k[i])).powi(2)
                } else {
                    0.0
                });
        let (mzero, dm_applied) = shifted_zero(&jc.motor_encoder, dm);
        let tau0 = c_off[i] - k[i] * (dm_applied / nr - dl[i]);
        let jt = &mut config.joints[i];
        jt.link_encoder.zero_offset_counts = link_zero[i];
        jt.motor_encoder.zero_offset_counts = mzero;
        jt.zero_torque_offset_nm = tau0;
        jt.stiffness_nm_per_rad = k[i];
        let table = format!("estimator.joints.{}", i + 1);
        let q_link = jc.link_encoder.quantum_rad();
        let q_motor = jc.motor_encoder.quantum_rad();
        params.push(Param {
            table: format!("{table}.link_encoder"),
            key: "zero_offset_counts".into(),
            value: link_zero[i] as f64,
            base: jc.link_encoder.zero_offset_counts as f64,
            source: if gravity {
                Source::Identified {
                    sigma: dl_sigma[i] / q_link,
                }
            } else {
                Source::Kept("not observable without gravity in the plane".into())
            },
        });
        params.push(Param {
            table: format!("{table}.motor_encoder"),
            key: "zero_offset_counts".into(),
            value: mzero as f64,
            base: jc.motor_encoder.zero_offset_counts as f64,
            source: Source::Identified {
                sigma: var.max(0.0).sqrt() / q_motor,
            },
        });
        params.push(Param {
            table: table.clone(),
            key: "zero_torque_offset_nm".into(),
            value: tau0,
            base: jc.zero_torque_offset_nm,
            source: Source::Kept(
                "the base's, plus the sub-count rest of the motor zero (not separable from the motor encoder's zero)".into(),
            ),
        });
        params.push(Param {
            table: table.clone(),
            key: "stiffness_nm_per_rad".into(),
            value: k[i],
            base: jc.stiffness_nm_per_rad,
            source: if stiffness_identified {
                Source::Identified { sigma: k_sigma[i] }
            } else {
                Source::Kept(
                    "no known-payload segment: the scale of torque versus inertia is not identifiable from the robot's own motion".into(),
                )
            },
        });
        let lt = format!("estimator.robot.links.{}", i + 1);
        let c = PARAMS_PER_LINK * i;
        let l = new_model.links()[i];
        let bl = base.robot.links[i];
        let m_sigma = pi_sigma[c];
        let m_src = if sel.contains(&c) {
            Source::Identified { sigma: m_sigma }
        } else {
            Source::Kept(format!(
                "not identifiable: regrouped into {}",
                if i == 0 {
                    "nothing (the first link does not translate)".to_string()
                } else {
                    format!("the first moment and inertia of link {i}")
                }
            ))
        };
        // σ of c = (m c)/m and I = J − (m c)²/m by the delta method (m fixed when kept).
        let mc = pi[c + 1];
        let m = l.mass_kg;
        let var_mc = pi_sigma[c + 1].powi(2);
        let var_j = pi_sigma[c + 2].powi(2);
        let var_m = if sel.contains(&c) {
            m_sigma.powi(2)
        } else {
            0.0
        };
        let com_sigma = (var_mc / (m * m) + var_m * (mc / (m * m)).powi(2)).sqrt();
        let i_sigma =
            (var_j + var_mc * (2.0 * mc / m).powi(2) + var_m * (mc * mc / (m * m)).powi(2)).sqrt();
        for (key, value, base_v, source) in [
            ("mass_kg", l.mass_kg, bl.mass_kg, m_src.clone()),
            (
                "com_m",
                l.com_m,
                bl.com_m,
                if sel.contains(&(c + 1)) {
                    Source::Identified { sigma: com_sigma }
                } else {
                    Source::Kept("its first moment does not enter the dynamics (no gravity in the plane, first link)".into())
                },
            ),
            (
                "inertia_kgm2",
                l.inertia_kgm2,
                bl.inertia_kgm2,
                if sel.contains(&(c + 1)) {
                    Source::Identified { sigma: i_sigma }
                } else {
                    // I = J − (m c)²/m with m c at the base's: only J is identified.
                    Source::Identified {
                        sigma: pi_sigma[c + 2],
                    }
                },
            ),
            (
                "viscous_nms",
                l.viscous_nms,
                bl.viscous_nms,
                Source::Identified {
                    sigma: pi_sigma[c + 3],
                },
            ),
            (
                "coulomb_nm",
                l.coulomb_nm,
                bl.coulomb_nm,
                Source::Identified {
                    sigma: pi_sigma[c + 4],
                },
            ),
        ] {
            params.push(Param {
                table: lt.clone(),
                key: key.into(),
                value,
                base: base_v,
                source,
            });
        }
    }
    if !stiffness_identified {
        notes.push("spring stiffness kept from the base config: without a known-payload segment the scale of torque versus inertia is not identifiable from the robot's own motion (give --payload-kg and --payload-at-m for a log with one)".into());
    }
    notes.push("the torque offsets are kept from the base config: a torque offset and a motor encoder zero are indistinguishable, so the motor encoder zero takes the whole motor-link difference".into());

    // Stage C.
    let accel_fit = if with_accel {
        fit_accelerometers(
            runs,
            &new_model,
            &dl,
            base,
            &mut config,
            &mut params,
            &mut notes,
        )?
    } else {
        Vec::new()
    };

    Ok(Identified {
        config,
        params,
        poses: (poses.len() - n_payload_poses, n_payload_poses),
        condition: fit.condition,
        static_condition,
        rows: (fit_rows.len(), held.len()),
        residual_rms_nm,
        validation_rms_nm,
        stiffness_identified,
        validation,
        accel_fit,
        notes,
        dynamic_parameters: pi,
    })
}

/// The zero offset that makes an encoder read `δ` less, rounded to whole counts; with the
/// correction actually applied (rad).
fn shifted_zero(cal: &hodo_estimation::sensors::EncoderCalibration, delta: f64) -> (u32, f64) {
    let quantum = cal.quantum_rad();
    let steps = (delta / quantum).round();
    let res = cal.resolution_counts as i64;
    let zero =
        (cal.zero_offset_counts as i64 + cal.direction as i64 * steps as i64).rem_euclid(res);
    (zero as u32, steps * quantum)
}

/// One accelerometer's X axis over time: (s, measured V, fitted V).
pub type AccelTrace = Vec<(f64, f64, f64)>;

/// Stage C (crate doc).
#[allow(clippy::too_many_arguments)]
fn fit_accelerometers(
    runs: &[Run],
    model: &ChainModel,
    dl: &[f64],
    base: &EstimatorConfig,
    config: &mut EstimatorConfig,
    params: &mut Vec<Param>,
    notes: &mut Vec<String>,
) -> Result<Vec<AccelTrace>, IdentifyError> {
    let n = model.joints();
    let chain = Chain::of(model);
    let fs = base.fs_hz;
    let dt = 1.0 / fs;
    let burn = (3.0 * fs) as usize;
    // Per link and run: the inputs of the high-pass (1 kHz) and the measured volts.
    struct Series {
        t0: f64,
        at: Vec<f64>,
        alpha: Vec<f64>,
        ar: Vec<f64>,
        om2: Vec<f64>,
        vx: Vec<f64>,
        vy: Vec<f64>,
    }
    let mut series: Vec<Vec<Series>> = (0..n).map(|_| Vec::new()).collect();
    for r in runs {
        let mut kin = Vec::with_capacity(r.len());
        for k in 0..r.len() {
            let mut q = JointVector::zeros();
            let mut dq = JointVector::zeros();
            let mut ddq = JointVector::zeros();
            for j in 0..n {
                q[j] = r.q[k][j] - dl[j];
                dq[j] = r.dq[k][j];
                ddq[j] = r.ddq[k][j];
            }
            kin.push(chain.kin(&q, &dq, &ddq));
        }
        for (i, s) in series.iter_mut().enumerate() {
            let Some(v) = &r.accel[i] else { continue };
            let (lo, hi) = (r.margin, r.len() - r.margin);
            if hi <= lo + burn + 10 {
                continue;
            }
            let mut x = Series {
                t0: (r.first + lo) as f64 * dt,
                at: Vec::new(),
                alpha: Vec::new(),
                ar: Vec::new(),
                om2: Vec::new(),
                vx: Vec::new(),
                vy: Vec::new(),
            };
            for k in lo..hi {
                let kk = &kin[k];
                let tr = kk.point_tangential_radial(i, 0.0);
                x.at.push(tr[0]);
                x.ar.push(tr[1]);
                x.alpha.push(kk.alpha[i]);
                x.om2.push(kk.omega[i] * kk.omega[i]);
                x.vx.push(v[k][0]);
                x.vy.push(v[k][1]);
            }
            s.push(x);
        }
    }
    let missing: Vec<usize> = (0..n).filter(|&i| series[i].is_empty()).collect();
    if !missing.is_empty() {
        return Err(not_excited(format!(
            "no long enough run of valid accelerometer readings of link{} {}: record the accelerometer frames (no overload) throughout",
            if missing.len() > 1 { "s" } else { "" },
            missing
                .iter()
                .map(|i| (i + 1).to_string())
                .collect::<Vec<_>>()
                .join(", ")
        )));
    }
    let hp = |x: &[f64], tau: f64| -> Vec<f64> {
        let (alpha, gain) = HighPassState::coefficients(tau, dt);
        let mut st = HighPassState::default();
        let mut out = Vec::with_capacity(x.len());
        // The sensor starts settled on its first input (the run starts at rest or after the
        // burn-in the start no longer matters).
        let x0 = x.first().copied().unwrap_or(0.0);
        for &v in x {
            out.push(st.step(alpha, gain, v - x0));
        }
        out
    };
    // X axis: V_x = s_x H[a_t] + (s_x r) H[α]; LS per link for a given τ.
    // A sensor whose joint origin does not accelerate tangentially (the first link of a robot
    // without gravity in its plane) sees `r α` only: there only `s_x r` is observable, and the
    // radius is kept from the base.
    let radius_kept: Vec<bool> = (0..n)
        .map(|i| {
            let r0 = base.joints[i].accel.mounting_radius_m;
            let (mut ea, mut er) = (0.0, 0.0);
            for s in &series[i] {
                ea += s.at.iter().map(|v| v * v).sum::<f64>();
                er += s.alpha.iter().map(|v| (r0 * v).powi(2)).sum::<f64>();
            }
            ea < 1e-6 * er
        })
        .collect();
    let fit_x = |i: usize, tau: f64| -> Option<(Lsq, usize)> {
        let mut rows_a = Vec::new();
        let mut rows_b = Vec::new();
        let r0 = base.joints[i].accel.mounting_radius_m;
        for s in &series[i] {
            let f1 = hp(&s.at, tau);
            let f2 = hp(&s.alpha, tau);
            for k in (burn..s.at.len()).step_by(5) {
                rows_a.push([f1[k], f2[k]]);
                rows_b.push(s.vx[k]);
            }
        }
        let b = DVector::from_vec(rows_b);
        if radius_kept[i] {
            let a = DMatrix::from_fn(rows_a.len(), 1, |r, _| rows_a[r][0] + r0 * rows_a[r][1]);
            let m = a.nrows();
            return lsq(&a, &b).map(|f| {
                let (sx, v) = (f.x[0], f.cov[(0, 0)]);
                let cov = DMatrix::from_row_slice(2, 2, &[v, v * r0, v * r0, v * r0 * r0]);
                (
                    Lsq {
                        x: DVector::from_vec(vec![sx, sx * r0]),
                        cov,
                        ..f
                    },
                    m,
                )
            });
        }
        let a = DMatrix::from_fn(rows_a.len(), 2, |r, c| rows_a[r][c]);
        let m = a.nrows();
        lsq(&a, &b).map(|f| (f, m))
    };
    let total_sse = |tau: f64| -> f64 {
        (0..n)
            .filter_map(|i| fit_x(i, tau))
            .map(|(f, m)| f.residual.norm_squared() / m as f64)
            .sum()
    };
    // Golden section on ln τ.
    let (mut lo, mut hi) = ((0.05f64).ln(), (20.0f64).ln());
    let gr = 0.618_033_988_749_895;
    let mut x1 = hi - gr * (hi - lo);
    let mut x2 = lo + gr * (hi - lo);
    let (mut f1, mut f2) = (total_sse(x1.exp()), total_sse(x2.exp()));
    for _ in 0..40 {
        if f1 < f2 {
            hi = x2;
            x2 = x1;
            f2 = f1;
            x1 = hi - gr * (hi - lo);
            f1 = total_sse(x1.exp());
        } else {
            lo = x1;
            x1 = x2;
            f1 = f2;
            x2 = lo + gr * (hi - lo);
            f2 = total_sse(x2.exp());
        }
    }
    let tau = (0.5 * (lo + hi)).exp();
    if !(tau > 0.06 && tau < 19.0) {
        return Err(not_excited(format!(
            "the accelerometers' discharge time constant is not determined (fit at the bound {tau:.3} s): the logs need motion at 0.1-1 Hz"
        )));
    }
    // σ(τ): curvature of Σ_i SSE_i/σ_i² (the profile of the likelihood).
    let h = 0.02 * tau;
    let mut curv = 0.0;
    let mut fits = Vec::new();
    for i in 0..n {
        let (Some((f0, m)), Some((fp, _)), Some((fm, _))) =
            (fit_x(i, tau), fit_x(i, tau + h), fit_x(i, tau - h))
        else {
            return Err(not_excited(format!(
                "accelerometer of link {}: too few samples",
                i + 1
            )));
        };
        let s2 = f0.residual.norm_squared() / m as f64;
        let corr = correlation_time(f0.residual.as_slice());
        curv += (fp.residual.norm_squared() - 2.0 * f0.residual.norm_squared()
            + fm.residual.norm_squared())
            / (h * h)
            / (2.0 * s2 * corr);
        fits.push((f0, corr));
    }
    let tau_sigma = if curv > 0.0 {
        (1.0 / curv).sqrt()
    } else {
        f64::INFINITY
    };
    config.accelerometer.discharge_time_constant_s = tau;
    params.push(Param {
        table: "estimator.accelerometer".into(),
        key: "discharge_time_constant_s".into(),
        value: tau,
        base: base.accelerometer.discharge_time_constant_s,
        source: Source::Identified { sigma: tau_sigma },
    });
    let mut figures = Vec::new();
    for i in 0..n {
        let (f, corr) = &fits[i];
        let sx = f.x[0];
        let sxr = f.x[1];
        if !(sx > 0.0) {
            return Err(not_excited(format!(
                "accelerometer of link {}: the tangential sensitivity fits to {sx:.3e} V/(m/s²) (not positive): check its mounting and direction",
                i + 1
            )));
        }
        let r = sxr / sx;
        let cov = &f.cov * *corr;
        let var_sx = cov[(0, 0)];
        let var_r = (cov[(1, 1)] + r * r * var_sx - 2.0 * r * cov[(0, 1)]) / (sx * sx);
        // Y axis with r: V_y = s_y H[a_r − r ω²].
        let mut num = 0.0;
        let mut den = 0.0;
        let mut ys = Vec::new();
        for s in &series[i] {
            let u: Vec<f64> = s.ar.iter().zip(&s.om2).map(|(a, w)| a - r * w).collect();
            let fy = hp(&u, tau);
            for k in (burn..fy.len()).step_by(5) {
                num += fy[k] * s.vy[k];
                den += fy[k] * fy[k];
                ys.push((fy[k], s.vy[k]));
            }
        }
        let sy = if den > 0.0 { num / den } else { f64::NAN };
        let ry: Vec<f64> = ys.iter().map(|(f, v)| v - sy * f).collect();
        let s2y = ry.iter().map(|v| v * v).sum::<f64>() / (ry.len().max(2) - 1) as f64;
        let var_sy = s2y / den * correlation_time(&ry);
        let cal = &base.joints[i].accel;
        let to_mv = STANDARD_GRAVITY / (1e-3 * cal.conditioner_gain);
        let jt = &mut config.joints[i].accel;
        jt.sensitivity_mv_per_g[0] = sx * to_mv;
        jt.sensitivity_mv_per_g[1] = sy * to_mv;
        jt.mounting_radius_m = r;
        if !(sy > 0.0 && r > 0.0 && r.is_finite()) {
            return Err(not_excited(format!(
                "accelerometer of link {}: radial sensitivity {sy:.3e} V/(m/s²), radius {r:.3} m are not physical: check its mounting",
                i + 1
            )));
        }
        let table = format!("estimator.joints.{}.accel", i + 1);
        params.push(Param {
            table: table.clone(),
            key: "sensitivity_mv_per_g.x".into(),
            value: sx * to_mv,
            base: cal.sensitivity_mv_per_g[0],
            source: Source::Identified {
                sigma: var_sx.max(0.0).sqrt() * to_mv,
            },
        });
        params.push(Param {
            table: table.clone(),
            key: "sensitivity_mv_per_g.y".into(),
            value: sy * to_mv,
            base: cal.sensitivity_mv_per_g[1],
            source: Source::Identified {
                sigma: var_sy.max(0.0).sqrt() * to_mv,
            },
        });
        params.push(Param {
            table: table.clone(),
            key: "sensitivity_mv_per_g.z".into(),
            value: cal.sensitivity_mv_per_g[2],
            base: cal.sensitivity_mv_per_g[2],
            source: Source::Kept(
                "the axis normal to the plane sees no acceleration on a planar robot".into(),
            ),
        });
        params.push(Param {
            table,
            key: "mounting_radius_m".into(),
            value: r,
            base: cal.mounting_radius_m,
            source: if radius_kept[i] {
                Source::Kept(
                    "its joint does not accelerate tangentially: only sensitivity × radius is observable".into(),
                )
            } else {
                Source::Identified {
                    sigma: var_r.max(0.0).sqrt(),
                }
            },
        });
        // Figure data: the first run's X axis, every 10th sample.
        let s = &series[i][0];
        let f1 = hp(&s.at, tau);
        let f2 = hp(&s.alpha, tau);
        figures.push(
            (burn..s.at.len())
                .step_by(10)
                .map(|k| (s.t0 + k as f64 * dt, s.vx[k], sx * f1[k] + sxr * f2[k]))
                .collect(),
        );
    }
    notes.push(
        "the conditioner gains are kept: only the product of sensitivity and gain is observable"
            .into(),
    );
    Ok(figures)
}
