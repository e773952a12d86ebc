//! Reproductions of the simulations (Sec. IV) of the HODO paper (J. Zhang, P. Nie, Y. Chen, B.
//! Zhang, "A Joint Acceleration Estimation Method Based on a High-Order Disturbance Observer"), on
//! the single-joint robot of Sec. IV (`ChainModel::single_joint_sec4`: M = 5 kg·m², 1 m / 10 kg
//! rod, hanging at q = 0), at 1 kHz, joint torque and external-torque compensation 0 (as in the
//! paper), plus finite-time convergence and bad-value handling.
//!
//! The plant is integrated by RK4 (10 substeps per 1 ms sample) of `q̈ = M⁻¹(−g(q)) + w(t)`, the
//! lumped disturbance `w` entering directly as an acceleration (Sec. IV-A). Encoder noise is the
//! VLX-60 quantization (2π/262144 rad) and, in Sec. IV-B, additive Gaussian position noise.
//! Velocities are backward differences of the measured angles (as the gateway does).
//!
//! All comparisons of filtered quantities use the gateway's 5th-order 50 Hz Butterworth on both
//! the estimate and the truth (the same causal filter, so lags cancel; Sec. V-A applies this
//! filter to every estimate). Its coefficients are checked against SciPy in
//! `crates/hodo-estimation/tests/filter_scipy.rs`.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use hodo_estimation::estimator::{EstimatorParams, EstimatorState, RECOVERY_SAMPLES};
use hodo_estimation::filter::{SosCoeffs, SosFilter};
use hodo_estimation::observer::hodo::{HodoParams, HodoState};
use hodo_estimation::observer::sosml::{SosmlParams, SosmlState};
use hodo_estimation::sensors::{AccelSample, CycleInput, EncoderSample, JointInput};
use hodo_model::{ChainModel, JointVector};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::f64::consts::TAU;

const H: f64 = 1e-3;
const QUANTUM: f64 = TAU / 262_144.0;
/// Sec. IV-B: "gaussian random signal, whose variance is 0.5 and the amplitude is 2.618e-5 rad":
/// we read this as `2.618e-5 · N(0, 0.5)`, i.e. standard deviation `2.618e-5 · √0.5` rad.
const GAUSS_SD: f64 = 2.618e-5 * std::f64::consts::FRAC_1_SQRT_2;

/// Sec. IV-A gains (tuned here, see the test doc): HODO `[K1..K6]` with the linear part
/// `s³ + K2 s² + K4 s + K6`, `K6 = 0.45 K2 K4` (Hurwitz for every L1 by the Appendix check).
const SEC4A_HODO: [f64; 6] = [1.0, 900.0, 5.0, 7.0e4, 50.0, 0.45 * 900.0 * 7.0e4];
/// Sec. IV-A SOSML gains: the same K1, K2 (the terms that set the noise, eq. 26) and K3, K4 raised
/// until its filtered noise matches the HODO's.
const SEC4A_SOSML: [f64; 4] = [1.0, 900.0, 5.0, 8.0e4];

fn gauss(r: &mut ChaCha8Rng) -> f64 {
    let u1: f64 = r.random_range(f64::MIN_POSITIVE..1.0);
    let u2: f64 = r.random_range(0.0..1.0);
    (-2.0 * u1.ln()).sqrt() * (TAU * u2).cos()
}

fn butter() -> SosFilter {
    SosFilter::new(SosCoeffs::butterworth_lowpass(5, 50.0, 1000.0).unwrap())
}

/// Nominal model term `f(q) = M⁻¹(−g(q))` of the single joint (τ = 0).
fn f_nominal(q: f64) -> f64 {
    let m = ChainModel::single_joint_sec4();
    let qv = JointVector::new(q, 0.0, 0.0);
    -m.gravity_torque(&qv)[0] / m.mass_matrix(&qv)[(0, 0)]
}

/// The single-joint plant with a disturbance acceleration `w(t)`.
struct Plant<W: Fn(f64) -> f64> {
    t: f64,
    q: f64,
    dq: f64,
    w: W,
}

