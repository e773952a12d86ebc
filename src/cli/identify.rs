//! `hodo-gateway identify LOG... [--config BASE.toml] [--payload-kg M --payload-at-m X,Y
//! [--payload-window-s T0,T1]] -o OUT.toml [--force] [--report DIR]`: the robot's parameters
//! from a commissioning run (the method: `hodo_identify`).
//!
//! Every log is read as `replay` reads it (the gateway core's cycle assembly, with the config's
//! interface rule for logs of both buses); the sensor samples of each cycle are what the
//! identification uses. OUT.toml is the base config's text without its `[estimator]` tables,
//! followed by the identified `[estimator]` (a complete one: the base's or the built-in robot's
//! with the identified values), each value commented with where it came from. It is validated
//! as `check-config` does before it is written, written to a temporary file beside it and
//! renamed; an existing file is replaced only with `--force`. A log that does not excite a
//! parameter is refused with exit 3, naming what is missing, and nothing is written.

use super::{config_error, ExitError, EXIT_BAD_INPUT, EXIT_IO, EXIT_OK, EXIT_USAGE};
use hodo_core::{CycleEstimator, Gateway};
use hodo_estimation::estimator::{CycleOutput, EstimatorConfig};
use hodo_estimation::sensors::CycleInput;
use hodo_gateway::config::{
    GatewayConfig, ValidatedConfig, DEFAULT_CONFIG_ORIGIN, DEFAULT_CONFIG_TOML,
};
use hodo_gateway::runtime::replay::{replay_mapped, IfaceMap, ReplayError, ReplayOptions};
use hodo_identify::{identify, Identified, Options, Payload, Source};
use std::fmt::Write as _;
use std::io::BufReader;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Arc;

/// Arguments.
#[derive(Debug, clap::Args)]
#[command(
    after_help = "Examples:\n  vcan-sim --scenario commissioning --log comm.log\n  hodo-gateway identify comm.log --payload-kg 2 --payload-at-m 0.2,0 -o robot.toml --report identify/\n  hodo-gateway check-config robot.toml"
)]
pub struct Args {
    /// Candump logs of commissioning runs (`candump -l`; each is its own run).
    #[arg(required = true, value_name = "LOG")]
    pub logs: Vec<PathBuf>,
    /// Base config (TOML): interfaces, DBC files, and the model and calibration to start from;
    /// the embedded default when omitted.
    #[arg(long, value_name = "BASE.toml")]
    pub config: Option<PathBuf>,
    /// Known payload mass attached during the payload segment (kg).
    #[arg(long, value_name = "M", requires = "payload_at_m")]
    pub payload_kg: Option<f64>,
    /// Its position in the last link's frame: along the link from the last joint, and normal
    /// to it (m).
    #[arg(long, value_name = "X,Y", requires = "payload_kg")]
    pub payload_at_m: Option<String>,
    /// When the payload was attached, seconds since each log's first sample (default: the
    /// built-in commissioning procedure's payload segment).
    #[arg(long, value_name = "T0,T1", requires = "payload_kg")]
    pub payload_window_s: Option<String>,
    /// Output config.
    #[arg(short, long, value_name = "OUT.toml")]
    pub output: PathBuf,
    /// Replace an existing OUT.toml.
    #[arg(long)]
    pub force: bool,
    /// Write figures into this directory (created).
    #[arg(long, value_name = "DIR")]
    pub report: Option<PathBuf>,
    /// Largest accepted condition number of the (column-equilibrated) regressors.
    #[arg(long, default_value_t = 1000.0, value_name = "K")]
    pub max_condition: f64,
}

/// The estimator the gateway core drives during the reading: it keeps every cycle's input.
#[derive(Debug, Default)]
struct Recorder {
    rows: Vec<CycleInput>,
}

