//! `hodo-gateway export LOG... -o OUT.(mcap|parquet|csv) [--config FILE] [--filter GLOB]
//! [--period DURATION]`: the decoded signals of recordings in the lab's formats
//! (docs/export.md).
//!
//! The logs are read as `report` reads them (merged by time, the config's interface rule):
//! when one of their first frames is an estimates frame of the config's joints, their frames
//! are exported as recorded; otherwise the gateway core runs over their sensor frames, as
//! `replay --all`, and the frames it emits are exported with them. The DBC files are the
//! config's (sensor and gateway bus) and the builtin truth catalogue; `--filter` selects
//! messages and signals as in `dump`.
//!
//! - [`mcap`]: every frame, one channel per message, JSON with a JSON Schema.
//! - [`parquet`]: one row per period, typed columns, freshness flags.
//! - CSV: exactly `dump --csv --period` of the exported frames (`hodo_inspect::dump::Printer`).
//!
//! The output is written to a temporary file beside it (`.NAME.tmp-PID`), renamed over it at
//! the end: a failed or interrupted export leaves no half-written file under the name (a
//! device or FIFO, e.g. `/dev/full`, is written in place). SIGINT or SIGTERM stops the export
//! (exit 0, nothing written).

mod decode;
mod hint;
mod mcap;
mod parquet;

use super::output::{Input, Output};
use super::report::input::{feed, Merged, Mode};
use super::report::output::{catch_signals, interrupted};
use super::{config_error, ExitError, EXIT_IO, EXIT_OK, EXIT_USAGE};
use decode::Selection;
use hodo_can::dbc::{Catalogue, SignalFilter};
use hodo_can::frame::TimedFrame;
use hodo_gateway::config::{load_validated, ValidatedConfig};
use hodo_inspect::dump::{LineRenderer, PeriodGrid, Printer, TimeMode};
use std::io::Write;
use std::path::{Path, PathBuf};

/// The formats, by file extension.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Format {
    /// MCAP, JSON messages.
    Mcap,
    /// Parquet.
    Parquet,
    /// CSV, as `dump --csv --period`.
    Csv,
}

/// The extensions `-o` takes, as said in errors.
const EXTENSIONS: &str = ".mcap, .parquet or .csv";

impl Format {
    fn from_name(s: &str) -> Option<Self> {
        match s.to_ascii_lowercase().as_str() {
            "mcap" => Some(Format::Mcap),
            "parquet" => Some(Format::Parquet),
            "csv" => Some(Format::Csv),
            _ => None,
        }
    }
}

/// Arguments.
#[derive(Debug, clap::Args)]
#[command(
    after_help = "Examples:\n  hodo-gateway export run.log -o run.mcap\n  hodo-gateway export can0.log can1.log -o run.parquet --period 1ms\n  hodo-gateway export sensors.log -o hodo.csv --filter '*_Estimates.Hodo*'"
)]
pub struct Args {
    /// Logs: candump, Vector ASC or BLF, PEAK TRC, told apart by content (docs/logs.md);
    /// several are merged by time; `-` = standard input.
    #[arg(required = true, value_name = "LOG")]
    pub logs: Vec<PathBuf>,
    /// Output file; its extension is the format: .mcap, .parquet or .csv.
    #[arg(short, long, value_name = "OUT")]
    pub output: PathBuf,
    /// The format, when the output's name does not end in it (`-o /dev/null`).
    #[arg(long, value_name = "mcap|parquet|csv", value_parser = ["mcap", "parquet", "csv"])]
    pub format: Option<String>,
    /// Gateway config (TOML): its DBC files, interfaces and the core that replays sensor-only
    /// logs; the embedded default when omitted.
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Export only messages (`Joint2*`) or signals (`*_Estimates.Hodo*`) matching this glob
    /// (`*`, `?`); repeatable.
    #[arg(long, value_name = "GLOB")]
    pub filter: Vec<String>,
    /// Parquet and CSV: one row per period (`1ms`, `500us`, `0.01s`) on the grid of its
    /// multiples [default: the config's sample period].
    #[arg(long, value_name = "DURATION", value_parser = super::dump::parse_period)]
    pub period: Option<u64>,
}

