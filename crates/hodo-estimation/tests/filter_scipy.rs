//! Butterworth design and filtering compared with SciPy 1.17 fixtures (`tests/data/scipy/`, made by
//! `scripts/gen_scipy_fixtures.py`).
//!
//! Tolerances:
//! - coefficients within 1e-12, *absolute on normalized sections*: the denominator rows are monic
//!   (`a0 = 1`) and compared absolutely; each numerator row is compared absolutely after dividing
//!   both rows by the reference row's largest |b| (so the tiny overall gain in section 0 of a
//!   low-cutoff filter is compared to 12 significant digits, not to 1e-12 absolute, which would be
//!   vacuous);
//! - `sosfilt` / `sosfiltfilt` outputs within 1e-10·max|x|.

#![allow(
    clippy::unwrap_used,
    clippy::expect_used,
    clippy::panic,
    clippy::excessive_precision
)]

use hodo_estimation::filter::{
    sosfilt, sosfilt_zi, sosfiltfilt, FilterError, SosCoeffs, SosFilter,
};
use std::collections::BTreeMap;
use std::path::PathBuf;

fn data_dir() -> PathBuf {
    hodo_testkit::repo_path("tests/data/scipy")
}

/// A simple CSV (no quoting) as header + rows of strings.
fn read_csv(name: &str) -> (Vec<String>, Vec<Vec<String>>) {
    let path = data_dir().join(name);
    let text = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let mut lines = text.lines().filter(|l| !l.trim().is_empty());
    let header: Vec<String> = lines
        .next()
        .expect("header")
        .split(',')
        .map(str::to_owned)
        .collect();
    let rows = lines
        .map(|l| l.split(',').map(str::to_owned).collect::<Vec<_>>())
        .collect();
    (header, rows)
}

fn f(s: &str) -> f64 {
    s.parse().unwrap_or_else(|e| panic!("bad float {s:?}: {e}"))
}

type DesignKey = (usize, u64, u64); // order, cutoff bits, fs bits

fn key(order: usize, fc: f64, fs: f64) -> DesignKey {
    (order, fc.to_bits(), fs.to_bits())
}

fn scipy_designs() -> BTreeMap<DesignKey, Vec<[f64; 6]>> {
    let (header, rows) = read_csv("butter.csv");
    assert_eq!(
        header,
        [
            "order",
            "cutoff_hz",
            "fs_hz",
            "section",
            "b0",
            "b1",
            "b2",
            "a0",
            "a1",
            "a2"
        ]
    );
    let mut out: BTreeMap<DesignKey, Vec<[f64; 6]>> = BTreeMap::new();
    for r in rows {
        let k = key(r[0].parse().expect("order"), f(&r[1]), f(&r[2]));
        let sec: usize = r[3].parse().expect("section");
        let v = out.entry(k).or_default();
        assert_eq!(v.len(), sec);
        let mut row = [0.0; 6];
        for (i, c) in row.iter_mut().enumerate() {
            *c = f(&r[4 + i]);
        }
        v.push(row);
    }
    out
}

/// Largest normalized difference of two SOS arrays (see the module doc).
fn coeff_error(got: &[[f64; 6]], want: &[[f64; 6]]) -> f64 {
    assert_eq!(got.len(), want.len(), "section count");
    let mut worst = 0.0_f64;
    for (g, w) in got.iter().zip(want) {
        let bscale = w[..3].iter().fold(0.0_f64, |m, v| m.max(v.abs()));
        for i in 0..3 {
            worst = worst.max((g[i] - w[i]).abs() / bscale);
        }
        for i in 3..6 {
            worst = worst.max((g[i] - w[i]).abs());
        }
    }
    worst
}

#[test]
fn butter_sos_equals_scipy_for_all_fixture_designs() {
    let designs = scipy_designs();
    assert!(
        designs.len() >= 8 * 14,
        "fixture has {} designs",
        designs.len()
    );
    let (mut worst, mut n_coeffs, mut n_exact) = (0.0_f64, 0usize, 0usize);
    for (&(order, fc_bits, fs_bits), want) in &designs {
        let (fc, fs) = (f64::from_bits(fc_bits), f64::from_bits(fs_bits));
        let c = SosCoeffs::butterworth_lowpass(order, fc, fs)
            .unwrap_or_else(|e| panic!("order {order} fc {fc} fs {fs}: {e}"));
        let err = coeff_error(c.sections(), want);
        assert!(
            err <= 1e-12,
            "order {order} fc {fc} fs {fs}: normalized error {err:e}\n got {:?}\nwant {want:?}",
            c.sections()
        );
        worst = worst.max(err);
        for (g, w) in c.sections().iter().zip(want) {
            for (a, b) in g.iter().zip(w) {
                n_coeffs += 1;
                n_exact += usize::from(a.to_bits() == b.to_bits() || (*a == 0.0 && *b == 0.0));
            }
        }
        // The padding rule depends on exact zeros in b2/a2: it must agree with SciPy's.
        let scipy = SosCoeffs::from_sections(want).expect("scipy sections");
        assert_eq!(c.padlen(), scipy.padlen(), "order {order} fc {fc} fs {fs}");
    }
    println!(
        "{} designs: worst normalized coefficient error {worst:e}; {n_exact}/{n_coeffs} coefficients bit-identical to SciPy",
        designs.len()
    );
}

