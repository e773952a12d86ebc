//! `hodo-gateway demo [--duration SECS] [--seed N] [--iface auto|in-process|IFACE] [--speed X]`:
//! the simulated robot (scenario `case2`, the paper's human-in-the-loop case) and the gateway,
//! with no hardware and no files. Prints every 100th cycle's `Joint2_Estimates` candump-style with
//! its decoded signals, then a table of RMS errors of the joint-acceleration estimates against the
//! simulator's ground truth, for joint 2 and over all joints, after an initial transient of 1 s.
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
use hodo_gateway::config::{load_validated, ValidatedConfig};
use hodo_gateway::runtime::live::{self, Control, LiveOptions};
use hodo_inspect::cantools::Renderer;
use std::io::Write;
use std::path::PathBuf;
use vcan_sim::{Scenario, SimOptions, Simulator, TruthSample};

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
    /// Gateway config; the embedded default when omitted.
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

const ESTIMATES: [(&str, &str); 5] = [
    ("HODO (filtered)", "HodoAccel"),
    ("HODO (raw)", "HodoAccelRaw"),
    ("SOSML", "SosmlAccel"),
    ("momentum observer", "MomentumAccel"),
    ("accelerometers", "AccelerometerAccel"),
];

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
    fn rms(&self) -> f64 {
        if self.n == 0 {
            f64::NAN
        } else {
            (self.sum_sq / self.n as f64).sqrt()
        }
    }
}

/// Collects the decoded estimate frames (per joint, per estimate, in cycle order) and prints
/// every `every`-th Joint2_Estimates frame.
struct Collector<'a> {
    /// The gateway database's cantools text.
    text: Renderer<'a>,
    est_msgs: Vec<Option<&'a Message>>,
    n: usize,
    every: u64,
    est: Vec<Vec<[f64; 5]>>,
    valid: Vec<Vec<[bool; 5]>>,
    printed_cycle: u64,
}

impl<'a> Collector<'a> {
    fn new(v: &'a ValidatedConfig, n: usize, every: u64) -> Self {
        let gdb = &v.gateway_db;
        let est_msgs = v
            .config
            .roles
            .joints
            .iter()
            .map(|r| gdb.message_by_name(&r.estimates))
            .collect();
        Self {
            text: Renderer::for_database(gdb),
            est_msgs,
            n,
            every,
            est: vec![Vec::new(); n],
            valid: vec![Vec::new(); n],
            printed_cycle: 0,
        }
    }

