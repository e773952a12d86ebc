//! `hodo-gateway check-config [FILE]`: validate a config (the embedded default when no file is
//! given) without running, and print what was derived: interfaces, DBC files and the resolved
//! role map, cycle timing, the HODO Hurwitz report per joint, the output Butterworth
//! coefficients, the robust-force gain (LMI) report. Exit 0 when every check passes, 1 when a
//! check fails (the whole report is printed first), 3 when the config is invalid, 4 when the
//! file cannot be read.
//!
//! Failed checks, which every other command refuses as an invalid config (exit 3,
//! [`GatewayConfig::validate`]): HODO gains that are not Hurwitz, robust-force gains that fail
//! the Theorem 2 check, and `estimator.fs_hz` against `cycle.sample_period_us`. Advice, printed
//! as a warning here and by every command that computes with the config, without failing
//! ([`hodo_gateway::config::CheckedConfig::advice`]): a bus load over the limit and
//! `realtime.cpu_affinity` naming a CPU this process may not run on here.

use super::{config_error, EXIT_CHECK_FAILED, EXIT_OK};
use hodo_gateway::config::{CheckedConfig, GatewayConfig, DEFAULT_CONFIG_ORIGIN};
use std::fmt::Write as _;
use std::path::PathBuf;

/// Arguments.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Config file (TOML); the embedded default when omitted.
    pub file: Option<PathBuf>,
}

use hodo_gateway::config::BUS_LOAD_LIMIT_PERCENT;

/// The assist loop model's verdict (`force::loop_model`: delays, sources, `τ_lin` feedback,
/// command delay) and, when the assist is enabled, a failure when it is unstable or without
/// the stated margin. Also says that the HODO check above is a necessary condition only.
fn assist_loop_lines(
    s: &mut String,
    failed: &mut Vec<String>,
    cfg: &hodo_force::ForceConfig,
    force: &hodo_force::ForceParams,
    est: &hodo_estimation::estimator::EstimatorParams,
) {
    if let Some(ap) = &force.admittance {
        let a = &cfg.assist.admittance;
        let d = hodo_force::admittance::POSITION_LOOP_DELAY_SAMPLES;
        let _ = writeln!(
            s,
            "  admittance position loop model (per joint, unit inertia; drive {} Hz, {d} samples of command delay, model inertia 0.5-2 times the plant's, backward-difference velocity): largest pole |z| = {:.4} (stable, required < 1)",
            a.drive_bandwidth_hz,
            ap.position_loop_pole_max(d)
        );
        let _ = writeln!(
            s,
            "  assist law: admittance (force/admittance.rs; not paper 002's): virtual mass {} kg, damping {} N*s/m, deadband {} N; momentum observer c = {} 1/s on the {} torque (drive {} Hz); computed-torque position loop {} Hz, zeta = {}; the joint friction of [estimator.robot.links] in the model (viscous {:?} N*m*s, Coulomb {:?} N*m); paper 002's assist loop model (its estimation loop) does not apply",
            a.virtual_mass_kg,
            a.virtual_damping_n_s_per_m,
            a.deadband_n,
            a.observer_gain_per_s,
            match a.torque_source {
                hodo_force::admittance::TorqueSource::Commanded => "commanded",
                hodo_force::admittance::TorqueSource::Measured => "measured",
            },
            a.drive_bandwidth_hz,
            a.bandwidth_hz,
            a.damping_ratio,
            est.model.links().iter().map(|l| l.viscous_nms).collect::<Vec<_>>(),
            est.model.links().iter().map(|l| l.coulomb_nm).collect::<Vec<_>>(),
        );
        if force.weight.is_some() {
            let _ = writeln!(
                s,
                "  assist load weight: measured over the first {} s of every activation (operator passive, the observer's estimate holding the leg), then in the model",
                cfg.assist.weight_calibration_s
            );
        }
        return;
    }
    let rep = force.assist_loop_report(cfg, est);
    let _ = writeln!(s, "{rep}");
    if force.weight.is_some() {
        let _ = writeln!(
            s,
            "  assist load weight: measured over the first {} s of every activation (operator passive), then held by a gravity term",
            cfg.assist.weight_calibration_s
        );
    }
    if force.assist.enabled() && !rep.margin_ok() {
        failed.push("the assist loop model finds the estimation loop unstable or without the required delay margin".into());
    }
}

