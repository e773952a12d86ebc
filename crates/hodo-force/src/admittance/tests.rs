use super::*;
use hodo_model::STANDARD_GRAVITY;

const LEG_KG: f64 = 8.0;

/// The rehabilitation robot with joint friction 5 N·m·s + 2 N·m (the identified model).
fn robot() -> ChainModel {
    let mut links = ChainModel::rehab_3link().links().to_vec();
    for l in &mut links {
        l.viscous_nms = 5.0;
        l.coulomb_nm = 2.0;
    }
    ChainModel::new(&links, [0.0, -STANDARD_GRAVITY], 0.0).unwrap()
}

/// The admittance law on the model's own rigid plant (with the 8 kg leg, hard-sign
/// friction, 10 sub-steps of semi-implicit Euler per 1 ms; applied torque = measured =
/// the previous command; the velocity the backward difference of the angles, as the
/// encoder source), with the weight calibrated over `cal` steps as
/// [`super::super::weight`] does (the mean over the second half) and the force `f` (N) on
/// the end effector from step `cal` on. Returns the end-effector positions, the outputs
/// and `m̂`.
fn simulate(
    p: &AdmittanceParams,
    steps: usize,
    cal: usize,
    f: [f64; 2],
) -> (Vec<[f64; 2]>, Vec<AdmittanceOutput>, f64) {
    simulate_delayed(p, steps, cal, f, false)
}

/// [`simulate`]; with `delayed` the command acts one sample after it is computed (as on
/// the bus), and the torque input is the torque applied over the last sample.
fn simulate_delayed(
    p: &AdmittanceParams,
    steps: usize,
    cal: usize,
    f: [f64; 2],
    delayed: bool,
) -> (Vec<[f64; 2]>, Vec<AdmittanceOutput>, f64) {
    let plant = robot().with_payload_kg(LEG_KG);
    let mut s = AdmittanceState::new();
    let (mut q, mut dq, mut dqt, mut tau) = (
        JointVector::new(1.2, -1.6, -0.4),
        JointVector::zeros(),
        JointVector::zeros(),
        JointVector::zeros(),
    );
    let (mut xs, mut outs) = (vec![], vec![]);
    let (mut load, mut sum, mut n) = (None, 0.0, 0);
    let mut next = JointVector::zeros();
    for k in 0..steps {
        let o = s.step(
            p,
            &AdmittanceInput {
                q,
                dq,
                torque_nm: tau,
                load_kg: load,
            },
        );
        if !o.valid {
            break;
        }
        if (cal / 2..cal).contains(&k) {
            sum += -o.force_n[1] / STANDARD_GRAVITY;
            n += 1;
        }
        if k + 1 == cal {
            load = Some(sum / f64::from(n));
        }
        let acting = if delayed { next } else { o.torque_nm };
        next = o.torque_nm;
        tau = acting;
        let force = if k >= cal { f } else { [0.0; 2] };
        let q0 = q;
        for _ in 0..10 {
            let ext = plant.jacobian(&q).transpose() * Vector2::new(force[0], force[1]);
            let Some(ddq) = plant.forward_dynamics(&q, &dqt, &(tau + ext), true) else {
                break;
            };
            dqt += ddq * 1e-4;
            q += dqt * 1e-4;
        }
        // The gateway's encoder velocity: the backward difference.
        dq = (q - q0) / 1e-3;
        xs.push(plant.end_effector(&q));
        outs.push(o);
    }
    (xs, outs, load.unwrap_or(f64::NAN))
}

fn dist(a: [f64; 2], b: [f64; 2]) -> f64 {
    (a[0] - b[0]).hypot(a[1] - b[1])
}

fn params(torque_source: TorqueSource) -> AdmittanceParams {
    // The test's drive applies the previous command at once: α = 1 − e^{−2π·10⁴·10⁻³} ≈ 1.
    let c = AdmittanceConfig {
        torque_source,
        drive_bandwidth_hz: 1e4,
        ..AdmittanceConfig::default()
    };
    AdmittanceParams::from_config(&c, &robot(), 1e-3, 0.02).unwrap()
}

