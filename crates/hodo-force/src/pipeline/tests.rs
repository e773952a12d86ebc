use super::*;

/// One cycle's inputs as plain numbers (entries `≥` the model's joint count ignored).
#[derive(Debug, Clone, Copy, Default)]
struct Cycle {
    q: JointVector,
    dq: JointVector,
    hodo_ddq: JointVector,
    accel_rad_s2: [Option<f64>; MAX_JOINTS],
    torque_nm: JointVector,
    now_ns: u64,
    inputs_ok: bool,
}

impl ForceState {
    /// [`ForceState::step`] on estimates that carry the numbers of `c`.
    fn step_cycle(&mut self, p: &ForceParams, c: &Cycle) -> ForceOutput {
        let mut estimates = CycleOutput::default();
        for (j, e) in estimates.joints.iter_mut().enumerate() {
            e.q_rad = c.q[j];
            e.dq_rad_s = c.dq[j];
            e.hodo = c.hodo_ddq[j];
            e.torque_nm = c.torque_nm[j];
            e.valid.accelerometer = c.accel_rad_s2[j].is_some();
            e.accelerometer_raw = c.accel_rad_s2[j].unwrap_or_default();
        }
        self.step(
            p,
            &ForceInput {
                estimates: &estimates,
                now_ns: c.now_ns,
                inputs_ok: c.inputs_ok,
            },
        )
    }
}

fn input(k: u64, inputs_ok: bool) -> Cycle {
    let t = k as f64 * 1e-3;
    Cycle {
        q: JointVector::new(-0.4 + 0.1 * t.sin(), 0.8, -0.3),
        dq: JointVector::new(0.1 * t.cos(), 0.0, 0.0),
        hodo_ddq: JointVector::new(-0.1 * t.sin(), 0.0, 0.0),
        accel_rad_s2: [Some(-0.1 * t.sin()), Some(0.0), None],
        torque_nm: JointVector::new(20.0, -5.0, 1.0),
        now_ns: k * 1_000_000,
        inputs_ok,
    }
}

#[test]
fn open_loop_force_is_invalid_and_no_command_when_assist_disabled() {
    let p = ForceParams::rehab_default().expect("valid");
    let mut s = ForceState::new(&p);
    for k in 0..50 {
        let out = s.step_cycle(&p, &input(k, true));
        assert!(!out.force_valid, "assist disabled: the loop is open");
        assert!(out.assist.is_none());
    }
    assert!(!s.assist_active());
}

#[test]
fn assist_closes_the_loop_while_enabled() {
    let mut cfg = super::super::ForceConfig::default();
    cfg.assist.enabled = true;
    cfg.robust.velocity = VelocitySource::AccelerometerAided;
    let p = ForceParams::from_config(&cfg, &hodo_model::ChainModel::rehab_3link(), 1e-3)
        .expect("valid");
    let mut s = ForceState::new(&p);
    let out = s.step_cycle(&p, &input(0, true));
    assert!(
        out.assist.is_some_and(|c| !c.active && c.inhibited()),
        "no enable seen yet"
    );
    for k in 1..20 {
        s.handle_enable(k * 1_000_000, true);
        let out = s.step_cycle(&p, &input(k, true));
        let c = out.assist.expect("assist enabled");
        assert!(c.active && s.assist_active(), "step {k}");
        assert!(out.force_valid, "step {k}");
        assert!(out.force_n.iter().all(|x| x.is_finite()));
    }
    let out = s.step_cycle(&p, &input(20, false));
    assert!(
        !out.force_valid
            && out
                .assist
                .is_some_and(|c| !c.active && c.torque_nm == [0.0; MAX_JOINTS])
    );
    assert_eq!(ForceState::new(&p), ForceState::new(&p));
}