/// The format of `args`: `--format`, else the output's extension.
fn format_of(args: &Args) -> anyhow::Result<Format> {
    if let Some(f) = args.format.as_deref().and_then(Format::from_name) {
        return Ok(f);
    }
    let ext = args
        .output
        .extension()
        .map(|e| e.to_string_lossy().into_owned());
    ext.as_deref().and_then(Format::from_name).ok_or_else(|| {
        ExitError::new(
            EXIT_USAGE,
            format!(
                "-o {}: the format is told from the extension: give a name ending in {EXTENSIONS} (or --format)",
                args.output.display()
            ),
        )
        .into()
    })
}

/// The standard output as a file (its descriptor duplicated), for `-o -`.
fn stdout_file(shown: &Path) -> anyhow::Result<std::fs::File> {
    use std::os::fd::AsFd;
    std::io::stdout()
        .as_fd()
        .try_clone_to_owned()
        .map(std::fs::File::from)
        .map_err(|e| write_error(shown, e))
}

/// The catalogue of the export: the databases `report` reads a recording with (the config's
/// DBC files and the builtin truth catalogue: a simulator's truth frames are exported too).
fn catalogue(v: &ValidatedConfig) -> Catalogue {
    Catalogue::new(super::report::report_dbs(v))
}

/// An I/O error of writing the output: exit 4, naming it.
fn write_error(out: &Path, e: impl std::fmt::Display) -> anyhow::Error {
    ExitError::new(EXIT_IO, format!("writing {}: {e}", out.display())).into()
}

/// What was written, for the summary line.
struct Written {
    /// Rows (Parquet) or messages (MCAP).
    count: Option<u64>,
    what: &'static str,
    /// Signal columns that never had a value (null in every Parquet row; no CSV row then).
    never: Vec<String>,
}

/// The output's format, and the argument combinations refused before any file is read.
fn check_usage(args: &Args) -> anyhow::Result<Format> {
    let format = format_of(args)?;
    if args.logs.iter().filter(|p| p.as_os_str() == "-").count() > 1 {
        return Err(ExitError::new(EXIT_USAGE, "`-` (standard input) can be given once").into());
    }
    if format == Format::Mcap && args.period.is_some() {
        return Err(ExitError::new(
            EXIT_USAGE,
            "--period is for the tables (.parquet, .csv: one row per period); an .mcap export holds every frame at its own time",
        )
        .into());
    }
    if format == Format::Mcap && args.output.as_os_str() == "-" {
        return Err(ExitError::new(
            EXIT_USAGE,
            "-o -: an MCAP file is written with seeks (its summary points back into it): give -o a file name",
        )
        .into());
    }
    Ok(format)
}

/// Warn of each `--filter` pattern that selects no signal of the catalogue.
fn warn_unmatched_filters(patterns: &[String], cat: &Catalogue) {
    for pat in patterns {
        let one = SignalFilter::new([pat]);
        let hits = cat
            .databases
            .iter()
            .flat_map(|d| &d.messages)
            .any(|m| m.signal_ids().any(|s| one.signal_selected(m, s)));
        if !hits {
            eprintln!("hodo-gateway: warning: --filter `{pat}` matches no signal");
        }
    }
}