/// No force: the calibration finds the leg's 8 kg within 0.02 kg (the plant is the model; measured 7.987 kg: the leg still returns through the friction in the second half), the estimate
/// after it is the residual (≪ the 1 N deadband) and the leg does not move: 2 s after the
/// calibration it is within 0.05 mm of where the calibration left it, for both torque
/// sources (here the measured torque is the command: the plant is rigid).
#[test]
fn a_passive_leg_is_weighed_and_held() {
    for src in [TorqueSource::Commanded, TorqueSource::Measured] {
        let (x, o, m) = simulate(&params(src), 2500, 400, [0.0; 2]);
        assert!((m - LEG_KG).abs() < 0.02, "{src:?}: m̂ = {m}");
        let f = o[500..]
            .iter()
            .map(|o| o.force_n[0].hypot(o.force_n[1]))
            .fold(0.0, f64::max);
        assert!(f < 0.2, "{src:?}: |F̂_H| up to {f} N");
        let d = x[500..]
            .iter()
            .map(|&p| dist(p, x[499]))
            .fold(0.0, f64::max);
        assert!(d < 5e-5, "{src:?}: drift {d} m");
    }
}

/// A constant 10 N along x: the estimate is the force within 0.5 N (the model's smoothed
/// Coulomb sign is 5 % below the plant's hard sign at these joint speeds, ≈ 0.2 rad/s), and
/// the leg moves along it at the virtual damper's speed `(|F̂_H| − F_db)/B_v` ≈ 0.17 m/s
/// (within 3 %), straight (the y motion under 3 % of the x motion: measured 1.8 %, the position loop lags the reference through the joints' friction).
#[test]
fn a_pushed_leg_moves_at_the_virtual_dampers_speed() {
    let p = params(TorqueSource::Commanded);
    let (x, o, _) = simulate(&p, 900, 400, [10.0, 0.0]);
    let f = o[850].force_n;
    assert!((f[0] - 10.0).abs() < 0.5 && f[1].abs() < 0.5, "{f:?}");
    let v = (x[899][0] - x[799][0]) / 0.1;
    let want = (f[0].hypot(f[1]) - 1.0) / 50.0;
    assert!((v - want).abs() < want * 0.03, "{v} m/s, want {want}");
    assert!(
        (x[899][1] - x[799][1]).abs() < 0.03 * (x[899][0] - x[799][0]),
        "{:?} {:?}",
        x[799],
        x[899]
    );
}

/// The position-loop model's verdict against the law itself on the rigid plant (where the
/// model's inertia is the plant's, `M̂/M = 1`, the drive is ideal and the command acts one
/// sample later, so the model is `position_loop_pole_max(ω², 2ω, ∞, dt, 1)`): at 45 Hz the
/// model finds |z| < 0.96 and the passive leg settles (within 0.1 mm over the last 0.5 s),
/// at 57 Hz |z| > 1.03 and the loop diverges. (Validation refuses both: it asks for stability
/// with 2 samples of delay and inertia errors 0.5–2.)
#[test]
fn the_position_loop_model_predicts_where_the_law_diverges() {
    let base = params(TorqueSource::Measured);
    let run = |hz: f64| {
        let w = core::f64::consts::TAU * hz;
        let z = position_loop_pole_max(w * w, 2.0 * w, 1e6, 1e-3, 1);
        let p = AdmittanceParams {
            kp_per_s2: w * w,
            kd_per_s: 2.0 * w,
            ..base
        };
        let (x, o, _) = simulate_delayed(&p, 1500, 400, [0.0; 2], true);
        let settled = x.len() == 1500
            && o.iter().all(|o| o.valid)
            && x[1000..].iter().all(|&p| dist(p, x[999]) < 1e-4);
        (z, settled)
    };
    let (z, settled) = run(45.0);
    assert!(z < 0.96 && settled, "45 Hz: |z| = {z}, settled = {settled}");
    let (z, settled) = run(57.0);
    assert!(
        z > 1.03 && !settled,
        "57 Hz: |z| = {z}, settled = {settled}"
    );
}