/// On a robot with gravity in its plane the reported force is the estimate plus the held
/// weight, `F̂_E + m̂ g_vec`, in both components. With the plane tilted (`g_vec = (3, −9.3)`
/// m/s²) and a constant acceleration input the p = 1 chain integrates, so the estimate is
/// linear in time (checked); the calibration takes `m̂ = mean (F̂_E·g_vec)/|g_vec|²` over
/// the second half of its 0.2 s, and afterwards (estimation phase) the force is the
/// extrapolated estimate plus `m̂ g_vec` (cargo-mutants: the x component's `+` as `−` passed, the other robots' gravity
/// having no x component).
#[test]
fn reported_force_adds_the_held_weight_in_both_components() {
    let g = [3.0, -9.3];
    let model = hodo_model::ChainModel::new(hodo_model::ChainModel::rehab_3link().links(), g, 0.0)
        .expect("valid");
    let mut cfg = super::super::ForceConfig::default();
    cfg.assist.enabled = true;
    let p = ForceParams::from_config(&cfg, &model, 1e-3).expect("valid");
    assert!(p.weight.is_some(), "gravity in the plane: calibration on");
    assert_eq!(p.acceleration, AccelSource::Hodo);
    let mut s = ForceState::new(&p);
    let inp = |k: u64| Cycle {
        q: JointVector::new(-0.4, 0.8, -0.3),
        hodo_ddq: JointVector::new(0.5, -0.2, 0.1),
        now_ns: k * 1_000_000,
        inputs_ok: true,
        accel_rad_s2: [Some(0.0); MAX_JOINTS],
        ..Cycle::default()
    };
    let mut f = vec![];
    for k in 0..300 {
        s.handle_enable(k * 1_000_000, true);
        f.push(s.step_cycle(&p, &inp(k)).force_n);
    }
    // During the calibration (steps 0..200) the reported force is the estimate itself.
    let slope = [f[150][0] - f[149][0], f[150][1] - f[149][1]];
    for k in [101, 180, 199] {
        for i in 0..2 {
            let d = f[k][i] - f[k - 1][i];
            assert!(
                (d - slope[i]).abs() < 1e-9 * slope[i].abs().max(1.0),
                "step {k}: not linear"
            );
        }
    }
    let g2 = g[0] * g[0] + g[1] * g[1];
    let m = f[100..200]
        .iter()
        .map(|e| (e[0] * g[0] + e[1] * g[1]) / g2)
        .sum::<f64>()
        / 100.0;
    assert!(m.abs() > 0.1, "m̂ {m}");
    // Step 210: the estimation phase of the first assist cycle after the calibration (the
    // amplification phase would freeze the estimate).
    let k = 210;
    let est = [
        f[199][0] + slope[0] * (k - 199) as f64,
        f[199][1] + slope[1] * (k - 199) as f64,
    ];
    let want = [est[0] + m * g[0], est[1] + m * g[1]];
    assert!(
        (f[k][0] - want[0]).abs() < 1e-6 && (f[k][1] - want[1]).abs() < 1e-6,
        "{:?} vs {want:?} (m̂ {m} kg)",
        f[k]
    );
}

