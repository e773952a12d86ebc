//! `hodo-gateway report` against numbers we did not compute: `scripts/gen_report_fixtures.py`
//! re-implements the method with SciPy (`butter`, `sosfiltfilt`, `sosfilt`) and numpy (FFT) on
//! the committed logs `tests/data/report/{disturbance,case2-faults}.log` (sensor, truth and
//! estimate frames of 2.5 s of `vcan-sim`, replayed with `replay --all`) and writes
//! `<case>.expected.json`.
//!
//! Tolerances: the reference and every RMS within 1e-9 relative (both sides are f64 with the
//! same filter to ~1e-12 (crates/hodo-estimation/tests/filter_scipy.rs) and sums over a few thousand samples: rounding
//! stays far below 1e-9), band errors within 1e-6 relative (the FFTs of numpy (pocketfft) and
//! rustfft differ in summation order, ~1e-13 relative per bin), lags and sample counts exactly.

use serde_json::Value;
use std::path::{Path, PathBuf};
use std::process::Output;
use support::{hodo_gateway, isclose, TempDir};

use crate::support;

const MARGIN: &str = "0.1";

fn data(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("tests/data/report")
        .join(name)
}

fn report(args: &[&str], dir: &Path) -> Output {
    hodo_gateway()
        .arg("report")
        .args(args)
        .arg("-o")
        .arg(dir)
        .output()
        .expect("run hodo-gateway report")
}

fn read_json(p: &Path) -> Value {
    serde_json::from_str(&std::fs::read_to_string(p).expect("read json")).expect("parse json")
}

fn f(v: &Value) -> f64 {
    v.as_f64().unwrap_or_else(|| panic!("not a number: {v}"))
}

/// Compare one Comparison object with the expected one.
fn check_cmp(what: &str, got: &Value, exp: &Value) {
    if exp.is_null() {
        assert!(got.is_null(), "{what}: expected no comparison, got {got}");
        return;
    }
    assert_eq!(got["samples"], exp["samples"], "{what}: samples");
    assert_eq!(
        got["band_samples"], exp["band_samples"],
        "{what}: band samples"
    );
    let rms = f(&exp["rms"]);
    for k in ["rms", "max_abs", "rms_aligned"] {
        assert!(
            isclose(f(&got[k]), f(&exp[k]), 1e-9),
            "{what}: {k} {} vs SciPy {}",
            got[k],
            exp[k]
        );
    }
    // The mean can be near 0: relative to the RMS.
    let (gm, em) = (f(&got["mean"]), f(&exp["mean"]));
    assert!(
        (gm - em).abs() <= 1e-9 * rms,
        "{what}: mean {gm} vs SciPy {em}"
    );
    assert_eq!(f(&got["lag_ms"]), f(&exp["lag_ms"]), "{what}: lag");
    let (gb, eb) = (
        got["bands_rms"].as_array().unwrap(),
        exp["bands_rms"].as_array().unwrap(),
    );
    assert_eq!(gb.len(), eb.len(), "{what}: bands");
    for (i, (g, e)) in gb.iter().zip(eb).enumerate() {
        // A band with (almost) no energy: relative to the whole error.
        let (g, e) = (f(g), f(e));
        assert!(
            (g - e).abs() <= 1e-6 * e.max(1e-3 * rms),
            "{what}: band {i}: {g} vs numpy {e}"
        );
    }
}

