//! The assist loop of S. Lichiardopol, N. van de Wouw, H. Nijmeijer, "Robust disturbance estimation
//! for human–robotic comanipulation" (John Wiley & Sons, 2013) over real sockets: `vcan-sim
//! --scenario comanip --assist --operator-enable` ⇄ `hodo-gateway run` with `config/comanip.toml`
//! on vcan0. The simulator's operator sends `AssistEnable`, the gateway answers every cycle with
//! `AssistCommand`, the simulator applies each command from its kernel receive time. Judged by
//! counters (one command per cycle, active while the enable arrives); the set-point error and the
//! desaturation time against the human alone (the same scenario and seed without assist, run
//! in-process) are printed, and asserted in process by `tests/integration/sim_comanip.rs`, where no VM stall
//! can spoil them.
//!
//! The bus runs at `speed()` × real time, so the config's wall-clock constants are scaled by
//! `1/speed` (cycle assembly and watchdog as in [`write_config`], the assist cycle `T`, `T_0`
//! and the enable timeout); the estimator's own `dt` (`fs_hz`) is unchanged, so per sample the
//! loop is the in-process one. VM stalls that break a cycle inhibit the assist (stale inputs)
//! and restart it: counted and printed.

use crate::can::Rx;
use crate::common::*;
use crate::session::Session;
use hodo_gateway::config::GatewayConfig;
use hodo_model::{ChainModel, JointVector};
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Duration;
use vcan_sim::{Scenario, SimOptions, Simulator};

/// Robot seconds simulated (the paper's figures run 8 s; the steady state needs them).
const DURATION_S: f64 = 8.0;
const SEED: u64 = 3;
/// The set point of the emulated operator (m).
const SET_POINT: [f64; 2] = [0.5, 0.5];
/// The operator's force saturation (N).
const SATURATION_N: f64 = 250.0;

/// One truth sample: link angles and the operator's force on the load.
#[derive(Clone, Copy)]
struct Row {
    q: [f64; 2],
    f: [f64; 2],
}

/// Time (s) of the first sample in which the operator's force is out of saturation.
fn first_desaturated_s(rows: &[Row]) -> f64 {
    rows.iter()
        .position(|r| r.f.iter().all(|f| f.abs() < SATURATION_N - 1e-9))
        .map_or(f64::INFINITY, |k| k as f64 * 1e-3)
}

fn write_comanip_config(dir: &Path) -> PathBuf {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let mut cfg =
        GatewayConfig::load(&root.join("config/comanip.toml")).expect("config/comanip.toml");
    let (period_us, wait_us) = cycle_timing_us();
    cfg.interfaces.sensors = IFACE.into();
    cfg.interfaces.gateway = IFACE.into();
    cfg.cycle.sample_period_us = period_us;
    cfg.cycle.speed = 1000.0 / period_us as f64;
    cfg.cycle.bounded_wait_us = wait_us;
    cfg.cycle.stale_timeout_ms = (period_us * 20 / 1000).max(5);
    cfg.realtime.rcvbuf_bytes = 8 << 20;
    let slow = 1.0 / speed();
    let a = &mut cfg.force.assist;
    a.cycle_s *= slow;
    a.estimation_s *= slow;
    a.enable_timeout_s *= slow;
    let p = dir.join("comanip.toml");
    std::fs::write(&p, toml::to_string(&cfg).expect("serialize")).expect("write config");
    p
}

/// Mean distance to the set point over the last 0.5 s (one row per 1 ms sample).
fn final_error_m(rows: &[Row]) -> f64 {
    let arm = ChainModel::arm_2link_paper2();
    let tail = &rows[rows.len().saturating_sub(500)..];
    let d: f64 = tail
        .iter()
        .map(|r| {
            let x = arm.end_effector(&JointVector::new(r.q[0], r.q[1], 0.0));
            ((x[0] - SET_POINT[0]).powi(2) + (x[1] - SET_POINT[1]).powi(2)).sqrt()
        })
        .sum();
    d / tail.len().max(1) as f64
}