impl CycleEstimator for Recorder {
    fn step(&mut self, input: &CycleInput) -> CycleOutput {
        self.rows.push(*input);
        CycleOutput::default()
    }
    fn reset(&mut self) {}
    fn gap(&mut self, lost_samples: u32) {
        // A gap keeps the sample numbering: empty samples (bounded: an unknown gap is one).
        let lost = if lost_samples == u32::MAX {
            1
        } else {
            lost_samples.min(60_000)
        };
        for _ in 0..lost {
            self.rows.push(CycleInput::default());
        }
    }
}

fn pair(s: &str, what: &str) -> anyhow::Result<[f64; 2]> {
    let bad = || {
        ExitError::new(
            EXIT_USAGE,
            format!("{what} must be two numbers `A,B`, got `{s}`"),
        )
    };
    let (a, b) = s.split_once(',').ok_or_else(bad)?;
    let a: f64 = a.trim().parse().map_err(|_| bad())?;
    let b: f64 = b.trim().parse().map_err(|_| bad())?;
    if !(a.is_finite() && b.is_finite()) {
        return Err(bad().into());
    }
    Ok([a, b])
}

/// The payload segment of the built-in commissioning procedure (s).
fn default_payload_window() -> Option<(f64, f64)> {
    let s = vcan_sim::scenario::builtin_spec("commissioning")?;
    let c = s.trajectory.commissioning.as_ref()?;
    let segs = vcan_sim::scenario::commissioning::Program::layout(s.robot, &s.trajectory.q0_rad, c);
    let first = segs.iter().find(|g| g.payload)?;
    let last = segs.iter().rev().find(|g| g.payload)?;
    Some((first.t0_s, last.t1_s))
}

/// The known payload of `--payload-kg` and `--payload-at-m` (none without both), attached
/// during `--payload-window-s` or the built-in procedure's payload segment.
fn payload_of(args: &Args) -> anyhow::Result<Option<Payload>> {
    Ok(match (args.payload_kg, &args.payload_at_m) {
        (Some(m), Some(at)) => {
            if !(m.is_finite() && m > 0.0) {
                return Err(ExitError::new(
                    EXIT_USAGE,
                    format!("--payload-kg must be positive, got {m}"),
                )
                .into());
            }
            let at_m = pair(at, "--payload-at-m")?;
            let window_s = match &args.payload_window_s {
                Some(w) => {
                    let [a, b] = pair(w, "--payload-window-s")?;
                    if !(b > a) {
                        return Err(
                            ExitError::new(EXIT_USAGE, "--payload-window-s needs T1 > T0").into(),
                        );
                    }
                    (a, b)
                }
                None => default_payload_window()
                    .ok_or_else(|| ExitError::new(EXIT_USAGE, "give --payload-window-s T0,T1"))?,
            };
            Some(Payload {
                mass_kg: m,
                at_m,
                window_s,
            })
        }
        _ => None,
    })
}

/// The identified config validates as check-config validates it, from the output's
/// directory (relative DBC paths).
fn validate_output(text: &str, output: &Path) -> anyhow::Result<()> {
    let out_origin = output.display().to_string();
    GatewayConfig::parse(text, &out_origin)
        .and_then(|c| c.validate(&out_origin))
        .map_err(|e| {
            ExitError::new(
                EXIT_BAD_INPUT,
                format!("the identified config does not validate ({e}); not written"),
            )
        })?;
    Ok(())
}

/// The figures and the summary of `--report` into `dir` (created).
fn write_figures(dir: &Path, id: &Identified) -> anyhow::Result<()> {
    std::fs::create_dir_all(dir)
        .map_err(|e| ExitError::new(EXIT_IO, format!("{}: {e}", dir.display())))?;
    let files = figures::draw(dir, id)
        .map_err(|e| ExitError::new(EXIT_IO, format!("{}: drawing figures: {e}", dir.display())))?;
    std::fs::write(dir.join("identify.md"), summary(id))
        .map_err(|e| ExitError::new(EXIT_IO, format!("{}: {e}", dir.display())))?;
    eprintln!(
        "identify: figures {} in {}",
        files.join(", "),
        dir.display()
    );
    Ok(())
}