/// Every activation starts afresh: after the enable lapses and returns, the load's weight
/// is calibrated again (the first `T_w` = 0.2 s is one long estimation phase), although the
/// assist cycle (`T_0` = 25 ms of 50) would otherwise amplify within it (cargo-mutants:
/// the reset's `restart || !active` as `&&`, which never resets, passed).
#[test]
fn a_new_activation_calibrates_the_weight_again() {
    let mut cfg = super::super::ForceConfig::default();
    cfg.assist.enabled = true;
    let p = ForceParams::from_config(&cfg, &hodo_model::ChainModel::rehab_3link(), 1e-3)
        .expect("valid");
    assert!(
        p.weight.is_some(),
        "the rehabilitation robot has gravity in its plane"
    );
    let mut s = ForceState::new(&p);
    let phases = |s: &mut ForceState, ks: std::ops::Range<u64>, enable: bool| {
        ks.map(|k| {
            if enable {
                s.handle_enable(k * 1_000_000, true);
            }
            s.step_cycle(&p, &input(k, true))
                .assist
                .map(|c| (c.active, c.phase))
        })
        .collect::<Vec<_>>()
    };
    let first = phases(&mut s, 0..300, true);
    let amplifying = |v: &[Option<(bool, AssistPhase)>]| {
        v.iter()
            .filter(|c| **c == Some((true, AssistPhase::Amplification)))
            .count()
    };
    assert_eq!(amplifying(&first[..200]), 0, "calibrating");
    assert!(
        amplifying(&first[200..]) > 0,
        "amplifying after the calibration"
    );
    // The enable lapses (10 ms timeout), then returns.
    let lapse = phases(&mut s, 300..330, false);
    assert!(
        lapse[20..].iter().all(|c| c.is_some_and(|(a, _)| !a)),
        "inactive"
    );
    let again = phases(&mut s, 330..700, true);
    assert!(
        again.iter().all(|c| c.is_some_and(|(a, _)| a)),
        "active again"
    );
    assert_eq!(amplifying(&again[..200]), 0, "calibrating again");
    assert!(amplifying(&again[200..]) > 0);
}

#[test]
fn ndob_runs_on_the_measured_torque_without_the_robust_estimator_and_resets_on_bad_inputs() {
    let mut cfg = super::super::ForceConfig::default();
    cfg.robust.enabled = false;
    assert!(cfg.ndob.enabled, "on by default");
    let model = hodo_model::ChainModel::rehab_3link();
    let p = ForceParams::from_config(&cfg, &model, 1e-3).expect("valid");
    let np = p.ndob.expect("ndob params");
    let mut s = ForceState::new(&p);
    let mut direct = NdobState::new(&np);
    for k in 0..30 {
        let i = input(k, true);
        let out = s.step_cycle(&p, &i);
        let d = direct.step(&np, &i.q, &i.dq, &i.torque_nm);
        assert!(out.ndob_force_valid && d.force_valid, "step {k}");
        assert_eq!(
            out.ndob_force_n, d.force_n,
            "step {k}: the encoder velocity, as given"
        );
        assert!(!out.force_valid && out.assist.is_none());
    }
    assert_ne!(s.step_cycle(&p, &input(30, true)).ndob_force_n, [0.0; 2]);
    let out = s.step_cycle(&p, &input(31, false));
    assert!(!out.ndob_force_valid);
    // After the bad cycle the NDOB starts again from a null estimate (as a fresh one).
    let mut fresh = NdobState::new(&np);
    let i = input(32, true);
    let out = s.step_cycle(&p, &i);
    assert_eq!(
        out.ndob_force_n,
        fresh.step(&np, &i.q, &i.dq, &i.torque_nm).force_n
    );
    cfg.ndob.enabled = false;
    let p = ForceParams::from_config(&cfg, &model, 1e-3).expect("valid");
    let mut s = ForceState::new(&p);
    assert!(!s.step_cycle(&p, &input(0, true)).ndob_force_valid);
}

/// With the torque form at the stretched pose (`J` singular) the estimate is no valid
/// Cartesian force, so the load-weight calibration takes no sample from it: after its
/// 0.2 s there is no mass (and the assist keeps calibrating) rather than a mass of 0 kg
/// from the zero force the step reports (cargo-mutants: the sample's validity
/// `valid && force_valid && inputs_ok` as `(valid && force_valid) || inputs_ok` passed).
#[test]
fn a_singular_pose_gives_the_weight_calibration_no_sample() {
    let mut cfg = super::super::ForceConfig::default();
    cfg.assist.enabled = true;
    cfg.robust.form = super::super::EtaForm::Torque;
    let p = ForceParams::from_config(&cfg, &hodo_model::ChainModel::rehab_3link(), 1e-3)
        .expect("valid");
    let w = p
        .weight
        .as_ref()
        .expect("gravity in the plane: calibration on");
    let mut s = ForceState::new(&p);
    for k in 0..300 {
        s.handle_enable(k * 1_000_000, true);
        let mut i = input(k, true);
        if k >= 50 {
            i.q = JointVector::new(0.3, 0.0, 0.0);
        }
        let out = s.step_cycle(&p, &i);
        assert!(k < 50 || !out.force_valid, "step {k}: {out:?}");
    }
    assert_eq!(s.weight.mass_kg(), None);
    assert!(s.weight.calibrating(w));
}