/// The human alone: the same scenario and seed without assist, in-process (deterministic).
fn human_alone() -> Vec<Row> {
    let sc = Scenario::builtin("comanip").expect("comanip");
    let opts = SimOptions {
        operator_enable: true,
        assist: false,
        ..SimOptions::default()
    };
    let mut sim = Simulator::with_options(&sc, SEED, opts).expect("sim");
    let mut frames = Vec::new();
    (0..(DURATION_S * 1000.0) as usize)
        .map(|_| {
            frames.clear();
            let t = sim.step(&mut frames);
            Row {
                q: [t.q[0], t.q[1]],
                f: t.force_n,
            }
        })
        .collect()
}

/// The AssistCommand frames of a capture, and why each inactive one is inactive.
struct Census {
    commands: usize,
    active: usize,
    /// Inactive, and a HodoValid of the same cycle is 0 (the assist requires valid inputs).
    invalid_inputs: usize,
    /// Inactive with valid inputs, and the last AssistEnable on the bus before the command is
    /// older than the enable timeout less the bounded wait (the gateway decides at its cycle
    /// time, up to the bounded wait before the command's kernel time), or said `Enable = 0`,
    /// or none came yet.
    enable_late: usize,
    /// Inactive for no reason the bus shows.
    unexplained: usize,
}

/// Count the commands of `rx` (the capture of the run with `config`) (the gateway emits a cycle's estimate frames, then its command,
/// so the latest estimate frame of each joint before a command is that cycle's).
fn command_census(cat: &Catalog, rx: &[Rx], config: &Path) -> Census {
    let cfg = GatewayConfig::load(config).expect("test config");
    let timeout_ns = (cfg.force.assist.enable_timeout_s * 1e9) as u64;
    let wait_ns = cfg.cycle.bounded_wait_us * 1000;
    let cmd = cat.gw("AssistCommand");
    let active = cmd.signal("Active").expect("Active");
    let enable = cat.gw("AssistEnable");
    let enable_bit = enable.signal("Enable").expect("Enable");
    // The joints the gateway estimates: those whose estimate frames are on the bus.
    let est: Vec<_> = (1..=3)
        .map(|j| cat.gw(&format!("Joint{j}_Estimates")))
        .filter(|m| rx.iter().any(|r| r.frame.id() == m.id))
        .map(|m| (m.id, m.signal("HodoValid").expect("HodoValid"), m))
        .collect();
    let mut hodo_valid = vec![None; est.len()];
    let mut last_enable: Option<(u64, bool)> = None;
    let mut c = Census {
        commands: 0,
        active: 0,
        invalid_inputs: 0,
        enable_late: 0,
        unexplained: 0,
    };
    for r in rx {
        let id = r.frame.id();
        if id == enable.id {
            let on = enable.decode_raw(&r.frame, enable_bit).ok().flatten() == Some(1);
            last_enable = Some((r.ts_ns, on));
        } else if let Some(j) = est.iter().position(|e| e.0 == id) {
            let (_, sig, m) = &est[j];
            hodo_valid[j] = Some(m.decode_raw(&r.frame, *sig).ok().flatten() == Some(1));
        } else if id == cmd.id {
            c.commands += 1;
            if cmd.decode_raw(&r.frame, active).ok().flatten() == Some(1) {
                c.active += 1;
            } else if hodo_valid.iter().any(|v| *v != Some(true)) {
                c.invalid_inputs += 1;
            } else if last_enable.is_none_or(|(t, on)| {
                !on || r.ts_ns.saturating_sub(t) > timeout_ns.saturating_sub(wait_ns)
            }) {
                c.enable_late += 1;
            } else {
                c.unexplained += 1;
            }
        }
    }
    c
}

