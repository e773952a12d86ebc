//! `hodo-gateway demo [--scenario X] [--duration SECS] [--seed N] [--iface auto|in-process|IFACE] [--speed X]`:
//! the simulated robot (default scenario `case2`, the paper's human-in-the-loop case) and the
//! gateway, with no hardware and no files. Prints every 100th cycle's `Joint2_Estimates` (joint 1
//! on the single-joint robot) candump-style with its decoded signals, then a table of RMS errors
//! of the joint-acceleration estimates against the simulator's ground truth, for that joint and
//! over all joints, after an initial transient of 1 s; for the scenarios with an external force
//! (S. Lichiardopol, N. van de Wouw, H. Nijmeijer, "Robust disturbance estimation for human–robotic
//! comanipulation" (John Wiley & Sons, 2013)), also the RMS errors of the force estimates.
//!
//! Each scenario knows its robot ([`scenario_config`]): the 3-link rehabilitation robot runs on
//! the embedded default config (`load3*`: `config/load3.toml`, embedded, the robust estimator
//! as its own closed loop, as `tests/integration/force_load3.rs` runs it), the 2-link arm of Lichiardopol et
//! al. on `config/comanip.toml` (embedded), the single joint of the HODO paper's Sec. IV on the
//! default config reduced to one joint with `EstimatorConfig::single_joint_sec4`. A `--config`
//! whose robot (joint count and link lengths) is not the scenario's is refused, naming the one that
//! fits. When the config enables the assist, the simulator applies the gateway's `AssistCommand`
//! and sends the operator's enable, so the loop is closed in-process.
//!
//! Two modes, chosen by `--iface` (default `auto`):
//! - **in-process** (`in-process`, or `auto` when the kernel has no `vcan0`): the simulator's frames
//!   are fed straight to the sans-IO core, with the simulator's own bus timestamps; as fast as the
//!   machine goes. This is the README's "main job on an embedded default".
//! - **on a SocketCAN interface** (`auto` when `vcan0` exists and is up, or a name): the simulator
//!   sends its sensor frames on the interface in real time (one sample every `1 ms / speed`), the
//!   gateway runs its live loop ([`hodo_gateway::runtime::live`]) on the same interface, and the
//!   demo reads the estimate frames back from the bus, through the kernel. Sensors and estimates
//!   share the one interface (their IDs are distinct). The gateway's estimates are aligned to the
//!   truth by cycle index, as in-process; lost cycles are reported.

use super::{config_error, ExitError, EXIT_BAD_INPUT, EXIT_IO, EXIT_OK};
use hodo_bus::socketcan::{iface_is_up, SocketCanBus};
use hodo_bus::{Bus, BusEvent};
use hodo_can::candump::format_line;
use hodo_can::dbc::Message;
use hodo_can::frame::{IfaceName, TimedFrame};
use hodo_core::drive::{feed_frame, flush_cycles};
use hodo_core::Gateway;
use hodo_force::LoadGravity;
use hodo_gateway::config::{GatewayConfig, ValidatedConfig};
use hodo_gateway::runtime::live::{self, Control, LiveOptions};
use hodo_inspect::cantools::Renderer;
use std::io::Write;
use std::path::PathBuf;
use vcan_sim::{Scenario, SimOptions, Simulator, TruthSample};

mod robots;
use robots::check_robot;
pub use robots::scenario_config;

/// Arguments.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Simulated seconds.
    #[arg(long, default_value_t = 5.0)]
    pub duration: f64,
    /// Seed of the simulator's noise.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Scenario (see `vcan-sim --list`).
    #[arg(long, default_value = "case2")]
    pub scenario: String,
    /// Print every N-th cycle of Joint2_Estimates (0: none).
    #[arg(long, default_value_t = 100)]
    pub every: u64,
    /// Gateway config; the one that fits the scenario's robot when omitted.
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Where sim and gateway meet: `auto` (vcan0 if the kernel has it and it is up, else
    /// in-process), `in-process`, or a SocketCAN interface name (e.g. `vcan0`).
    #[arg(long, default_value = "auto")]
    pub iface: String,
    /// On an interface: real-time pacing factor (1 = 1 kHz; 0.1 = 100 Hz for slow machines and
    /// VMs). Frames and their sample counters are unchanged; the gateway's cycle timing
    /// (`cycle.sample_period_us`, `bounded_wait_us`, `stale_timeout_ms`) is divided by it.
    #[arg(long, default_value_t = 1.0)]
    pub speed: f64,
}

