//! `dump --csv --period`: one row per period, forward-filled, no empty cell, so the output
//! feeds `filter` directly. Checked against the per-timestamp CSV of the same log (each period
//! row must equal the last per-timestamp row before the period's end).

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use std::path::PathBuf;
use support::{hodo_gateway, TempDir};

mod support;

fn log() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/data/report/case2-faults.log")
}

fn dump(args: &[&str]) -> (String, String, Option<i32>) {
    let out = hodo_gateway()
        .arg("dump")
        .arg("--log")
        .arg(log())
        .args(args)
        .output()
        .expect("run dump");
    (
        String::from_utf8(out.stdout).unwrap(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
        out.status.code(),
    )
}

/// (time in ns, the rest of the row) from CSV text without its header.
fn rows(csv: &str) -> Vec<(u64, String)> {
    csv.lines()
        .skip(1)
        .map(|l| {
            let (t, rest) = l.split_once(',').unwrap();
            let (s, frac) = t.split_once('.').unwrap();
            let ns = s.parse::<u64>().unwrap() * 1_000_000_000
                + format!("{frac:0<9}").parse::<u64>().unwrap();
            (ns, rest.to_string())
        })
        .collect()
}

#[test]
fn one_forward_filled_row_per_period_without_empty_cells() {
    let filters = [
        "--filter",
        "Joint2_Estimates.HodoAccel",
        "--filter",
        "Joint2_LinkEncoder.Count",
        "--filter",
        "Truth_Joint2.Ddq",
    ];
    let mut a = vec!["--csv", "--period", "1ms"];
    a.extend_from_slice(&filters);
    let (period_csv, err, code) = dump(&a);
    assert_eq!(code, Some(0), "{err}");
    let mut b = vec!["--csv"];
    b.extend_from_slice(&filters);
    let (plain_csv, _, _) = dump(&b);
    assert_eq!(
        period_csv.lines().next(),
        plain_csv.lines().next(),
        "same header"
    );
    let p = rows(&period_csv);
    let q = rows(&plain_csv);
    assert!(p.len() > 2000, "{} rows", p.len());
    for w in p.windows(2) {
        assert_eq!(w[1].0 - w[0].0, 1_000_000, "rows 1 ms apart");
    }
    assert_eq!(p[0].0 % 1_000_000, 0, "on the grid of multiples of 1 ms");
    for (t, rest) in &p {
        assert!(
            !rest.split(',').any(str::is_empty),
            "empty cell at {t}: {rest}"
        );
        // The last per-timestamp row before the end of the period.
        let last = q.iter().rev().find(|(u, _)| *u < t + 1_000_000).unwrap();
        assert_eq!(rest, &last.1, "row {t}");
    }
    // The first row is the first period by which every column has a value.
    let first_full = q
        .iter()
        .find(|(_, r)| !r.split(',').any(str::is_empty))
        .unwrap()
        .0;
    assert_eq!(p[0].0, first_full - first_full % 1_000_000);
    // The last row is the period of the last frame.
    let last_time = q.last().unwrap().0;
    assert!(p.last().unwrap().0 <= last_time && last_time < p.last().unwrap().0 + 1_000_000);

    // `filter` takes it as it is (it refuses empty cells).
    let dir = TempDir::new("dump-period");
    let csv = dir.write("p.csv", &period_csv);
    let out = hodo_gateway()
        .args([
            "filter",
            "--zero-phase",
            "--columns",
            "Joint2_Estimates.HodoAccel",
        ])
        .arg(&csv)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
}

#[test]
fn a_column_that_never_has_a_value_is_named() {
    let (csv, err, code) = dump(&[
        "--csv",
        "--period",
        "10ms",
        "--filter",
        "AssistCommand.Joint1Torque",
        "--filter",
        "Joint1_LinkEncoder.Count",
    ]);
    assert_eq!(code, Some(0));
    assert_eq!(csv.lines().count(), 1, "header only");
    assert!(
        err.contains("no value for AssistCommand.Joint1Torque"),
        "{err}"
    );
}

#[test]
fn a_period_needs_a_unit_and_csv() {
    let (_, err, code) = dump(&["--csv", "--period", "5"]);
    assert_eq!(code, Some(2));
    assert!(err.contains("give a unit"), "{err}");
    let (_, _, code) = dump(&["--period", "1ms"]);
    assert_eq!(code, Some(2));
}