impl<W: Fn(f64) -> f64> Plant<W> {
    fn new(w: W) -> Self {
        Self {
            t: 0.0,
            q: 0.0,
            dq: 0.0,
            w,
        }
    }
    fn accel(&self, t: f64, q: f64) -> f64 {
        f_nominal(q) + (self.w)(t)
    }
    /// Advance one sample period by RK4 with 10 substeps.
    fn advance(&mut self) {
        let hh = H / 10.0;
        for _ in 0..10 {
            let (t, q, v) = (self.t, self.q, self.dq);
            let k1q = v;
            let k1v = self.accel(t, q);
            let k2q = v + 0.5 * hh * k1v;
            let k2v = self.accel(t + 0.5 * hh, q + 0.5 * hh * k1q);
            let k3q = v + 0.5 * hh * k2v;
            let k3v = self.accel(t + 0.5 * hh, q + 0.5 * hh * k2q);
            let k4q = v + hh * k3v;
            let k4v = self.accel(t + hh, q + hh * k3q);
            self.q += hh / 6.0 * (k1q + 2.0 * k2q + 2.0 * k3q + k4q);
            self.dq += hh / 6.0 * (k1v + 2.0 * k2v + 2.0 * k3v + k4v);
            self.t += hh;
        }
    }
}

/// Encoder model: optional Gaussian noise, then quantization.
fn measure(q: f64, gauss_sd: f64, rng: &mut ChaCha8Rng) -> f64 {
    ((q + gauss_sd * gauss(rng)) / QUANTUM).round() * QUANTUM
}

fn rms(sum_sq: f64, n: usize) -> f64 {
    (sum_sq / n.max(1) as f64).sqrt()
}

/// Sec. IV-A chirp: `w = 2 sin(2π(6t + t²/8))`, frequency 6 → 8 Hz over 8 s.
fn chirp(t: f64) -> f64 {
    2.0 * (TAU * (6.0 * t + t * t / 8.0)).sin()
}

#[derive(Debug, Default)]
struct Run {
    /// RMS of filtered `x̂₂ − w` after 1 s.
    hodo_dist: f64,
    sosml_dist: f64,
    /// RMS of the filtered acceleration error after 1 s.
    hodo_acc: f64,
    sosml_acc: f64,
    /// Same, unfiltered.
    hodo_acc_raw: f64,
    sosml_acc_raw: f64,
}

fn run_pair(
    kh: [f64; 6],
    ks: [f64; 4],
    w: impl Fn(f64) -> f64 + Copy,
    gauss_sd: f64,
    seed: u64,
) -> Run {
    let hp = HodoParams::new(kh, H).unwrap();
    let sp = SosmlParams::new(ks, H).unwrap();
    let mut plant = Plant::new(w);
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut prev = measure(plant.q, gauss_sd, &mut rng);
    let mut hs = HodoState::new(0.0);
    let mut ss = SosmlState::new(0.0);
    let (mut f_w, mut f_a, mut f_hd, mut f_sd, mut f_ha, mut f_sa) =
        (butter(), butter(), butter(), butter(), butter(), butter());
    let mut sq = [0.0; 6];
    let mut count = 0;
    for k in 1..=8000 {
        plant.advance();
        let t = k as f64 * H;
        let qm = measure(plant.q, gauss_sd, &mut rng);
        let v = (qm - prev) / H;
        prev = qm;
        let f = f_nominal(qm);
        let oh = hs.step(&hp, v, f);
        let os = ss.step(&sp, v, f);
        let truth_acc = plant.accel(t, plant.q);
        let (wf, af) = (f_w.step(w(t)), f_a.step(truth_acc));
        let e = [
            f_hd.step(oh.disturbance_rad_s2) - wf,
            f_sd.step(os.disturbance_rad_s2) - wf,
            f_ha.step(oh.accel_rad_s2) - af,
            f_sa.step(os.accel_rad_s2) - af,
            oh.accel_rad_s2 - truth_acc,
            os.accel_rad_s2 - truth_acc,
        ];
        if t > 1.0 {
            count += 1;
            for (s, e) in sq.iter_mut().zip(e) {
                *s += e * e;
            }
        }
    }
    Run {
        hodo_dist: rms(sq[0], count),
        sosml_dist: rms(sq[1], count),
        hodo_acc: rms(sq[2], count),
        sosml_acc: rms(sq[3], count),
        hodo_acc_raw: rms(sq[4], count),
        sosml_acc_raw: rms(sq[5], count),
    }
}

