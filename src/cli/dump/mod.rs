//! `hodo-gateway dump`: candump-style inspection, decoded with the DBC files.
//!
//! Sources: a live SocketCAN interface (`dump can0`, kernel receive timestamps, [`live`]) or a
//! log (`dump --log FILE`, `-` for stdin): a candump log read by [`LogScanner`], or a Vector
//! ASC/BLF or PEAK TRC log read by [`LogInput`], told apart by content. What is printed for
//! each frame, as `cantools decode --single-line` prints it or as CSV, is `hodo_inspect::dump`.

use super::{ExitError, EXIT_BAD_INPUT, EXIT_IO, EXIT_OK, EXIT_USAGE};
// `TimedFrame` also serves the live source (`use super::*`).
use hodo_can::candump::{skipped_report, too_many_bad, LogScanner, ReadError};
use hodo_can::dbc::{Catalogue, DbcEncoding, DbcError, SignalFilter};
use hodo_can::frame::TimedFrame;
use hodo_can::logs::{detect, LogFormat, LogInput, DETECT_LEN};
use hodo_inspect::dump::{LineRenderer, Printer, TimeMode};
use std::io::{self, Write};
use std::path::PathBuf;

/// Arguments.
#[derive(Debug, clap::Args)]
#[command(
    after_help = "Examples:\n  hodo-gateway dump can0\n  hodo-gateway dump --log tests/data/logs/robot_5ms.log --filter 'Joint2*'\n  hodo-gateway dump --log run.log --csv --filter '*_Estimates.Hodo*' > hodo.csv"
)]
pub struct Args {
    /// Live SocketCAN interface to read (e.g. `can0`); or give `--log`.
    #[arg(
        value_name = "IFACE",
        required_unless_present = "log",
        conflicts_with = "log"
    )]
    pub iface: Option<String>,
    /// Read a log instead: candump, Vector ASC or BLF, PEAK TRC, told apart by content
    /// (docs/logs.md); `-` = standard input.
    #[arg(long, value_name = "FILE")]
    pub log: Option<PathBuf>,
    /// DBC file (repeatable; default: the project's builtin dbc/*.dbc).
    #[arg(long, value_name = "FILE")]
    pub dbc: Vec<PathBuf>,
    /// Text encoding of the DBC files: auto = UTF-8 when valid, else Windows-1252; cp1252 =
    /// always Windows-1252, as cantools reads them (identical text also for UTF-8 files).
    #[arg(long, value_name = "auto|cp1252", default_value = "auto", value_parser = ["auto", "cp1252"])]
    pub dbc_encoding: String,
    /// Show only messages (`Joint2*`) or signals (`*_Estimates.Hodo*`) matching this glob
    /// (`*`, `?`); repeatable.
    #[arg(long, value_name = "GLOB")]
    pub filter: Vec<String>,
    /// Timestamps as candump: a = absolute, d = delta to the previous frame, z = since the first.
    #[arg(short = 't', value_name = "a|d|z", default_value = "a", value_parser = ["a", "d", "z"])]
    pub timestamps: String,
    /// Raw integer values (no scaling, no value tables, no units).
    #[arg(long)]
    pub raw: bool,
    /// CSV: one row per timestamp, one column per selected signal, last value held.
    #[arg(long)]
    pub csv: bool,
    /// With --csv: one row per period (`1ms`, `500us`, `0.01s`, `10ms`) on the grid of its
    /// multiples, each column forward-filled; rows start once every column has a value.
    #[arg(long, value_name = "DURATION", requires = "csv", value_parser = parse_period)]
    pub period: Option<u64>,
    /// With --period: a jump of the log's time by more than this (forward or back) ends the
    /// grid, which resumes at the next frame once every column has a value again, said on
    /// stderr [default: the default config's cycle.max_silence_ms, 1s, or the period if longer].
    #[arg(long, value_name = "DURATION", requires = "period", value_parser = parse_period)]
    pub max_silence: Option<u64>,
    /// Skip malformed log lines instead of failing: their count and the first 5 (number and
    /// reason) go to stderr. Still exit 3 when more than half the lines are malformed or no
    /// line holds a frame.
    #[arg(long)]
    pub skip_bad: bool,
}

/// A duration with a unit (`ns`, `us`, `ms`, `s`) as nanoseconds, at least 1 µs.
pub fn parse_period(s: &str) -> Result<u64, String> {
    let t = s.trim();
    let (num, scale) = [
        ("ns", 1.0),
        ("us", 1e3),
        ("µs", 1e3),
        ("ms", 1e6),
        ("s", 1e9),
    ]
    .iter()
    .find_map(|(u, k)| t.strip_suffix(u).map(|n| (n, *k)))
    .ok_or_else(|| format!("`{s}`: give a unit: ns, us, ms or s (e.g. 1ms)"))?;
    let v: f64 = num
        .trim()
        .parse()
        .map_err(|_| format!("`{s}`: not a number followed by a unit"))?;
    let ns = (v * scale).round();
    if !(1e3..=3.6e12).contains(&ns) {
        return Err(format!("`{s}`: the period must be between 1us and 1 hour"));
    }
    Ok(ns as u64)
}

