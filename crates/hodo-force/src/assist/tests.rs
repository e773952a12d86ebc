//! Unit tests of the assist state machine.
#![allow(clippy::expect_used, clippy::unwrap_used)]

use super::*;

fn ms(t: u64) -> u64 {
    t * 1_000_000
}

#[test]
fn psi_of_the_paper_is_7() {
    let p = AssistParams::paper_2link().expect("valid");
    assert!((p.psi() - 7.0).abs() < 1e-12, "{}", p.psi());
    // Φ as given (cargo-mutants: `phi → 1.0` passed).
    assert_eq!(p.phi(), 3.0);
    // The getters report the configured T and T_0 (cargo-mutants: `cycle_s → 1.0`).
    assert_eq!((p.cycle_s(), p.estimation_s()), (0.010, 0.005));
    let d = AssistParams::rehab_default();
    assert_eq!((d.cycle_s(), d.estimation_s()), (0.050, 0.025));
    assert!((AssistParams::rehab_default().psi() - 3.0).abs() < 1e-12);
}

#[test]
fn deadband_gain_holds_inside_and_tends_to_psi_outside() {
    let p = AssistParams::rehab_default();
    assert_eq!(p.estimate_gain(0.3), 3.0, "no deadband: Ψ");
    assert_eq!(p.deadband_n(), 0.0, "none by default");
    let p = p.with_deadband_n(3.0).expect("valid");
    // The getter reports it (cargo-mutants: `deadband_n → −1.0` passed).
    assert_eq!(p.deadband_n(), 3.0);
    // Inside: −1 (the holding force −F̂_E); at the edge: continuous; far out: → Ψ = 3.
    assert_eq!(p.estimate_gain(0.0), -1.0);
    assert_eq!(p.estimate_gain(2.9), -1.0);
    assert!((p.estimate_gain(3.0) + 1.0).abs() < 1e-12);
    // f = 6 N: s = 1/2, g = 4·0.5 − 1 = 1 (hand-computed).
    assert!((p.estimate_gain(6.0) - 1.0).abs() < 1e-12);
    assert!((p.estimate_gain(3e5) - 3.0).abs() < 1e-3);
    assert!(p.with_deadband_n(-1.0).is_err() && p.with_damping_n_s_per_m(f64::NAN).is_err());
}

#[test]
fn phases_follow_the_cycle() {
    let p = AssistParams::new(
        true,
        0.010,
        0.005,
        3.0,
        [100.0; MAX_JOINTS],
        [1e9; MAX_JOINTS],
        0.010,
        1e-3,
        2,
    )
    .expect("valid");
    let mut s = AssistState::new();
    let mut phases = vec![];
    for k in 0..20u64 {
        s.handle_enable(ms(k), true);
        let plan = s.plan(&p, ms(k), true);
        assert!(plan.active);
        assert_eq!(plan.restart, k == 0);
        phases.push(plan.phase.bit());
        // The command carries the plan's phase and that phase's law: `τ_lin + Jᵀ F̂` in the
        // estimation phase, `τ_lin + Ψ Jᵀ F̂_E` (Ψ = 7) in the amplification phase
        // (cargo-mutants: the command's phase left at its default passed every other test).
        let t = AssistTorques {
            valid: true,
            tau_lin_nm: JointVector::new(1.0, 0.0, 0.0),
            control_nm: JointVector::new(0.5, 0.0, 0.0),
            estimate_nm: JointVector::new(0.25, 0.0, 0.0),
        };
        let c = s.command(&p, &plan, &t);
        assert!(c.active && c.inhibit.is_none());
        assert_eq!(c.phase, plan.phase, "step {k}");
        let want = if plan.phase.bit() {
            1.0 + 7.0 * 0.25
        } else {
            1.5
        };
        assert!(
            (c.torque_nm[0] - want).abs() < 1e-12,
            "step {k}: {:?}",
            c.torque_nm
        );
    }
    let expect: Vec<bool> = (0..20).map(|k| k % 10 >= 5).collect();
    assert_eq!(phases, expect);
    // An invalid estimator output inhibits the command, which still reports the phase
    // (cargo-mutants: that field left at its default passed).
    s.handle_enable(ms(25), true);
    let plan = s.plan(&p, ms(25), true);
    assert_eq!(plan.phase, AssistPhase::Amplification);
    let c = s.command(&p, &plan, &AssistTorques::default());
    assert!(!c.active && c.inhibit == Some(Inhibit::InvalidInputs));
    assert_eq!(c.phase, AssistPhase::Amplification);
}