/// Sec. IV-A. Both observers are tuned (`SEC4A_HODO`, `SEC4A_SOSML`: twice the bandwidth of the
/// rehab defaults, for the 6–8 Hz chirp) to the same noise level: **same noise level** means the RMS of the Butterworth-filtered
/// acceleration estimate of the joint at rest (w = 0) under the Sec. IV-B Gaussian position noise
/// plus quantization, which must agree within ±15 % (checked here, not assumed). Then, with the
/// chirp and the VLX-60 quantization as encoder noise, the RMS error of the (filtered)
/// disturbance observation `x̂₂` after the first second must be ≥ 3× smaller for the HODO than
/// for the SOSML, and below 10 % of the 2 rad/s² amplitude.
#[test]
fn sec4a_hodo_observes_fast_chirp_disturbance_better_than_sosml() {
    let kh = SEC4A_HODO;
    let ks = SEC4A_SOSML;
    let noise = run_pair(kh, ks, |_| 0.0, GAUSS_SD, 11);
    let noise_ratio = noise.hodo_acc / noise.sosml_acc;
    println!(
        "noise level (filtered accel RMS at rest, Gaussian {GAUSS_SD:.3e} rad + quantization): HODO {:.4}, SOSML {:.4} rad/s² (ratio {noise_ratio:.3}); raw HODO {:.3}, SOSML {:.3}",
        noise.hodo_acc, noise.sosml_acc, noise.hodo_acc_raw, noise.sosml_acc_raw
    );
    assert!(
        (0.85..=1.15).contains(&noise_ratio),
        "observers not at the same noise level: {noise:?}"
    );

    let r = run_pair(kh, ks, chirp, 0.0, 12);
    let ratio = r.sosml_dist / r.hodo_dist;
    println!(
        "chirp 6→8 Hz, 2 rad/s², quantized encoder: disturbance RMS error HODO {:.4} ({:.1} % of amplitude), SOSML {:.4} rad/s²; SOSML/HODO = {ratio:.2}",
        r.hodo_dist,
        100.0 * r.hodo_dist / 2.0,
        r.sosml_dist
    );
    println!(
        "  acceleration RMS error (filtered): HODO {:.4}, SOSML {:.4} rad/s²",
        r.hodo_acc, r.sosml_acc
    );
    assert!(ratio >= 3.0, "HODO must be ≥ 3× better: {r:?}");
    assert!(
        r.hodo_dist < 0.1 * 2.0,
        "HODO error must be < 10 % of the amplitude: {r:?}"
    );
}

/// Raw (unfiltered) RMS of the acceleration estimate of the HODO at rest under Gaussian noise.
fn hodo_noise(k: [f64; 6], seed: u64) -> f64 {
    let hp = HodoParams::new(k, H).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut prev = measure(0.0, GAUSS_SD, &mut rng);
    let mut hs = HodoState::new(0.0);
    let mut sq = 0.0;
    let mut n = 0;
    for k in 1..=3000 {
        let qm = measure(0.0, GAUSS_SD, &mut rng);
        let v = (qm - prev) / H;
        prev = qm;
        let a = hs.step(&hp, v, f_nominal(qm)).accel_rad_s2;
        if k > 500 {
            sq += a * a;
            n += 1;
        }
    }
    rms(sq, n)
}

/// Sec. IV-B, Fig. 4: with the Gaussian position noise of amplitude 2.618e-5 rad and the joint
/// acceleration kept at zero, `K1` changes the noise of the estimated acceleration more than
/// `K2`. Eq. 26: the noise enters as `K1 |e1 + κ|^½ sgn(e1 + κ) + K2 κ`, and `|κ|^½ ≫ |κ|` for
/// the small velocity noise κ (~0.03 rad/s). Both gains are swept over the same range
/// (10 → 40, the other one at 20; K3..K6 fixed), the other gains as in the paper "consistent".
#[test]
fn sec4b_k1_changes_noise_more_than_k2() {
    let base = [20.0, 20.0, 50.0, 400.0, 200.0, 2000.0];
    let with = |i: usize, v: f64| {
        let mut k = base;
        k[i] = v;
        k
    };
    let k1_lo = hodo_noise(with(0, 10.0), 5);
    let k1_hi = hodo_noise(with(0, 40.0), 5);
    let k2_lo = hodo_noise(with(1, 10.0), 5);
    let k2_hi = hodo_noise(with(1, 40.0), 5);
    println!("accel noise RMS: K1 10→40: {k1_lo:.3} → {k1_hi:.3}; K2 10→40: {k2_lo:.3} → {k2_hi:.3} rad/s²");
    let d1 = k1_hi - k1_lo;
    let d2 = k2_hi - k2_lo;
    assert!(d1 > 0.0, "more K1 must mean more noise");
    assert!(
        d1 > 2.0 * d2.abs(),
        "K1 must change the noise more than K2: ΔK1 {d1:.3}, ΔK2 {d2:.3}"
    );
}

