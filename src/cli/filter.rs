//! `hodo-gateway filter`: Butterworth-filter columns of a CSV file (causal or zero-phase).
//!
//! A thin layer over [`hodo_estimation::filter::csv::filter_csv`] (see there for the accepted CSV).
//! Exit codes: 0 ok; 2 bad order/cutoff/sample rate; 3 bad CSV (message has file:line) or too few
//! rows for zero-phase; 4 input file missing/unreadable or output not writable (a reader of the
//! output that goes away is not an error: exit 0).

use super::{ExitError, EXIT_BAD_INPUT, EXIT_IO, EXIT_OK, EXIT_USAGE};
use hodo_estimation::filter::csv::{filter_csv, CsvError, CsvFilterSpec};
use hodo_estimation::filter::SosCoeffs;
use std::io::Read;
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
    /// Comma-separated header names of the columns to filter (default: all but the first).
    #[arg(long, value_name = "A,B", value_delimiter = ',')]
    pub columns: Option<Vec<String>>,
    /// Input CSV with a header line (stdin when absent or `-`).
    #[arg(value_name = "FILE.csv")]
    pub file: Option<PathBuf>,
}

/// Run the subcommand; returns the exit code.
pub fn run(args: Args) -> anyhow::Result<u8> {
    let coeffs = SosCoeffs::butterworth_lowpass(args.order, args.cutoff_hz, args.fs_hz)
        .map_err(|e| ExitError::new(EXIT_USAGE, format!("filter: {e}")))?;
    let (name, input) = match args.file.as_deref() {
        Some(p) if p.as_os_str() != "-" => {
            let name = p.display().to_string();
            let bytes =
                std::fs::read(p).map_err(|e| ExitError::new(EXIT_IO, format!("{name}: {e}")))?;
            (name, bytes)
        }
        _ => {
            let mut bytes = Vec::new();
            std::io::stdin()
                .lock()
                .read_to_end(&mut bytes)
                .map_err(|e| ExitError::new(EXIT_IO, format!("<stdin>: {e}")))?;
            ("<stdin>".to_owned(), bytes)
        }
    };
    let spec = CsvFilterSpec {
        coeffs,
        zero_phase: args.zero_phase,
        columns: args.columns,
    };
    let mut out = std::io::BufWriter::new(super::StdoutWriter::new());
    match filter_csv(&input, &name, &spec, &mut out) {
        Ok(()) => Ok(EXIT_OK),
        // The `io::Error` is kept: a closed pipe ends quietly (exit 0), a full disk is exit 4.
        Err(CsvError::Write(e)) => Err(e.into()),
        Err(e) => Err(ExitError::new(EXIT_BAD_INPUT, e.to_string()).into()),
    }
}