/// Validate a config and print what was derived from it; returns the exit code.
pub fn run(args: Args) -> anyhow::Result<u8> {
    let (c, origin) = match args.file.as_deref() {
        Some(p) => (GatewayConfig::load(p), p.display().to_string()),
        None => (
            GatewayConfig::embedded_default(),
            DEFAULT_CONFIG_ORIGIN.to_string(),
        ),
    };
    let c = c.map_err(config_error)?;
    let v = c.check(&origin).map_err(config_error)?;
    let mut s = String::new();
    let mut failed = Vec::new();
    let _ = writeln!(s, "config: {} — valid", v.origin);
    let _ = writeln!(
        s,
        "interfaces: sensors = {}, gateway = {}",
        v.sensors_iface, v.gateway_iface
    );
    buses_and_roles(&mut s, &v);
    estimator_lines(&mut s, &mut failed, &v);
    force_lines(&mut s, &mut failed, &c, &v);
    bus_loads(&mut s, &v);
    if let Err(e) = hodo_core::check_sample_rate(&v.core, &v.estimator) {
        failed.push(e.to_string());
    }
    let advice = v.advice();
    if failed.is_empty() {
        s.push_str("check-config: all checks passed\n");
    }
    for f in &failed {
        let _ = writeln!(s, "check-config: FAILED: {f}");
    }
    for a in &advice {
        let _ = writeln!(s, "check-config: WARNING: {a}");
    }
    super::write_stdout(s.as_bytes())?;
    Ok(if failed.is_empty() {
        EXIT_OK
    } else {
        EXIT_CHECK_FAILED
    })
}

/// The DBC files, the resolved role map and the outputs per cycle.
fn buses_and_roles(s: &mut String, v: &CheckedConfig) {
    let core = &v.core;
    for (bus, db) in [("sensors", &v.sensors_db), ("gateway", &v.gateway_db)] {
        let b = &db.bus;
        let _ = writeln!(
            s,
            "dbc {bus}: {} ({}, {} messages, {} kbit/s{})",
            db.origin,
            b.name,
            db.messages.len(),
            b.bitrate / 1000,
            b.data_bitrate
                .map_or(String::new(), |d| format!(", FD data {} kbit/s", d / 1000))
        );
    }
    let _ = writeln!(s, "roles:");
    for (j, r) in v.roles.joints.iter().enumerate() {
        let id = |n: &str| {
            v.sensors_db
                .message_by_name(n)
                .map_or("?".to_string(), |m| format!("0x{:X}", m.id.raw()))
        };
        let oid = v
            .gateway_db
            .message_by_name(&r.estimates)
            .map_or("?".to_string(), |m| format!("0x{:X}", m.id.raw()));
        let _ = writeln!(
            s,
            "  joint {}: motor {} ({}), link {} ({}), accelerometer {} ({}) -> {} ({})",
            j + 1,
            r.motor_encoder,
            id(&r.motor_encoder),
            r.link_encoder,
            id(&r.link_encoder),
            r.accelerometer,
            id(&r.accelerometer),
            r.estimates,
            oid
        );
    }
    let _ = writeln!(
        s,
        "  outputs per cycle: {} frames; status `{}` every {} ms",
        core.frames_per_cycle(),
        v.roles.status,
        v.cycle.status_period_ms
    );
}

/// The worst-case load of each bus against [`BUS_LOAD_LIMIT_PERCENT`] (over it is advice).
fn bus_loads(s: &mut String, v: &CheckedConfig) {
    for (bus, db) in [("sensors", &v.sensors_db), ("gateway", &v.gateway_db)] {
        let load = hodo_can::busload::bus_load(db);
        let ok = load.load_percent <= BUS_LOAD_LIMIT_PERCENT;
        let _ = writeln!(
            s,
            "bus load {bus} ({}): {:.2} % worst case (limit {BUS_LOAD_LIMIT_PERCENT} %) {}",
            load.name,
            load.load_percent,
            if ok { "ok" } else { "OVER" }
        );
    }
}

/// The cycle timing, the estimator's rate, the HODO check and the observers' design, the
/// output filter.
fn estimator_lines(s: &mut String, failed: &mut Vec<String>, v: &CheckedConfig) {
    let est = &v.estimator;
    let _ = writeln!(
        s,
        "cycle: sample period {} µs, bounded wait {} µs, staleness watchdog {} ms",
        v.cycle.sample_period_us, v.cycle.bounded_wait_us, v.cycle.stale_timeout_ms
    );
    let _ = writeln!(
        s,
        "estimator: {} joints, dt = {} s (fs = {} Hz)",
        est.joints,
        est.dt_s,
        1.0 / est.dt_s
    );
    let _ = writeln!(
        s,
        "HODO Appendix check (A(e1) of eq. 28 Hurwitz over 0 < |e1| <= L1, pointwise: a necessary condition only; the Appendix's proof needs one common Lyapunov matrix P for all e1, which is not searched):"
    );
    for (j, h) in est.hurwitz.iter().enumerate().take(est.joints) {
        let _ = writeln!(
            s,
            "  joint {}: {} — worst Re(eig) = {:.4e} at |e1| = {:.4} rad/s, min Routh margin {:.4e}, L1 = {} rad/s, {} samples",
            j + 1,
            if h.hurwitz { "Hurwitz" } else { "NOT Hurwitz" },
            h.worst_real_part,
            h.worst_at_e1,
            h.min_routh_margin,
            h.l1_rad_s,
            h.samples
        );
        if !h.hurwitz {
            failed.push(format!(
                "HODO gains of joint {} are not Hurwitz over |e1| <= L1",
                j + 1
            ));
        }
    }
    observer_design(s, est);
    let f = &est.output_filter;
    let _ = writeln!(
        s,
        "output Butterworth low-pass, {} second-order sections [b0 b1 b2 a0 a1 a2]:",
        f.n_sections
    );
    for sec in f.sections.iter().take(f.n_sections) {
        let _ = writeln!(
            s,
            "  [{}]",
            sec.iter()
                .map(|x| format!("{x:+.12e}"))
                .collect::<Vec<_>>()
                .join(" ")
        );
    }
}