/// Finite-time convergence from a wrong initial state (noise-free, exact angles): with
/// significant sign gains the implicit-Euler HODO reaches the discrete sliding set `e1 = 0`
/// exactly in finite time and stays there, and `x̂2` then follows the disturbance closely.
#[test]
fn finite_time_convergence_from_wrong_initial_state() {
    let k = [15.0, 30.0, 400.0, 300.0, 2000.0, 1000.0];
    let hp = HodoParams::new(k, H).unwrap();
    let w = |t: f64| 1.5 * (TAU * 0.5 * t).sin() + 0.5;
    let mut plant = Plant::new(w);
    let mut prev = plant.q;
    // Wrong initial state: velocity off by 0.5 rad/s, disturbance off by 3 rad/s², its rate by 5.
    let mut hs = HodoState::new(0.5);
    hs.x.x2 = -3.0;
    hs.x.x3 = 5.0;
    // Index of the last sample with e1 ≠ 0 (sliding from the next one on), and the x̂2 error.
    let mut last_off = 0usize;
    let mut errs = Vec::with_capacity(4000);
    for kk in 1..=4000 {
        plant.advance();
        let t = kk as f64 * H;
        let v = (plant.q - prev) / H;
        prev = plant.q;
        let out = hs.step(&hp, v, f_nominal(plant.q));
        if v - out.velocity_rad_s != 0.0 {
            last_off = kk;
        }
        // The velocity difference is centred at t − h/2: compare x̂2 with w there.
        errs.push((out.disturbance_rad_s2 - w(t - 0.5 * H)).abs());
    }
    let k0 = last_off + 1;
    let max_err_after = errs[(k0 + 200).min(errs.len() - 1)..]
        .iter()
        .cloned()
        .fold(0.0, f64::max);
    let initial_err = errs[0];
    println!(
        "from |x̂2 − w| = {initial_err:.2}: e1 = 0 exactly for every sample from {k0} ({:.3} s) to the end (4 s); max |x̂2 − w| from 0.2 s later: {max_err_after:.4} rad/s²",
        k0 as f64 * H
    );
    assert!(k0 < 1500, "convergence took {k0} samples");
    assert!(max_err_after < 0.05, "x̂2 error {max_err_after}");
}