fn load_catalogue(paths: &[PathBuf], encoding: &str) -> anyhow::Result<Catalogue> {
    let encoding = if encoding == "cp1252" {
        DbcEncoding::Cp1252
    } else {
        DbcEncoding::Auto
    };
    let r = if paths.is_empty() {
        Catalogue::builtin()
    } else {
        Catalogue::load_with(paths, encoding)
    };
    r.map_err(|e| match e {
        DbcError::Io { .. } => anyhow::Error::new(ExitError::new(EXIT_IO, e.to_string())),
        other => anyhow::Error::new(other),
    })
}

/// The standard output as an unbuffered file (a duplicate of descriptor 1): the printer
/// buffers itself, so `Stdout`'s line buffering and locking would only add copies. Falls back
/// to `Stdout` if the descriptor cannot be duplicated.
fn stdout_sink() -> Box<dyn Write> {
    use std::os::fd::AsFd;
    match io::stdout().as_fd().try_clone_to_owned() {
        Ok(fd) => Box::new(std::fs::File::from(fd)),
        Err(_) => Box::new(io::stdout()),
    }
}

/// Run the subcommand; returns the exit code.
pub fn run(args: Args) -> anyhow::Result<u8> {
    let cat = load_catalogue(&args.dbc, &args.dbc_encoding)?;
    for db in cat.databases.iter().filter(|d| d.messages.is_empty()) {
        eprintln!(
            "hodo-gateway: warning: {}: the DBC defines no messages: its frames are not decoded",
            db.origin
        );
    }
    let filter = SignalFilter::new(&args.filter);
    for pat in &args.filter {
        let one = SignalFilter::new([pat]);
        let hits = cat.databases.iter().flat_map(|d| &d.messages).any(|m| {
            m.signal_ids().any(|s| one.signal_selected(m, s))
                || (m.signals.is_empty() && one.whole_message_selected(m))
        });
        if !hits {
            eprintln!("hodo-gateway: warning: --filter `{pat}` matches no message or signal");
        }
    }
    let lines = LineRenderer::new(&cat, &filter, args.raw);
    let mode = match args.timestamps.as_str() {
        "d" => TimeMode::Delta,
        "z" => TimeMode::Zero,
        _ => TimeMode::Absolute,
    };
    let silence = silence_ns(args.period, args.max_silence)?;
    let mut p = Printer::new(stdout_sink(), lines, mode, args.csv);
    if let (Some(ns), Some(silence)) = (args.period, silence) {
        p = p.with_period(ns, silence);
    }
    // A closed output pipe (`dump … | head`) comes back as an `io::Error` of kind BrokenPipe;
    // `main` ends quietly with 0 on it, as for every subcommand.
    match (&args.log, &args.iface) {
        (Some(path), _) => dump_log(&mut p, path, args.skip_bad, silence),
        (None, Some(iface)) => live::dump_live(&mut p, iface),
        (None, None) => Err(anyhow::Error::new(ExitError::new(
            super::EXIT_USAGE,
            "give an interface or --log FILE",
        ))),
    }
}

/// `cycle.max_silence_ms` of the default config, the silence of `--period` unless
/// `--max-silence` is given.
fn default_silence_ns() -> u64 {
    hodo_gateway::config::GatewayConfig::embedded_default()
        .map_or(1000, |c| c.cycle.max_silence_ms)
        .saturating_mul(1_000_000)
}

/// The silence of `--period` (ns): `--max-silence`, which must not be shorter than the
/// period, or the default, lengthened to the period. `None` without `--period`.
fn silence_ns(period: Option<u64>, max_silence: Option<u64>) -> anyhow::Result<Option<u64>> {
    let Some(p) = period else { return Ok(None) };
    match max_silence {
        Some(s) if s < p => Err(anyhow::Error::new(ExitError::new(
            EXIT_USAGE,
            format!(
                "--max-silence {} is shorter than --period {}: give at least the period",
                seconds(s),
                seconds(p)
            ),
        ))),
        Some(s) => Ok(Some(s)),
        None => Ok(Some(default_silence_ns().max(p))),
    }
}

/// Nanoseconds as seconds with their unit, without trailing zeros (`0.0005 s`, `1 s`).
fn seconds(ns: u64) -> String {
    let s = format!("{}.{:09}", ns / 1_000_000_000, ns % 1_000_000_000);
    let s = s.trim_end_matches('0').trim_end_matches('.');
    format!("{s} s")
}