#[test]
fn reference_example_from_scipy_filtering_md() {
    // scipy.signal.butter(5, 50, fs=1000, output='sos') as SciPy 1.17 prints it.
    let want = [
        [
            5.9795780370003229e-05,
            1.1959156074000646e-04,
            5.9795780370003229e-05,
            1.0,
            -0.72654252800536101,
            0.0,
        ],
        [1.0, 2.0, 1.0, 1.0, -1.5216904260722459, 0.60000000000000009],
        [1.0, 1.0, 0.0, 1.0, -1.7363101655347295, 0.82566454862066063],
    ];
    let c = SosCoeffs::butterworth_lowpass(5, 50.0, 1000.0).expect("design");
    assert_eq!(c.n_sections, 3);
    for (g, w) in c.sections().iter().zip(want.iter()) {
        for (a, b) in g.iter().zip(w) {
            assert!((a - b).abs() <= 1e-12, "{g:?} vs {w:?}");
        }
    }
    assert!(coeff_error(c.sections(), &want) <= 1e-12);
}

struct Case {
    name: String,
    order: usize,
    fc: f64,
    fs: f64,
    padlen: usize,
    x: Vec<f64>,
    y_sosfilt: Vec<f64>,
    y_sosfiltfilt: Vec<f64>,
}

fn cases() -> Vec<Case> {
    let (header, rows) = read_csv("filt_cases.csv");
    assert_eq!(
        header,
        ["name", "order", "cutoff_hz", "fs_hz", "n", "padlen", "seed"]
    );
    rows.into_iter()
        .map(|r| {
            let (h, data) = read_csv(&format!("filt_{}.csv", r[0]));
            assert_eq!(h, ["x", "sosfilt", "sosfiltfilt"]);
            let col = |i: usize| data.iter().map(|row| f(&row[i])).collect::<Vec<_>>();
            let n: usize = r[4].parse().expect("n");
            assert_eq!(data.len(), n, "{}", r[0]);
            Case {
                name: r[0].clone(),
                order: r[1].parse().expect("order"),
                fc: f(&r[2]),
                fs: f(&r[3]),
                padlen: r[5].parse().expect("padlen"),
                x: col(0),
                y_sosfilt: col(1),
                y_sosfiltfilt: col(2),
            }
        })
        .collect()
}

/// max |got − want| / max|x|.
fn rel_err(got: &[f64], want: &[f64], x: &[f64]) -> f64 {
    assert_eq!(got.len(), want.len());
    let amp = x.iter().fold(0.0_f64, |m, v| m.max(v.abs()));
    got.iter()
        .zip(want)
        .fold(0.0_f64, |m, (g, w)| m.max((g - w).abs()))
        / amp
}

#[test]
fn sosfilt_and_sosfiltfilt_equal_scipy() {
    let designs = scipy_designs();
    let cases = cases();
    assert!(cases.len() >= 8);
    assert!(
        cases.iter().any(|c| c.x.len() <= c.padlen + 5),
        "need cases just longer than padlen"
    );
    for c in &cases {
        let ours = SosCoeffs::butterworth_lowpass(c.order, c.fc, c.fs).expect("design");
        let theirs =
            SosCoeffs::from_sections(&designs[&key(c.order, c.fc, c.fs)]).expect("scipy sos");
        assert_eq!(ours.padlen(), c.padlen, "{}", c.name);
        for (label, coeffs) in [("our design", &ours), ("scipy's sos", &theirs)] {
            let y = sosfilt(coeffs, &c.x);
            let e1 = rel_err(&y, &c.y_sosfilt, &c.x);
            let yy = sosfiltfilt(coeffs, &c.x).expect("long enough");
            let e2 = rel_err(&yy, &c.y_sosfiltfilt, &c.x);
            println!(
                "{:>20} n={:>5} padlen={:>2} {label:>11}: sosfilt {e1:.2e}, sosfiltfilt {e2:.2e}",
                c.name,
                c.x.len(),
                c.padlen
            );
            assert!(
                e1 <= 1e-10,
                "{} ({label}) sosfilt relative error {e1:e}",
                c.name
            );
            assert!(
                e2 <= 1e-10,
                "{} ({label}) sosfiltfilt relative error {e2:e}",
                c.name
            );
            // The streaming filter is the same computation as sosfilt.
            let mut f = SosFilter::new(*coeffs);
            assert!(c
                .x
                .iter()
                .zip(&y)
                .all(|(x, y)| f.step(*x).to_bits() == y.to_bits()));
        }
        // One sample fewer than SciPy accepts is an error, as in SciPy.
        assert_eq!(
            sosfiltfilt(&ours, &c.x[..c.padlen]),
            Err(FilterError::TooShort {
                len: c.padlen,
                padlen: c.padlen
            })
        );
    }
}

#[test]
fn sosfilt_zi_is_the_step_steady_state() {
    // SciPy's documented property: sosfilt(sos, ones, zi=sosfilt_zi(sos)) is constant at the DC
    // gain from the first sample (1 for Butterworth; to ~1e-9 for the very low cutoffs, whose
    // coefficients are ill-conditioned). Checked on every fixture design.
    let mut worst = 0.0_f64;
    for &(order, fc_bits, fs_bits) in scipy_designs().keys() {
        let (fc, fs) = (f64::from_bits(fc_bits), f64::from_bits(fs_bits));
        let c = SosCoeffs::butterworth_lowpass(order, fc, fs).expect("design");
        let gain = c.dc_gain();
        assert!(
            (gain - 1.0).abs() <= 1e-6,
            "order {order} fc {fc} fs {fs}: DC gain {gain}"
        );
        let zi = sosfilt_zi(&c);
        let mut filt = SosFilter::new(c);
        filt.state = zi;
        for _ in 0..50 {
            let y = filt.step(1.0);
            worst = worst.max((y - gain).abs());
            assert!(
                (y - gain).abs() <= 1e-10,
                "order {order} fc {fc} fs {fs}: {y} vs DC gain {gain}"
            );
        }
    }
    println!("steady-state start: worst |y - dc_gain| = {worst:e}");
}
