//! `hodo-gateway replay IN.log -o OUT.log [--config FILE] [--all]`: the gateway core over a
//! candump log; output frames written as a candump log (byte-identical to the live path's).

use super::{config_error, ExitError, EXIT_BAD_INPUT, EXIT_IO, EXIT_OK};
use anyhow::Context;
use hodo_gateway::config::load_validated;
use hodo_core::Gateway;
use hodo_gateway::runtime::replay::{replay, ReplayError, ReplayOptions};
use std::io::{BufReader, BufWriter, IsTerminal, Write};
use std::path::PathBuf;

/// Arguments.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Input candump log (`candump -l` format).
    pub input: PathBuf,
    /// Output candump log of the gateway's frames.
    #[arg(short, long)]
    pub output: PathBuf,
    /// Gateway config (TOML); the embedded default when omitted.
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Also copy the input frames to the output.
    #[arg(long)]
    pub all: bool,
    /// Skip malformed log lines (counted) instead of failing.
    #[arg(long)]
    pub skip_bad: bool,
}

/// Run the subcommand; returns the exit code.
pub fn run(args: Args) -> anyhow::Result<u8> {
    let v = load_validated(args.config.as_deref()).map_err(config_error)?;
    let params = v.params.clone();
    let mut gw = Gateway::new(&params);
    let origin = args.input.display().to_string();
    let file = std::fs::File::open(&args.input).map_err(|e| ExitError::new(EXIT_IO, format!("{origin}: {e}")))?;
    let size = file.metadata().map(|m| m.len()).unwrap_or(0);
    let out_file = std::fs::File::create(&args.output).map_err(|e| ExitError::new(EXIT_IO, format!("{}: {e}", args.output.display())))?;
    let mut out = BufWriter::with_capacity(1 << 20, out_file);
    let tty = std::io::stderr().is_terminal();
    let start = std::time::Instant::now();
    // ~60 bytes per candump line of a sensor frame: a good enough estimate for a progress bar.
    let est_total = (size / 60).max(1);
    let progress = |n: u64| {
        if tty {
            let pct = (n * 100 / est_total).min(99);
            let bar = "#".repeat((pct / 5) as usize);
            eprint!("\rreplay [{bar:<20}] ~{pct:>2}% {n} frames {:.1} s", start.elapsed().as_secs_f64());
        }
    };
    let opts = ReplayOptions { all: args.all, skip_bad: args.skip_bad };
    let res = replay(&mut gw, BufReader::with_capacity(1 << 20, file), &origin, &mut out, opts, progress);
    if tty {
        eprintln!();
    }
    let sum = match res {
        Ok(s) => s,
        Err(e @ ReplayError::Read { .. }) => {
            let io = matches!(&e, ReplayError::Read { source: hodo_can::candump::ReadError::Io(_), .. });
            return Err(ExitError::new(if io { EXIT_IO } else { EXIT_BAD_INPUT }, e.to_string()).into());
        }
        Err(e) => return Err(ExitError::new(EXIT_IO, e.to_string()).into()),
    };
    out.flush().with_context(|| format!("writing {}", args.output.display()))?;
    let secs = start.elapsed().as_secs_f64();
    eprintln!(
        "replay: {} input frames -> {} output frames in {secs:.2} s ({:.2} M frames/s){}",
        sum.frames_in,
        sum.frames_out,
        sum.frames_in as f64 / secs.max(1e-9) / 1e6,
        if sum.skipped > 0 { format!(", {} malformed lines skipped", sum.skipped) } else { String::new() }
    );
    eprintln!("replay: {}", gw.stats());
    eprintln!("replay: cycle latency {}", gw.latency());
    Ok(EXIT_OK)
}