/// Validation runs the model with the configured drive (60 Hz by default), two samples of
/// delay and inertia errors 0.5–2: the default 5 Hz passes (|z| = 0.983); 15 Hz does not
/// (1.019) and is refused naming the key, the pole and what to do; with an ideal drive and
/// one sample it would pass (0.949): the drive's lag and the delay are what limit it.
#[test]
fn validation_refuses_a_position_loop_the_model_finds_unstable() {
    let p =
        AdmittanceParams::from_config(&AdmittanceConfig::default(), &robot(), 1e-3, 0.02).unwrap();
    let z = p.position_loop_pole_max(POSITION_LOOP_DELAY_SAMPLES);
    assert!((z - 0.9826).abs() < 1e-3, "{z}");
    let c = AdmittanceConfig {
        bandwidth_hz: 15.0,
        ..AdmittanceConfig::default()
    };
    let e = AdmittanceParams::from_config(&c, &robot(), 1e-3, 0.02).unwrap_err();
    assert!(
        e.path == "force.assist.admittance.bandwidth_hz"
            && e.what.contains("|z| = 1.019")
            && e.what.contains("lower bandwidth_hz"),
        "{e}"
    );
    let w = core::f64::consts::TAU * 15.0;
    let ideal = INERTIA_RATIOS
        .iter()
        .map(|r| position_loop_pole_max(w * w * r, 2.0 * w * r, 1e6, 1e-3, 1))
        .fold(0.0, f64::max);
    assert!(ideal < 0.96, "{ideal}");
}

/// The drive model of `torque_source = "commanded"` is the exact first-order lag:
/// `α = 1 − e^{−2π·60·0.001}` = 0.31408 at 60 Hz and 1 ms (computed here by hand), and the
/// position loop's derivative gain is `2ζω` (ζ = 0.7 moves the model's pole as the
/// explicit gains do).
#[test]
fn the_drive_lag_and_the_loop_gains_are_the_documented_ones() {
    let p =
        AdmittanceParams::from_config(&AdmittanceConfig::default(), &robot(), 1e-3, 0.02).unwrap();
    assert!(
        (p.drive_alpha - 0.314_078).abs() < 1e-5,
        "{}",
        p.drive_alpha
    );
    let c = AdmittanceConfig {
        damping_ratio: 0.7,
        ..AdmittanceConfig::default()
    };
    let p7 = AdmittanceParams::from_config(&c, &robot(), 1e-3, 0.02).unwrap();
    let w = core::f64::consts::TAU * 5.0;
    let want = INERTIA_RATIOS
        .iter()
        .map(|r| position_loop_pole_max(w * w * r, 1.4 * w * r, 60.0, 1e-3, 2))
        .fold(0.0, f64::max);
    let got = p7.position_loop_pole_max(2);
    assert!(
        (got - want).abs() < 1e-12 && (got - p.position_loop_pole_max(2)).abs() > 1e-4,
        "{got} {want}"
    );
    // The commanded torque reaches the observer through that lag: a command step of 10 N·m
    // at joint 1 is seen as α·10 one sample later and (1 − (1 − α)²)·10 two samples later.
    let mut s = AdmittanceState {
        last_tau: Some(JointVector::new(10.0, 0.0, 0.0)),
        ..AdmittanceState::new()
    };
    let before = s.drive_tau;
    let _ = s.step(
        &p,
        &AdmittanceInput {
            q: JointVector::new(1.2, -1.6, -0.4),
            dq: JointVector::zeros(),
            torque_nm: JointVector::zeros(),
            load_kg: None,
        },
    );
    assert!(
        (s.drive_tau[0] - before[0] - 0.314_078 * 10.0).abs() < 1e-4,
        "{:?}",
        s.drive_tau
    );
}

/// A non-finite gain, drive or a zero period gives an infinite pole (unstable), not a number.
#[test]
fn the_loop_model_of_non_finite_inputs_is_unstable() {
    assert_eq!(
        position_loop_pole_max(f64::NAN, 60.0, 60.0, 1e-3, 1),
        f64::INFINITY
    );
    assert_eq!(
        position_loop_pole_max(986.0, f64::INFINITY, 60.0, 1e-3, 1),
        f64::INFINITY
    );
    assert_eq!(
        position_loop_pole_max(986.0, 63.0, f64::NAN, 1e-3, 1),
        f64::INFINITY
    );
    assert_eq!(
        position_loop_pole_max(986.0, 63.0, 60.0, 0.0, 1),
        f64::INFINITY
    );
    assert!(position_loop_pole_max(986.0, 63.0, 60.0, 1e-3, 1) < 1.0);
}