/// Transient excluded from the RMS table (s).
pub const TRANSIENT_S: f64 = 1.0;

/// Shortest statistics window after the transient (s): 1000 samples at 1 kHz.
pub const MIN_WINDOW_S: f64 = 1.0;

/// Rows of the table: name, signal, validity signal.
const ESTIMATES: [(&str, &str, &str); NEST] = [
    ("HODO (filtered)", "HodoAccel", "HodoValid"),
    ("HODO (raw)", "HodoAccelRaw", "HodoValid"),
    ("SOSML", "SosmlAccel", "SosmlValid"),
    ("momentum observer", "MomentumAccel", "MomentumValid"),
    ("accelerometers", "AccelerometerAccel", "AccelerometerValid"),
    ("fused", "FusedAccel", "FusedValid"),
];
const NEST: usize = 6;

/// Force rows: name, x, y, validity signal of `InteractionForce`.
const FORCES: [(&str, &str, &str, &str); NFORCE] = [
    ("robust (paper 002)", "Fx", "Fy", "ForceValid"),
    ("NDOB (nominal load)", "NdobFx", "NdobFy", "NdobForceValid"),
    ("GM observer", "GmFx", "GmFy", "GmForceValid"),
];
const NFORCE: usize = 3;

/// "1st", "2nd", "3rd", "4th", …, "11th", "12th", "13th", "21st".
fn ordinal(n: u64) -> String {
    let suffix = match (n % 10, n % 100) {
        (_, 11..=13) => "th",
        (1, _) => "st",
        (2, _) => "nd",
        (3, _) => "rd",
        _ => "th",
    };
    format!("{n}{suffix}")
}

#[derive(Default, Clone, Copy)]
struct Acc {
    sum_sq: f64,
    n: u64,
}

impl Acc {
    fn add(&mut self, e: f64) {
        self.sum_sq += e * e;
        self.n += 1;
    }
    fn rms(&self) -> Option<f64> {
        let r = (self.sum_sq / self.n as f64).sqrt();
        (self.n > 0 && r.is_finite()).then_some(r)
    }
}

/// An RMS cell: the value, or `-` when no sample was valid.
fn cell(r: Option<f64>) -> String {
    r.map_or_else(|| "-".to_string(), |x| format!("{x:.4}"))
}

/// Collects the decoded estimate frames (per joint, per estimate, in cycle order) and prints
/// every `every`-th Joint2_Estimates frame.
struct Collector<'a> {
    /// The gateway database's cantools text.
    text: Renderer<'a>,
    est_msgs: Vec<Option<&'a Message>>,
    force_msg: Option<&'a Message>,
    n: usize,
    /// The joint whose frames are printed (joint 2, or joint 1 of a single joint).
    shown: usize,
    every: u64,
    est: Vec<Vec<[f64; NEST]>>,
    valid: Vec<Vec<[bool; NEST]>>,
    /// Per cycle and row of [`FORCES`]: the force, or `None` when not valid.
    force: Vec<[Option<[f64; 2]>; NFORCE]>,
    printed_cycle: u64,
}

impl<'a> Collector<'a> {
    fn new(v: &'a ValidatedConfig, n: usize, every: u64) -> Self {
        let gdb = &v.gateway_db;
        let est_msgs = v
            .roles
            .joints
            .iter()
            .map(|r| gdb.message_by_name(&r.estimates))
            .collect();
        Self {
            text: Renderer::for_database(gdb),
            est_msgs,
            force_msg: gdb.message_by_name(&v.roles.interaction_force),
            n,
            shown: n.min(2).saturating_sub(1),
            every,
            force: Vec::new(),
            est: vec![Vec::new(); n],
            valid: vec![Vec::new(); n],
            printed_cycle: 0,
        }
    }