fn check_case(case: &str, args: &[&str]) -> Value {
    let dir = TempDir::new(&format!("report-{case}"));
    let log = data(&format!("{case}.log"));
    let mut a = vec![log.to_str().unwrap(), "--margin", MARGIN];
    a.extend_from_slice(args);
    let out = report(&a, dir.path());
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let got = read_json(&dir.join("report.json"));
    let exp = read_json(&data(&format!("{case}.expected.json")));
    let joints = got["report"]["joints"].as_array().unwrap();
    assert_eq!(joints.len(), 3);
    for (gj, ej) in joints.iter().zip(exp["joints"].as_array().unwrap()) {
        let j = &gj["joint"];
        let used: Vec<Value> = gj["segments"]
            .as_array()
            .unwrap()
            .iter()
            .filter(|s| s["used"] == true)
            .map(|s| {
                Value::from(vec![
                    (f(&s["start_s"]) * 1000.0).round() as u64,
                    s["samples"].as_u64().unwrap(),
                ])
            })
            .collect();
        assert_eq!(Value::from(used), ej["segments"], "joint {j}: segments");
        let names: Vec<&str> = gj["estimates"]
            .as_array()
            .unwrap()
            .iter()
            .map(|e| e["name"].as_str().unwrap())
            .collect();
        let exp_names: Vec<&str> = ej["estimates"]
            .as_object()
            .unwrap()
            .keys()
            .map(String::as_str)
            .collect();
        let mut sorted = names.clone();
        sorted.sort_unstable();
        let mut exp_sorted = exp_names.clone();
        exp_sorted.sort_unstable();
        assert_eq!(sorted, exp_sorted, "joint {j}: estimates");
        for e in gj["estimates"].as_array().unwrap() {
            let name = e["name"].as_str().unwrap();
            let x = &ej["estimates"][name];
            check_cmp(
                &format!("{case} joint {j} {name} vs reference"),
                &e["vs_reference"],
                &x["vs_reference"],
            );
            check_cmp(
                &format!("{case} joint {j} {name} vs truth"),
                &e["vs_truth"],
                &x["vs_truth"],
            );
        }
        check_cmp(
            &format!("{case} joint {j} reference vs truth"),
            &gj["reference_vs_truth"]["interior"],
            &ej["reference_vs_truth"],
        );
    }
    got
}

#[test]
fn numbers_match_scipy_and_numpy_on_a_clean_log() {
    let got = check_case("disturbance", &[]);
    assert_eq!(got["input"]["mode"], "recorded");
    // Every sample valid: every estimate has band errors.
    for j in got["report"]["joints"].as_array().unwrap() {
        for e in j["estimates"].as_array().unwrap() {
            assert_eq!(
                e["vs_reference"]["bands_rms"].as_array().unwrap().len(),
                6,
                "{}",
                e["name"]
            );
        }
    }
}

#[test]
fn numbers_match_scipy_and_numpy_with_gaps_and_invalid_samples() {
    let got = check_case("case2-faults", &[]);
    // The faults split segments and flag samples invalid; both are reported.
    let j1 = &got["report"]["joints"][0];
    assert!(
        j1["segments"].as_array().unwrap().len() >= 2,
        "{}",
        j1["segments"]
    );
    let hodo = j1["estimates"]
        .as_array()
        .unwrap()
        .iter()
        .find(|e| e["name"] == "HodoAccel")
        .unwrap();
    assert!(
        hodo["invalid_samples"].as_u64().unwrap() + hodo["missing_samples"].as_u64().unwrap() > 0
    );
}

/// The reference itself, sample by sample, through the library (the JSON holds statistics only).
#[test]
fn reference_matches_sosfiltfilt_sample_by_sample() {
    use hodo_can::candump::LogReader;
    use hodo_gateway::config::load_validated;
    use hodo_report::{analyze, Collector, JointNames, Params};
    for case in ["disturbance", "case2-faults"] {
        let v = load_validated(None).unwrap();
        let mut dbs = vec![v.sensors_db.clone(), v.gateway_db.clone()];
        dbs.extend(hodo_can::dbc::Database::builtin().unwrap());
        let names: Vec<JointNames> = v
            .roles
            .joints
            .iter()
            .enumerate()
            .map(|(i, j)| JointNames {
                sensors: vec![
                    j.motor_encoder.clone(),
                    j.link_encoder.clone(),
                    j.accelerometer.clone(),
                ],
                link_encoder: j.link_encoder.clone(),
                count_signal: "Count".into(),
                error_signal: "Error".into(),
                counter_signal: "Counter".into(),
                estimates: j.estimates.clone(),
                truth: format!("Truth_Joint{}", i + 1),
            })
            .collect();
        let mut col =
            Collector::new(&dbs, &names, "InteractionForce", 1_000_000, 1_000_000_000).unwrap();
        let file = std::fs::File::open(data(&format!("{case}.log"))).unwrap();
        let mut r = LogReader::new(std::io::BufReader::new(file), false);
        while let Some(tf) = r.next_frame().unwrap() {
            col.push(tf.time, &tf.frame);
        }
        let rec = col.finish();
        let links = v
            .params
            .estimator()
            .joint
            .iter()
            .map(|j| j.link_encoder)
            .collect();
        let mut p = Params::new(1000.0, 5, 50.0, links);
        p.margin_s = 0.1;
        let (_, data_) = analyze(&rec, &p).unwrap();
        let exp = read_json(&data(&format!("{case}.expected.json")));
        for (d, ej) in data_.iter().zip(exp["joints"].as_array().unwrap()) {
            let at = &ej["reference_at"];
            let seg = &d.segs[at["segment"].as_u64().unwrap() as usize];
            let pos = at["positions"].as_array().unwrap();
            assert!(pos.len() > 10);
            for (p, e) in pos.iter().zip(at["values"].as_array().unwrap()) {
                let got = seg.reference[p.as_u64().unwrap() as usize];
                assert!(
                    isclose(got, f(e), 1e-9),
                    "{case} joint {}: reference at {p}: {got} vs SciPy {e}",
                    d.joint
                );
            }
        }
    }
}