/// Bad values never propagate, on the full estimator of the single-joint robot: error flags,
/// missing frames, out-of-range counts, NaN/∞/overloaded accelerometer readings mark the sample's
/// estimates invalid, keep the observer state finite, and the estimates are valid again
/// at most [`RECOVERY_SAMPLES`] samples after good data returns (2 after a link-encoder fault, 1
/// otherwise), with the raw HODO error over the next 50 samples no worse than 1.5× its pre-fault
/// RMS, and the Butterworth-filtered HODO back within 1.2× its pre-fault error bound within 40
/// samples (the filter transient).
#[test]
fn bad_values_mark_invalid_keep_state_finite_and_recover() {
    let p = EstimatorParams::single_joint_sec4();
    let cal = p.joint[0].link_encoder;
    let mut st = EstimatorState::new(&p);
    let w = |t: f64| 1.0 * (TAU * 2.0 * t).sin();
    let mut plant = Plant::new(w);
    let good = |q: f64| {
        let c = cal.count_for_angle(q);
        let e = Some(EncoderSample {
            count: c,
            error: false,
        });
        let accel = Some(AccelSample {
            volts: [0.0; 3],
            overload: false,
            fault: false,
        });
        JointInput {
            motor: e,
            link: e,
            accel,
        }
    };
    type Fault = fn(JointInput) -> JointInput;
    let faults: [(&str, Fault, bool); 7] = [
        (
            "link error flag",
            |mut j| {
                j.link = j.link.map(|e| EncoderSample { error: true, ..e });
                j
            },
            true,
        ),
        (
            "motor error flag",
            |mut j| {
                j.motor = j.motor.map(|e| EncoderSample { error: true, ..e });
                j
            },
            true,
        ),
        (
            "missing link frame",
            |mut j| {
                j.link = None;
                j
            },
            true,
        ),
        (
            "count out of range",
            |mut j| {
                j.link = Some(EncoderSample {
                    count: u32::MAX,
                    error: false,
                });
                j
            },
            true,
        ),
        (
            "accel NaN",
            |mut j| {
                j.accel = Some(AccelSample {
                    volts: [f64::NAN, 0.0, 0.0],
                    overload: false,
                    fault: false,
                });
                j
            },
            false,
        ),
        (
            "accel inf",
            |mut j| {
                j.accel = Some(AccelSample {
                    volts: [0.0, f64::INFINITY, 0.0],
                    overload: false,
                    fault: false,
                });
                j
            },
            false,
        ),
        (
            "accel overload",
            |mut j| {
                j.accel = j.accel.map(|a| AccelSample {
                    overload: true,
                    ..a
                });
                j
            },
            false,
        ),
    ];
    let mut k = 0usize;
    let mut f_truth = butter();
    let mut step = |st: &mut EstimatorState, plant: &mut Plant<_>, fault: Option<Fault>| {
        plant.advance();
        k += 1;
        let mut j = good(plant.q);
        if let Some(f) = fault {
            j = f(j);
        }
        let mut input = CycleInput::default();
        input.joints[0] = j;
        let out = st.step(&p, &input);
        let truth = plant.accel(plant.t, plant.q);
        (out, truth, f_truth.step(truth))
    };
    // Warm up 1 s and measure the error bounds: max |filtered HODO − filtered truth| and the RMS
    // of the raw HODO error.
    let mut bound = 0.0f64;
    let mut raw_sq = 0.0;
    for i in 0..1000 {
        let (out, truth, truth_f) = step(&mut st, &mut plant, None);
        if i > 500 {
            assert!(out.joints[0].valid.hodo);
            bound = bound.max((out.joints[0].hodo - truth_f).abs());
            raw_sq += (out.joints[0].hodo_raw - truth).powi(2);
        }
    }
    let raw_rms = rms(raw_sq, 499);
    println!("before faults: filtered HODO error bound {bound:.3}, raw HODO RMS error {raw_rms:.3} rad/s²");
    for (name, fault, kills_dynamics) in faults {
        for _ in 0..25 {
            let (out, _, _) = step(&mut st, &mut plant, Some(fault));
            let v = out.joints[0].valid;
            if kills_dynamics {
                assert!(
                    !v.hodo && !v.sosml && !v.momentum && !v.ext_torque,
                    "{name}: {v:?}"
                );
            } else {
                assert!(v.hodo && !v.accelerometer, "{name}: {v:?}");
            }
            let h = st.hodo_state(0).unwrap();
            assert!(h.x.is_finite(), "{name}: state {h:?}");
            if v.hodo {
                // The state reported is the one behind this cycle's output (x̂₂ is the
                // disturbance estimate sent), not a fresh one.
                assert_eq!(h.x.x2, out.joints[0].hodo_disturbance_rad_s2, "{name}");
                assert_ne!(h.x.x2, 0.0, "{name}: a disturbance is observed");
            }
            assert!(out.joints[0].hodo.is_finite() && out.joints[0].hodo_raw.is_finite());
        }
        let mut valid_at = None;
        let mut within_at = None;
        let mut post_sq = 0.0;
        for i in 1..=100 {
            let (out, truth, truth_f) = step(&mut st, &mut plant, None);
            let e = out.joints[0];
            if e.valid.hodo && valid_at.is_none() {
                valid_at = Some(i);
            }
            if (e.hodo - truth_f).abs() > 1.2 * bound + 0.02 {
                within_at = None;
            } else if e.valid.hodo {
                within_at.get_or_insert(i);
            }
            if (RECOVERY_SAMPLES..RECOVERY_SAMPLES + 50).contains(&i) {
                post_sq += (e.hodo_raw - truth).powi(2);
            }
            if valid_at.is_some() {
                assert!(e.valid.hodo, "{name}: validity flickered at {i}");
            }
            if i >= RECOVERY_SAMPLES {
                assert!(e.valid.accelerometer, "{name}: accelerometer at {i}");
            }
        }
        let valid_at = valid_at.unwrap_or(usize::MAX);
        let within_at = within_at.unwrap_or(usize::MAX);
        let post_rms = rms(post_sq, 50);
        println!("{name}: valid again after {valid_at} samples; raw RMS error over the next 50: {post_rms:.3}; filtered within bound from sample {within_at}");
        if kills_dynamics {
            assert!(valid_at <= RECOVERY_SAMPLES, "{name}: {valid_at}");
        } else {
            assert_eq!(valid_at, 1, "{name}");
        }
        assert!(
            post_rms <= 1.5 * raw_rms,
            "{name}: raw RMS {post_rms} vs {raw_rms} before"
        );
        assert!(
            within_at <= 40,
            "{name}: filtered HODO settled only after {within_at}"
        );
    }
}