/// When the weight's calibration ends the load enters the model and the observer's state is
/// shifted so that the estimate goes on from where it was: the human-force estimate right
/// after is the external force of the step before less the calibrated weight `m̂ g`, also
/// while the leg moves (the momentum `c M̂ q̇` changes with the load, and the shift takes
/// that out too). Inputs held constant: q, q̇ (0.3 rad/s per joint), the torque.
#[test]
fn the_switch_to_the_calibrated_load_keeps_the_estimate_continuous() {
    let p = params(TorqueSource::Measured);
    let q = JointVector::new(1.2, -1.6, -0.4);
    let input = |load_kg| AdmittanceInput {
        q,
        dq: JointVector::new(0.3, -0.3, 0.3),
        torque_nm: JointVector::new(60.0, 40.0, 10.0),
        load_kg,
    };
    let mut s = AdmittanceState::new();
    let mut before = AdmittanceOutput::default();
    for _ in 0..400 {
        before = s.step(&p, &input(None));
    }
    let after = s.step(&p, &input(Some(7.0)));
    let w = [0.0, -7.0 * STANDARD_GRAVITY];
    let want = [before.force_n[0] - w[0], before.force_n[1] - w[1]];
    assert!(
        (after.force_n[0] - want[0]).abs() < 0.05 && (after.force_n[1] - want[1]).abs() < 0.05,
        "{:?} vs {want:?}",
        after.force_n
    );
}

/// Near a singular pose the reference stops: with the reference at the stretched arm
/// (`σ_min(J) = 0`) and a reference velocity left over, the joint reference velocity is 0
/// and the task-space one is reset; the force is not valid there.
#[test]
fn the_reference_stops_at_a_singular_pose() {
    let p = params(TorqueSource::Commanded);
    let q = JointVector::new(0.3, 0.0, 0.0);
    let mut s = AdmittanceState {
        q_ref: Some(q),
        v_ref: [0.1, 0.0],
        load_kg: Some(LEG_KG),
        ..AdmittanceState::new()
    };
    let o = s.step(
        &p,
        &AdmittanceInput {
            q,
            dq: JointVector::zeros(),
            torque_nm: JointVector::zeros(),
            load_kg: Some(LEG_KG),
        },
    );
    assert!(o.valid && !o.force_valid, "{o:?}");
    assert_eq!(s.v_ref, [0.0; 2]);
    assert_eq!(s.dq_ref, JointVector::zeros());
}

/// The command is the documented computed torque: with the reference on the leg, moving
/// at `v_r` (task space), `τ = M̂(q)(q̈_r + 2ζω (q̇_r − q̇)) + Ĉ(q_r, q̇_r) q̇_r + ĝ(q; m̂) +
/// f̂(q̇_r)`, each term evaluated here from the model (the Coriolis term's sign included:
/// at 0.5 m/s it is a few N·m).
#[test]
fn the_command_is_the_computed_torque() {
    let p = params(TorqueSource::Commanded);
    let q = JointVector::new(1.2, -1.6, -0.4);
    let model = robot().with_payload_kg(LEG_KG);
    let jr = model.jacobian(&q);
    let v = [0.5, -0.2];
    let dq_ref0 =
        jr.transpose() * ((jr * jr.transpose()).try_inverse().unwrap() * Vector2::new(v[0], v[1]));
    let mut s = AdmittanceState {
        q_ref: Some(q),
        v_ref: v,
        dq_ref: dq_ref0,
        load_kg: Some(LEG_KG),
        ..AdmittanceState::new()
    };
    let dq = JointVector::new(0.1, 0.2, -0.1);
    let o = s.step(
        &p,
        &AdmittanceInput {
            q,
            dq,
            torque_nm: JointVector::zeros(),
            load_kg: Some(LEG_KG),
        },
    );
    // No force estimate drives it (deadband): v_r decays by M_v/(M_v + dt B_v).
    let k = 3.0 / (3.0 + 1e-3 * 50.0);
    let dq_ref = dq_ref0 * k;
    let q_ref = q + dq_ref * 1e-3;
    let w = core::f64::consts::TAU * 5.0;
    let pd = (dq_ref - dq_ref0) / 1e-3 + (q_ref - q) * (w * w) + (dq_ref - dq) * (2.0 * w);
    let fr = |x: f64, i: usize| {
        robot().links()[i].viscous_nms * x + robot().links()[i].coulomb_nm * x / (x.abs() + 0.01)
    };
    let f = JointVector::new(fr(dq_ref[0], 0), fr(dq_ref[1], 1), fr(dq_ref[2], 2));
    let want = model.mass_matrix(&q) * pd
        + model.coriolis(&q_ref, &dq_ref) * dq_ref
        + model.gravity_torque(&q)
        + f;
    assert!(
        (o.torque_nm - want).norm() < 1e-9,
        "{} vs {want}",
        o.torque_nm
    );
    assert!((model.coriolis(&q_ref, &dq_ref) * dq_ref).norm() > 1.0);
}

