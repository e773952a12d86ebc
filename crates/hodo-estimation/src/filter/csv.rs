//! Filter columns of a simple CSV (the engine of `hodo-gateway filter`).
//!
//! # Accepted CSV
//! - The first non-blank line is the header: column names separated by `,` (surrounding spaces
//!   are ignored when matching names).
//! - Every further non-blank line is a row with exactly as many `,`-separated fields as the header.
//!   Blank lines are skipped (but counted in line numbers); a trailing `\r` is removed (CRLF files).
//! - No quoting or escaping: a field cannot contain `,` or a line break.
//! - Fields of filtered columns are decimal numbers as Rust's `f64::from_str` reads them (surrounding
//!   spaces allowed; also `NaN`, `inf`); other columns may hold anything and are copied byte for byte.
//!
//! # Output
//! The header and every unfiltered field are written unchanged; filtered fields are written with
//! Rust's `{}` for `f64` (shortest text that reads back to the same value). Lines end in `\n`.
//!
//! # Filtering
//! Each selected column is one signal, filtered independently: causally with [`sosfilt`] (zero
//! initial state, like `scipy.signal.sosfilt`) or zero-phase with [`sosfiltfilt`] (like
//! `scipy.signal.sosfiltfilt` with default padding; needs more than `padlen` rows).

use super::{sosfilt, sosfiltfilt, FilterError, SosCoeffs};
use std::io::Write;

/// What to filter and how.
#[derive(Debug, Clone)]
pub struct CsvFilterSpec {
    /// The filter.
    pub coeffs: SosCoeffs,
    /// Forward–backward (zero-phase) instead of causal.
    pub zero_phase: bool,
    /// Column names to filter; `None` = all but the first column.
    pub columns: Option<Vec<String>>,
}