/// The design procedure of the default gains (`default_gains`, `EstimatorConfig::rehab_default`):
/// the HODO's linear part by its poles ([`HodoParams::from_poles`], `default_gains::HODO_POLES`),
/// at the SOSML's noise level, measured as in the Sec. IV-A test (single joint at rest, Gaussian
/// position noise + VLX-60 quantization, the 50 Hz Butterworth on both): HODO/SOSML within
/// ±15 %, the tolerance of that test. The critically damped design
/// ([`HodoParams::from_bandwidth`]) reaches the same level at 15.9 Hz (poles at −100 rad/s);
/// half and double that bandwidth must move the noise the right way (it rises with the
/// bandwidth), so the check is of the procedure, not of a coincidence.
#[test]
fn default_hodo_gains_are_at_the_sosml_noise_level() {
    use hodo_estimation::estimator::default_gains as d;
    let sign = [d::HODO[0], d::HODO[2], d::HODO[4]];
    let (p, f, z) = d::HODO_POLES;
    let k = HodoParams::from_poles(p, f, z, sign, H).unwrap().gains();
    for (a, b) in k.iter().zip(d::HODO) {
        assert!(
            (a - b).abs() <= 1e-9 * b.abs(),
            "HODO_POLES give {k:?}, not {:?}",
            d::HODO
        );
    }
    let noise = |kh: [f64; 6]| {
        let r = run_pair(kh, d::SOSML, |_| 0.0, GAUSS_SD, 11);
        r.hodo_acc / r.sosml_acc
    };
    let bw = |f: f64| HodoParams::from_bandwidth(f, sign, H).unwrap().gains();
    let fb = 100.0 / TAU;
    let (at, binomial, lo, hi) = (
        noise(d::HODO),
        noise(bw(fb)),
        noise(bw(0.5 * fb)),
        noise(bw(2.0 * fb)),
    );
    println!(
        "HODO/SOSML filtered noise at rest: default gains {at:.3}; from_bandwidth {fb:.2} Hz: {binomial:.3}, half: {lo:.3}, double: {hi:.3}"
    );
    assert!(
        (0.85..=1.15).contains(&at),
        "default gains not at the SOSML's noise level: {at}"
    );
    assert!(
        (0.85..=1.15).contains(&binomial),
        "from_bandwidth({fb}): {binomial}"
    );
    assert!(
        lo < binomial && binomial < hi,
        "noise must rise with the bandwidth: {lo} {binomial} {hi}"
    );
}