/// Absolute time as the log writes it (`SSSSSSSSSS.UUUUUU`, 9 decimals when it has ns).
fn log_time(t: hodo_can::frame::Timestamp) -> String {
    let ns = t.as_nanos();
    if ns % 1_000 == 0 {
        format!("{}.{:06}", ns / 1_000_000_000, (ns % 1_000_000_000) / 1_000)
    } else {
        format!("{}.{:09}", ns / 1_000_000_000, ns % 1_000_000_000)
    }
}

/// Errors of the output side are kept apart from input errors so a closed pipe ends quietly;
/// they name the standard output and keep their kind (a full disk is exit 4).
fn out_err(e: io::Error) -> anyhow::Error {
    anyhow::Error::new(io::Error::new(
        e.kind(),
        format!("writing standard output: {e}"),
    ))
}

/// Dump the log at `path` (`-`: standard input); `silence`: the silence of `--period`, if given.
fn dump_log<W: Write>(
    p: &mut Printer<W>,
    path: &PathBuf,
    skip_bad: bool,
    silence: Option<u64>,
) -> anyhow::Result<u8> {
    let (name, mut reader) = open_log(path, skip_bad)?;
    p.header().map_err(out_err)?;
    let read = print_frames(p, &mut reader, silence.is_some(), &name)?;
    p.finish().map_err(out_err)?;
    if let Some(limit) = silence {
        warn_period(p, &name, limit, &read);
    }
    judge_log(&reader, &name, read.frames)?;
    Ok(EXIT_OK)
}

/// The log at `path` (`-`: standard input) opened in its format, with its name in messages.
fn open_log(path: &PathBuf, skip_bad: bool) -> anyhow::Result<(String, Source)> {
    let is_stdin = path.as_os_str() == "-";
    let name = if is_stdin {
        "<stdin>".to_string()
    } else {
        path.display().to_string()
    };
    let input: Box<dyn io::Read> = if is_stdin {
        Box::new(io::stdin().lock())
    } else {
        Box::new(
            std::fs::File::open(path)
                .map_err(|e| ExitError::new(EXIT_IO, format!("{name}: {e}")))?,
        )
    };
    let reader = Source::open(input, skip_bad)
        .map_err(|e| anyhow::Error::new(ExitError::new(EXIT_IO, format!("{name}: {e}"))))?;
    Ok((name, reader))
}

/// What [`print_frames`] read: the frames, and the lines of the first silence that ended the
/// `--period` grid and of the first frame before its period.
struct Printed {
    frames: u64,
    silence_line: Option<u64>,
    backward_line: Option<u64>,
}

/// Every frame of `reader` through the printer (`period`: with `--period`, whose silences
/// and backward times are located); an input error finishes the printer and ends the dump
/// (exit 4 for I/O, 3 for a malformed log).
fn print_frames<W: Write>(
    p: &mut Printer<W>,
    reader: &mut Source,
    period: bool,
    name: &str,
) -> anyhow::Result<Printed> {
    let mut read = Printed {
        frames: 0,
        silence_line: None,
        backward_line: None,
    };
    loop {
        match reader.next_frame() {
            Ok(Some((tf, orig))) => {
                read.frames += 1;
                p.frame(&tf, orig).map_err(out_err)?;
                if period {
                    let s = p.silences();
                    if read.silence_line.is_none() && s.count > 0 {
                        read.silence_line = Some(reader.line_no());
                    }
                    if read.backward_line.is_none() && s.backward > 0 {
                        read.backward_line = Some(reader.line_no());
                    }
                }
            }
            Ok(None) => return Ok(read),
            Err(ReadError::Io(e)) => {
                p.finish().map_err(out_err)?;
                return Err(anyhow::Error::new(ExitError::new(
                    EXIT_IO,
                    format!("{name}: {e}"),
                )));
            }
            Err(ReadError::Malformed(e)) => {
                p.finish().map_err(out_err)?;
                return Err(anyhow::Error::new(ExitError::new(
                    EXIT_BAD_INPUT,
                    format!("{name}: {e}"),
                )));
            }
        }
    }
}