/// Errors of [`filter_csv`]; every variant names the input (`file`) and, where it applies, the line.
#[derive(Debug, thiserror::Error)]
pub enum CsvError {
    /// No header line.
    #[error("{file}: empty input (no header line)")]
    NoHeader {
        /// Input name.
        file: String,
    },
    /// The input is not UTF-8 text.
    #[error("{file}:{line}: not valid UTF-8 text")]
    NotUtf8 {
        /// Input name.
        file: String,
        /// 1-based line of the first invalid byte.
        line: usize,
    },
    /// A selected column is not in the header.
    #[error("{file}:{line}: unknown column '{name}' (header: {header})")]
    UnknownColumn {
        /// Input name.
        file: String,
        /// Header line.
        line: usize,
        /// The requested name.
        name: String,
        /// The header as read.
        header: String,
    },
    /// A selected column name occurs more than once in the header.
    #[error("{file}:{line}: column name '{name}' occurs more than once in the header")]
    AmbiguousColumn {
        /// Input name.
        file: String,
        /// Header line.
        line: usize,
        /// The requested name.
        name: String,
    },
    /// A row with a different number of fields than the header.
    #[error("{file}:{line}: {got} fields, but the header has {want}")]
    Ragged {
        /// Input name.
        file: String,
        /// 1-based line.
        line: usize,
        /// Fields in this row.
        got: usize,
        /// Fields in the header.
        want: usize,
    },
    /// A field of a filtered column that is not a number.
    #[error("{file}:{line}: column '{column}' (field {field}): not a number: {text:?}")]
    BadNumber {
        /// Input name.
        file: String,
        /// 1-based line.
        line: usize,
        /// Column name.
        column: String,
        /// 1-based field index.
        field: usize,
        /// The offending text.
        text: String,
    },
    /// Filtering a column failed (zero-phase on too few rows).
    #[error("{file}: column '{column}': {source}")]
    Filter {
        /// Input name.
        file: String,
        /// Column name.
        column: String,
        /// Why.
        #[source]
        source: FilterError,
    },
    /// Writing the output failed.
    #[error("writing output: {0}")]
    Write(#[from] std::io::Error),
}

/// Filter the CSV `input` (named `file` in messages) according to `spec` and write it to `out`.
pub fn filter_csv(
    input: &[u8],
    file: &str,
    spec: &CsvFilterSpec,
    out: &mut dyn Write,
) -> Result<(), CsvError> {
    let text = std::str::from_utf8(input).map_err(|e| CsvError::NotUtf8 {
        file: file.to_owned(),
        line: 1 + input[..e.valid_up_to()]
            .iter()
            .filter(|&&b| b == b'\n')
            .count(),
    })?;
    let mut lines = text
        .split('\n')
        .enumerate()
        .map(|(i, l)| (i + 1, l.strip_suffix('\r').unwrap_or(l)))
        .filter(|(_, l)| !l.trim().is_empty());
    let (header_line, header_text) = lines.next().ok_or_else(|| CsvError::NoHeader {
        file: file.to_owned(),
    })?;
    let header: Vec<&str> = header_text.split(',').collect();
    let names: Vec<&str> = header.iter().map(|h| h.trim()).collect();

    let selected: Vec<usize> = match &spec.columns {
        None => (1..names.len()).collect(),
        Some(want) => {
            let mut idx = Vec::with_capacity(want.len());
            for name in want {
                let name = name.trim();
                let mut hits = names
                    .iter()
                    .enumerate()
                    .filter(|(_, h)| **h == name)
                    .map(|(i, _)| i);
                let first = hits.next().ok_or_else(|| CsvError::UnknownColumn {
                    file: file.to_owned(),
                    line: header_line,
                    name: name.to_owned(),
                    header: header_text.to_owned(),
                })?;
                if hits.next().is_some() {
                    return Err(CsvError::AmbiguousColumn {
                        file: file.to_owned(),
                        line: header_line,
                        name: name.to_owned(),
                    });
                }
                if !idx.contains(&first) {
                    idx.push(first);
                }
            }
            idx
        }
    };

    // Read all rows (fields as text) and the selected columns as numbers.
    let mut rows: Vec<(usize, Vec<&str>)> = Vec::new();
    let mut signals: Vec<Vec<f64>> = vec![Vec::new(); selected.len()];
    for (line, l) in lines {
        let fields: Vec<&str> = l.split(',').collect();
        if fields.len() != header.len() {
            return Err(CsvError::Ragged {
                file: file.to_owned(),
                line,
                got: fields.len(),
                want: header.len(),
            });
        }
        for (sig, &c) in signals.iter_mut().zip(&selected) {
            let t = fields[c].trim();
            let v: f64 = t.parse().map_err(|_| CsvError::BadNumber {
                file: file.to_owned(),
                line,
                column: names[c].to_owned(),
                field: c + 1,
                text: fields[c].to_owned(),
            })?;
            sig.push(v);
        }
        rows.push((line, fields));
    }

    let mut filtered: Vec<Vec<f64>> = Vec::with_capacity(selected.len());
    for (sig, &c) in signals.iter().zip(&selected) {
        let y = if spec.zero_phase {
            sosfiltfilt(&spec.coeffs, sig).map_err(|source| CsvError::Filter {
                file: file.to_owned(),
                column: names[c].to_owned(),
                source,
            })?
        } else {
            sosfilt(&spec.coeffs, sig)
        };
        filtered.push(y);
    }

    // Column index → position in `filtered`.
    let mut slot: Vec<Option<usize>> = vec![None; header.len()];
    for (k, &c) in selected.iter().enumerate() {
        slot[c] = Some(k);
    }
    writeln!(out, "{header_text}")?;
    for (r, (_, fields)) in rows.iter().enumerate() {
        for (c, field) in fields.iter().enumerate() {
            if c > 0 {
                out.write_all(b",")?;
            }
            match slot[c] {
                Some(k) => write!(out, "{}", filtered[k][r])?,
                None => out.write_all(field.as_bytes())?,
            }
        }
        out.write_all(b"\n")?;
    }
    out.flush()?;
    Ok(())
}

#[cfg(test)]
#[allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]
mod tests {
    use super::*;

    fn spec(zero_phase: bool, columns: Option<&[&str]>) -> CsvFilterSpec {
        CsvFilterSpec {
            coeffs: SosCoeffs::butterworth_lowpass(2, 50.0, 1000.0).unwrap(),
            zero_phase,
            columns: columns.map(|c| c.iter().map(|s| s.to_string()).collect()),
        }
    }

    fn run(input: &str, s: &CsvFilterSpec) -> Result<String, CsvError> {
        let mut out = Vec::new();
        filter_csv(input.as_bytes(), "in.csv", s, &mut out)?;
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
        let e = filter_csv(b"t,a\n0,\xff\n", "in.csv", &spec(false, None), &mut out).unwrap_err();
        assert_eq!(e.to_string(), "in.csv:2: not valid UTF-8 text");
    }

    #[test]
    fn unselected_columns_need_not_be_numbers_and_header_only_is_fine() {
        let out = run("t,a,label\n0,1,x\n", &spec(false, Some(&["a"]))).unwrap();
        let c = SosCoeffs::butterworth_lowpass(2, 50.0, 1000.0).unwrap();
        assert_eq!(out, format!("t,a,label\n0,{},x\n", sosfilt(&c, &[1.0])[0]));
        assert_eq!(run("t,a\n", &spec(false, None)).unwrap(), "t,a\n");
    }
}