    fn handle(&mut self, o: &TimedFrame, out: &mut dyn Write) -> std::io::Result<()> {
        if let Some(m) = self.force_msg.filter(|m| m.id == o.frame.id()) {
            let get = |name: &str| {
                m.signal(name)
                    .and_then(|s| m.decode_signal(&o.frame, s).ok().flatten())
            };
            let mut row = [None; NFORCE];
            for (r, (_, x, y, valid)) in row.iter_mut().zip(FORCES) {
                if get(valid) == Some(1.0) {
                    if let (Some(x), Some(y)) = (get(x), get(y)) {
                        *r = Some([x, y]);
                    }
                }
            }
            self.force.push(row);
        }
        for (j, m) in self.est_msgs.iter().enumerate().take(self.n) {
            let Some(m) = m else { continue };
            if o.frame.id() != m.id {
                continue;
            }
            let mut vals = [f64::NAN; NEST];
            let mut ok = [false; NEST];
            for (k, (_, sig, vname)) in ESTIMATES.iter().enumerate() {
                if let Some(s) = m.signal(sig) {
                    vals[k] = m
                        .decode_signal(&o.frame, s)
                        .ok()
                        .flatten()
                        .unwrap_or(f64::NAN);
                }
                ok[k] = m
                    .signal(vname)
                    .and_then(|s| m.decode_signal(&o.frame, s).ok().flatten())
                    == Some(1.0);
            }
            self.est[j].push(vals);
            self.valid[j].push(ok);
            if j == self.shown {
                if self.every > 0 && self.printed_cycle % self.every == 0 {
                    let mut line = Vec::new();
                    format_line(&mut line, o);
                    let mut dec = String::new();
                    let _ = self.text.fmt_cantools(&o.frame, false, &mut dec);
                    writeln!(out, "{} ::{dec}", String::from_utf8_lossy(&line))?;
                }
                self.printed_cycle += 1;
            }
        }
        Ok(())
    }
}

/// Where the simulator and the gateway meet.
enum Mode {
    InProcess,
    Iface(IfaceName),
}

fn choose_mode(args: &Args) -> Result<Mode, ExitError> {
    match args.iface.as_str() {
        "in-process" => Ok(Mode::InProcess),
        "auto" => Ok(match IfaceName::new("vcan0") {
            Some(vcan0) if iface_is_up(&vcan0) => Mode::Iface(vcan0),
            _ => Mode::InProcess,
        }),
        name => {
            let i = IfaceName::new(name).ok_or_else(|| {
                ExitError::new(
                    super::EXIT_USAGE,
                    format!("--iface: `{name}` is not an interface name"),
                )
            })?;
            if !iface_is_up(&i) {
                return Err(ExitError::new(
                    EXIT_IO,
                    format!("interface {name} does not exist or is down (for a virtual one: `ip link add dev {name} type vcan && ip link set {name} mtu 72 up`)"),
                ));
            }
            Ok(Mode::Iface(i))
        }
    }
}

