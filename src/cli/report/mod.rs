//! `hodo-gateway report LOG... [--config FILE] [--truth FILE.csv] [-o DIR] [--from S] [--to S]
//! [--joint N]`: how good are the estimates on this recording? Reads the logs ([`input`]),
//! computes with `hodo_report`, writes `DIR/report.md`, `DIR/report.json` ([`write`]) and the
//! PNG figures ([`figures`]).

mod checks;
pub(crate) mod figures;
pub(crate) mod input;
pub(crate) mod output;
mod write;

use super::{config_error, ExitError, EXIT_BAD_INPUT, EXIT_IO, EXIT_OK, EXIT_USAGE};
use hodo_gateway::config::{load_validated, ValidatedConfig};
use hodo_report::{analyze, Collector, Params};
use std::path::PathBuf;

/// Arguments.
#[derive(Debug, clap::Args)]
#[command(
    after_help = "Examples:\n  vcan-sim --scenario case2 --duration 20 --log case2.log --truth case2.csv\n  hodo-gateway report case2.log --truth case2.csv -o report/\n  hodo-gateway report can0.log can1.log --config config/robot.toml --from 5 --to 65 --joint 2"
)]
pub struct Args {
    /// Logs: candump (`candump -l`), Vector ASC or BLF, PEAK TRC, told apart by content
    /// (docs/logs.md); several are merged by time; `-` = standard input.
    #[arg(required = true, value_name = "LOG")]
    pub logs: Vec<PathBuf>,
    /// Gateway config (TOML); the embedded default when omitted.
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Ground truth: the `vcan-sim --truth` CSV of the same run (row n = sample n).
    #[arg(long, value_name = "FILE.csv")]
    pub truth: Option<PathBuf>,
    /// Output directory (created).
    #[arg(short, long, default_value = "report", value_name = "DIR")]
    pub output: PathBuf,
    /// Window start, seconds since the first sample.
    #[arg(long, value_name = "S")]
    pub from: Option<f64>,
    /// Window end, seconds since the first sample.
    #[arg(long, value_name = "S")]
    pub to: Option<f64>,
    /// Report only this joint (1-based).
    #[arg(long, value_name = "N")]
    pub joint: Option<usize>,
    /// Samples excluded at both ends of every segment, seconds.
    #[arg(long, value_name = "S", default_value_t = 0.5)]
    pub margin: f64,
    /// Length of the time-series figure's window, seconds.
    #[arg(long, value_name = "S", default_value_t = 2.0)]
    pub window: f64,
}

/// The largest `--from`, `--to`, `--margin` and `--window` (s): about 31 years, longer than
/// any log, small enough that its sample count is exact.
pub const MAX_SECONDS: f64 = 1e9;

/// The report's parameters from the config and the arguments.
fn params(v: &ValidatedConfig, a: &Args) -> anyhow::Result<Params> {
    let (order, cutoff_hz) = v.params.estimator().output_filter_design;
    let links = v
        .params
        .estimator()
        .joint
        .iter()
        .map(|j| j.link_encoder)
        .collect();
    let mut p = Params::new(1.0 / v.params.estimator().dt_s, order, cutoff_hz, links);
    let usage = |m: String| anyhow::Error::new(ExitError::new(EXIT_USAGE, m));
    for (name, s) in [("--from", a.from), ("--to", a.to)] {
        if s.is_some_and(|s| !(s.is_finite() && (0.0..=MAX_SECONDS).contains(&s))) {
            return Err(usage(format!(
                "{name} must be a number of seconds in 0..={MAX_SECONDS:e}"
            )));
        }
    }
    if let (Some(f), Some(t)) = (a.from, a.to) {
        if t <= f {
            return Err(usage(format!("--to {t} must be after --from {f}")));
        }
    }
    if !(a.margin.is_finite() && (0.0..=MAX_SECONDS).contains(&a.margin)) {
        return Err(usage(format!(
            "--margin must be a number of seconds in 0..={MAX_SECONDS:e}"
        )));
    }
    if !(a.window.is_finite() && a.window > 0.0 && a.window <= MAX_SECONDS) {
        return Err(usage(format!(
            "--window must be a number of seconds in (0, {MAX_SECONDS:e}]"
        )));
    }
    p.figure_window_s = a.window;
    p.from_s = a.from;
    p.to_s = a.to;
    p.margin_s = a.margin;
    let n = v.roles.joints.len();
    if let Some(j) = a.joint {
        if j == 0 || j > n {
            return Err(usage(format!("--joint {j}: the config has joints 1..={n}")));
        }
        p.joints = Some(vec![j - 1]);
    }
    Ok(p)
}

/// The config's DBC files and the truth catalogue (truth frames in the log are used).
pub(crate) fn report_dbs(v: &ValidatedConfig) -> Vec<hodo_can::dbc::Database> {
    let mut dbs = vec![v.sensors_db.clone(), v.gateway_db.clone()];
    if let Ok(b) = hodo_can::dbc::Database::builtin() {
        dbs.extend(
            b.into_iter()
                .filter(|d| d.message_by_name("Truth_Joint1").is_some()),
        );
    }
    dbs
}

