//! Unit tests of the CSV filter engine (`super`).
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use super::*;

use crate::filter::sosfilt;

fn spec(zero_phase: bool, columns: Option<&[&str]>) -> CsvFilterSpec {
    CsvFilterSpec {
        coeffs: SosCoeffs::butterworth_lowpass(2, 50.0, 1000.0).unwrap(),
        zero_phase,
        columns: columns.map(|c| c.iter().map(|s| s.to_string()).collect()),
        unfilterable: vec![("M.Counter".into(), "a counter")],
        format: rust_display,
    }
}

fn run(input: &str, s: &CsvFilterSpec) -> Result<String, CsvError> {
    let mut out = Vec::new();
    filter_csv(&mut input.as_bytes(), "in.csv", s, &mut out)?;
    Ok(String::from_utf8(out).unwrap())
}

#[test]
fn causal_filters_default_columns_and_copies_the_rest() {
    let input = "t, a ,b\r\n0.000,1,2\n\n0.001,1,2\n0.002,1,2\n";
    let out = run(input, &spec(false, None)).unwrap();
    let c = SosCoeffs::butterworth_lowpass(2, 50.0, 1000.0).unwrap();
    let ya = sosfilt(&c, &[1.0; 3]);
    let yb = sosfilt(&c, &[2.0; 3]);
    let want = format!(
        "t, a ,b\n0.000,{},{}\n0.001,{},{}\n0.002,{},{}\n",
        ya[0], yb[0], ya[1], yb[1], ya[2], yb[2]
    );
    assert_eq!(out, want);
}

#[test]
fn errors_name_file_and_line() {
    let e = run("t,a\n0,1\n1,x\n", &spec(false, None)).unwrap_err();
    assert_eq!(
        e.to_string(),
        "in.csv:3: column 'a' (field 2): not a number: \"x\""
    );
    let e = run("t,a\n0,1\n1,2,3\n", &spec(false, None)).unwrap_err();
    assert_eq!(e.to_string(), "in.csv:3: 3 fields, but the header has 2");
    let e = run("t,a\n0,1\n", &spec(false, Some(&["q"]))).unwrap_err();
    assert!(
        e.to_string().starts_with("in.csv:1: unknown column 'q'"),
        "{e}"
    );
    let e = run("t,a,a\n0,1,1\n", &spec(false, Some(&["a"]))).unwrap_err();
    assert!(matches!(e, CsvError::AmbiguousColumn { .. }));
    let e = run("\n\n", &spec(false, None)).unwrap_err();
    assert!(matches!(e, CsvError::NoHeader { .. }));
    let e = run("t,a\n0,1\n1,2\n", &spec(true, None)).unwrap_err();
    assert_eq!(e.to_string(), "in.csv: column 'a': signal of 2 samples is too short for zero-phase filtering (needs more than 9)");
    let mut out = Vec::new();
    let e = filter_csv(
        &mut &b"t,a\n0,\xff\n"[..],
        "in.csv",
        &spec(false, None),
        &mut out,
    )
    .unwrap_err();
    assert_eq!(e.to_string(), "in.csv:2: not valid UTF-8 text");
}

#[test]
fn unselected_columns_need_not_be_numbers_and_header_only_is_fine() {
    let out = run("t,a,label\n0,1,x\n", &spec(false, Some(&["a"]))).unwrap();
    let c = SosCoeffs::butterworth_lowpass(2, 50.0, 1000.0).unwrap();
    assert_eq!(out, format!("t,a,label\n0,{},x\n", sosfilt(&c, &[1.0])[0]));
    assert_eq!(run("t,a\n", &spec(false, None)).unwrap(), "t,a\n");
}

#[test]
fn non_finite_values_are_errors_naming_line_and_column() {
    for zero_phase in [false, true] {
        for bad in ["NaN", "inf", "-inf", "1e999"] {
            let input = format!("t,a,b\n0,1,1\n1,1,{bad}\n");
            let e = run(&input, &spec(zero_phase, None)).unwrap_err();
            assert!(
                matches!(
                    e,
                    CsvError::NonFinite {
                        line: 3,
                        field: 3,
                        ..
                    }
                ),
                "{e}"
            );
            assert!(
                e.to_string().starts_with("in.csv:3: column 'b' (field 3)"),
                "{e}"
            );
        }
    }
}