/// At the stretched pose (`J` singular) the NDOB still runs on valid inputs, but its
/// Cartesian force is not reported valid (cargo-mutants: with `valid && force_valid` →
/// `||` the step's own validity sufficed).
#[test]
fn ndob_force_is_invalid_at_a_singular_pose() {
    let mut cfg = super::super::ForceConfig::default();
    cfg.robust.enabled = false;
    let model = hodo_model::ChainModel::rehab_3link();
    let p = ForceParams::from_config(&cfg, &model, 1e-3).expect("valid");
    let mut s = ForceState::new(&p);
    let mut i = input(0, true);
    let out = s.step_cycle(&p, &i);
    assert!(out.ndob_force_valid, "a regular pose first");
    i.q = JointVector::new(0.3, 0.0, 0.0);
    i.now_ns += 1_000_000;
    let out = s.step_cycle(&p, &i);
    assert!(!out.ndob_force_valid, "{out:?}");
}

/// The admittance law's parameters on `model` (measured torque, so that a test can hold the
/// leg with a given torque), assist enabled.
fn admittance_params(model: &hodo_model::ChainModel) -> ForceParams {
    let mut cfg = super::super::ForceConfig::default();
    cfg.assist.enabled = true;
    cfg.assist.law = super::super::AssistLaw::Admittance;
    cfg.assist.admittance.torque_source = super::super::admittance::TorqueSource::Measured;
    ForceParams::from_config(&cfg, model, 1e-3).expect("valid")
}

/// A leg of `kg` held still at `q` by the measured torque (its gravity torque).
fn held(model: &hodo_model::ChainModel, q: JointVector, kg: f64, k: u64) -> Cycle {
    Cycle {
        q,
        torque_nm: model.with_payload_kg(kg).gravity_torque(&q),
        now_ns: k * 1_000_000,
        inputs_ok: true,
        accel_rad_s2: [Some(0.0); MAX_JOINTS],
        ..Cycle::default()
    }
}

/// With the admittance law the reported force is the external force including the load's
/// weight, as the robust estimator's: while calibrating the observer's (nominal load
/// included), after it the human's estimate plus `m̂ g_vec`. On a plane tilted so that
/// gravity is (3, −9.3) m/s², with a 6 kg leg held still, both are ≈ 6 g_vec in both
/// components, valid; the phase is Estimation while calibrating and Amplification after,
/// and the calibrated mass is 6 kg (measured 6.004; cargo-mutants: the weight's `+` as `−` or `*` passed,
/// the built-in robot's gravity having no x component, and so did dropping `force_n`).
#[test]
fn admittance_reports_the_external_force_with_the_held_weight() {
    let g = [3.0, -9.3];
    let model = hodo_model::ChainModel::new(hodo_model::ChainModel::rehab_3link().links(), g, 0.0)
        .expect("valid");
    let p = admittance_params(&model);
    let cal = p.weight.as_ref().expect("calibration").calibration_steps();
    let q = JointVector::new(1.2, -1.6, -0.4);
    let mut s = ForceState::new(&p);
    for k in 0..cal + 300 {
        s.handle_enable(k * 1_000_000, true);
        let out = s.step_cycle(&p, &held(&model, q, 6.0, k));
        let c = out.assist.expect("assist on");
        assert!(c.active, "step {k}");
        let calibrating = k < cal;
        assert_eq!(c.phase.bit(), !calibrating, "step {k}");
        if k > 200 {
            assert!(out.force_valid, "step {k}");
            assert!(
                (out.force_n[0] - 18.0).abs() < 0.05 && (out.force_n[1] + 55.8).abs() < 0.05,
                "step {k}: {:?}",
                out.force_n
            );
        }
    }
    let m = s.weight.mass_kg().expect("calibrated");
    // Within 0.01 kg: the observer still converges from the nominal 9 kg over the window's
    // second half (e^(−c·0.1 s) = 0.7 % of the 3 kg at its start).
    assert!((m - 6.0).abs() < 0.01, "{m}");
}