#[test]
fn estimation_only_never_amplifies_and_needs_phi_zero() {
    let mk = |phi: f64| {
        AssistParams::new(
            true,
            0.010,
            0.010,
            phi,
            [100.0; MAX_JOINTS],
            [1e9; MAX_JOINTS],
            0.010,
            1e-3,
            2,
        )
    };
    let p = mk(0.0).expect("T_0 = T is valid with Φ = 0");
    assert!(p.estimation_only());
    assert_eq!(p.psi(), 0.0);
    let mut s = AssistState::new();
    for k in 0..35u64 {
        s.handle_enable(ms(k), true);
        let plan = s.plan(&p, ms(k), true);
        assert!(
            plan.active && plan.phase == AssistPhase::Estimation,
            "k = {k}"
        );
    }
    let e = mk(1.0).expect_err("Φ > 0 with T_0 = T");
    assert!(e.to_string().contains("force.assist.phi"), "{e}");
    // T_0 > T stays an error; T_0 < T is the alternating cycle.
    assert!(AssistParams::new(
        true,
        0.010,
        0.011,
        0.0,
        [1.0; MAX_JOINTS],
        [1.0; MAX_JOINTS],
        0.01,
        1e-3,
        2
    )
    .is_err());
    assert!(!AssistParams::paper_2link()
        .expect("valid")
        .estimation_only());
}

/// The paper's cycle (10 ms, 5 ms, Φ = 3) on two joints with limits of 10 N·m and
/// 2000 N·m/s (2 N·m per 1 ms step), a 10 ms enable timeout.
fn limited_params() -> AssistParams {
    AssistParams::new(
        true,
        0.010,
        0.005,
        3.0,
        [10.0; MAX_JOINTS],
        [2000.0; MAX_JOINTS],
        0.010,
        1e-3,
        2,
    )
    .expect("valid")
}

#[test]
fn limits_clip_torque_and_rate() {
    let p = limited_params();
    let mut s = AssistState::new();
    s.handle_enable(ms(0), true);
    let plan = s.plan(&p, ms(0), true);
    let t = AssistTorques {
        valid: true,
        tau_lin_nm: JointVector::new(50.0, -1.0, 0.0),
        ..Default::default()
    };
    let c = s.command(&p, &plan, &t);
    assert!(c.active && c.limited);
    assert_eq!(c.torque_nm, [2.0, -1.0, 0.0]); // rate: 2000 N·m/s · 1 ms
    let mut last = c;
    for k in 1..10 {
        s.handle_enable(ms(k), true);
        let plan = s.plan(&p, ms(k), true);
        last = s.command(&p, &plan, &t);
    }
    assert_eq!(last.torque_nm[0], 10.0);
    assert!(last.limited);
    // Inside both limits on every joint: nothing is clipped and `limited` says so
    // (cargo-mutants: `v != want` as `==` passed, the one joint inside the limits above
    // setting the flag as the clipped one did).
    let mut s = AssistState::new();
    s.handle_enable(ms(0), true);
    let plan = s.plan(&p, ms(0), true);
    let inside = AssistTorques {
        valid: true,
        tau_lin_nm: JointVector::new(1.5, -1.0, 0.0),
        ..Default::default()
    };
    let c = s.command(&p, &plan, &inside);
    assert!(c.active && !c.limited, "{c:?}");
    assert_eq!(c.torque_nm, [1.5, -1.0, 0.0]);
}

#[test]
fn disabled_in_config_never_commands() {
    let p = AssistParams::paper_2link()
        .expect("valid")
        .with_enabled(false);
    let mut s = AssistState::new();
    s.handle_enable(ms(0), true);
    let plan = s.plan(&p, ms(0), true);
    let c = s.command(
        &p,
        &plan,
        &AssistTorques {
            valid: true,
            tau_lin_nm: JointVector::new(1.0, 1.0, 0.0),
            ..Default::default()
        },
    );
    assert!(
        !c.active
            && c.torque_nm == [0.0; MAX_JOINTS]
            && c.inhibit == Some(Inhibit::Disabled)
            && !c.inhibited()
    );
}