#[test]
fn leading_empty_cells_stay_empty_and_the_signal_starts_at_the_first_value() {
    let c = SosCoeffs::butterworth_lowpass(2, 50.0, 1000.0).unwrap();
    let out = run("t,a,b\n0,,1\n1,2,1\n2,3,1\n", &spec(false, None)).unwrap();
    let ya = sosfilt(&c, &[2.0, 3.0]);
    let yb = sosfilt(&c, &[1.0; 3]);
    let want = format!(
        "t,a,b\n0,,{}\n1,{},{}\n2,{},{}\n",
        yb[0], ya[0], yb[1], ya[1], yb[2]
    );
    assert_eq!(out, want);
    // Zero-phase: the series of `a` is its 11 values from row 2 on.
    let mut input = String::from("t,a\n0,\n");
    let xs: Vec<f64> = (0..11).map(|i| f64::from(i) * 0.5).collect();
    for (i, x) in xs.iter().enumerate() {
        input.push_str(&format!("{},{x}\n", i + 1));
    }
    let out = run(&input, &spec(true, None)).unwrap();
    let y = sosfiltfilt(&c, &xs).unwrap();
    let lines: Vec<&str> = out.lines().collect();
    assert_eq!(lines[1], "0,");
    for (i, v) in y.iter().enumerate() {
        assert_eq!(lines[i + 2], format!("{},{v}", i + 1));
    }
}

#[test]
fn leading_non_finite_values_are_copied_and_the_signal_starts_after_them() {
    let c = SosCoeffs::butterworth_lowpass(2, 50.0, 1000.0).unwrap();
    let out = run("t,a\n0,nan\n1,\n2,2\n3,3\n", &spec(false, None)).unwrap();
    let y = sosfilt(&c, &[2.0, 3.0]);
    assert_eq!(out, format!("t,a\n0,nan\n1,\n2,{}\n3,{}\n", y[0], y[1]));
}

#[test]
fn a_gap_after_the_first_value_is_an_error() {
    for zero_phase in [false, true] {
        let e = run("t,a\n0,1\n1, \n2,3\n", &spec(zero_phase, None)).unwrap_err();
        assert!(matches!(e, CsvError::Gap { line: 3, .. }), "{e}");
    }
}

/// The summary counts the data rows written, blank lines not, in both modes (cargo-mutants:
/// the zero-phase count's `+= 1` as `*= 1` passed, every row count checked being causal).
#[test]
fn the_summary_counts_the_data_rows_in_both_modes() {
    let mut input = String::from("t,a\n");
    for k in 0..30 {
        input.push_str(&format!("{k},{}\n", k % 3));
        if k == 10 {
            input.push('\n');
        }
    }
    for zero_phase in [false, true] {
        let mut out = Vec::new();
        let sum = filter_csv(
            &mut input.as_bytes(),
            "in.csv",
            &spec(zero_phase, None),
            &mut out,
        )
        .unwrap();
        assert_eq!(sum.rows, 30, "zero_phase {zero_phase}");
        assert_eq!(String::from_utf8(out).unwrap().lines().count(), 31);
    }
}

#[test]
fn unfilterable_columns_are_skipped_by_default_and_refused_by_name() {
    let mut out = Vec::new();
    let sum = filter_csv(
        &mut &b"t,a,M.Counter\n0,1,7\n"[..],
        "in.csv",
        &spec(false, None),
        &mut out,
    )
    .unwrap();
    assert_eq!(sum.filtered, ["a"]);
    assert_eq!(sum.skipped, [("M.Counter".to_owned(), "a counter")]);
    assert_eq!(sum.rows, 1);
    assert!(String::from_utf8(out).unwrap().ends_with(",7\n"));
    let e = run(
        "t,a,M.Counter\n0,1,7\n",
        &spec(false, Some(&["a", "M.Counter"])),
    )
    .unwrap_err();
    assert_eq!(
        e.to_string(),
        "in.csv:1: column 'M.Counter' is a counter: it cannot be filtered"
    );
}

#[test]
fn designs_that_cannot_reproduce_a_constant_are_refused() {
    // 0.01 Hz at 1 kHz (wn = 2e-5) is fine; 1e-4 Hz (wn = 2e-7) has a DC gain off by more
    // than 1e-6 (SciPy's by 6e-5); 1e-6 Hz has no finite steady state.
    let ok = SosCoeffs::butterworth_lowpass(5, 0.01, 1000.0).unwrap();
    assert!(check_design(&ok, true).is_ok());
    for cutoff in [1e-4, 1e-6] {
        let c = SosCoeffs::butterworth_lowpass(5, cutoff, 1000.0).unwrap();
        assert!(check_design(&c, true).is_err(), "{cutoff}");
        let s = CsvFilterSpec {
            coeffs: c,
            ..spec(true, None)
        };
        let e = run("t,a\n0,1\n", &s).unwrap_err();
        assert!(e.to_string().contains("numerically unusable"), "{e}");
    }
}