/// The tracking error is bounded: a leg that does not move (blocked) while the human-force
/// estimate drives the reference leaves `|q_r − q| ≤ max_tracking_error_rad` per joint.
#[test]
fn the_reference_waits_for_a_blocked_leg() {
    let p = params(TorqueSource::Measured);
    let q = JointVector::new(1.2, -1.6, -0.4);
    let model = robot().with_payload_kg(LEG_KG);
    // The measured torque holds the leg against its weight and a 30 N push along x.
    let torque_nm =
        model.gravity_torque(&q) - model.jacobian(&q).transpose() * Vector2::new(30.0, 0.0);
    let mut s = AdmittanceState {
        load_kg: Some(LEG_KG),
        ..AdmittanceState::new()
    };
    for _ in 0..3000 {
        let o = s.step(
            &p,
            &AdmittanceInput {
                q,
                dq: JointVector::zeros(),
                torque_nm,
                load_kg: Some(LEG_KG),
            },
        );
        assert!(o.valid);
    }
    assert!((s.v_ref[0] - 29.0 / 50.0).abs() < 0.01, "{:?}", s.v_ref);
    let e = s.q_ref.unwrap() - q;
    assert!(
        e.iter().all(|x| x.abs() <= 0.05 + 1e-12) && e.amax() > 0.049,
        "{e}"
    );
    // The command is still the computed torque of the reference alone: once calibrated the
    // human's force is estimated, not rejected (no `−τ̂_d`, which would add ≈ Jᵀ F).
    let prev = s.dq_ref;
    let input = AdmittanceInput {
        q,
        dq: JointVector::zeros(),
        torque_nm,
        load_kg: Some(LEG_KG),
    };
    let o = s.step(&p, &input);
    let (q_ref, dq_ref) = (s.q_ref.unwrap(), s.dq_ref);
    let w = core::f64::consts::TAU * 5.0;
    let pd = (dq_ref - prev) / 1e-3 + (q_ref - q) * (w * w) + dq_ref * (2.0 * w);
    let want = model.mass_matrix(&q) * pd
        + model.coriolis(&q_ref, &dq_ref) * dq_ref
        + model.gravity_torque(&q)
        + p.friction_nm(&dq_ref);
    assert!(
        (o.torque_nm - want).norm() < 1e-9,
        "{} vs {want}",
        o.torque_nm
    );
}