/// Run the subcommand; returns the exit code.
pub fn run(args: Args) -> anyhow::Result<u8> {
    let format = check_usage(&args)?;
    // Refused before any log is read: an output that is one of the input logs.
    let inputs: Vec<Input> = args.logs.iter().filter_map(|p| Input::of_path(p)).collect();
    let out = Output::plan(&args.output, &inputs, "export")?;
    let v = load_validated(args.config.as_deref()).map_err(config_error)?;
    v.warn();
    let cat = catalogue(&v);
    let filter = SignalFilter::new(&args.filter);
    warn_unmatched_filters(&args.filter, &cat);
    let period_ns = args.period.unwrap_or(v.params.core().sample_period_ns);
    let silence_ns = v.params.core().max_silence_ns.max(period_ns);
    catch_signals();
    let start = std::time::Instant::now();
    let mut logs = Merged::open(&args.logs, &v)?;
    let file = match out.open()? {
        Some(f) => f,
        None => stdout_file(&args.output)?,
    };
    let bar = super::progress_bar("export", logs.total_bytes);
    let tick = |m: &Merged| {
        bar.set_position(m.bytes.load(std::sync::atomic::Ordering::Relaxed));
        bar.set_message(format!("{} frames", m.frames));
        interrupted()
    };
    let logs_names: Vec<String> = args.logs.iter().map(|p| p.display().to_string()).collect();
    let meta = vec![
        ("hodo.logs".to_string(), logs_names.join(" ")),
        ("hodo.config".to_string(), v.origin.clone()),
    ];
    let sel = Selection::new(&cat, &filter);
    let name = &args.output;
    let res = match format {
        Format::Mcap => export_mcap(&mut logs, &v, &sel, file, name, tick, &meta),
        Format::Parquet => export_parquet(
            &mut logs,
            &v,
            &sel,
            file,
            name,
            PeriodGrid::new(period_ns, silence_ns),
            tick,
            &meta,
        ),
        Format::Csv => export_csv(
            &mut logs,
            &v,
            (&cat, &filter),
            file,
            name,
            (period_ns, silence_ns),
            tick,
        ),
    };
    bar.finish_and_clear();
    if interrupted() {
        eprintln!(
            "export: interrupted: {}",
            out.abandon("what was exported up to there")
        );
        return Ok(EXIT_OK);
    }
    let (mode, w) = out.finish(res)?;
    for w in logs.warnings() {
        eprintln!("{w}");
    }
    if !w.never.is_empty() {
        missing_note(format, &args, &cat, &sel, &w.never);
    }
    if logs.frames == 0 {
        eprintln!("hodo-gateway: warning: no frames in the logs");
    }
    eprintln!(
        "export: {} frames (estimates {}) -> {}{} in {}: {:.2} s",
        logs.frames,
        mode.as_str(),
        w.count.map_or(String::new(), |n| format!("{n} ")),
        w.what,
        out.name(),
        start.elapsed().as_secs_f64()
    );
    Ok(EXIT_OK)
}

/// Say which selected messages never came (`never`: the columns that never had a value): a
/// note for Parquet (their columns are null), for the CSV (no row at all then) a warning with
/// the `--filter` that gives rows.
fn missing_note(
    format: Format,
    args: &Args,
    cat: &Catalogue,
    sel: &Selection<'_>,
    never: &[String],
) {
    let never: std::collections::HashSet<&str> = never.iter().map(String::as_str).collect();
    let column = |m: &decode::Msg<'_>, s: &decode::Sig<'_>| {
        never.contains(format!("{}.{}", m.message.name, s.signal.name).as_str())
    };
    // Parquet: the messages none of whose columns had a value; CSV: any column without one.
    let missing: Vec<&str> = sel
        .msgs
        .iter()
        .filter(|m| match format {
            Format::Csv => m.sigs.iter().any(|s| column(m, s)),
            _ => m.sigs.iter().all(|s| column(m, s)),
        })
        .map(|m| m.message.name.as_str())
        .collect();
    if missing.is_empty() {
        return;
    }
    let out = args.output.display();
    let list = missing.join(", ");
    if format != Format::Csv {
        eprintln!(
            "hodo-gateway: note: no frame of {list} in the logs: their columns in {out} are null in every row"
        );
        return;
    }
    let entries: Vec<hint::Entry<'_>> = cat
        .databases
        .iter()
        .flat_map(|d| &d.messages)
        .map(|m| hint::Entry {
            name: &m.name,
            signals: m.signals.iter().map(|s| s.name.as_str()).collect(),
            came: !missing.contains(&m.name.as_str()),
        })
        .collect();
    let filters = hint::filters_that_give_rows(&entries, &args.filter);
    if filters.is_empty() {
        eprintln!(
            "hodo-gateway: warning: {out} has no row: no frame of the selected messages ({list}) in the logs; check the logs and the config's interfaces (docs/export.md)"
        );
    } else {
        let args: Vec<String> = filters.iter().map(|f| format!("--filter '{f}'")).collect();
        eprintln!(
            "hodo-gateway: warning: {out} has no row: a CSV row needs a value in every column, and no frame of {list} is in the logs. For rows, export what came: {} (or -o a .parquet: its columns of missing messages are null)",
            args.join(" ")
        );
    }
}

