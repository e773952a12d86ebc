//! `hodo-gateway demo [--duration SECS] [--seed N]`: the simulated robot (scenario `case2`, the
//! paper's human-in-the-loop case) and the gateway, in-process, with no hardware, no vcan and no
//! files. Prints every 100th cycle's `Joint2_Estimates` candump-style with its decoded signals,
//! then a table of RMS errors of the joint-acceleration estimates against the simulator's ground
//! truth, for joint 2 and over all joints, after an initial transient of 1 s.

use super::{config_error, ExitError, EXIT_BAD_INPUT, EXIT_OK};
use hodo_gateway::candump::format_line;
use hodo_gateway::config::load_validated;
use hodo_gateway::core::{Gateway, GatewayParams};
use hodo_gateway::runtime::{feed_frame, flush_cycles};
use hodo_gateway::sim::{Scenario, Simulator};
use std::io::Write;
use std::path::PathBuf;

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

/// Run the subcommand; returns the exit code.
pub fn run(args: Args) -> anyhow::Result<u8> {
    if !(args.duration > 0.0 && args.duration <= 3600.0) {
        return Err(ExitError::new(super::EXIT_USAGE, "--duration must be in (0, 3600] s").into());
    }
    let v = load_validated(args.config.as_deref()).map_err(config_error)?;
    let params = GatewayParams::from_validated(&v).map_err(config_error)?;
    let scenario = Scenario::builtin(&args.scenario).map_err(|e| ExitError::new(EXIT_BAD_INPUT, e.to_string()))?;
    let mut sim = Simulator::new(&scenario, args.seed).map_err(|e| ExitError::new(EXIT_BAD_INPUT, e.to_string()))?;
    let mut gw = Gateway::new(&params);
    let n = params.core.joints.min(sim.joints());
    let gdb = &v.gateway_db;
    let est_msgs: Vec<_> = v.config.roles.joints.iter().map(|r| gdb.message_by_name(&r.estimates)).collect();
    let samples = (args.duration * 1000.0).round() as u64;

    let stdout = std::io::stdout();
    let mut out = std::io::BufWriter::new(stdout.lock());
    writeln!(
        out,
        "demo: scenario `{}` ({}), seed {}, {} s simulated in-process; every {}th Joint2_Estimates frame:",
        scenario.name, scenario.description, args.seed, args.duration, args.every
    )?;

    let mut truths = Vec::with_capacity(samples as usize);
    let mut frames = Vec::new();
    let mut outputs = Vec::new();
    // Per joint, per estimate: the decoded values of each closed cycle in order.
    let mut est: Vec<Vec<[f64; 5]>> = vec![Vec::new(); n];
    let mut valid: Vec<Vec<[bool; 5]>> = vec![Vec::new(); n];
    let mut printed_cycle = 0u64;
    let mut handle = |o: hodo_gateway::frame::TimedFrame, out: &mut dyn Write| -> std::io::Result<()> {
        for (j, m) in est_msgs.iter().enumerate().take(n) {
            let Some(m) = m else { continue };
            if o.frame.id() != m.id {
                continue;
            }
            let mut vals = [f64::NAN; 5];
            let mut ok = [false; 5];
            for (k, (_, sig)) in ESTIMATES.iter().enumerate() {
                if let Some(s) = m.signal(sig) {
                    vals[k] = m.decode_signal(&o.frame, s).ok().flatten().unwrap_or(f64::NAN);
                }
                let vname = match *sig {
                    "HodoAccel" | "HodoAccelRaw" => "HodoValid",
                    "SosmlAccel" => "SosmlValid",
                    "MomentumAccel" => "MomentumValid",
                    _ => "AccelerometerValid",
                };
                ok[k] = m.signal(vname).and_then(|s| m.decode_signal(&o.frame, s).ok().flatten()) == Some(1.0);
            }
            est[j].push(vals);
            valid[j].push(ok);
            if j == 1 {
                if args.every > 0 && printed_cycle % args.every == 0 {
                    let mut line = Vec::new();
                    format_line(&mut line, &o);
                    let mut dec = String::new();
                    let _ = gdb.fmt_cantools(&o.frame, false, &mut dec);
                    writeln!(out, "{} ::{dec}", String::from_utf8_lossy(&line))?;
                }
                printed_cycle += 1;
            }
        }
        Ok(())
    };
    for _ in 0..samples {
        frames.clear();
        let truth = sim.step(&mut frames);
        truths.push(truth);
        frames.sort_by_key(|f| f.time);
        for f in &frames {
            feed_frame(&mut gw, f, |o| outputs.push(o));
        }
        for o in outputs.drain(..) {
            sim.handle_frame(&o);
            handle(o, &mut out)?;
        }
    }
    flush_cycles(&mut gw, |o| outputs.push(o));
    for o in outputs.drain(..) {
        handle(o, &mut out)?;
    }

    // RMS table: cycle i of the gateway is sample i of the simulator (one cycle per sample).
    writeln!(out)?;
    writeln!(out, "gateway: {}", gw.stats())?;
    writeln!(out, "gateway: cycle latency {}", gw.latency())?;
    let cycles = est.first().map_or(0, Vec::len);
    if cycles as u64 != samples {
        writeln!(out, "note: {cycles} cycles for {samples} samples; estimates are aligned by cycle index")?;
    }
    let mut joint2 = [Acc::default(); 5];
    let mut all = [Acc::default(); 5];
    let mut invalid = [0u64; 5];
    for (i, t) in truths.iter().enumerate() {
        if t.t_s < TRANSIENT_S {
            continue;
        }
        for j in 0..n {
            let (Some(e), Some(ok)) = (est[j].get(i), valid[j].get(i)) else { continue };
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
        "RMS error of the joint acceleration estimates vs. ground truth (rad/s^2), window t >= {TRANSIENT_S} s .. {} s, {} joints:",
        args.duration, n
    )?;
    writeln!(out, "{:<20} {:>12} {:>12} {:>14}", "estimate", "joint 2", "all joints", "invalid samples")?;
    for (k, (name, _)) in ESTIMATES.iter().enumerate() {
        writeln!(out, "{:<20} {:>12.4} {:>12.4} {:>14}", name, joint2[k].rms(), all[k].rms(), invalid[k])?;
    }
    writeln!(out, "(RMS of the true joint-2 acceleration in the window: {rms_truth2:.4} rad/s^2; filtered estimates include the 50 Hz Butterworth's lag)")?;
    out.flush()?;
    Ok(EXIT_OK)
}