/// The warnings of `--period` with the silence `limit` once the log `name` is printed: the
/// first silence that ended the grid, the frames before the period in progress, the columns
/// that never had a value.
fn warn_period<W: Write>(p: &Printer<W>, name: &str, limit: u64, read: &Printed) {
    let sil = p.silences();
    if let (Some((from, to)), Some(line)) = (sil.first, read.silence_line) {
        let (how, by) = if to >= from {
            ("jumps forward", to.saturating_sub(from))
        } else {
            ("goes back", from.saturating_sub(to))
        };
        eprintln!(
            "hodo-gateway: warning: {name}:{line}: time {how} by {} (from {} to {}), more than the silence of {} (--max-silence): the --period grid ends there and resumes at the next frame, with rows again once every column has a value{}",
            seconds(by),
            log_time(from),
            log_time(to),
            seconds(limit),
            if sil.count > 1 {
                format!(" ({} such silences in all)", sil.count)
            } else {
                String::new()
            }
        );
    }
    if let Some(line) = read.backward_line {
        eprintln!(
            "hodo-gateway: warning: {name}:{line}: time goes back, by up to {} before the period in progress ({} frame(s) in all), by less than the silence of {} (--max-silence): such frames count in the period in progress (a shorter --max-silence starts a new grid at them)",
            seconds(sil.backward_max_ns),
            sil.backward,
            seconds(limit)
        );
    }
    let unfilled = p.unfilled_columns();
    if !unfilled.is_empty() {
        eprintln!(
            "hodo-gateway: warning: {name}: no value for {} in the log, so no row (--period writes rows once every column has a value; leave them out with --filter)",
            unfilled.join(", ")
        );
    }
}

/// The log `name` judged once read (`frames` frames): the `--skip-bad` report and exit 3
/// when too many of its lines are malformed, a warning when it holds no frame.
fn judge_log(reader: &Source, name: &str, frames: u64) -> anyhow::Result<()> {
    if reader.skipped() > 0 {
        eprintln!(
            "{}",
            skipped_report(
                "hodo-gateway: ",
                name,
                reader.skipped(),
                reader.line_no(),
                reader.first_bad()
            )
        );
        if too_many_bad(reader.skipped(), reader.line_no(), frames) {
            return Err(anyhow::Error::new(ExitError::new(
                EXIT_BAD_INPUT,
                format!(
                    "{name}: {} of {} lines malformed{}: not a candump log?",
                    reader.skipped(),
                    reader.line_no(),
                    if frames == 0 { ", no frame" } else { "" }
                ),
            )));
        }
    } else if frames == 0 {
        eprintln!(
            "hodo-gateway: warning: {name}: no frames in the log ({} line(s))",
            reader.line_no()
        );
    }
    Ok(())
}

/// A log source: the fast candump scanner, or the reader of the other formats.
enum Source {
    Candump(LogScanner<Head>),
    Other(LogInput<io::BufReader<Head>>),
}

/// A frame, with its line as read when the log is a candump log.
type Next<'a> = Option<(TimedFrame, Option<&'a [u8]>)>;

/// The first bytes read to tell the format, then the rest of the input.
type Head = io::Chain<io::Cursor<Vec<u8>>, Box<dyn io::Read>>;

impl Source {
    /// Read the first line (at most [`DETECT_LEN`] bytes; no more, so that a pipe's first
    /// frames are shown at once) and open the reader of its format.
    fn open(mut input: Box<dyn io::Read>, skip_bad: bool) -> io::Result<Self> {
        let mut head = vec![0u8; DETECT_LEN];
        let mut n = 0;
        while n < head.len() && !head[..n].contains(&b'\n') {
            match input.read(&mut head[n..]) {
                Ok(0) => break,
                Ok(k) => n += k,
                Err(e) if e.kind() == io::ErrorKind::Interrupted => {}
                Err(e) => return Err(e),
            }
        }
        head.truncate(n);
        let format = detect(&head);
        let chained = io::Read::chain(io::Cursor::new(head), input);
        Ok(match format {
            LogFormat::Candump => Source::Candump(LogScanner::new(chained, skip_bad)),
            _ => Source::Other(LogInput::open(
                io::BufReader::with_capacity(1 << 16, chained),
                skip_bad,
            )?),
        })
    }

    /// The next frame, with its line as read for a candump log.
    fn next_frame(&mut self) -> Result<Next<'_>, ReadError> {
        match self {
            Source::Candump(r) => Ok(r.next_frame()?.map(|(f, l)| (f, Some(l)))),
            Source::Other(r) => Ok(r.next_frame()?.map(|f| (f, None))),
        }
    }

    fn line_no(&self) -> u64 {
        match self {
            Source::Candump(r) => r.line_no,
            Source::Other(r) => r.line_no(),
        }
    }

    fn skipped(&self) -> u64 {
        match self {
            Source::Candump(r) => r.skipped,
            Source::Other(r) => r.skipped(),
        }
    }

    fn first_bad(&self) -> &[hodo_can::candump::LogError] {
        match self {
            Source::Candump(r) => &r.first_bad,
            Source::Other(r) => r.first_bad(),
        }
    }
}

/// The live source: SocketCAN (Linux).
mod live;