/// Run the subcommand; returns the exit code.
pub fn run(args: Args) -> anyhow::Result<u8> {
    check_durations(&args)?;
    let scenario = Scenario::builtin(&args.scenario)
        .map_err(|e| ExitError::new(EXIT_BAD_INPUT, e.to_string()))?;
    let mode = choose_mode(&args)?;
    let v = demo_config(&args, &scenario, &mode)?;
    let params = v.params.clone();
    // With the assist enabled, the simulator applies the gateway's AssistCommand and the operator
    // holds the enable: the loop is closed through the demo.
    let assist = params.force().assist.enabled();
    let sim_opts = SimOptions {
        sensor_iface: v.sensors_iface,
        gateway_iface: v.gateway_iface,
        assist,
        operator_enable: assist,
        ..SimOptions::default()
    };
    let mut sim = Simulator::with_options(&scenario, args.seed, sim_opts)
        .map_err(|e| ExitError::new(EXIT_BAD_INPUT, e.to_string()))?;
    let mut gw = Gateway::new(&params);
    let n = params.core().joints.min(sim.joints());
    let samples = (args.duration * 1000.0).round() as u64;

    let mut out = std::io::LineWriter::new(super::StdoutWriter::new());
    let where_ = match mode {
        Mode::InProcess if args.iface == "auto" => "in-process (no vcan0 here)".to_string(),
        Mode::InProcess => "in-process".to_string(),
        Mode::Iface(i) => format!(
            "on {i} through the kernel, live, at {}× real time",
            args.speed
        ),
    };
    let mut col = Collector::new(&v, n, args.every);
    let shown = v
        .roles
        .joints
        .get(col.shown)
        .map_or("estimates", |r| r.estimates.as_str());
    let frames = match args.every {
        0 => format!("no {shown} frames printed (--every 0)"),
        1 => format!("every {shown} frame:"),
        k => format!("every {} {shown} frame:", ordinal(k)),
    };
    writeln!(
        out,
        "demo: scenario `{}` ({}), seed {}, {} s simulated {where_}, config: {}{}; {frames}",
        scenario.name,
        scenario.description,
        args.seed,
        args.duration,
        v.origin,
        if assist { ", assist loop closed" } else { "" },
    )?;

    let mut truths = Vec::with_capacity(samples as usize);
    match mode {
        Mode::InProcess => {
            run_in_process(&mut sim, &mut gw, samples, &mut truths, &mut col, &mut out)?
        }
        Mode::Iface(_) => run_on_iface(
            &v,
            &mut sim,
            &mut gw,
            samples,
            args.speed,
            &mut truths,
            &mut col,
            &mut out,
        )?,
    }
    let (robust_gravity, first_row) = force_rows(&params);
    report(
        &mut out,
        &gw,
        &truths,
        &col,
        args.duration,
        robust_gravity,
        first_row,
    )?;
    Ok(EXIT_OK)
}

/// `--duration` and `--speed` in range, and long enough for the statistics.
fn check_durations(args: &Args) -> anyhow::Result<()> {
    if !(args.duration > 0.0 && args.duration <= 3600.0) {
        return Err(ExitError::new(super::EXIT_USAGE, "--duration must be in (0, 3600] s").into());
    }
    if !(args.speed > 0.0 && args.speed <= 10.0) {
        return Err(ExitError::new(super::EXIT_USAGE, "--speed must be in (0, 10]").into());
    }
    if args.duration < TRANSIENT_S + MIN_WINDOW_S {
        return Err(ExitError::new(
            super::EXIT_USAGE,
            format!(
                "--duration {}: the statistics start after the {TRANSIENT_S} s transient of the observers and the filter, and need at least {MIN_WINDOW_S} s after it; use --duration {} or more",
                args.duration,
                TRANSIENT_S + MIN_WINDOW_S
            ),
        )
        .into());
    }
    Ok(())
}

