//! Command-line front end: one module per subcommand, each a thin layer over the library.
//!
//! # Exit codes
//! | code | meaning |
//! |---|---|
//! | 0 | success; also when the reader of the standard output goes away (BrokenPipe) |
//! | 1 | a check failed (`busload` over the limit, `check-config` found a problem) |
//! | 2 | usage error (bad arguments, printed by clap; `replay` onto its own input) |
//! | 3 | bad input: malformed log, DBC, config or CSV (the message names file and line) |
//! | 4 | I/O or interface error (file not found or unreadable, config included; output not writable or disk full; CAN interface missing or down at start) |
//! | 5 | runtime error (real-time option not permitted, internal failure) |

pub mod busload;
pub mod check_config;
pub mod demo;
pub mod dump;
#[cfg(feature = "export")]
pub mod export;
pub mod filter;
pub mod identify;
mod output;
pub mod replay;
pub mod report;
pub mod run;

use clap::{Parser, Subcommand};
use std::io::IsTerminal;

/// Exit code: success.
pub const EXIT_OK: u8 = 0;
/// Exit code: a check failed.
pub const EXIT_CHECK_FAILED: u8 = 1;
/// Exit code: usage error.
pub const EXIT_USAGE: u8 = 2;
/// Exit code: bad input (log, DBC, config, CSV).
pub const EXIT_BAD_INPUT: u8 = 3;
/// Exit code: I/O or interface error.
pub const EXIT_IO: u8 = 4;
/// Exit code: runtime error.
pub const EXIT_RUNTIME: u8 = 5;

/// An error that carries its exit code explicitly.
#[derive(Debug, thiserror::Error)]
#[error("{message}")]
pub struct ExitError {
    /// Process exit code (see the module doc).
    pub code: u8,
    /// What to print.
    pub message: String,
}

impl ExitError {
    /// An error with this code and message.
    pub fn new(code: u8, message: impl Into<String>) -> Self {
        Self {
            code,
            message: message.into(),
        }
    }
}

/// hodo-gateway: joint acceleration (HODO), torque and interaction-force estimation on CAN.
#[derive(Debug, Parser)]
#[command(name = "hodo-gateway", version, about, after_help = EXIT_CODES_HELP)]
pub struct Cli {
    /// The subcommand.
    #[command(subcommand)]
    pub command: Command,
}

/// Exit codes, as shown by `--help`.
pub const EXIT_CODES_HELP: &str = "Exit codes: 0 ok, 1 check failed, 2 usage error, 3 bad input (log/DBC/config/CSV), 4 I/O or interface error, 5 runtime error.";

/// Subcommands.
#[derive(Debug, Subcommand)]
pub enum Command {
    /// Run the simulated robot and the gateway together and report estimation errors (no hardware).
    Demo(demo::Args),
    /// Run the gateway live on SocketCAN interfaces.
    Run(run::Args),
    /// Run the gateway over a candump log and write its output frames as a candump log.
    Replay(replay::Args),
    /// Show frames decoded, candump-style, from an interface or a log.
    Dump(dump::Args),
    /// Export the decoded signals of logs (replayed when sensor-only) as MCAP, Parquet or CSV.
    #[cfg(feature = "export")]
    Export(export::Args),
    /// Judge the acceleration estimates on recorded logs: tables (Markdown, JSON) and figures (PNG).
    Report(report::Args),
    /// Worst-case bus load of the DBC catalogue at its documented bitrates.
    Busload(busload::Args),
    /// Butterworth-filter columns of a CSV (causal or zero-phase).
    Filter(filter::Args),
    /// Validate a config and print what was derived from it.
    CheckConfig(check_config::Args),
    /// Identify the robot's calibration and model from commissioning logs; writes a config.
    Identify(identify::Args),
}

/// Run the parsed command line.
pub fn run(cli: Cli) -> anyhow::Result<u8> {
    match cli.command {
        Command::Demo(a) => demo::run(a),
        Command::Run(a) => run::run(a),
        Command::Replay(a) => replay::run(a),
        Command::Dump(a) => dump::run(a),
        #[cfg(feature = "export")]
        Command::Export(a) => export::run(a),
        Command::Report(a) => report::run(a),
        Command::Busload(a) => busload::run(a),
        Command::Filter(a) => filter::run(a),
        Command::CheckConfig(a) => check_config::run(a),
        Command::Identify(a) => identify::run(a),
    }
}

/// The progress bar of a long command (`what`: its name) on a terminal, over `total_bytes` of
/// logs; hidden when stderr is not a terminal.
pub fn progress_bar(what: &str, total_bytes: u64) -> indicatif::ProgressBar {
    if std::io::stderr().is_terminal() {
        let b = indicatif::ProgressBar::new(total_bytes.max(1));
        b.set_style(
            indicatif::ProgressStyle::with_template(&format!(
                "{what} [{{bar:30}}] {{percent:>3}}% {{msg}} {{elapsed}}"
            ))
            .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
        );
        b
    } else {
        indicatif::ProgressBar::hidden()
    }
}

/// A config error as an [`ExitError`]: 4 when the file cannot be read, else 3 (the message
/// names file, line and column).
pub fn config_error(e: hodo_gateway::config::ConfigError) -> anyhow::Error {
    let code = if matches!(e, hodo_gateway::config::ConfigError::Io { .. }) {
        EXIT_IO
    } else {
        EXIT_BAD_INPUT
    };
    ExitError::new(code, e.to_string()).into()
}

/// Write `bytes` to the standard output and flush it. A reader that went away gives an
/// `io::Error` of kind BrokenPipe (which `main` ends quietly on, exit 0); any other failure,
/// such as a full disk, is an I/O error (exit 4) that names the standard output.
pub fn write_stdout(bytes: &[u8]) -> anyhow::Result<()> {
    use std::io::Write as _;
    let mut out = StdoutWriter::new();
    out.write_all(bytes)?;
    Ok(out.flush()?)
}

/// The locked standard output, whose errors name it (`writing standard output: …`) and keep
/// their kind: BrokenPipe (the reader went away) ends quietly in `main`, any other error
/// (a full disk) is exit 4.
pub struct StdoutWriter(std::io::StdoutLock<'static>);

impl StdoutWriter {
    /// Lock the standard output.
    pub fn new() -> Self {
        Self(std::io::stdout().lock())
    }
}

impl Default for StdoutWriter {
    fn default() -> Self {
        Self::new()
    }
}

fn label(e: std::io::Error) -> std::io::Error {
    std::io::Error::new(e.kind(), format!("writing standard output: {e}"))
}

impl std::io::Write for StdoutWriter {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        self.0.write(buf).map_err(label)
    }
    fn write_all(&mut self, buf: &[u8]) -> std::io::Result<()> {
        self.0.write_all(buf).map_err(label)
    }
    fn flush(&mut self) -> std::io::Result<()> {
        self.0.flush().map_err(label)
    }
}

/// Map an error to its exit code: an [`ExitError`] carries its own; parse errors of untrusted
/// input are 3; I/O errors are 4; anything else is 5.
pub fn exit_code_for(err: &anyhow::Error) -> u8 {
    for cause in err.chain() {
        if let Some(e) = cause.downcast_ref::<ExitError>() {
            return e.code;
        }
        if cause.is::<hodo_can::dbc::DbcError>()
            || cause.is::<hodo_can::candump::ReadError>()
            || cause.is::<hodo_can::candump::LogError>()
        {
            return EXIT_BAD_INPUT;
        }
        if cause.is::<std::io::Error>() {
            return EXIT_IO;
        }
    }
    EXIT_RUNTIME
}
