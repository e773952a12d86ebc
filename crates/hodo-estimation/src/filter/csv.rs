//! Filter columns of a simple CSV (the engine of `hodo-gateway filter`).
//!
//! # Accepted CSV
//! - The first non-blank line is the header: column names separated by `,` (surrounding spaces
//!   are ignored when matching names).
//! - Every further non-blank line is a row with exactly as many `,`-separated fields as the header.
//!   Blank lines are skipped (but counted in line numbers); a trailing `\r` is removed (CRLF files).
//! - A UTF-8 byte-order mark at the start of the input (spreadsheets write one) is dropped: it
//!   is not part of the first column's name, and the output has none.
//! - No quoting or escaping: a field cannot contain `,` or a line break.
//! - Fields of filtered columns are finite decimal numbers as Rust's `f64::from_str` reads them
//!   (surrounding spaces allowed); other columns may hold anything and are copied byte for byte.
//!
//! # Policy for what cannot be filtered
//! - **Before a column's first finite value**, empty cells (`dump --csv` leaves a signal empty
//!   until its first frame) and non-finite values (`nan`: an estimate not valid yet) are copied
//!   unchanged, and the column's signal starts at its first finite number (causal: from the zero
//!   state there; zero-phase: the series from there on).
//! - **After it**, a non-finite value (`NaN`, `inf`, or a number too large for `f64`) is an error
//!   naming the line and column ([`CsvError::NonFinite`]): one NaN would turn the rest of a
//!   causally filtered column, and all of a zero-phase one, into NaN. An empty cell is an error
//!   too ([`CsvError::Gap`]): a filter cannot run across a hole, and inventing a value would be
//!   a guess.
//! - **Discrete columns** ([`CsvFilterSpec::unfilterable`], e.g. flags, counters, value tables,
//!   named by the caller): skipped from the default selection and copied unchanged (listed in
//!   [`CsvSummary::skipped`]); naming one in [`CsvFilterSpec::columns`] is an error
//!   ([`CsvError::NotFilterable`]).
//!
//! # Output
//! The header and every unfiltered field are written unchanged; filtered fields are written with
//! [`CsvFilterSpec::format`] (the CLI passes Python's `repr`, as `dump --csv` prints). Lines end
//! in `\n`.
//!
//! # Filtering and memory
//! Each selected column is one signal, filtered independently: causally (zero initial state,
//! like `scipy.signal.sosfilt`), streaming row by row in constant memory (one line buffer and
//! one [`SosFilter`] per column: the input is never held), or zero-phase with [`sosfiltfilt`]
//! (like `scipy.signal.sosfiltfilt` with default padding; needs more than `padlen` rows), which
//! must hold the whole input. [`check_design`] refuses coefficients that cannot reproduce a
//! constant (see there).

use super::{sosfilt_zi, sosfiltfilt, FilterError, SosCoeffs, SosFilter};
use std::io::{BufRead, Write};

/// Writes a filtered value into a buffer.
pub type NumberFormat = fn(f64, &mut Vec<u8>);

/// Rust's `{}` for `f64`: the shortest text that reads back to the same value.
pub fn rust_display(x: f64, out: &mut Vec<u8>) {
    let _ = write!(out, "{x}");
}