/// The config the demo runs (`--config` or the one that fits the scenario), validated, checked
/// against the scenario's robot and, on an interface, with the cycle timing scaled to `--speed`.
fn demo_config(args: &Args, scenario: &Scenario, mode: &Mode) -> anyhow::Result<ValidatedConfig> {
    let (fitting, fitting_name) = scenario_config(scenario).map_err(config_error)?;
    let (raw, origin) = match args.config.as_deref() {
        Some(path) => (
            GatewayConfig::load(path).map_err(config_error)?,
            path.display().to_string(),
        ),
        None => (fitting, fitting_name.to_string()),
    };
    let mut v = raw.validate(&origin).map_err(config_error)?;
    v.warn();
    if let Err(why) = check_robot(&v, scenario) {
        return Err(ExitError::new(
            EXIT_BAD_INPUT,
            format!(
                "{}: {why}; the config that fits is {fitting_name} (omit --config to use it)",
                v.origin
            ),
        )
        .into());
    }
    if let Mode::Iface(i) = mode {
        let mut cfg = raw.clone();
        cfg.interfaces.sensors = i.as_str().to_string();
        cfg.interfaces.gateway = i.as_str().to_string();
        // The bus runs `speed` times real time: the gateway's wall-clock cycle timing (cycle
        // assembly, bounded wait, watchdog) scales with it; the estimators' dt does not.
        let scale = |x: u64| ((x as f64 / args.speed).round() as u64).max(1);
        cfg.cycle.sample_period_us = scale(cfg.cycle.sample_period_us);
        cfg.cycle.speed = args.speed;
        cfg.cycle.bounded_wait_us = scale(cfg.cycle.bounded_wait_us);
        cfg.cycle.stale_timeout_ms = scale(cfg.cycle.stale_timeout_ms);
        v = cfg.validate(&v.origin).map_err(config_error)?;
    }
    Ok(v)
}

/// What the robust row's truth includes (the load's weight with `LoadGravity::InEstimate`) and
/// the name of the first force row.
fn force_rows(params: &hodo_core::GatewayParams) -> ([f64; 2], &'static str) {
    // The robust estimate holds the load's weight (`LoadGravity::InEstimate`: `F̂_E → F_E + m
    // g_vec`), so its row is compared with that; with the weight in the model, with `F_E`.
    let r = &params.force().robust;
    let robust_gravity = match r.load_gravity() {
        LoadGravity::InEstimate => r.model().gravity(),
        LoadGravity::InModel => [0.0, 0.0],
    };
    // With the admittance law the first row is that law's observer (its force also includes
    // the load's weight).
    let first_row = if params.force().admittance.is_some() {
        "admittance observer"
    } else {
        FORCES[0].0
    };
    (robust_gravity, first_row)
}

/// Simulator frames straight into the core, in bus-time order; outputs go back to the simulator
/// (assist commands) and to the collector.
fn run_in_process(
    sim: &mut Simulator,
    gw: &mut Gateway,
    samples: u64,
    truths: &mut Vec<TruthSample>,
    col: &mut Collector<'_>,
    out: &mut dyn Write,
) -> anyhow::Result<()> {
    let mut frames = Vec::new();
    let mut outputs = Vec::new();
    for _ in 0..samples {
        frames.clear();
        truths.push(sim.step(&mut frames));
        frames.sort_by_key(|f| f.time);
        for f in &frames {
            feed_frame(gw, f, |o| outputs.push(o));
        }
        for o in outputs.drain(..) {
            sim.handle_frame(&o);
            col.handle(&o, out)?;
        }
    }
    flush_cycles(gw, |o| outputs.push(o));
    for o in outputs.drain(..) {
        col.handle(&o, out)?;
    }
    Ok(())
}