/// Without the gateway's frames the report runs the core itself: the same numbers.
#[test]
fn replayed_estimates_equal_the_recorded_ones() {
    let dir = TempDir::new("report-replayed");
    let text = std::fs::read_to_string(data("disturbance.log")).unwrap();
    let sensors: String = text
        .lines()
        .filter(|l| {
            !(l.contains(" 201##")
                || l.contains(" 202##")
                || l.contains(" 203##")
                || l.contains(" 210##")
                || l.contains(" 300##"))
        })
        .map(|l| format!("{l}\n"))
        .collect();
    assert!(sensors.len() < text.len());
    let log = dir.write("sensors.log", sensors);
    let out = report(
        &[log.to_str().unwrap(), "--margin", MARGIN],
        &dir.join("out"),
    );
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let got = read_json(&dir.join("out/report.json"));
    assert_eq!(got["input"]["mode"], "replayed");
    let rec_dir = TempDir::new("report-recorded");
    let out = report(
        &[
            data("disturbance.log").to_str().unwrap(),
            "--margin",
            MARGIN,
        ],
        rec_dir.path(),
    );
    assert!(out.status.success());
    let recorded = read_json(&rec_dir.join("report.json"));
    assert_eq!(got["report"], recorded["report"]);
}

fn png_size_and_variance(p: &Path) -> (u32, u32, f64) {
    let decoder = png::Decoder::new(std::io::BufReader::new(std::fs::File::open(p).unwrap()));
    let mut reader = decoder.read_info().unwrap();
    let mut buf = vec![0; reader.output_buffer_size()];
    let info = reader.next_frame(&mut buf).unwrap();
    let px = &buf[..info.buffer_size()];
    let mean = px.iter().map(|&b| f64::from(b)).sum::<f64>() / px.len() as f64;
    let var = px
        .iter()
        .map(|&b| (f64::from(b) - mean).powi(2))
        .sum::<f64>()
        / px.len() as f64;
    (info.width, info.height, var)
}

#[test]
fn figures_exist_have_their_size_and_are_not_blank() {
    let dir = TempDir::new("report-figures");
    let out = report(
        &[
            data("disturbance.log").to_str().unwrap(),
            "--margin",
            MARGIN,
        ],
        dir.path(),
    );
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let json = read_json(&dir.join("report.json"));
    let figs: Vec<&str> = json["figures"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_str().unwrap())
        .collect();
    let md = std::fs::read_to_string(dir.join("report.md")).unwrap();
    let mut sizes = vec![];
    for j in 1..=3 {
        sizes.push((format!("joint{j}_timeseries.png"), (1200, 600)));
        sizes.push((format!("joint{j}_spectra.png"), (1200, 900)));
        sizes.push((format!("joint{j}_rms.png"), (1200, 600)));
        sizes.push((format!("joint{j}_torque.png"), (1200, 700)));
    }
    sizes.push(("force.png".into(), (1200, 700)));
    for (name, (w, h)) in sizes {
        assert!(figs.contains(&name.as_str()), "{name} not in {figs:?}");
        assert!(
            md.contains(&format!("]({name})")),
            "report.md does not link {name}"
        );
        let (gw, gh, var) = png_size_and_variance(&dir.join(&name));
        assert_eq!((gw, gh), (w, h), "{name}");
        // A white image has variance 0; axes, text and curves give hundreds (8-bit channels).
        assert!(var > 100.0, "{name}: pixel variance {var}: blank?");
    }
    // No NaN anywhere in the tables.
    assert!(!md.contains("NaN") && !md.contains("nan"));
}

