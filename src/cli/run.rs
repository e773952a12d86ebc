//! `hodo-gateway run [--config FILE] [--iface-sensors IF] [--iface-gateway IF]`: the gateway live
//! on SocketCAN. SIGINT/SIGTERM: flush, print the final counters, exit 0. SIGUSR1: print the
//! counters. Real-time options that are configured but not permitted: exit 5.

use super::{config_error, ExitError, EXIT_IO, EXIT_OK, EXIT_RUNTIME, EXIT_USAGE};
use hodo_bus::socketcan::SocketCanBus;
use hodo_core::Gateway;
use hodo_gateway::config::{GatewayConfig, DEFAULT_CONFIG_ORIGIN};
use hodo_gateway::runtime::live::{self, Control, LiveOptions};
use hodo_gateway::runtime::rt;
use std::path::PathBuf;

/// Arguments.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Gateway config (TOML); the embedded default (vcan0) when omitted.
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Override `interfaces.sensors`.
    #[arg(long, value_name = "IF")]
    pub iface_sensors: Option<String>,
    /// Override `interfaces.gateway`.
    #[arg(long, value_name = "IF")]
    pub iface_gateway: Option<String>,
}

/// Run the subcommand; returns the exit code.
pub fn run(args: Args) -> anyhow::Result<u8> {
    let (mut cfg, origin) = match &args.config {
        Some(p) => (
            GatewayConfig::load(p).map_err(config_error)?,
            p.display().to_string(),
        ),
        None => (
            GatewayConfig::embedded_default().map_err(config_error)?,
            DEFAULT_CONFIG_ORIGIN.to_string(),
        ),
    };
    // An interface given on the command line is checked here, so that its error names the
    // option rather than the config it overrides, and is a usage error (2), as every bad
    // argument (a bad name in the config file is bad input, 3).
    for (opt, value) in [
        ("--iface-sensors", &args.iface_sensors),
        ("--iface-gateway", &args.iface_gateway),
    ] {
        if let Some(name) = value.as_deref() {
            if hodo_can::frame::IfaceName::new(name).is_none() {
                return Err(ExitError::new(
                    EXIT_USAGE,
                    format!("{opt}: `{name}` is not an interface name (1..=15 bytes, no whitespace or `/`): give the name `ip link` shows, e.g. can0"),
                )
                .into());
            }
        }
    }
    if let Some(i) = args.iface_sensors {
        cfg.interfaces.sensors = i;
    }
    if let Some(i) = args.iface_gateway {
        cfg.interfaces.gateway = i;
    }
    let v = cfg.validate(&origin).map_err(config_error)?;
    v.warn();
    if v.builtin_estimator {
        tracing::warn!(
            "{origin}: no [estimator] table: running the built-in model of the simulated robot (its masses, springs, encoder zero offsets and accelerometer calibration), not this robot's; identify them with `hodo-gateway identify` (docs/commissioning.md)"
        );
    }
    let params = v.params.clone();

    // Real-time options first, on the thread that will run the whole (current-thread) runtime.
    match rt::apply(&v.realtime) {
        Ok(done) => {
            for d in done {
                tracing::info!("real-time: {d}");
            }
        }
        Err(e) => {
            return Err(
                ExitError::new(EXIT_RUNTIME, format!("real-time option not applied: {e}")).into(),
            )
        }
    }

    let runtime = tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()?;
    runtime.block_on(async move {
        let mut bus = SocketCanBus::open(&[v.sensors_iface, v.gateway_iface], v.realtime.rcvbuf_bytes)
            .map_err(|e| ExitError::new(EXIT_IO, format!("cannot open CAN interface: {e} (is it up? `ip link show`)")))?;
        tracing::info!(
            "running: sensors on {}, estimates on {} (config {origin}); bounded wait {} µs, status every {} ms",
            v.sensors_iface,
            v.gateway_iface,
            v.cycle.bounded_wait_us,
            v.cycle.status_period_ms
        );
        let (tx, mut rx) = tokio::sync::mpsc::channel::<Control>(8);
        spawn_signals(tx)?;
        let mut gw = Gateway::new(&params);
        let summary = live::run(&mut gw, &mut bus, &LiveOptions::default(), &mut rx).await;
        live::log_stats(&gw, "final counters");
        eprintln!("hodo-gateway: final counters: {}", gw.stats());
        eprintln!("hodo-gateway: latency first input frame -> cycle close: {}", gw.latency());
        eprintln!("hodo-gateway: latency cycle close -> socket write: {}", summary.write_latency);
        eprintln!(
            "hodo-gateway: send errors {}, interface-down events {}, deadline overruns {}, frames without kernel timestamp {}, frames read after their deadline {}",
            summary.send_errors, summary.down_events, summary.overruns, bus.untimestamped, summary.read_after_deadline
        );
        eprintln!(
            "hodo-gateway: frames dropped by the kernel (receive queue full, SO_RXQ_OVFL) {}, interface events dropped {}",
            bus.rx_dropped, bus.events_dropped
        );
        Ok::<u8, anyhow::Error>(EXIT_OK)
    })
}

fn spawn_signals(tx: tokio::sync::mpsc::Sender<Control>) -> anyhow::Result<()> {
    use tokio::signal::unix::{signal, SignalKind};
    let mut int = signal(SignalKind::interrupt())?;
    let mut term = signal(SignalKind::terminate())?;
    let mut usr1 = signal(SignalKind::user_defined1())?;
    tokio::spawn(async move {
        loop {
            let c = tokio::select! {
                _ = int.recv() => Control::Shutdown,
                _ = term.recv() => Control::Shutdown,
                _ = usr1.recv() => Control::PrintStats,
            };
            if tx.send(c).await.is_err() || c == Control::Shutdown {
                break;
            }
        }
    });
    Ok(())
}