#[test]
fn assist_over_vcan_commands_every_cycle_while_the_operator_enables_it() {
    let _g = serial();
    let cat = Catalog::load();
    let mut s = Session::start_with("assist", false, write_comanip_config);
    let truth = s.dir.join("truth.csv");
    let mut c = Command::new(sim_bin());
    c.args([
        "--scenario",
        "comanip",
        "--iface",
        IFACE,
        "--assist",
        "--operator-enable",
    ])
    .arg("--duration")
    .arg(format!("{DURATION_S}"))
    .arg("--seed")
    .arg(SEED.to_string())
    .arg("--speed")
    .arg(format!("{}", speed()))
    .arg("--truth")
    .arg(&truth);
    let mut sim = Proc::spawn("vcan-sim", &s.dir, c);
    let limit = Duration::from_secs_f64(DURATION_S / speed() + 60.0);
    let st = sim.wait_timeout(limit);
    assert!(
        st.is_some_and(|s| s.success()),
        "vcan-sim failed or timed out ({st:?}):\n{}",
        sim.stderr_tail()
    );
    s.assert_gateway_alive("during the simulation");
    let s_dir = s.dir.clone();
    let (rx, _, _gw) = s.finish();

    // The gateway's commands on the bus: one per cycle, active unless inhibited.
    let census = command_census(&cat, &rx, &s_dir.join("comanip.toml"));
    let (commands, live) = (census.commands, census.active);
    let text = std::fs::read_to_string(&truth).expect("truth CSV");
    // Columns: t, q1, q2, dq1, dq2, ddq1, ddq2, tau1, tau2, tau_ext1, tau_ext2, fx, fy, mass.
    assert!(
        text.starts_with("t,q1,q2,")
            && text
                .lines()
                .next()
                .is_some_and(|h| h.ends_with(",fx,fy,mass")),
        "truth CSV header"
    );
    let q: Vec<Row> = text
        .lines()
        .skip(1)
        .map(|l| {
            let v: Vec<f64> = l.split(',').map(|x| x.parse().expect("number")).collect();
            Row {
                q: [v[1], v[2]],
                f: [v[11], v[12]],
            }
        })
        .collect();
    let alone = human_alone();
    let (h, a) = (final_error_m(&alone), final_error_m(&q));
    let (hd, ad) = (first_desaturated_s(&alone), first_desaturated_s(&q));
    println!(
        "assist over {IFACE} at {}× real time: {} truth samples, {commands} AssistCommand frames, {live} active ({:.1} %); inactive: {} in cycles with invalid inputs, {} with the enable late on the bus, {} unexplained; final |x − x_d| {:.2} mm with assist vs {:.2} mm for the human alone; human force out of saturation at {ad:.3} s vs {hd:.3} s",
        speed(),
        q.len(),
        100.0 * live as f64 / commands.max(1) as f64,
        census.invalid_inputs,
        census.enable_late,
        census.unexplained,
        a * 1e3,
        h * 1e3
    );
    assert_eq!(
        q.len(),
        (DURATION_S * 1000.0) as usize,
        "one truth row per sample"
    );
    assert!(
        commands as f64 >= 0.9 * q.len() as f64,
        "the gateway commands every cycle: {commands}"
    );
    // Every inactive command has its reason on the bus: the cycle's estimates say its inputs
    // were invalid (a cycle a VM stall broke), or the operator's enable was late on the bus
    // (a stalled simulator). A stall decides how many such cycles there are, not whether the
    // gateway is right in each.
    assert!(
        census.unexplained as f64 <= 0.005 * commands as f64,
        "inactive commands with valid inputs and a fresh enable: {} of {commands}",
        census.unexplained
    );
    assert!(
        live as f64 >= 0.5 * commands as f64,
        "commands active (the operator's enable arrives): {live} of {commands}"
    );
    // The set-point error and the desaturation time are settled results that a TCG stall can
    // spoil (a stalled gateway misses commands, and the plant runs on): they are printed here and
    // asserted in process by tests/integration/sim_comanip.rs. Here the loop is judged by its counters: the
    // gateway commands every cycle, and the operator's enable reaches it over the bus.
    let _ = (h, a, hd, ad);
}