/// The admittance law's force is invalid at a singular pose (the observer's `J^{-T}`), where
/// the calibration takes no sample either (no mass after the window, so it goes on
/// calibrating: Phase estimation), and with the assist not enabled (no command yet: the
/// force is not reported valid before the loop runs).
#[test]
fn admittance_force_validity_and_the_calibrations_samples() {
    let model = hodo_model::ChainModel::rehab_3link();
    let p = admittance_params(&model);
    let cal = p.weight.as_ref().expect("calibration").calibration_steps();
    let mut s = ForceState::new(&p);
    let out = s.step_cycle(&p, &held(&model, JointVector::new(1.2, -1.6, -0.4), 8.0, 0));
    assert!(
        !out.force_valid && out.assist.is_some_and(|c| !c.active),
        "{out:?}"
    );
    let stretched = JointVector::new(0.3, 0.0, 0.0);
    for k in 1..cal + 50 {
        s.handle_enable(k * 1_000_000, true);
        let out = s.step_cycle(&p, &held(&model, stretched, 8.0, k));
        assert!(!out.force_valid, "step {k}: {out:?}");
        assert!(
            out.assist.is_some_and(|c| c.active && !c.phase.bit()),
            "step {k}"
        );
    }
    assert_eq!(s.weight.mass_kg(), None);
}

/// A new activation calibrates again: enabled through the calibration, then the enable
/// stops (timeout: inhibited), then it comes back: the phase is Estimation again for a new
/// calibration window (cargo-mutants: resetting only when `restart && !active` passed).
/// And a non-finite input with `inputs_ok` set gives an inhibited command, not an active
/// zero torque.
#[test]
fn admittance_recalibrates_on_reactivation_and_refuses_non_finite_inputs() {
    let model = hodo_model::ChainModel::rehab_3link();
    let p = admittance_params(&model);
    let cal = p.weight.as_ref().expect("calibration").calibration_steps();
    let q = JointVector::new(1.2, -1.6, -0.4);
    let mut s = ForceState::new(&p);
    let mut k = 0;
    while k < cal + 20 {
        s.handle_enable(k * 1_000_000, true);
        let _ = s.step_cycle(&p, &held(&model, q, 8.0, k));
        k += 1;
    }
    assert!(s.weight.mass_kg().is_some());
    for _ in 0..30 {
        let out = s.step_cycle(&p, &held(&model, q, 8.0, k));
        k += 1;
        let _ = out;
    }
    assert!(!s.assist_active(), "the enable timed out");
    s.handle_enable(k * 1_000_000, true);
    let out = s.step_cycle(&p, &held(&model, q, 8.0, k));
    k += 1;
    assert!(
        out.assist.is_some_and(|c| c.active && !c.phase.bit()),
        "{out:?}"
    );
    assert_eq!(s.weight.mass_kg(), None, "a new calibration");
    let mut bad = held(&model, q, 8.0, k);
    bad.q[0] = f64::NAN;
    s.handle_enable(k * 1_000_000, true);
    let out = s.step_cycle(&p, &bad);
    assert!(
        out.assist
            .is_some_and(|c| !c.active && c.inhibit == Some(super::super::Inhibit::InvalidInputs)),
        "{out:?}"
    );
}