/// Run the subcommand; returns the exit code.
pub fn run(args: Args) -> anyhow::Result<u8> {
    let start = std::time::Instant::now();
    if args.output.exists() && !args.force {
        return Err(ExitError::new(
            EXIT_USAGE,
            format!(
                "{} exists: give --force to replace it",
                args.output.display()
            ),
        )
        .into());
    }
    let payload = payload_of(&args)?;
    let (v, base, base_text) = load_base(args.config.as_deref())?;
    let bar = super::progress_bar(
        "identify",
        args.logs
            .iter()
            .filter_map(|p| std::fs::metadata(p).ok())
            .map(|m| m.len())
            .sum(),
    );
    let logs = read_logs(&args.logs, &v, &bar)?;
    bar.set_message("fitting");
    let read_s = start.elapsed().as_secs_f64();
    let opts = Options {
        max_condition: args.max_condition,
        ..Options::default()
    };
    let id = identify(&logs, &base, payload, &opts, |_, _| {})
        .map_err(|e| ExitError::new(EXIT_BAD_INPUT, format!("identify: {e}; no config written")))?;
    bar.finish_and_clear();
    let text = output_text(&base_text, &id, &args, payload.as_ref())?;
    validate_output(&text, &args.output)?;
    write_replacing(&args.output, &text, args.force)?;
    print!("{}", summary(&id));
    if let Some(dir) = &args.report {
        write_figures(dir, &id)?;
    }
    eprintln!(
        "identify: {} logs read in {read_s:.2} s, fit {:.2} s: {}",
        args.logs.len(),
        start.elapsed().as_secs_f64() - read_s,
        args.output.display()
    );
    Ok(EXIT_OK)
}

/// The base config (`--config`, or the embedded default), validated: the validated config,
/// the estimator to start from (the base's or the built-in robot's) and the base's text.
fn load_base(config: Option<&Path>) -> anyhow::Result<(ValidatedConfig, EstimatorConfig, String)> {
    let (raw, origin) = match config {
        Some(p) => (GatewayConfig::load(p), p.display().to_string()),
        None => (
            GatewayConfig::embedded_default(),
            DEFAULT_CONFIG_ORIGIN.to_string(),
        ),
    };
    let raw = raw.map_err(config_error)?;
    let v = raw.validate(&origin).map_err(config_error)?;
    v.warn();
    let base: EstimatorConfig = raw
        .estimator
        .clone()
        .unwrap_or_else(EstimatorConfig::rehab_default);
    let base_text = match config {
        Some(p) => std::fs::read_to_string(p)
            .map_err(|e| ExitError::new(EXIT_IO, format!("{}: {e}", p.display())))?,
        None => DEFAULT_CONFIG_TOML.to_string(),
    };
    Ok((v, base, base_text))
}

/// Every log read as replay reads it: the cycle inputs of each, in order, with the progress
/// on `bar`.
fn read_logs(
    paths: &[PathBuf],
    v: &ValidatedConfig,
    bar: &indicatif::ProgressBar,
) -> anyhow::Result<Vec<Vec<CycleInput>>> {
    let bytes = Arc::new(AtomicU64::new(0));
    let mut logs = Vec::new();
    for path in paths {
        let rows = read_log(path, v, bar, &bytes)?;
        if rows.is_empty() {
            bar.suspend(|| eprintln!("identify: warning: {}: no sensor samples", path.display()));
        }
        logs.push(rows);
    }
    Ok(logs)
}