    fn handle(&mut self, o: &TimedFrame, out: &mut dyn Write) -> std::io::Result<()> {
        for (j, m) in self.est_msgs.iter().enumerate().take(self.n) {
            let Some(m) = m else { continue };
            if o.frame.id() != m.id {
                continue;
            }
            let mut vals = [f64::NAN; 5];
            let mut ok = [false; 5];
            for (k, (_, sig)) in ESTIMATES.iter().enumerate() {
                if let Some(s) = m.signal(sig) {
                    vals[k] = m
                        .decode_signal(&o.frame, s)
                        .ok()
                        .flatten()
                        .unwrap_or(f64::NAN);
                }
                let vname = match *sig {
                    "HodoAccel" | "HodoAccelRaw" => "HodoValid",
                    "SosmlAccel" => "SosmlValid",
                    "MomentumAccel" => "MomentumValid",
                    _ => "AccelerometerValid",
                };
                ok[k] = m
                    .signal(vname)
                    .and_then(|s| m.decode_signal(&o.frame, s).ok().flatten())
                    == Some(1.0);
            }
            self.est[j].push(vals);
            self.valid[j].push(ok);
            if j == 1 {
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
    if !(args.duration > 0.0 && args.duration <= 3600.0) {
        return Err(ExitError::new(super::EXIT_USAGE, "--duration must be in (0, 3600] s").into());
    }
    if !(args.speed > 0.0 && args.speed <= 10.0) {
        return Err(ExitError::new(super::EXIT_USAGE, "--speed must be in (0, 10]").into());
    }
    let mode = choose_mode(&args)?;
    let mut v = load_validated(args.config.as_deref()).map_err(config_error)?;
    if let Mode::Iface(i) = mode {
        let mut cfg = v.config.clone();
        cfg.interfaces.sensors = i.as_str().to_string();
        cfg.interfaces.gateway = i.as_str().to_string();
        // The bus runs `speed` times real time: the gateway's wall-clock cycle timing (cycle
        // assembly, bounded wait, watchdog) scales with it; the estimators' dt does not.
        let scale = |x: u64| ((x as f64 / args.speed).round() as u64).max(1);
        cfg.cycle.sample_period_us = scale(cfg.cycle.sample_period_us);
        cfg.cycle.bounded_wait_us = scale(cfg.cycle.bounded_wait_us);
        cfg.cycle.stale_timeout_ms = scale(cfg.cycle.stale_timeout_ms);
        v = cfg.validate(&v.origin).map_err(config_error)?;
    }
    let params = v.params.clone();
    let scenario = Scenario::builtin(&args.scenario)
        .map_err(|e| ExitError::new(EXIT_BAD_INPUT, e.to_string()))?;
    let sim_opts = SimOptions {
        sensor_iface: v.sensors_iface,
        gateway_iface: v.gateway_iface,
        ..SimOptions::default()
    };
    let mut sim = Simulator::with_options(&scenario, args.seed, sim_opts)
        .map_err(|e| ExitError::new(EXIT_BAD_INPUT, e.to_string()))?;
    let mut gw = Gateway::new(&params);
    let n = params.core.joints.min(sim.joints());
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
    writeln!(
        out,
        "demo: scenario `{}` ({}), seed {}, {} s simulated {where_}; every {}th Joint2_Estimates frame:",
        scenario.name, scenario.description, args.seed, args.duration, args.every
    )?;

    let mut col = Collector::new(&v, n, args.every);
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
    report(&mut out, &gw, &truths, &col, args.duration)?;
    Ok(EXIT_OK)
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
    let rcvbuf = v.config.realtime.rcvbuf_bytes;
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
            "gateway (live): send errors {}, interface-down events {}, deadline overruns {}, frames without kernel timestamp {untimestamped}",
            summary.send_errors, summary.down_events, summary.overruns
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
    let mut joint2 = [Acc::default(); 5];
    let mut all = [Acc::default(); 5];
    let mut invalid = [0u64; 5];
    for (i, t) in truths.iter().enumerate() {
        if t.t_s < TRANSIENT_S {
            continue;
        }
        for j in 0..n {
            let (Some(e), Some(ok)) = (col.est[j].get(i), col.valid[j].get(i)) else {
                continue;
            };
            for k in 0..5 {
                if !ok[k] || !e[k].is_finite() {
                    invalid[k] += 1;
                    continue;
                }
                let err = e[k] - t.ddq[j];
                all[k].add(err);
                if j == 1 {
                    joint2[k].add(err);
                }
            }
        }
    }
    let rms_truth2 = {
        let mut a = Acc::default();
        for t in truths.iter().filter(|t| t.t_s >= TRANSIENT_S) {
            a.add(t.ddq[1]);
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
        "estimate", "joint 2", "all joints", "invalid samples"
    )?;
    for (k, (name, _)) in ESTIMATES.iter().enumerate() {
        writeln!(
            out,
            "{:<20} {:>12.4} {:>12.4} {:>14}",
            name,
            joint2[k].rms(),
            all[k].rms(),
            invalid[k]
        )?;
    }
    writeln!(out, "(RMS of the true joint-2 acceleration in the window: {rms_truth2:.4} rad/s^2; filtered estimates include the 50 Hz Butterworth's lag)")?;
    out.flush()
}