/// The simulator paced on the interface (absolute deadlines, drift-free), the gateway's live loop
/// on its own sockets, and the collector reading the estimates back from the bus. One
/// current-thread runtime runs both; the gateway is shut down 200 ms (bus time) after the last
/// sample so its last estimates get out.
#[allow(clippy::too_many_arguments)]
fn run_on_iface(
    v: &ValidatedConfig,
    sim: &mut Simulator,
    gw: &mut Gateway,
    samples: u64,
    speed: f64,
    truths: &mut Vec<TruthSample>,
    col: &mut Collector<'_>,
    out: &mut dyn Write,
) -> anyhow::Result<()> {
    let rcvbuf = v.realtime.rcvbuf_bytes;
    let ifaces = [v.sensors_iface, v.gateway_iface];
    let open_err = |e| ExitError::new(EXIT_IO, format!("cannot open CAN interface: {e}"));
    let runtime = tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()?;
    runtime.block_on(async {
        let mut gw_bus = SocketCanBus::open(&ifaces, rcvbuf).map_err(open_err)?;
        let mut sim_bus = SocketCanBus::open(&ifaces, rcvbuf).map_err(open_err)?;
        let (tx, mut rx) = tokio::sync::mpsc::channel::<Control>(2);
        let opts = LiveOptions { stats_interval: None, ..LiveOptions::default() };
        let gateway = async {
            let summary = live::run(gw, &mut gw_bus, &opts, &mut rx).await;
            (summary, gw_bus.untimestamped)
        };
        let simulator = async {
            let period = std::time::Duration::from_secs_f64(1e-3 / speed);
            let start = tokio::time::Instant::now();
            let mut frames = Vec::new();
            let mut k = 0u64;
            let mut send_errors = 0u64;
            let mut late = 0u64;
            let end = |k: u64| start + period * u32::try_from(k).unwrap_or(u32::MAX);
            let grace = std::time::Duration::from_millis(200);
            loop {
                let due = end(k);
                tokio::select! {
                    biased;
                    ev = sim_bus.recv() => match ev {
                        BusEvent::Frame(o) => {
                            sim.handle_frame(&o);
                            col.handle(&o, out)?;
                        }
                        BusEvent::Down(i) => tracing::warn!("demo: {i} went down"),
                        BusEvent::Up(_) => {}
                        BusEvent::Closed => break,
                    },
                    _ = tokio::time::sleep_until(due), if k < samples => {
                        if tokio::time::Instant::now() > due + period {
                            late += 1;
                        }
                        frames.clear();
                        truths.push(sim.step(&mut frames));
                        frames.sort_by_key(|f| f.time);
                        for f in &frames {
                            if sim_bus.send(f).is_err() {
                                send_errors += 1;
                            }
                        }
                        k += 1;
                    },
                    _ = tokio::time::sleep_until(end(samples) + grace), if k >= samples => break,
                }
            }
            let _ = tx.send(Control::Shutdown).await;
            if send_errors > 0 || late > 0 {
                writeln!(out, "demo: simulator: {send_errors} frames not sent, {late} samples paced late (try a lower --speed)")?;
            }
            Ok::<(), anyhow::Error>(())
        };
        let ((summary, untimestamped), sim_result) = tokio::join!(gateway, simulator);
        sim_result?;
        writeln!(
            out,
            "gateway (live): send errors {}, interface-down events {}, deadline overruns {}, frames without kernel timestamp {untimestamped}, frames read after their deadline {}",
            summary.send_errors, summary.down_events, summary.overruns, summary.read_after_deadline
        )?;
        Ok::<(), anyhow::Error>(())
    })
}

/// The stats lines and the RMS table. Cycle i of the gateway is sample i of the simulator.
fn report(
    out: &mut dyn Write,
    gw: &Gateway,
    truths: &[TruthSample],
    col: &Collector<'_>,
    duration: f64,
    robust_gravity: [f64; 2],
    first_row: &str,
) -> std::io::Result<()> {
    let n = col.n;
    let samples = truths.len();
    writeln!(out)?;
    writeln!(out, "gateway: {}", gw.stats())?;
    writeln!(out, "gateway: cycle latency {}", gw.latency())?;
    let cycles = col.est.first().map_or(0, Vec::len);
    if cycles != samples {
        writeln!(
            out,
            "note: {cycles} cycles for {samples} samples; estimates are aligned by cycle index"
        )?;
    }
    let shown = col.shown;
    let mut joint2 = [Acc::default(); NEST];
    let mut all = [Acc::default(); NEST];
    let mut invalid = [0u64; NEST];
    for (i, t) in truths.iter().enumerate() {
        if t.t_s < TRANSIENT_S {
            continue;
        }
        for j in 0..n {
            let (Some(e), Some(ok)) = (col.est[j].get(i), col.valid[j].get(i)) else {
                continue;
            };
            for k in 0..NEST {
                if !ok[k] || !e[k].is_finite() {
                    invalid[k] += 1;
                    continue;
                }
                let err = e[k] - t.ddq[j];
                all[k].add(err);
                if j == shown {
                    joint2[k].add(err);
                }
            }
        }
    }
    let rms_truth2 = {
        let mut a = Acc::default();
        for t in truths.iter().filter(|t| t.t_s >= TRANSIENT_S) {
            a.add(t.ddq[shown]);
        }
        a.rms()
    };
    writeln!(
        out,
        "RMS error of the joint acceleration estimates vs. ground truth (rad/s^2), window t >= {TRANSIENT_S} s .. {duration} s, {n} joints:"
    )?;
    writeln!(
        out,
        "{:<20} {:>12} {:>12} {:>14}",
        "estimate",
        format!("joint {}", shown + 1),
        "all joints",
        "invalid samples"
    )?;
    for (k, (name, _, _)) in ESTIMATES.iter().enumerate() {
        writeln!(
            out,
            "{:<20} {:>12} {:>12} {:>14}",
            name,
            cell(joint2[k].rms()),
            cell(all[k].rms()),
            invalid[k]
        )?;
    }
    writeln!(out, "(RMS of the true joint-{} acceleration in the window: {} rad/s^2; filtered estimates include the 50 Hz Butterworth's lag; `fused` has its own, shorter one; `-`: no valid sample)", shown + 1, cell(rms_truth2))?;
    if truths.iter().any(|t| t.force_n != [0.0, 0.0]) {
        force_table(out, truths, col, duration, robust_gravity, first_row)?;
    }
    out.flush()
}

