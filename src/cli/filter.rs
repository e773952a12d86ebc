//! `hodo-gateway filter`: Butterworth-filter columns of a CSV file (causal or zero-phase).
//!
//! A thin layer over [`hodo_estimation::filter::csv::filter_csv`] (see there for the accepted CSV
//! and the policy on non-finite values, empty cells and discrete columns). Here:
//! - numbers are printed as Python prints them ([`hodo_inspect::pyfmt`]), as `dump --csv` does;
//! - the discrete columns are the `Message.Signal` columns of the builtin DBC (the names
//!   `dump --csv` writes) that are flags (1 bit), value tables, multiplexors, rolling counters or
//!   checksums (`…Counter`, `Crc`): skipped by default (named on stderr), refused when named in
//!   `--columns`;
//! - causal mode streams the input (constant memory); zero-phase reads it all.
//!
//! Exit codes: 0 ok; 2 bad order/cutoff/sample rate, or a numerically unusable design; 3 bad CSV
//! (message has file:line), a non-finite value, a gap, a discrete column asked for, or too few
//! rows for zero-phase; 4 input file missing/unreadable or output not writable (a reader of the
//! output that goes away is not an error: exit 0).

use super::{ExitError, EXIT_BAD_INPUT, EXIT_IO, EXIT_OK, EXIT_USAGE};
use hodo_can::dbc::Catalogue;
use hodo_estimation::filter::csv::{check_design, filter_csv, CsvError, CsvFilterSpec};
use hodo_estimation::filter::SosCoeffs;
use hodo_inspect::pyfmt::PyFloatBuf;
use std::io::BufRead;
use std::path::PathBuf;

/// Arguments.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Butterworth order (1..=16).
    #[arg(long, default_value_t = 5)]
    pub order: usize,
    /// −3 dB cutoff frequency in Hz.
    #[arg(long = "cutoff", value_name = "HZ", default_value_t = 50.0)]
    pub cutoff_hz: f64,
    /// Sample rate of the rows in Hz.
    #[arg(long = "fs", value_name = "HZ", default_value_t = 1000.0)]
    pub fs_hz: f64,
    /// Zero-phase forward–backward filtering (like scipy.signal.sosfiltfilt) instead of causal
    /// (like scipy.signal.sosfilt, zero initial state).
    #[arg(long)]
    pub zero_phase: bool,
    /// Comma-separated header names of the columns to filter (default: all but the first and
    /// the flags, counters and value tables of the builtin DBC).
    #[arg(long, value_name = "A,B", value_delimiter = ',')]
    pub columns: Option<Vec<String>>,
    /// Input CSV with a header line (stdin when absent or `-`).
    #[arg(value_name = "FILE.csv")]
    pub file: Option<PathBuf>,
}

/// Python's `repr` of a float, as `dump --csv` prints numbers.
fn python_repr(x: f64, out: &mut Vec<u8>) {
    out.extend_from_slice(PyFloatBuf::new().format(x).as_bytes());
}

/// The `Message.Signal` names of the builtin DBC that hold discrete values, with what they are.
fn discrete_columns() -> Vec<(String, &'static str)> {
    let Ok(cat) = Catalogue::builtin() else {
        return Vec::new();
    };
    let mut v = Vec::new();
    for db in &cat.databases {
        for m in &db.messages {
            for s in &m.signals {
                let why = if s.is_multiplexor {
                    "a multiplexor"
                } else if !s.choices.is_empty() {
                    "a value table"
                } else if s.size == 1 {
                    "a flag"
                } else if s.name.ends_with("Counter") {
                    "a counter"
                } else if s.name == "Crc" {
                    "a checksum"
                } else {
                    continue;
                };
                v.push((format!("{}.{}", m.name, s.name), why));
            }
        }
    }
    v
}

/// The design's arguments, each blamed on its option (exit 2): the sample rate first, as the
/// cutoff's range follows from it.
fn check_args(args: &Args) -> Result<(), ExitError> {
    let usage = |m: String| ExitError::new(EXIT_USAGE, format!("filter: {m}"));
    if !(args.fs_hz.is_finite() && args.fs_hz > 0.0) {
        return Err(usage(format!(
            "--fs {}: the sample rate must be a positive number of Hz, the rate of the CSV's rows (e.g. --fs 1000 for rows 1 ms apart)",
            args.fs_hz
        )));
    }
    let nyquist = args.fs_hz / 2.0;
    if !(args.cutoff_hz > 0.0 && args.cutoff_hz < nyquist) {
        return Err(usage(format!(
            "--cutoff {} Hz: the cutoff must be in (0, {nyquist}) Hz, below half the sample rate --fs {} Hz",
            args.cutoff_hz, args.fs_hz
        )));
    }
    if !(1..=hodo_estimation::filter::MAX_ORDER).contains(&args.order) {
        return Err(usage(format!(
            "--order {}: the order must be in 1..={}",
            args.order,
            hodo_estimation::filter::MAX_ORDER
        )));
    }
    Ok(())
}

/// Run the subcommand; returns the exit code.
pub fn run(args: Args) -> anyhow::Result<u8> {
    check_args(&args)?;
    let coeffs = SosCoeffs::butterworth_lowpass(args.order, args.cutoff_hz, args.fs_hz)
        .map_err(|e| ExitError::new(EXIT_USAGE, format!("filter: {e}")))?;
    check_design(&coeffs, args.zero_phase).map_err(|e| {
        ExitError::new(
            EXIT_USAGE,
            format!(
                "filter: order {} cutoff {} Hz at {} Hz: {e}",
                args.order, args.cutoff_hz, args.fs_hz
            ),
        )
    })?;
    let (name, mut input): (String, Box<dyn BufRead>) = match args.file.as_deref() {
        Some(p) if p.as_os_str() != "-" => {
            let name = p.display().to_string();
            let f = std::fs::File::open(p)
                .map_err(|e| ExitError::new(EXIT_IO, format!("{name}: {e}")))?;
            (
                name,
                Box::new(std::io::BufReader::with_capacity(1 << 16, f)),
            )
        }
        _ => ("<stdin>".to_owned(), Box::new(std::io::stdin().lock())),
    };
    let spec = CsvFilterSpec {
        coeffs,
        zero_phase: args.zero_phase,
        columns: args.columns,
        unfilterable: discrete_columns(),
        format: python_repr,
    };
    let mut out = std::io::BufWriter::with_capacity(1 << 16, super::StdoutWriter::new());
    match filter_csv(&mut input, &name, &spec, &mut out) {
        Ok(sum) => {
            if !sum.skipped.is_empty() {
                let names: Vec<&str> = sum.skipped.iter().map(|(n, _)| n.as_str()).collect();
                eprintln!(
                    "filter: {} column(s) copied unfiltered (flags, counters, value tables): {}",
                    names.len(),
                    names.join(", ")
                );
            }
            Ok(EXIT_OK)
        }
        // The `io::Error` is kept: a closed pipe ends quietly (exit 0), a full disk is exit 4.
        Err(CsvError::Write(e)) => Err(e.into()),
        Err(e @ CsvError::Read { .. }) => Err(ExitError::new(EXIT_IO, e.to_string()).into()),
        Err(e) => Err(ExitError::new(EXIT_BAD_INPUT, e.to_string()).into()),
    }
}
