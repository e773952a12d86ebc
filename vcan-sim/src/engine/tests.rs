use super::*;
use crate::scenario::builtin_spec;

fn run(name: &str, seconds: f64, seed: u64) -> (Engine, Vec<TruthSample>, Vec<SensorSample>) {
    let spec = builtin_spec(name).expect("builtin");
    let mut e = Engine::new(&spec, seed).expect("engine");
    let n = (seconds / DT_S) as usize;
    let mut t = Vec::with_capacity(n);
    let mut s = Vec::with_capacity(n);
    for _ in 0..n {
        let (a, b) = e.step_sample();
        t.push(a);
        s.push(b);
    }
    (e, t, s)
}

#[test]
fn case1_tracks_the_lifting_motion() {
    let (e, truth, _) = run("case1", 8.0, 1);
    let mut worst: f64 = 0.0;
    for tr in truth.iter().skip(500) {
        let (qd, _, _) = e.desired(tr.t_s);
        for i in 0..3 {
            worst = worst.max((tr.q[i] - qd[i]).abs());
        }
    }
    // A 3 Hz link loop with a 5 % mass mismatch and friction: a few hundredths of a rad.
    assert!(worst < 0.05, "tracking error {worst} rad");
    // Joint 2 really moves by ~1 rad.
    let q2: Vec<f64> = truth.iter().map(|t| t.q[1]).collect();
    let span =
        q2.iter().cloned().fold(f64::MIN, f64::max) - q2.iter().cloned().fold(f64::MAX, f64::min);
    assert!((span - 1.0).abs() < 0.05, "span {span}");
    // ddq is consistent with a finite difference of dq.
    let mut err: f64 = 0.0;
    for w in truth.windows(3).skip(100) {
        let fd = (w[2].dq[1] - w[0].dq[1]) / (2.0 * DT_S);
        err = err.max((fd - w[1].ddq[1]).abs());
    }
    assert!(err < 0.05 * 1.3 + 0.05, "ddq vs finite difference {err}");
}

#[test]
fn passive_single_joint_conserves_energy() {
    // Drive off, no friction, no disturbance: elastic + rigid-body energy is conserved by RK4.
    let mut spec = builtin_spec("chirp").expect("chirp");
    spec.disturbance.chirps.clear();
    spec.plant.motor_damping_nms = vec![0.0];
    spec.plant.motor_coulomb_nm = vec![0.0];
    spec.trajectory.q0_rad = vec![0.8];
    let mut e = Engine::new(&spec, 1).expect("engine");
    // Start away from equilibrium: released from 0.8 rad with the spring unloaded.
    e.state.theta_m = e.state.q;
    let energy = |e: &Engine| {
        let model = ChainModel::single_joint_sec4();
        let s = e.state;
        let k = e.plant.sea.stiffness_nm_per_rad[0];
        model.energy(&s.q, &s.dq)
            + 0.5 * e.plant.sea.motor_inertia_kgm2[0] * s.dtheta_m[0] * s.dtheta_m[0]
            + 0.5 * k * (s.theta_m[0] - s.q[0]).powi(2)
    };
    let e0 = energy(&e);
    for _ in 0..3000 {
        e.step_sample();
    }
    let e1 = energy(&e);
    assert!(
        e.state.q[0].abs() > 0.1 || e.state.dq[0].abs() > 0.1,
        "it swings"
    );
    assert!(
        (e1 - e0).abs() < 1e-6 * e0.abs().max(1.0),
        "energy drift {e0} -> {e1}"
    );
}

#[test]
fn encoder_noise_statistics() {
    // Hold still (case1 at t < 0 is not available, so use chirp without disturbance).
    let mut spec = builtin_spec("chirp").expect("chirp");
    spec.disturbance.chirps.clear();
    let mut e = Engine::new(&spec, 9).expect("engine");
    let enc = e.encoders().1[0];
    let quantum = TAU / enc.resolution as f64;
    let mut sum = 0.0;
    let mut sum2 = 0.0;
    let n = 20_000;
    let mut distinct = std::collections::BTreeSet::new();
    for _ in 0..n {
        let (truth, s) = e.step_sample();
        let err = enc.angle(s.link_count[0]) - truth.q[0];
        assert!(err.abs() < quantum * 0.5 + 6.0 * 1.851e-5, "err {err}");
        sum += err;
        sum2 += err * err;
        distinct.insert(s.link_count[0]);
    }
    let mean = sum / n as f64;
    let var = sum2 / n as f64 - mean * mean;
    // Quantization (q²/12) plus Gaussian noise of σ² = (2.618e-5)² · 0.5.
    let expect = quantum * quantum / 12.0 + 2.618e-5f64.powi(2) * 0.5;
    assert!(
        (var / expect - 1.0).abs() < 0.15,
        "var {var} expect {expect}"
    );
    assert!(distinct.len() >= 3, "noise dithers the count: {distinct:?}");
}

#[test]
fn accelerometer_shows_no_gravity_and_matches_tangential_accel() {
    let (e, truth, s) = run("case1", 6.0, 3);
    let acc = e.accelerometers();
    // At start the piezo reads ≈ 0 despite gravity (no DC response).
    let v0 = acc[1].accel(0, s[0].accel_volts[1][0]);
    assert!(v0.abs() < 0.2, "{v0}");
    // The input of link 2's X axis is the proper tangential acceleration: at rest it is the
    // projection of +g on u⊥(θ2).
    let th2 = truth[0].q[0] + truth[0].q[1];
    let g = hodo_model::STANDARD_GRAVITY;
    assert!(
        (s[0].accel_input_mps2[1][0] - g * th2.cos()).abs() < 0.05,
        "{} vs {}",
        s[0].accel_input_mps2[1][0],
        g * th2.cos()
    );
}