/// An analysis error for the user; a too short window of a log whose time goes backward says
/// that this is why.
fn analysis_error(
    e: &hodo_report::ReportError,
    rec: &hodo_report::collect::Recording,
) -> ExitError {
    let mut m = e.to_string();
    if let (hodo_report::ReportError::TooShort { .. }, Some((at, by))) = (e, rec.first_backward) {
        m = format!(
            "time goes backward in the log ({} sensor frames, first by {:.6} s at log time {:.6} s), so its samples do not line up: {m}",
            rec.backward_frames,
            by as f64 * 1e-9,
            at.as_secs_f64()
        );
    }
    ExitError::new(EXIT_BAD_INPUT, m)
}

/// Read the logs into the recording (the config's DBC files and the truth catalogue: truth
/// frames in the log are used), with a progress bar; `None` when interrupted.
fn read_recording(
    args: &Args,
    v: &ValidatedConfig,
) -> anyhow::Result<Option<(hodo_report::Recording, input::Merged, input::Mode)>> {
    let dbs = report_dbs(v);
    let mut col = Collector::new(
        &dbs,
        &v.report_joint_names(),
        &v.roles.interaction_force,
        v.params.core().sample_period_ns,
        v.params.core().max_silence_ns,
    )
    .map_err(|e| ExitError::new(EXIT_BAD_INPUT, format!("{}: {e}", v.origin)))?;
    let mut logs = input::Merged::open(&args.logs, v)?;
    let bar = super::progress_bar("report", logs.total_bytes);
    let mode = input::feed(
        &mut logs,
        v,
        |f| {
            col.push(f.time, &f.frame);
            Ok(())
        },
        |m| {
            bar.set_position(m.bytes.load(std::sync::atomic::Ordering::Relaxed));
            bar.set_message(format!("{} frames", m.frames));
            output::interrupted()
        },
    )?;
    bar.finish_and_clear();
    if output::interrupted() {
        return Ok(None);
    }
    for w in logs.warnings() {
        eprintln!("{w}");
    }
    Ok(Some((col.finish(), logs, mode)))
}

/// Run the subcommand; returns the exit code.
pub fn run(args: Args) -> anyhow::Result<u8> {
    if args.logs.iter().filter(|p| p.as_os_str() == "-").count() > 1 {
        return Err(ExitError::new(EXIT_USAGE, "`-` (standard input) can be given once").into());
    }
    output::catch_signals();
    let v = load_validated(args.config.as_deref()).map_err(config_error)?;
    v.warn();
    let p = params(&v, &args)?;
    let start = std::time::Instant::now();
    let Some((mut rec, logs, mode)) = read_recording(&args, &v)? else {
        return Ok(EXIT_OK);
    };
    let mut warnings = checks::log_checks(&rec, &logs, &v, mode)?;
    let mut truth_rows = 0;
    if let Some(t) = &args.truth {
        truth_rows = input::read_truth(t, &mut rec)?;
    }
    let read_s = start.elapsed().as_secs_f64();
    let (report, data) = analyze(&rec, &p).map_err(|e| analysis_error(&e, &rec))?;
    if let Some(t) = &args.truth {
        checks::truth_checks(&rec, &p, &data, truth_rows, &t.display().to_string())?;
    }
    for j in report.joints.iter().filter(|j| j.status != "ok") {
        warnings.push(format!("joint {}: no numbers: {}", j.joint, j.status));
    }
    for w in &warnings {
        eprintln!("report: warning: {w}");
    }
    if output::interrupted() {
        return Ok(EXIT_OK);
    }
    let stage = output::Staging::new(&args.output)?;
    let meta = write::Meta {
        logs: args.logs.iter().map(|p| p.display().to_string()).collect(),
        config: v.origin.clone(),
        mode: mode.as_str(),
        frames: logs.frames,
        sensor_frames: rec.sensor_frames,
        estimate_frames: rec.estimate_frames,
        truth_frames: rec.truth_frames,
        truth_csv: args.truth.as_ref().map(|t| t.display().to_string()),
        truth_csv_rows: truth_rows,
        unplaced_estimate_frames: rec.unplaced_estimate_frames,
        dropped_old_frames: rec.too_old_frames,
        duplicate_frames: rec.duplicate_frames,
        conflicting_frames: rec.conflicting_frames,
        sessions: rec.sessions.clone(),
        warnings,
    };
    let mut figs = figures::draw_all(&stage.tmp, &report, &data, &rec, output::interrupted)
        .map_err(|e| {
            ExitError::new(
                EXIT_IO,
                format!("{}: drawing figures: {e}", args.output.display()),
            )
        })?;
    if output::interrupted() {
        return Ok(EXIT_OK);
    }
    write::write_all(&stage.tmp, &meta, &report, &figs)?;
    figs.extend(["report.json".to_string(), "report.md".to_string()]);
    stage.commit(&figs)?;
    eprintln!(
        "report: {} frames ({} estimates) in {:.2} s, analysis {:.2} s: {}",
        logs.frames,
        mode.as_str(),
        read_s,
        start.elapsed().as_secs_f64() - read_s,
        args.output.join("report.md").display()
    );
    Ok(EXIT_OK)
}