/// The robust force's gain report and velocity source, the assist's loop, the NDOB baseline.
fn force_lines(s: &mut String, failed: &mut Vec<String>, c: &GatewayConfig, v: &CheckedConfig) {
    let (est, force) = (&v.estimator, &v.force);
    if force.robust_enabled {
        let r = force.gain_report();
        let _ = write!(s, "{r}");
        if !s.ends_with('\n') {
            s.push('\n');
        }
        let _ = match force.velocity {
            hodo_force::VelocitySource::Encoder if force.assist.enabled() => writeln!(
                s,
                "  velocity: encoder (backward difference of the link angle); note: the assist amplifies its noise (Psi K_0 sigma_v), consider force.robust.velocity = \"accelerometer_aided\""
            ),
            hodo_force::VelocitySource::Encoder => writeln!(s, "  velocity: encoder (backward difference of the link angle)"),
            hodo_force::VelocitySource::AccelerometerAided => {
                let (l1, l2) = force.aided_velocity.gains();
                writeln!(s, "  velocity: accelerometer_aided, f_c = {} Hz (l_1 = {l1:.6e}, l_2 = {l2:.6e} 1/s)", force.aided_velocity.bandwidth_hz())
            }
        };
        if !r.all_ok() {
            failed.push("robust force gains fail the Theorem 2 check".into());
        }
        assist_loop_lines(s, failed, &c.force, force, est);
    } else {
        let _ = writeln!(
            s,
            "robust force estimator: disabled (force.robust.enabled = false)"
        );
    }
    let _ = match force.ndob.as_ref() {
        Some(n) => writeln!(
            s,
            "NDOB baseline (paper 002's comparison, InteractionForce.NdobFx/NdobFy): nominal load {} kg, L = c I with c = {} 1/s (a first-order low-pass of the disturbance, {:.2} Hz)",
            c.force.ndob.nominal_load_kg,
            n.gain_per_s(),
            n.gain_per_s() / std::f64::consts::TAU
        ),
        None => writeln!(s, "NDOB baseline: disabled (force.ndob.enabled = false)"),
    };
}

/// The observers' design figures per joint: the HODO's linear-part bandwidth
/// (`HodoParams::linear_bandwidth_hz`) and the raw acceleration noise eq. 26 predicts for the
/// HODO and the SOSML from the link encoder's quantization (backward-difference velocity).
fn observer_design(s: &mut String, est: &hodo_estimation::estimator::EstimatorParams) {
    use hodo_estimation::observer::hodo::{eq26_noise_rms, quantized_velocity_sd_rad_s};
    let _ = writeln!(
        s,
        "observer design (linear part s^3 + K2 s^2 + K4 s + K6, HodoParams::from_poles / from_bandwidth; eq. 26 noise from the link encoder's quantization):"
    );
    for j in 0..est.joints {
        let (Some(h), Some(so), Some(jp)) = (est.hodo.get(j), est.sosml.get(j), est.joint.get(j))
        else {
            continue;
        };
        let sd =
            quantized_velocity_sd_rad_s(f64::from(jp.link_encoder.resolution_counts), est.dt_s);
        let [k1, k2, ..] = h.gains();
        let [s1, s2, ..] = so.gains();
        let _ = writeln!(
            s,
            "  joint {}: HODO bandwidth {:.2} Hz (K6^(1/3)/2π); velocity noise {:.3e} rad/s RMS -> eq. 26 raw acceleration noise HODO {:.3} rad/s^2 (K1 = {k1}, K2 = {k2}), SOSML {:.3} rad/s^2 (K1 = {s1}, K2 = {s2})",
            j + 1,
            h.linear_bandwidth_hz(),
            sd,
            eq26_noise_rms(k1, k2, sd),
            eq26_noise_rms(s1, s2, sd),
        );
    }
}