/// RMS of `|F̂ − F|` (N) of each force estimate against the simulator's external force `F`;
/// the first row (named `first_row`: the robust estimator's, or the admittance observer's)
/// against `F + m g_vec` with `g_vec = robust_gravity` (what it estimates: the external force
/// including the load's weight; zero without gravity in the plane). Cycle `i` of the force
/// frames is sample `i`.
fn force_table(
    out: &mut dyn Write,
    truths: &[TruthSample],
    col: &Collector<'_>,
    duration: f64,
    robust_gravity: [f64; 2],
    first_row: &str,
) -> std::io::Result<()> {
    let with_weight = robust_gravity != [0.0, 0.0];
    let mut acc = [Acc::default(); NFORCE];
    let mut invalid = [0u64; NFORCE];
    let mut truth = Acc::default();
    for (t, f) in truths.iter().zip(&col.force) {
        if t.t_s < TRANSIENT_S {
            continue;
        }
        truth.add(t.force_n[0].hypot(t.force_n[1]));
        for k in 0..NFORCE {
            let mut r = t.force_n;
            if k == 0 {
                r[0] += t.mass_kg * robust_gravity[0];
                r[1] += t.mass_kg * robust_gravity[1];
            }
            match f[k] {
                Some([x, y]) => acc[k].add((x - r[0]).hypot(y - r[1])),
                None => invalid[k] += 1,
            }
        }
    }
    writeln!(
        out,
        "RMS error |F_est - F| of the end-effector force estimates (N), window t >= {TRANSIENT_S} s .. {duration} s:"
    )?;
    writeln!(
        out,
        "{:<20} {:>12} {:>14}",
        "estimate", "|F| error", "invalid samples"
    )?;
    for (k, (name, _, _, _)) in FORCES.iter().enumerate() {
        let name = if k == 0 { first_row } else { name };
        writeln!(
            out,
            "{:<20} {:>12} {:>14}",
            name,
            cell(acc[k].rms()),
            invalid[k]
        )?;
    }
    if with_weight {
        if first_row == FORCES[0].0 {
            writeln!(
                out,
                "(the robust estimate includes the load's weight, force.robust.load_gravity = \"in_estimate\": its row is |F_est - (F + m g)|)"
            )?;
        } else {
            writeln!(
                out,
                "(the {first_row}'s force is the human's plus the calibrated load weight m^ g: its row is |F_est - (F + m g)|)"
            )?;
        }
    }
    writeln!(
        out,
        "(RMS of the true |F|: {} N; the robust force is valid only while the assist loop is closed; the NDOB's error holds its nominal-mass error, force.ndob.nominal_load_kg)",
        cell(truth.rms())
    )
}
