//! The `filter` subcommand's CSV reader and writer (`hodo_estimation::filter::csv::filter_csv`)
//! on arbitrary bytes, causal and zero-phase, with a Butterworth design from the first bytes.
//!
//! Input: `[order, cutoff, flags, text…]`: order 1..=8, cutoff (1..=255)·2 Hz at 1 kHz (below
//! Nyquist), `flags & 1` zero-phase, `flags & 2` filter only the columns named on the text's
//! first line after a `#` (comma-separated), else every column but the first.
//!
//! Properties, besides "no panic": on success the output is UTF-8 with the header line, then
//! one line per non-blank input row, each with as many fields as the header; fields of
//! unfiltered columns are copied byte for byte, filtered ones read back as numbers. A UTF-8
//! byte-order mark at the start of the text is dropped (the CLI reference documents it), so the
//! header line is copied without it.
#![no_main]

use hodo_estimation::filter::csv::{filter_csv, rust_display, CsvFilterSpec};
use hodo_estimation::filter::SosCoeffs;
use libfuzzer_sys::fuzz_target;

fuzz_target!(|input: &[u8]| {
    let [order, cutoff, flags, text @ ..] = input else {
        return;
    };
    let order = usize::from(order % 8) + 1;
    let cutoff_hz = f64::from((*cutoff).clamp(1, 249)) * 2.0;
    let Ok(coeffs) = SosCoeffs::butterworth_lowpass(order, cutoff_hz, 1000.0) else {
        return;
    };
    let (columns, text) = match (flags & 2 != 0, text.split_first()) {
        (true, Some((b'#', rest))) => {
            let end = rest.iter().position(|&c| c == b'\n').unwrap_or(rest.len());
            let names = String::from_utf8_lossy(&rest[..end])
                .split(',')
                .map(str::to_owned)
                .collect::<Vec<_>>();
            (Some(names), rest.get(end + 1..).unwrap_or(&[]))
        }
        _ => (None, text),
    };
    let filtered_cols = columns.is_some();
    let spec = CsvFilterSpec {
        coeffs,
        zero_phase: flags & 1 != 0,
        columns,
        unfilterable: Vec::new(),
        format: rust_display,
    };
    let mut out = Vec::new();
    if filter_csv(&mut &text[..], "fuzz.csv", &spec, &mut out).is_err() {
        return;
    }
    let out = std::str::from_utf8(&out).unwrap_or_else(|e| panic!("output not UTF-8: {e}"));
    let input = std::str::from_utf8(text).unwrap_or_else(|e| panic!("accepted non-UTF-8: {e}"));
    let input = input.strip_prefix('\u{feff}').unwrap_or(input);
    let rows: Vec<&str> = input
        .split('\n')
        .map(|l| l.strip_suffix('\r').unwrap_or(l))
        .filter(|l| !l.trim().is_empty())
        .collect();
    let lines: Vec<&str> = out.strip_suffix('\n').unwrap_or(out).split('\n').collect();
    assert_eq!(lines.len(), rows.len(), "one output line per input line");
    let width = rows[0].split(',').count();
    for (o, i) in lines.iter().zip(&rows).skip(1) {
        let (of, inf): (Vec<&str>, Vec<&str>) = (o.split(',').collect(), i.split(',').collect());
        assert_eq!(of.len(), width, "{o:?}");
        for (c, (a, b)) in of.iter().zip(&inf).enumerate() {
            if a != b {
                // Only a filtered column may differ, and then it is a number.
                assert!(c > 0 || filtered_cols, "column {c} changed: {b:?} -> {a:?}");
                assert!(
                    a.parse::<f64>().is_ok(),
                    "column {c}: {a:?} is not a number"
                );
            }
        }
    }
    assert_eq!(lines[0], rows[0], "header copied");
});
