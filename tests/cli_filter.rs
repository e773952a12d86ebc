//! `hodo-gateway filter` run as a binary on fixture CSVs, compared with SciPy-generated expected
//! CSVs (`scripts/gen_scipy_fixtures.py`): filtered columns within 1e-10·max|x|, every other field
//! byte-identical.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use std::io::Write;
use std::path::PathBuf;
use std::process::{Output, Stdio};
use support::hodo_gateway;

mod support;

fn data(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("tests/data/scipy")
        .join(name)
}

fn run(args: &[&str], stdin: Option<&[u8]>) -> Output {
    let mut child = hodo_gateway()
        .arg("filter")
        .args(args)
        .stdin(if stdin.is_some() {
            Stdio::piped()
        } else {
            Stdio::null()
        })
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .env("RUST_LOG", "warn")
        .spawn()
        .expect("spawn hodo-gateway");
    if let Some(input) = stdin {
        // The binary may exit (e.g. on a bad argument) before reading stdin: a broken pipe here
        // is not a test failure; the exit code and stderr are checked by the caller.
        let _ = child.stdin.take().expect("stdin").write_all(input);
    }
    child.wait_with_output().expect("wait")
}

fn table(text: &str) -> Vec<Vec<String>> {
    text.lines()
        .map(|l| l.split(',').map(str::to_owned).collect())
        .collect()
}

/// Compare the binary's output with the expected CSV: `filtered` columns numerically
/// (1e-10·max|input column|), all other fields as text.
fn assert_matches(out: &Output, input: &str, expected: &str, filtered: &[&str]) {
    assert!(
        out.status.success(),
        "exit {:?}, stderr: {}",
        out.status.code(),
        String::from_utf8_lossy(&out.stderr)
    );
    let got = table(std::str::from_utf8(&out.stdout).expect("utf8 stdout"));
    let want = table(&std::fs::read_to_string(data(expected)).expect("expected csv"));
    let inp = table(&std::fs::read_to_string(data(input)).expect("input csv"));
    assert_eq!(got.len(), want.len(), "row count");
    assert_eq!(got[0], want[0], "header");
    let header = &want[0];
    for (c, name) in header.iter().enumerate() {
        if filtered.contains(&name.as_str()) {
            let amp = inp[1..]
                .iter()
                .map(|r| r[c].parse::<f64>().expect("num").abs())
                .fold(0.0, f64::max);
            let mut worst = 0.0_f64;
            for (g, w) in got[1..].iter().zip(&want[1..]) {
                let (g, w): (f64, f64) = (
                    g[c].parse().expect("got num"),
                    w[c].parse().expect("want num"),
                );
                worst = worst.max((g - w).abs() / amp);
            }
            println!("{expected}: column {name}: max error {worst:.2e}·max|x|");
            assert!(worst <= 1e-10, "{expected}: column {name}: {worst:e}");
        } else {
            for (i, (g, w)) in got[1..].iter().zip(&want[1..]).enumerate() {
                assert_eq!(
                    g[c],
                    w[c],
                    "{expected}: column {name} row {} must be unchanged",
                    i + 1
                );
            }
        }
    }
}

#[test]
fn causal_from_file_equals_scipy_sosfilt() {
    let file = data("cli_input.csv");
    let out = run(
        &[
            "--order",
            "5",
            "--cutoff",
            "50",
            "--fs",
            "1000",
            "--columns",
            "ax,ay,az",
            file.to_str().expect("path"),
        ],
        None,
    );
    assert_matches(
        &out,
        "cli_input.csv",
        "cli_expected_causal_o5_50.csv",
        &["ax", "ay", "az"],
    );
}

#[test]
fn zero_phase_from_stdin_equals_scipy_sosfiltfilt() {
    let input = std::fs::read(data("cli_input.csv")).expect("input");
    let out = run(
        &[
            "--order",
            "4",
            "--cutoff",
            "20",
            "--fs",
            "1000",
            "--zero-phase",
            "--columns",
            "ax,az",
        ],
        Some(&input),
    );
    assert_matches(
        &out,
        "cli_input.csv",
        "cli_expected_zerophase_o4_20_ax_az.csv",
        &["ax", "az"],
    );
}

fn assert_fails(out: &Output, code: i32, needle: &str) {
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(code), "stderr: {err}");
    assert!(
        err.contains(needle),
        "stderr {err:?} should contain {needle:?}"
    );
}

#[test]
fn bad_input_exits_3_with_file_and_line() {
    let file = data("cli_input.csv");
    let path = file.to_str().expect("path");
    // Default columns include the text column `label`, first data row is line 2.
    assert_fails(
        &run(
            &["--order", "5", "--cutoff", "50", "--fs", "1000", path],
            None,
        ),
        3,
        "cli_input.csv:2: column 'label'",
    );
    assert_fails(
        &run(&["--columns", "nope", path], None),
        3,
        "cli_input.csv:1: unknown column 'nope'",
    );
    assert_fails(
        &run(&[], Some(b"t,a\n0,1\n1,2,3\n")),
        3,
        "<stdin>:3: 3 fields, but the header has 2",
    );
    assert_fails(
        &run(&[], Some(b"t,a\n0,1\n1,1e\n")),
        3,
        "<stdin>:3: column 'a' (field 2): not a number: \"1e\"",
    );
    assert_fails(
        &run(&["--zero-phase"], Some(b"t,a\n0,1\n1,2\n")),
        3,
        "too short for zero-phase",
    );
}

#[test]
fn missing_file_exits_4_and_bad_design_exits_2() {
    assert_fails(
        &run(&["/nonexistent/dir/x.csv"], None),
        4,
        "/nonexistent/dir/x.csv",
    );
    assert_fails(&run(&["--order", "0"], Some(b"t,a\n")), 2, "order 0");
    assert_fails(
        &run(&["--cutoff", "600", "--fs", "1000"], Some(b"t,a\n")),
        2,
        "cutoff 600",
    );
}