#[test]
fn a_log_without_sensor_frames_is_an_error() {
    let dir = TempDir::new("report-nosensors");
    let log = dir.write(
        "x.log",
        "(1700000000.000000) can0 123#DEADBEEF\n(1700000000.001000) can0 123#DEADBEEF\n",
    );
    let out = report(&[log.to_str().unwrap()], &dir.join("out"));
    assert_eq!(out.status.code(), Some(3));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("no sensor frames of the config's joints"),
        "{err}"
    );
    assert!(!dir.join("out/report.json").exists());
}

#[test]
fn a_window_shorter_than_the_filter_needs_is_an_error() {
    let dir = TempDir::new("report-short");
    let out = report(
        &[
            data("disturbance.log").to_str().unwrap(),
            "--from",
            "1",
            "--to",
            "1.1",
        ],
        &dir.join("out"),
    );
    assert_eq!(out.status.code(), Some(3));
    let err = String::from_utf8_lossy(&out.stderr);
    // 100 samples against 2·500 + 1 (margin 0.5 s).
    assert!(
        err.contains("window shorter than the filter needs")
            && err.contains("has 100 samples")
            && err.contains("at least 1001"),
        "{err}"
    );
}

/// Every `Joint2_LinkEncoder` frame with its Error flag (bit 24): joint 2 alone is an error,
/// all joints give numbers for 1 and 3 and say why joint 2 has none.
#[test]
fn a_joint_with_every_sample_invalid_is_an_error_or_an_explicit_result() {
    let dir = TempDir::new("report-invalid");
    let text = std::fs::read_to_string(data("disturbance.log")).unwrap();
    let flagged: String = text
        .lines()
        .map(|l| match l.split_once(" 104##") {
            Some((head, rest)) => {
                // rest = flags nibble + 5 data bytes; byte 3 bit 0 is the Error flag.
                let (flags, hex) = rest.split_at(1);
                let mut b = (0..5)
                    .map(|i| u8::from_str_radix(&hex[2 * i..2 * i + 2], 16).unwrap())
                    .collect::<Vec<_>>();
                b[3] |= 1;
                let hex: String = b.iter().map(|x| format!("{x:02X}")).collect();
                format!("{head} 104##{flags}{hex}\n")
            }
            None => format!("{l}\n"),
        })
        .collect();
    let log = dir.write("flagged.log", flagged);
    let out = report(&[log.to_str().unwrap(), "--joint", "2"], &dir.join("a"));
    assert_eq!(out.status.code(), Some(3));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("joint 2: every link encoder sample is invalid"),
        "{err}"
    );
    let out = report(&[log.to_str().unwrap()], &dir.join("b"));
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let json = read_json(&dir.join("b/report.json"));
    let j2 = &json["report"]["joints"][1];
    assert_eq!(j2["status"], "every link encoder sample is invalid");
    assert_eq!(j2["estimates"].as_array().unwrap().len(), 0);
    assert_eq!(j2["link_invalid"], 2500);
    assert_eq!(json["report"]["joints"][0]["status"], "ok");
    let md = std::fs::read_to_string(dir.join("b/report.md")).unwrap();
    assert!(md.contains("No numbers for this joint: every link encoder sample is invalid"));
}

#[test]
fn interfaces_that_match_no_bus_are_warned_about() {
    let dir = TempDir::new("report-ifaces");
    let out = report(
        &[
            data("disturbance.log").to_str().unwrap(),
            "--margin",
            MARGIN,
        ],
        dir.path(),
    );
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("the log's interfaces (can0) match none of the config's buses (sensors = vcan0, gateway = vcan0)"), "{err}");
}