/// What to filter and how.
#[derive(Debug, Clone)]
pub struct CsvFilterSpec {
    /// The filter.
    pub coeffs: SosCoeffs,
    /// Forward–backward (zero-phase) instead of causal.
    pub zero_phase: bool,
    /// Column names to filter; `None` = all but the first column and the unfilterable ones.
    pub columns: Option<Vec<String>>,
    /// Columns that are never filtered, each with the reason (`"a flag"`, `"a counter"`).
    pub unfilterable: Vec<(String, &'static str)>,
    /// How filtered numbers are written.
    pub format: NumberFormat,
}

/// What [`filter_csv`] did.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct CsvSummary {
    /// Data rows written.
    pub rows: u64,
    /// Names of the filtered columns.
    pub filtered: Vec<String>,
    /// Columns of the default selection left unfiltered, with the reason.
    pub skipped: Vec<(String, &'static str)>,
}

/// Largest relative error of the design's DC gain that is accepted: a Butterworth low-pass has
/// gain 1 at DC exactly; SciPy's own design is off by 1.3e-6 at `wn = 2e-6` (0.001 Hz at
/// 1 kHz) and by 6e-5 at `wn = 2e-7`, where the poles crowd `z = 1` and the sections lose the
/// digits that matter. 1e-6 keeps every design whose constants come out right to six digits.
pub const MAX_DC_GAIN_ERROR: f64 = 1e-6;

/// Refuse a numerically unusable design: non-finite coefficients, a DC gain off by more than
/// [`MAX_DC_GAIN_ERROR`], or (zero-phase) a non-finite steady state `sosfilt_zi` (what
/// `sosfiltfilt` starts from: a cutoff of 1e-6 Hz at 1 kHz gives 0/0 there, so every output was
/// NaN).
pub fn check_design(coeffs: &SosCoeffs, zero_phase: bool) -> Result<(), FilterError> {
    let gain = coeffs.dc_gain();
    if !gain.is_finite() || (gain - 1.0).abs() > MAX_DC_GAIN_ERROR {
        return Err(FilterError::BadSections(
            "numerically unusable design: the DC gain is off by more than 1e-6 (cutoff too low for the sample rate)",
        ));
    }
    if zero_phase
        && !sosfilt_zi(coeffs)
            .iter()
            .take(coeffs.n_sections)
            .flatten()
            .all(|v| v.is_finite())
    {
        return Err(FilterError::BadSections(
            "numerically unusable design: no finite steady state for zero-phase filtering (cutoff too low for the sample rate)",
        ));
    }
    Ok(())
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
    /// A requested column that cannot be filtered (a flag, counter, value table).
    #[error("{file}:{line}: column '{name}' is {why}: it cannot be filtered")]
    NotFilterable {
        /// Input name.
        file: String,
        /// Header line.
        line: usize,
        /// The requested name.
        name: String,
        /// What it is.
        why: &'static str,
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
    /// A NaN or infinite value in a filtered column.
    #[error("{file}:{line}: column '{column}' (field {field}): {text:?} is not finite: a filter cannot pass it (it would turn the rest of the column into NaN)")]
    NonFinite {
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
    /// An empty cell after the first number of a filtered column.
    #[error("{file}:{line}: column '{column}' (field {field}): empty cell after the column's first value: a filter cannot run across a gap (hold or fill the values first)")]
    Gap {
        /// Input name.
        file: String,
        /// 1-based line.
        line: usize,
        /// Column name.
        column: String,
        /// 1-based field index.
        field: usize,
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
    /// Reading the input failed.
    #[error("{file}: reading: {source}")]
    Read {
        /// Input name.
        file: String,
        /// Why.
        #[source]
        source: std::io::Error,
    },
    /// Writing the output failed.
    #[error("writing output: {0}")]
    Write(#[from] std::io::Error),
}

/// Lines of the input with their 1-based numbers, the `\n` and a trailing `\r` removed; blank
/// lines skipped. One buffer, reused.
/// The UTF-8 encoding of U+FEFF, the byte-order mark.
const UTF8_BOM: &[u8] = b"\xEF\xBB\xBF";

struct Lines<'a> {
    input: &'a mut dyn BufRead,
    file: &'a str,
    buf: Vec<u8>,
    line: usize,
}

impl Lines<'_> {
    /// The next non-blank line, or `None` at the end.
    fn next_line(&mut self) -> Result<Option<(usize, &str)>, CsvError> {
        let end = loop {
            self.buf.clear();
            let n = self
                .input
                .read_until(b'\n', &mut self.buf)
                .map_err(|source| CsvError::Read {
                    file: self.file.to_owned(),
                    source,
                })?;
            if n == 0 {
                return Ok(None);
            }
            self.line += 1;
            if self.line == 1 && self.buf.starts_with(UTF8_BOM) {
                self.buf.drain(..UTF8_BOM.len());
            }
            let mut end = self.buf.len();
            if self.buf[..end].ends_with(b"\n") {
                end -= 1;
            }
            if self.buf[..end].ends_with(b"\r") {
                end -= 1;
            }
            let text = std::str::from_utf8(&self.buf[..end]).map_err(|_| CsvError::NotUtf8 {
                file: self.file.to_owned(),
                line: self.line,
            })?;
            if !text.trim().is_empty() {
                break end;
            }
        };
        let text = std::str::from_utf8(&self.buf[..end]).map_err(|_| CsvError::NotUtf8 {
            file: self.file.to_owned(),
            line: self.line,
        })?;
        Ok(Some((self.line, text)))
    }
}

/// Split `line` at `,` into `ranges` (byte ranges, reused); returns the field count.
fn split_fields(line: &str, ranges: &mut Vec<(usize, usize)>) -> usize {
    ranges.clear();
    let mut start = 0;
    for (i, b) in line.bytes().enumerate() {
        if b == b',' {
            ranges.push((start, i));
            start = i + 1;
        }
    }
    ranges.push((start, line.len()));
    ranges.len()
}

/// A field of a filtered column: `None` when empty or (before the column has `started`) not
/// finite, else its finite value.
fn parse_cell(
    text: &str,
    file: &str,
    line: usize,
    column: &str,
    c: usize,
    started: bool,
) -> Result<Option<f64>, CsvError> {
    let t = text.trim();
    if t.is_empty() {
        return Ok(None);
    }
    let v: f64 = t.parse().map_err(|_| CsvError::BadNumber {
        file: file.to_owned(),
        line,
        column: column.to_owned(),
        field: c + 1,
        text: text.to_owned(),
    })?;
    if !v.is_finite() {
        if !started {
            return Ok(None);
        }
        return Err(CsvError::NonFinite {
            file: file.to_owned(),
            line,
            column: column.to_owned(),
            field: c + 1,
            text: text.to_owned(),
        });
    }
    Ok(Some(v))
}

/// Columns left out of the default selection, with the reason.
type Skipped = Vec<(String, &'static str)>;

/// The columns to filter (indices into the header) and the default-selection columns skipped.
fn select(
    names: &[&str],
    header_text: &str,
    header_line: usize,
    file: &str,
    spec: &CsvFilterSpec,
) -> Result<(Vec<usize>, Skipped), CsvError> {
    let why = |name: &str| {
        spec.unfilterable
            .iter()
            .find(|(n, _)| n == name)
            .map(|(_, w)| *w)
    };
    let Some(want) = &spec.columns else {
        let mut skipped = Vec::new();
        let mut idx = Vec::new();
        for (i, name) in names.iter().enumerate().skip(1) {
            match why(name) {
                Some(w) => skipped.push(((*name).to_owned(), w)),
                None => idx.push(i),
            }
        }
        return Ok((idx, skipped));
    };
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
        if let Some(why) = why(name) {
            return Err(CsvError::NotFilterable {
                file: file.to_owned(),
                line: header_line,
                name: name.to_owned(),
                why,
            });
        }
        if !idx.contains(&first) {
            idx.push(first);
        }
    }
    Ok((idx, Vec::new()))
}

/// Filter the CSV `input` (named `file` in messages) according to `spec` and write it to `out`.
/// Causal mode streams (constant memory); zero-phase reads everything first. The design is
/// checked with [`check_design`] (as [`CsvError::Filter`] on the first filtered column).
pub fn filter_csv(
    input: &mut dyn BufRead,
    file: &str,
    spec: &CsvFilterSpec,
    out: &mut dyn Write,
) -> Result<CsvSummary, CsvError> {
    let mut lines = Lines {
        input,
        file,
        buf: Vec::with_capacity(4096),
        line: 0,
    };
    let (header_line, header_text) = match lines.next_line()? {
        Some((n, t)) => (n, t.to_owned()),
        None => {
            return Err(CsvError::NoHeader {
                file: file.to_owned(),
            })
        }
    };
    let header_names: Vec<String> = header_text
        .split(',')
        .map(|h| h.trim().to_owned())
        .collect();
    let names: Vec<&str> = header_names.iter().map(String::as_str).collect();
    let (selected, skipped) = select(&names, &header_text, header_line, file, spec)?;
    if let Some(&c) = selected.first() {
        check_design(&spec.coeffs, spec.zero_phase).map_err(|source| CsvError::Filter {
            file: file.to_owned(),
            column: names[c].to_owned(),
            source,
        })?;
    }
    // Column index → position in `selected`.
    let mut slot: Vec<Option<usize>> = vec![None; names.len()];
    for (k, &c) in selected.iter().enumerate() {
        slot[c] = Some(k);
    }
    writeln!(out, "{header_text}")?;
    let mut summary = CsvSummary {
        rows: 0,
        filtered: selected.iter().map(|&c| names[c].to_owned()).collect(),
        skipped,
    };
    let ctx = Ctx {
        file,
        names: &names,
        selected: &selected,
        slot: &slot,
        spec,
    };
    if spec.zero_phase {
        zero_phase(&mut lines, &ctx, out, &mut summary)?;
    } else {
        causal(&mut lines, &ctx, out, &mut summary)?;
    }
    out.flush()?;
    Ok(summary)
}

/// What both modes need to know about the columns.
struct Ctx<'a> {
    file: &'a str,
    names: &'a [&'a str],
    selected: &'a [usize],
    slot: &'a [Option<usize>],
    spec: &'a CsvFilterSpec,
}

impl Ctx<'_> {
    /// Split a row into `ranges`, refusing a ragged one.
    fn fields(
        &self,
        line: usize,
        text: &str,
        ranges: &mut Vec<(usize, usize)>,
    ) -> Result<(), CsvError> {
        let got = split_fields(text, ranges);
        if got != self.names.len() {
            return Err(CsvError::Ragged {
                file: self.file.to_owned(),
                line,
                got,
                want: self.names.len(),
            });
        }
        Ok(())
    }