/// Acceleration errors of the HODO and SOSML (Sec. IV-A gains, equal noise) on the single joint
/// with disturbance `w` and an encoder of quantum `quantum_rad` (no Gaussian noise):
/// `(paper, aligned)`, each `[HODO, SOSML]` RMS after 1 s. *paper*: the causal 50 Hz
/// Butterworth on the estimate against the zero-phase (`sosfiltfilt`) filtered truth, as Sec. V
/// compares (the filter's lag counts); *aligned*: the same causal filter on estimate and truth
/// (the lag cancels).
fn accel_errors(w: impl Fn(f64) -> f64 + Copy, quantum_rad: f64) -> ([f64; 2], [f64; 2]) {
    use hodo_estimation::filter::sosfiltfilt;
    let hp = HodoParams::new(SEC4A_HODO, H).unwrap();
    let sp = SosmlParams::new(SEC4A_SOSML, H).unwrap();
    let mut plant = Plant::new(w);
    let meas = |q: f64| (q / quantum_rad).round() * quantum_rad;
    let mut prev = meas(plant.q);
    let mut hs = HodoState::new(0.0);
    let mut ss = SosmlState::new(0.0);
    let (mut fh, mut fs, mut ft) = (butter(), butter(), butter());
    let (mut est, mut truth, mut truth_c) = (vec![], vec![], vec![]);
    for k in 1..=8000 {
        plant.advance();
        let t = k as f64 * H;
        let qm = meas(plant.q);
        let v = (qm - prev) / H;
        prev = qm;
        let f = f_nominal(qm);
        let a = plant.accel(t, plant.q);
        est.push([
            fh.step(hs.step(&hp, v, f).accel_rad_s2),
            fs.step(ss.step(&sp, v, f).accel_rad_s2),
        ]);
        truth.push(a);
        truth_c.push(ft.step(a));
    }
    let bw = SosCoeffs::butterworth_lowpass(5, 50.0, 1000.0).unwrap();
    let zp = sosfiltfilt(&bw, &truth).unwrap();
    let mut sq = [[0.0; 2]; 2];
    let n = est.len() - 1000;
    for k in 1000..est.len() {
        for i in 0..2 {
            sq[0][i] += (est[k][i] - zp[k]).powi(2);
            sq[1][i] += (est[k][i] - truth_c[k]).powi(2);
        }
    }
    let r = |s: [f64; 2]| [rms(s[0], n), rms(s[1], n)];
    (r(sq[0]), r(sq[1]))
}

/// Sec. IV-A's acceleration claim at equal noise, and the conditions under which it holds.
/// HODO observes the chirp disturbance ≥ 3× better than SOSML (above), but its *acceleration*
/// estimate gains only what the disturbance error contributes next to the noise both share
/// (eq. 26: the same `K₁, K₂`). Measured here: at the paper's chirp (6→8 Hz, 2 rad/s²) and the
/// VLX-60 quantum, the two are within 5 % of each other, lag-aligned; the HODO's advantage grows
/// with the disturbance's bandwidth (the SOSML's disturbance estimate, one integrator short,
/// lags a fast `w`) and with a finer encoder (less of the shared noise floor). Asserted: at the
/// paper's condition the two agree within 10 % (the claim "HODO's acceleration is better" does
/// not hold there); with a 16→20 Hz chirp and a 2²⁴-count encoder, HODO is ≥ 1.3× better
/// lag-aligned — the bound is the measured ratio with a margin for the seedless quantization's
/// sensitivity to the sweep.
#[test]
fn sec4a_acceleration_advantage_needs_a_fast_disturbance_and_a_fine_encoder() {
    let fast = |t: f64| 2.0 * (TAU * (16.0 * t + t * t / 4.0)).sin();
    let fine = TAU / 16_777_216.0;
    type Disturbance<'a> = &'a dyn Fn(f64) -> f64;
    let cases: [(&str, Disturbance<'_>, f64); 4] = [
        ("chirp 6-8 Hz, 2^18", &chirp, QUANTUM),
        ("chirp 6-8 Hz, 2^24", &chirp, fine),
        ("chirp 16-20 Hz, 2^18", &fast, QUANTUM),
        ("chirp 16-20 Hz, 2^24", &fast, fine),
    ];
    let mut ratios = Vec::new();
    for (name, w, q) in cases {
        let (paper, aligned) = accel_errors(w, q);
        let r = [paper[1] / paper[0], aligned[1] / aligned[0]];
        println!(
            "{name}: acceleration RMS error paper-way HODO {:.4} SOSML {:.4} (SOSML/HODO {:.3}); lag-aligned HODO {:.4} SOSML {:.4} ({:.3})",
            paper[0], paper[1], r[0], aligned[0], aligned[1], r[1]
        );
        ratios.push(r);
    }
    assert!(
        (0.9..=1.1).contains(&ratios[0][1]),
        "paper condition: {ratios:?}"
    );
    assert!(
        ratios[3][1] >= 1.3,
        "fast disturbance, fine encoder: {ratios:?}"
    );
}