/// The cycle inputs of the log at `path`, through the gateway core's cycle assembly with the
/// config's interface rule; the bytes read are added to `bytes` for `bar`.
fn read_log(
    path: &Path,
    v: &ValidatedConfig,
    bar: &indicatif::ProgressBar,
    bytes: &Arc<AtomicU64>,
) -> anyhow::Result<Vec<CycleInput>> {
    let never = std::sync::atomic::AtomicBool::new(false);
    let origin = path.display().to_string();
    let file =
        std::fs::File::open(path).map_err(|e| ExitError::new(EXIT_IO, format!("{origin}: {e}")))?;
    let input = BufReader::with_capacity(
        1 << 20,
        super::replay::Counting {
            inner: file,
            bytes: Arc::clone(bytes),
        },
    );
    let mut gw = Gateway::with_estimator(v.params.core(), Recorder::default());
    let res = replay_mapped(
        &mut gw,
        input,
        &origin,
        &mut std::io::sink(),
        (
            ReplayOptions::default(),
            Some(IfaceMap::new(v.sensors_iface, v.gateway_iface)),
            &never,
        ),
        |n| {
            bar.set_position(bytes.load(Ordering::Relaxed));
            bar.set_message(format!("{n} frames"));
        },
    );
    match res {
        Ok(sum) => {
            if let Some(w) = sum
                .ifaces
                .as_ref()
                .and_then(|m| m.warning("identify: ", &origin))
            {
                bar.suspend(|| eprintln!("{w}"));
            }
        }
        Err(e @ ReplayError::Read { .. }) => return Err(super::replay::read_failed(&e).into()),
        Err(ReplayError::Write(e)) => return Err(e.into()),
    }
    Ok(std::mem::take(&mut Recorder::rows_of(&mut gw)))
}

impl Recorder {
    fn rows_of(gw: &mut Gateway<Recorder>) -> Vec<CycleInput> {
        gw.estimator().rows.clone()
    }
}

/// The run's numbers, as printed and in `identify.md`.
pub fn summary(id: &Identified) -> String {
    let mut s = String::new();
    let _ = writeln!(s, "# Identification\n");
    let _ = writeln!(
        s,
        "static poses: {} (with the payload: {}); dynamics rows: {} fitted, {} held out",
        id.poses.0, id.poses.1, id.rows.0, id.rows.1
    );
    if let Some(k) = id.static_condition {
        let _ = writeln!(s, "condition number, static poses: {k:.1}");
    }
    let _ = writeln!(
        s,
        "condition number, dynamics regressor: {:.1}",
        id.condition
    );
    let fmt = |v: &[f64]| {
        v.iter()
            .map(|x| format!("{x:.4}"))
            .collect::<Vec<_>>()
            .join(" / ")
    };
    let _ = writeln!(
        s,
        "residual torque RMS per joint (N·m): {}",
        fmt(&id.residual_rms_nm)
    );
    let _ = writeln!(
        s,
        "cross-validation on the held-out blocks, torque RMS per joint (N·m): {}",
        fmt(&id.validation_rms_nm)
    );
    let _ = writeln!(
        s,
        "\n| parameter | value | ± σ | base | source |\n|---|---|---|---|---|"
    );
    for p in &id.params {
        let (sig, src) = match &p.source {
            Source::Identified { sigma } => (format!("{sigma:.3e}"), "identified".to_string()),
            Source::Kept(why) => ("".into(), format!("kept: {why}")),
        };
        let _ = writeln!(
            s,
            "| {}.{} | {:.6} | {sig} | {:.6} | {src} |",
            p.table, p.key, p.value, p.base
        );
    }
    for n in &id.notes {
        let _ = writeln!(s, "\nnote: {n}");
    }
    s
}

/// Lines of `text` without its `[estimator…]` tables.
fn strip_estimator(text: &str) -> String {
    let mut out = String::new();
    let mut skipping = false;
    for line in text.lines() {
        let t = line.trim_start();
        if t.starts_with('[') {
            let name = t.trim_start_matches('[').trim_start();
            skipping = name.starts_with("estimator");
        }
        if !skipping {
            out.push_str(line);
            out.push('\n');
        }
    }
    out
}