    /// The cell of selected column `k` (header index `c`): `None` while the column has not
    /// started, an error for a gap after its start.
    fn cell(
        &self,
        line: usize,
        text: &str,
        c: usize,
        started: bool,
    ) -> Result<Option<f64>, CsvError> {
        let v = parse_cell(text, self.file, line, self.names[c], c, started)?;
        if v.is_none() && started {
            return Err(CsvError::Gap {
                file: self.file.to_owned(),
                line,
                column: self.names[c].to_owned(),
                field: c + 1,
            });
        }
        Ok(v)
    }
}

/// Causal: one row in, one row out; per column a filter and whether it has started.
fn causal(
    lines: &mut Lines<'_>,
    ctx: &Ctx<'_>,
    out: &mut dyn Write,
    summary: &mut CsvSummary,
) -> Result<(), CsvError> {
    let mut filters: Vec<Option<SosFilter>> = vec![None; ctx.selected.len()];
    let mut ranges: Vec<(usize, usize)> = Vec::with_capacity(ctx.names.len());
    let mut row: Vec<u8> = Vec::with_capacity(4096);
    while let Some((line, text)) = lines.next_line()? {
        ctx.fields(line, text, &mut ranges)?;
        row.clear();
        for (c, &(a, b)) in ranges.iter().enumerate() {
            if c > 0 {
                row.push(b',');
            }
            let field = &text[a..b];
            match ctx.slot[c] {
                Some(k) => {
                    let f = &mut filters[k];
                    match ctx.cell(line, field, c, f.is_some())? {
                        Some(x) => {
                            let y = f
                                .get_or_insert_with(|| SosFilter::new(ctx.spec.coeffs))
                                .step(x);
                            (ctx.spec.format)(y, &mut row);
                        }
                        None => row.extend_from_slice(field.as_bytes()),
                    }
                }
                None => row.extend_from_slice(field.as_bytes()),
            }
        }
        row.push(b'\n');
        out.write_all(&row)?;
        summary.rows += 1;
    }
    Ok(())
}