/// While calibrating, the reported force is the external force including the nominal
/// load's weight, `J^{-T} τ̂_d + m_nom g_vec`, in both components: on a plane tilted so that
/// gravity is (3, −9.3) m/s² and a leg of 6 kg held still (measured torque = its gravity
/// torque) it converges to `6 g_vec` = (18, −55.8) N (cargo-mutants: the x component's `+`
/// as `*` passed, this robot's gravity having no x component).
#[test]
fn the_calibration_reports_the_whole_weight_in_both_components() {
    let g = [3.0, -9.3];
    let tilted = ChainModel::new(robot().links(), g, 0.0).unwrap();
    let p = AdmittanceParams::from_config(
        &AdmittanceConfig {
            torque_source: TorqueSource::Measured,
            ..AdmittanceConfig::default()
        },
        &tilted,
        1e-3,
        0.02,
    )
    .unwrap();
    let q = JointVector::new(1.2, -1.6, -0.4);
    let torque_nm = tilted.with_payload_kg(6.0).gravity_torque(&q);
    let mut s = AdmittanceState::new();
    let mut o = AdmittanceOutput::default();
    for _ in 0..500 {
        o = s.step(
            &p,
            &AdmittanceInput {
                q,
                dq: JointVector::zeros(),
                torque_nm,
                load_kg: None,
            },
        );
    }
    assert!(
        (o.force_n[0] - 18.0).abs() < 1e-3 && (o.force_n[1] + 55.8).abs() < 1e-3,
        "{:?}",
        o.force_n
    );
}

/// The deadband: below `F_db` the reference does not move, above it the force in excess
/// drives it (`s(f) = 1 − F_db/f`, continuous at `F_db`).
#[test]
fn deadband_scale_is_soft() {
    let p = params(TorqueSource::Commanded);
    assert_eq!(p.deadband_scale(0.0), 0.0);
    assert_eq!(p.deadband_scale(1.0), 0.0);
    assert!((p.deadband_scale(4.0) - 0.75).abs() < 1e-12);
    assert!(p.deadband_scale(1.0 + 1e-9) < 1e-8);
}

/// Invalid parameters are refused with their path (a 100 Hz position loop by the loop
/// model).
#[test]
fn invalid_parameters_name_their_key() {
    let bad = |f: &dyn Fn(&mut AdmittanceConfig), key: &str| {
        let mut c = AdmittanceConfig::default();
        f(&mut c);
        let e = AdmittanceParams::from_config(&c, &robot(), 1e-3, 0.02).unwrap_err();
        assert!(e.path.ends_with(key), "{e}");
    };
    bad(&|c| c.virtual_mass_kg = 0.0, "virtual_mass_kg");
    bad(
        &|c| c.virtual_damping_n_s_per_m = -1.0,
        "virtual_damping_n_s_per_m",
    );
    bad(&|c| c.deadband_n = f64::NAN, "deadband_n");
    bad(&|c| c.observer_gain_per_s = 2000.0, "observer_gain_per_s");
    bad(&|c| c.bandwidth_hz = 100.0, "bandwidth_hz");
    bad(&|c| c.damping_ratio = 0.0, "damping_ratio");
    bad(
        &|c| c.friction_smoothing_rad_s = 0.0,
        "friction_smoothing_rad_s",
    );
    bad(
        &|c| c.max_tracking_error_rad = 0.0,
        "max_tracking_error_rad",
    );
    bad(&|c| c.nominal_load_kg = -1.0, "nominal_load_kg");
    bad(&|c| c.drive_bandwidth_hz = 0.0, "drive_bandwidth_hz");
    assert!(
        AdmittanceParams::from_config(&AdmittanceConfig::default(), &robot(), 1e-3, 0.02).is_ok()
    );
}

/// Non-finite inputs give an invalid output and leave the state as it was.
#[test]
fn non_finite_inputs_are_refused() {
    let p = params(TorqueSource::Commanded);
    let mut s = AdmittanceState::new();
    let before = s;
    let o = s.step(
        &p,
        &AdmittanceInput {
            q: JointVector::new(f64::NAN, 0.0, 0.0),
            dq: JointVector::zeros(),
            torque_nm: JointVector::zeros(),
            load_kg: None,
        },
    );
    assert!(!o.valid);
    assert_eq!(s, before);
}

/// A drive bandwidth beyond the matrix exponential's range is an infinite pole at once (the
/// exponential would not return).
#[test]
fn a_drive_bandwidth_beyond_the_exponentials_range_is_an_infinite_pole() {
    assert_eq!(
        position_loop_pole_max(100.0, 20.0, 1.0e300, 0.001, 1),
        f64::INFINITY
    );
    assert!(position_loop_pole_max(100.0, 20.0, 45.0, 0.001, 1) < 1.0);
}