/// An enable frame keeps the assist on for `enable_timeout_s` to the nanosecond: active at
/// exactly that age ("no more than … ago", the safety logic's words), stopped 1 ns later
/// (cargo-mutants: `age > timeout` as `>=` passed, `crates/hodo-force/tests/assist_safety.rs` checking the stop
/// within a window of cycles).
#[test]
fn the_enable_timeout_is_inclusive_to_the_nanosecond() {
    let p = AssistParams::rehab_default().with_enabled(true);
    let timeout_ns = (p.enable_timeout_s() * 1e9).round() as u64;
    assert!(timeout_ns > 0);
    let mut s = AssistState::new();
    s.handle_enable(ms(3), true);
    assert!(s.plan(&p, ms(3) + timeout_ns, true).active);
    let late = s.plan(&p, ms(3) + timeout_ns + 1, true);
    assert!(
        !late.active && late.inhibit == Some(Inhibit::EnableTimeout),
        "{late:?}"
    );
}

/// An inhibition stops the assist: the next activation is a restart (a new cycle origin, so it
/// opens with the estimation phase, and the limiter ramps from zero torque again), not a
/// continuation of the torque reached before (cargo-mutants: `stop` as a no-op passed,
/// `crates/hodo-force/tests/assist_safety.rs` ramping torques too small to tell).
#[test]
fn an_inhibition_makes_the_next_activation_a_restart_from_zero_torque() {
    let p = limited_params();
    let t = AssistTorques {
        valid: true,
        tau_lin_nm: JointVector::new(50.0, 0.0, 0.0),
        ..Default::default()
    };
    let mut s = AssistState::new();
    let mut last = AssistCommand::default();
    for k in 0..13 {
        s.handle_enable(ms(k), true);
        let plan = s.plan(&p, ms(k), true);
        assert_eq!(plan.restart, k == 0, "step {k}");
        last = s.command(&p, &plan, &t);
    }
    assert_eq!(last.torque_nm[0], 10.0, "at the torque limit");
    s.handle_enable(ms(13), false);
    let off = s.plan(&p, ms(13), true);
    assert!(!off.active && off.inhibit == Some(Inhibit::NotEnabled));
    assert_eq!(s.command(&p, &off, &t).torque_nm, [0.0; MAX_JOINTS]);
    // Re-enabled 7 ms into what was the amplification phase of the old cycle.
    s.handle_enable(ms(17), true);
    let plan = s.plan(&p, ms(17), true);
    assert!(plan.active && plan.restart, "{plan:?}");
    assert_eq!(plan.phase, AssistPhase::Estimation);
    let c = s.command(&p, &plan, &t);
    assert_eq!(c.torque_nm[0], 2.0, "one rate step from zero: {c:?}");
}

/// The `Phase` bit of an inhibited command is the plan's (cargo-mutants: dropping `phase`
/// from the inactive return of `command_with`, leaving the default `Estimation`, passed).
#[test]
fn an_inhibited_command_still_reports_the_cycles_phase() {
    let p = limited_params();
    let mut s = AssistState::new();
    s.handle_enable(ms(0), true);
    let _ = s.plan(&p, ms(0), true);
    s.handle_enable(ms(7), true);
    let plan = s.plan(&p, ms(7), true);
    assert!(
        plan.active && plan.phase == AssistPhase::Amplification,
        "{plan:?}"
    );
    // Invalid estimator output: inhibited, in the amplification phase, and the state stops.
    let invalid = AssistTorques::default();
    let c = s.command(&p, &plan, &invalid);
    assert!(
        !c.active && c.inhibit == Some(Inhibit::InvalidInputs),
        "{c:?}"
    );
    assert_eq!(c.phase, AssistPhase::Amplification);
    // The same plan again, now with the state stopped: still the plan's phase.
    let valid = AssistTorques {
        valid: true,
        ..Default::default()
    };
    let c = s.command(&p, &plan, &valid);
    assert!(
        !c.active && c.inhibit == Some(Inhibit::InvalidInputs),
        "{c:?}"
    );
    assert_eq!(c.phase, AssistPhase::Amplification);
}