#[test]
fn accelerometer_input_matches_the_sensors_md_formula() {
    // a_t,i = Σ_{k≤i} (Σ_{j=k}^{i−1} l_j cos(θ_i − θ_j) + r_i) q̈_k + Σ_{j<i} l_j ω_j² sin(θ_i − θ_j)
    //         + r_i·0 (centripetal is radial) + g cos θ_i (gravity (0, −g), proper acceleration)
    let mut spec = builtin_spec("case2").expect("case2");
    spec.sensors.vibration_coupling = 0.0;
    let mut e = Engine::new(&spec, 8).expect("engine");
    let l = [0.40, 0.38, 0.20];
    let r = [0.25, 0.22, 0.12];
    let g = hodo_model::STANDARD_GRAVITY;
    let mut worst: f64 = 0.0;
    for _ in 0..3000 {
        let (t, s) = e.step_sample();
        let mut th = [0.0; 3];
        let mut om = [0.0; 3];
        let (mut a, mut w) = (0.0, 0.0);
        for i in 0..3 {
            a += t.q[i];
            w += t.dq[i];
            th[i] = a;
            om[i] = w;
        }
        for i in 0..3 {
            let mut at = g * th[i].cos();
            for k in 0..=i {
                let mut c = r[i];
                for j in k..i {
                    c += l[j] * (th[i] - th[j]).cos();
                }
                at += c * t.ddq[k];
            }
            for j in 0..i {
                at += l[j] * om[j] * om[j] * (th[i] - th[j]).sin();
            }
            worst = worst.max((at - s.accel_input_mps2[i][0]).abs());
        }
    }
    assert!(worst < 1e-9, "{worst}");
}

#[test]
fn case2_has_band_limited_human_torques() {
    let (_, truth, _) = run("case2", 20.0, 5);
    let tau2: Vec<f64> = truth.iter().map(|t| t.tau_ext[1]).collect();
    let peak = tau2.iter().fold(0.0f64, |a, &b| a.max(b.abs()));
    assert!(peak > 1.0 && peak < 12.0, "peak {peak}");
    // Energy above 10 Hz is small: compare the second difference with the signal.
    let d2: f64 = tau2
        .windows(3)
        .map(|w| (w[2] - 2.0 * w[1] + w[0]).powi(2))
        .sum::<f64>();
    let e: f64 = tau2.iter().map(|x| x * x).sum::<f64>();
    // For content ≤ 8 Hz: |2 − 2cos(2π·8·1e-3)|² ≈ 6.3e-5.
    assert!(d2 / e < 1e-4, "{}", d2 / e);
    // Different seeds give different pushes; same seed the same.
    let (_, t1, _) = run("case2", 3.0, 5);
    let (_, t2, _) = run("case2", 3.0, 6);
    assert_eq!(t1, truth[..3000].to_vec());
    assert_ne!(t1, t2);
}

#[test]
fn comanip_operator_pushes_the_load_towards_the_set_point() {
    // No commands: the torque drive holds zero torque (horizontal arm); the operator alone
    // moves the load from (1.02, 0.42) m towards (0.5, 0.5) m against the joint friction.
    let (e, truth, _) = run("comanip", 3.0, 1);
    let x = e.end_effector_m();
    assert!(
        ((x[0] - 0.5).powi(2) + (x[1] - 0.5).powi(2)).sqrt() < 0.05,
        "{x:?}"
    );
    // The first sample: the 0.52 m error through the operator's lead saturates x at −250 N.
    assert_eq!(truth[0].force_n[0], -250.0);
    let f = e.operator_output().expect("operator");
    assert!(f.force_n[0].abs() < 250.0 && !f.saturated[0]);
}

#[test]
fn torque_drive_delivers_the_commanded_joint_torque() {
    // load3 with a command of the hold torque plus 5 N·m on joint 3. Once the deflection
    // loop has settled (≈ 3 ms at √((k_s + K_p,m)/B) ≈ 1460 rad/s, ζ = 0.7) the spring
    // delivers the command up to the reflected motor inertia, τ_s = τ_d − k_s/(k_s + K_p,m)·B q̈.
    let spec = builtin_spec("load3").expect("load3");
    let mut e = Engine::new(&spec, 1).expect("engine");
    let hold = e.plant.elastic_torque(&e.state);
    let cmd = hold + JointVector::new(0.0, 0.0, 5.0);
    e.assist_torque_nm = cmd;
    e.assist_active = true;
    let b = spec.plant.motor_inertia_kgm2[0];
    let kpm = b * (TAU * spec.plant.motor_bandwidth_hz).powi(2);
    let ks = spec.plant.stiffness_nm_per_rad[0];
    let mut worst: f64 = 0.0;
    for k in 0..30 {
        let tr = e.step_sample().0;
        if k >= 10 {
            for i in 0..3 {
                worst = worst.max((tr.tau[i] - (cmd[i] - ks / (ks + kpm) * b * tr.ddq[i])).abs());
            }
        }
    }
    assert!(worst < 0.05, "{worst}");
}

#[test]
fn load_scenario_mass_and_force() {
    let (_, truth, _) = run("load", 2.0, 1);
    for tr in truth.iter().step_by(97) {
        let m = 40.0 * (-tr.t_s / 2.0).exp() + 10.0;
        assert!((tr.mass_kg - m).abs() < 1e-9);
        assert!((tr.force_n[0] - 10.0 * (TAU * tr.t_s).cos()).abs() < 1e-9);
        assert!((tr.force_n[1] - 10.0 * (TAU * tr.t_s).sin()).abs() < 1e-9);
        assert!(
            tr.q[0].is_finite() && (tr.q[0] - 0.5).abs() < 0.2,
            "holds: {}",
            tr.q[0]
        );
    }
}