/// Zero-phase: all rows first (the unfiltered fields as text), then each column's series
/// from its first value through [`sosfiltfilt`].
fn zero_phase(
    lines: &mut Lines<'_>,
    ctx: &Ctx<'_>,
    out: &mut dyn Write,
    summary: &mut CsvSummary,
) -> Result<(), CsvError> {
    let mut rows: Vec<String> = Vec::new();
    // Per selected column: the row of its first value and the values from there.
    let mut series: Vec<(usize, Vec<f64>)> = vec![(0, Vec::new()); ctx.selected.len()];
    let mut ranges: Vec<(usize, usize)> = Vec::with_capacity(ctx.names.len());
    while let Some((line, text)) = lines.next_line()? {
        ctx.fields(line, text, &mut ranges)?;
        for (k, &c) in ctx.selected.iter().enumerate() {
            let (a, b) = ranges[c];
            let (start, values) = &mut series[k];
            if let Some(x) = ctx.cell(line, &text[a..b], c, !values.is_empty())? {
                if values.is_empty() {
                    *start = rows.len();
                }
                values.push(x);
            }
        }
        rows.push(text.to_owned());
    }
    let mut filtered: Vec<(usize, Vec<f64>)> = Vec::with_capacity(series.len());
    for ((start, values), &c) in series.into_iter().zip(ctx.selected) {
        if values.is_empty() {
            filtered.push((start, values));
            continue;
        }
        let y = sosfiltfilt(&ctx.spec.coeffs, &values).map_err(|source| CsvError::Filter {
            file: ctx.file.to_owned(),
            column: ctx.names[c].to_owned(),
            source,
        })?;
        filtered.push((start, y));
    }
    let mut row: Vec<u8> = Vec::with_capacity(4096);
    for (r, text) in rows.iter().enumerate() {
        split_fields(text, &mut ranges);
        row.clear();
        for (c, &(a, b)) in ranges.iter().enumerate() {
            if c > 0 {
                row.push(b',');
            }
            match ctx.slot[c] {
                Some(k) => {
                    let (start, y) = &filtered[k];
                    match r.checked_sub(*start).and_then(|i| y.get(i)) {
                        Some(&v) => (ctx.spec.format)(v, &mut row),
                        None => row.extend_from_slice(&text.as_bytes()[a..b]),
                    }
                }
                None => row.extend_from_slice(&text.as_bytes()[a..b]),
            }
        }
        row.push(b'\n');
        out.write_all(&row)?;
        summary.rows += 1;
    }
    Ok(())
}

#[cfg(test)]
mod tests;
