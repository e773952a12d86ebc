//! Assist-mode safety logic at the gateway rate (1 kHz, rehabilitation-robot defaults with
//! assist enabled): commanding stops (zero torque, `active = false`, an inhibit reason) within
//! 2 cycles when the enable frame stops, when it says `Enable = 0`, when inputs go stale or
//! invalid, or when the estimator output is invalid; and it never starts without all of them.
#![allow(
    clippy::expect_used,
    clippy::unwrap_used,
    clippy::needless_range_loop,
    clippy::panic
)]

use hodo_force::{AssistCommand, AssistParams, AssistState, AssistTorques, Inhibit};
use hodo_model::JointVector;

fn params() -> AssistParams {
    AssistParams::rehab_default().with_enabled(true)
}

/// `k` ms in ns.
fn ms(k: u64) -> u64 {
    k * 1_000_000
}

fn torques() -> AssistTorques {
    AssistTorques {
        valid: true,
        tau_lin_nm: JointVector::new(5.0, -3.0, 1.0),
        control_nm: JointVector::new(1.0, 1.0, 1.0),
        estimate_nm: JointVector::new(-0.5, 0.2, 0.1),
    }
}

/// Scripted run: per 1 ms cycle `k`, `enable(k)` says whether an enable frame arrives (and its
/// bit), `valid(k)` the input validity, `est_valid(k)` the estimator validity.
fn script(
    cycles: u64,
    enable: &dyn Fn(u64) -> Option<bool>,
    valid: &dyn Fn(u64) -> bool,
    est_valid: &dyn Fn(u64) -> bool,
) -> Vec<AssistCommand> {
    let p = params();
    let mut s = AssistState::new();
    let mut out = vec![];
    for k in 0..cycles {
        if let Some(bit) = enable(k) {
            s.handle_enable(ms(k), bit);
        }
        let plan = s.plan(&p, ms(k), valid(k));
        let mut t = torques();
        t.valid = est_valid(k);
        out.push(s.command(&p, &plan, &t));
    }
    out
}

fn assert_stopped(c: &AssistCommand, k: u64) {
    assert!(
        !c.active && c.torque_nm == [0.0; 3] && c.inhibit.is_some() && c.inhibited(),
        "cycle {k}: {c:?}"
    );
}

#[test]
fn enable_frame_timeout_stops_within_two_cycles() {
    let p = params();
    let timeout_ms = (p.enable_timeout_s() * 1e3).round() as u64;
    // Enable frames every 2 ms until cycle 100, then nothing.
    let cmds = script(
        200,
        &|k| (k <= 100 && k % 2 == 0).then_some(true),
        &|_| true,
        &|_| true,
    );
    assert!(cmds[50].active && cmds[100].active);
    let deadline = 100 + timeout_ms + 2; // timeout expiry + 2 cycles
    let first_stop = cmds.iter().position(|c| !c.active).expect("stops") as u64;
    println!("last enable at cycle 100, timeout {timeout_ms} ms: first inactive cycle {first_stop} (deadline {deadline})");
    assert!(
        first_stop > 100 + timeout_ms - 1 && first_stop <= deadline,
        "{first_stop}"
    );
    for (k, c) in cmds.iter().enumerate().skip(first_stop as usize) {
        assert_stopped(c, k as u64);
        assert_eq!(c.inhibit, Some(Inhibit::EnableTimeout));
    }
}

#[test]
fn enable_bit_zero_stops_at_once_and_restart_needs_enable() {
    let cmds = script(120, &|k| Some(!(60..80).contains(&k)), &|_| true, &|_| true);
    assert!(cmds[59].active);
    for k in 60..80 {
        assert_stopped(&cmds[k], k as u64);
        assert_eq!(cmds[k].inhibit, Some(Inhibit::NotEnabled));
    }
    assert!(cmds[80].active);
    // The rate limiter restarts from zero torque on re-activation.
    let step = 2e4 * 1e-3;
    assert!(
        cmds[80].torque_nm.iter().all(|t| t.abs() <= step + 1e-12),
        "{:?}",
        cmds[80].torque_nm
    );
}

#[test]
fn stale_or_invalid_inputs_stop_within_two_cycles() {
    // Inputs invalid during 40..45, estimator invalid during 70..72.
    let cmds = script(100, &|_| Some(true), &|k| !(40..45).contains(&k), &|k| {
        !(70..72).contains(&k)
    });
    assert!(cmds[39].active && cmds[45].active && cmds[69].active && cmds[72].active);
    for k in 40..45 {
        assert_stopped(&cmds[k], k as u64);
        assert_eq!(cmds[k].inhibit, Some(Inhibit::InvalidInputs));
    }
    for k in 70..72 {
        assert_stopped(&cmds[k], k as u64);
    }
}

#[test]
fn never_commands_without_any_enable_frame() {
    let cmds = script(50, &|_| None, &|_| true, &|_| true);
    for (k, c) in cmds.iter().enumerate() {
        assert_stopped(c, k as u64);
        assert_eq!(c.inhibit, Some(Inhibit::NotEnabled));
    }
}

#[test]
fn non_finite_request_is_inhibited() {
    let p = params();
    let mut s = AssistState::new();
    s.handle_enable(ms(0), true);
    let plan = s.plan(&p, ms(0), true);
    let mut t = torques();
    t.control_nm[1] = f64::NAN;
    let c = s.command(&p, &plan, &t);
    assert_stopped(&c, 0);
}
