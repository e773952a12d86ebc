//! `hodo-gateway busload`: worst-case load per bus of the DBC catalogue (see
//! `hodo_can::busload` for the bit arithmetic).

use super::{ExitError, EXIT_CHECK_FAILED, EXIT_IO, EXIT_OK};
use hodo_can::busload::{bus_load, BusLoad};
use hodo_can::dbc::{Database, DbcError};
use std::io::Write;
use std::path::PathBuf;

/// Arguments.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// DBC file, one per bus (repeatable). Default: the builtin dbc/ catalogue.
    #[arg(long = "dbc", value_name = "FILE")]
    pub dbc: Vec<PathBuf>,
    /// Highest acceptable load per bus, in percent.
    #[arg(long, value_name = "PCT", default_value_t = 80.0)]
    pub limit: f64,
}

/// Run the subcommand; returns the exit code (1 when a bus exceeds the limit).
pub fn run(args: Args) -> anyhow::Result<u8> {
    if !(args.limit.is_finite() && args.limit > 0.0) {
        return Err(ExitError::new(
            super::EXIT_USAGE,
            format!("--limit must be a positive percentage, not {}", args.limit),
        )
        .into());
    }
    let dbs = if args.dbc.is_empty() {
        Database::builtin()?
    } else {
        let mut v = Vec::with_capacity(args.dbc.len());
        for p in &args.dbc {
            match Database::load(p) {
                Ok(db) => v.push(db),
                Err(e @ DbcError::Io { .. }) => {
                    return Err(ExitError::new(EXIT_IO, e.to_string()).into())
                }
                Err(e) => return Err(e.into()),
            }
        }
        v
    };
    let mut out = super::StdoutWriter::new();
    let mut over = Vec::new();
    for db in &dbs {
        let load = bus_load(db);
        print_bus(&mut out, &load, args.limit)?;
        if load.load_percent > args.limit {
            over.push(format!("{} ({:.2} %)", load.name, load.load_percent));
        }
    }
    if over.is_empty() {
        out.flush()?;
        Ok(EXIT_OK)
    } else {
        writeln!(
            out,
            "FAILED: over the {} % limit: {}",
            args.limit,
            over.join(", ")
        )?;
        out.flush()?;
        Ok(EXIT_CHECK_FAILED)
    }
}

fn kbit(b: u32) -> String {
    if b % 1000 == 0 {
        format!("{} kbit/s", b / 1000)
    } else {
        format!("{b} bit/s")
    }
}

fn print_bus(out: &mut impl Write, load: &BusLoad, limit: f64) -> std::io::Result<()> {
    let rates = match load.data_bitrate {
        Some(d) => format!("CAN FD, {} nominal, {} data", kbit(load.bitrate), kbit(d)),
        None => format!("CAN, {}", kbit(load.bitrate)),
    };
    let assumed = if load.bitrate_from_dbc {
        ""
    } else {
        " (no Baudrate attribute: assumed)"
    };
    writeln!(out, "Bus {} ({}): {rates}{assumed}", load.name, load.origin)?;
    let w = load
        .messages
        .iter()
        .map(|m| m.name.len())
        .max()
        .unwrap_or(7)
        .max(7);
    writeln!(
        out,
        "  {:<w$}  {:>8}  {:>3}  {:<6}  {:>7}  {:>14}  {:>8}  {:>10}  {:>9}",
        "message", "id", "len", "frame", "period", "bits/frame", "frame µs", "bit/s", "µs/s"
    )?;
    for m in &load.messages {
        let frame = match (m.fd, m.brs) {
            (true, true) => "FD+BRS",
            (true, false) => "FD",
            (false, _) => "CAN",
        };
        let period = m.period_ms.map_or("-".to_string(), |p| format!("{p} ms"));
        let bits = if m.fd {
            format!("{}+{}", m.bits.nominal_bits, m.bits.data_bits)
        } else {
            m.bits.total().to_string()
        };
        let (bps, us) = if m.period_ms.is_some() {
            (
                format!("{:.0}", m.bits_per_s),
                format!("{:.1}", m.busy_us_per_s),
            )
        } else {
            ("-".into(), "-".into())
        };
        writeln!(
            out,
            "  {:<w$}  {:>8}  {:>3}  {:<6}  {:>7}  {:>14}  {:>8.2}  {:>10}  {:>9}",
            m.name,
            m.id.to_string(),
            m.len,
            frame,
            period,
            bits,
            m.frame_time_us,
            bps,
            us
        )?;
    }
    let aperiodic: Vec<&str> = load.aperiodic().map(|m| m.name.as_str()).collect();
    if !aperiodic.is_empty() {
        writeln!(
            out,
            "  no GenMsgCycleTime (excluded): {}",
            aperiodic.join(", ")
        )?;
    }
    let verdict = if load.load_percent > limit {
        "OVER LIMIT"
    } else {
        "ok"
    };
    writeln!(
        out,
        "  load: {:.2} % (limit {limit} %) {verdict}",
        load.load_percent
    )?;
    writeln!(out)
}