/// The MCAP export.
fn export_mcap(
    logs: &mut Merged,
    v: &ValidatedConfig,
    sel: &Selection<'_>,
    file: std::fs::File,
    name: &Path,
    tick: impl FnMut(&Merged) -> bool,
    meta: &[(String, String)],
) -> anyhow::Result<(Mode, Written)> {
    let buf = std::io::BufWriter::with_capacity(1 << 20, file);
    let mut m = mcap::McapOut::new(sel, buf, meta).map_err(|e| write_error(name, e))?;
    let mode = feed(
        logs,
        v,
        |f: &TimedFrame| m.frame(f).map_err(|e| write_error(name, e)),
        tick,
    )?;
    let (count, mut inner) = m
        .finish(&[("hodo.estimates".into(), mode.as_str().into())])
        .map_err(|e| write_error(name, e))?;
    inner.flush().map_err(|e| write_error(name, e))?;
    Ok((
        mode,
        Written {
            count: Some(count),
            what: "messages",
            never: Vec::new(),
        },
    ))
}

/// The Parquet export.
#[allow(clippy::too_many_arguments)]
fn export_parquet(
    logs: &mut Merged,
    v: &ValidatedConfig,
    sel: &Selection<'_>,
    file: std::fs::File,
    name: &Path,
    grid: PeriodGrid,
    tick: impl FnMut(&Merged) -> bool,
    meta: &[(String, String)],
) -> anyhow::Result<(Mode, Written)> {
    let mut meta = meta.to_vec();
    meta.push(("hodo.period_ns".into(), grid.period_ns().to_string()));
    let buf = std::io::BufWriter::with_capacity(1 << 20, file);
    let mut p =
        parquet::ParquetOut::new(sel, grid, buf, &meta).map_err(|e| write_error(name, e))?;
    let mode = feed(
        logs,
        v,
        |f: &TimedFrame| p.frame(f).map_err(|e| write_error(name, e)),
        tick,
    )?;
    let (count, never) = p
        .finish(&[("hodo.estimates".into(), mode.as_str().into())])
        .map_err(|e| write_error(name, e))?;
    Ok((
        mode,
        Written {
            count: Some(count),
            what: "rows",
            never,
        },
    ))
}

/// The CSV export: `dump --csv --period` of the exported frames.
fn export_csv(
    logs: &mut Merged,
    v: &ValidatedConfig,
    (cat, filter): (&Catalogue, &SignalFilter),
    file: std::fs::File,
    name: &Path,
    (period_ns, silence_ns): (u64, u64),
    tick: impl FnMut(&Merged) -> bool,
) -> anyhow::Result<(Mode, Written)> {
    let lines = LineRenderer::new(cat, filter, false);
    let mut p =
        Printer::new(file, lines, TimeMode::Absolute, true).with_period(period_ns, silence_ns);
    p.header().map_err(|e| write_error(name, e))?;
    let mode = feed(
        logs,
        v,
        |f: &TimedFrame| p.frame(f, None).map_err(|e| write_error(name, e)),
        tick,
    )?;
    p.finish().map_err(|e| write_error(name, e))?;
    Ok((
        mode,
        Written {
            count: None,
            what: "rows",
            never: p.unfilled_columns(),
        },
    ))
}