/// The output config's text: the base without its estimator, then the identified one with a
/// comment at every identified or kept value.
fn output_text(
    base_text: &str,
    id: &Identified,
    args: &Args,
    payload: Option<&Payload>,
) -> anyhow::Result<String> {
    let est = toml::to_string(&Wrap {
        estimator: id.config.clone(),
    })
    .map_err(|e| ExitError::new(EXIT_BAD_INPUT, format!("serializing the estimator: {e}")))?;
    let mut s = strip_estimator(base_text);
    let _ = writeln!(
        s,
        "\n# [estimator]: identified by `hodo-gateway identify` from {} ({} static poses, {} with a {}; regressor condition number {:.1}; residual torque RMS {} N·m, held out {} N·m).\n# Values marked `identified` carry their standard error; `kept` ones are the base config's.",
        args.logs.iter().map(|p| p.display().to_string()).collect::<Vec<_>>().join(", "),
        id.poses.0,
        id.poses.1,
        payload.map_or("payload: none".to_string(), |p| format!("known payload {} kg at ({}, {}) m", p.mass_kg, p.at_m[0], p.at_m[1])),
        id.condition,
        id.residual_rms_nm.iter().map(|x| format!("{x:.3}")).collect::<Vec<_>>().join("/"),
        id.validation_rms_nm.iter().map(|x| format!("{x:.3}")).collect::<Vec<_>>().join("/"),
    );
    // Walk the serialized tables, numbering the arrays of tables, and comment the keys.
    let mut table = String::new();
    let mut counts: std::collections::HashMap<String, usize> = Default::default();
    for line in est.lines() {
        let t = line.trim();
        if let Some(name) = t.strip_prefix("[[").and_then(|x| x.strip_suffix("]]")) {
            let c = counts.entry(name.to_string()).or_insert(0);
            *c += 1;
            table = format!("{name}.{c}");
        } else if let Some(name) = t.strip_prefix('[').and_then(|x| x.strip_suffix(']')) {
            // A sub-table of the last array element (estimator.joints.motor_encoder).
            let mut numbered = name.to_string();
            for (arr, c) in &counts {
                if let Some(rest) = name.strip_prefix(arr.as_str()) {
                    if rest.starts_with('.') {
                        numbered = format!("{arr}.{c}{rest}");
                    }
                }
            }
            table = numbered;
        }
        let key = t.split('=').next().unwrap_or("").trim();
        let comments: Vec<String> = id
            .params
            .iter()
            .filter(|p| p.table == table && (p.key == key || p.key.starts_with(&format!("{key}."))))
            .map(|p| {
                let axis = p
                    .key
                    .strip_prefix(&format!("{key}."))
                    .map(|a| format!("{a}: "))
                    .unwrap_or_default();
                match &p.source {
                    Source::Identified { sigma } => {
                        format!("{axis}identified {:.6} ± {:.2e}", p.value, sigma)
                    }
                    Source::Kept(why) => format!("{axis}kept from the base ({why})"),
                }
            })
            .collect();
        s.push_str(line);
        if !comments.is_empty() && !key.is_empty() && t.contains('=') {
            s.push_str("  # ");
            s.push_str(&comments.join("; "));
        }
        s.push('\n');
    }
    Ok(s)
}

#[derive(serde::Serialize)]
struct Wrap {
    estimator: EstimatorConfig,
}

/// Write `text` to `path` through a temporary file beside it; refuse to replace without `force`.
fn write_replacing(path: &Path, text: &str, force: bool) -> anyhow::Result<()> {
    if path.exists() && !force {
        return Err(ExitError::new(
            EXIT_USAGE,
            format!("{} exists: give --force to replace it", path.display()),
        )
        .into());
    }
    let file = path
        .file_name()
        .map(|f| f.to_string_lossy().into_owned())
        .unwrap_or_else(|| "identify".into());
    let tmp = path.with_file_name(format!(".{file}.tmp-{}", std::process::id()));
    std::fs::write(&tmp, text).map_err(|e| {
        let _ = std::fs::remove_file(&tmp);
        ExitError::new(EXIT_IO, format!("writing {}: {e}", tmp.display()))
    })?;
    std::fs::rename(&tmp, path).map_err(|e| {
        let _ = std::fs::remove_file(&tmp);
        ExitError::new(
            EXIT_IO,
            format!("renaming {} to {}: {e}", tmp.display(), path.display()),
        )
    })?;
    Ok(())
}

mod figures;
