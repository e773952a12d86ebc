//! The built-in scenarios: cases 1 and 2 of the HODO paper (J. Zhang, P. Nie, Y. Chen, B. Zhang, "A
//! Joint Acceleration Estimation Method Based on a High-Order Disturbance Observer") (with faults,
//! disturbances, chirp), and the load and co-manipulation scenarios of S. Lichiardopol, N. van de
//! Wouw, H. Nijmeijer, "Robust disturbance estimation for human–robotic comanipulation" (John Wiley
//! & Sons, 2013).

use super::commissioning::{CommissioningSpec, Limits, Program};
use super::{
    ChirpDisturbance, DriveMode, FaultSpec, ForceSpec, LoadLaw, LoadSpec, Robot, ScenarioSpec,
    SineDisturbance, TrajectorySpec,
};

/// Built-in scenario names and descriptions.
pub const BUILTIN: &[(&str, &str)] = &[
    ("case1", "3-link robot; joint 2 performs the periodic lifting motion (1 rad, 4 s), joints 1 and 3 hold; no external torque (paper 000 Fig. 6)"),
    ("case2", "case1 plus random human external torques, band-limited to 8 Hz, random amplitudes and onsets (paper 000 Fig. 7)"),
    ("case2-faults", "case2 with sensor faults: dropped, duplicated, late, stuck, corrupted frames, encoder error, accelerometer overload"),
    ("disturbance", "case2 plus sinusoidal lumped disturbances of 1 rad/s² at 6, 7 and 8 Hz on joint 2 (paper 000 Sec. V-D)"),
    ("chirp", "single-joint robot of paper 000 Sec. IV, drive off, lumped disturbance 2 rad/s² sweeping 6 → 8 Hz in 8 s"),
    ("load", "2-link horizontal arm of paper 002 Sec. 5.1.2 holding a load m(t) = 40 e^(−t/2) + 10 kg, force Fx = 10 cos 2πt, Fy = 10 sin 2πt N"),
    ("load-sawtooth", "as `load` with a sawtooth load mass from 10 to 50 kg, period 0.5 s (paper 002 Fig. 10)"),
    ("load3", "3-link rehabilitation robot in joint-torque drive (stiff SEAs) holding m(t) = 40 e^(−t/2) + 10 kg at the end effector, force Fx = 10 cos 2πt, Fy = 10 sin 2πt N; run with --assist: the gateway's AssistCommand (τ_lin + Jᵀ F̂) closes the loop"),
    ("load3-sawtooth", "as `load3` with the sawtooth load mass from 10 to 50 kg, period 0.5 s (paper 002 Fig. 10)"),
    ("load3-comanip", "3-link rehabilitation robot as `load3` (joint-torque drive, stiff SEAs), joint friction 5 N·m·s + 2 N·m, holding a constant 8 kg leg at the end effector (0.63, 0.08) m; the emulated operator H(s) = 250 (1 + s)/(s/2π + 1), ±250 N, passive for the first 0.5 s, then pushing the load to (0.45, 0.30) m; run with --assist: the gateway measures the weight while the operator is passive, holds it, and amplifies the human"),
    ("commissioning", "the commissioning procedure on the 3-link robot (the plant of case1): static poses over each joint's range, an excitation trajectory designed for identification (Fourier series of minimal regressor condition number within the joint, speed and torque limits), the poses again with a known 2 kg payload at the end effector; for `hodo-gateway identify`; --export-trajectory writes its set points"),
    ("comanip", "2-link arm of paper 002 Sec. 5.2 in joint-torque drive, load m(t) = 40 e^(−t/2) + 10 kg, joint friction 5 N·m·s + 2 N·m, the emulated operator H(s) = 250 (1 + s)/(s/2π + 1), ±250 N, pushing the load to (0.5, 0.5) m from (q1, q2) = (π/4, 0); with --assist the gateway's AssistCommand amplifies the human"),
];

/// The spec of a built-in scenario.
pub fn builtin_spec(name: &str) -> Option<ScenarioSpec> {
    let desc = BUILTIN.iter().find(|(n, _)| *n == name)?.1;
    let mut s = ScenarioSpec {
        name: name.into(),
        description: desc.into(),
        ..ScenarioSpec::default()
    };
    match name {
        "case1" => {}
        "commissioning" => commissioning(&mut s),
        "case2" => s.human.enabled = true,
        "case2-faults" => {
            s.human.enabled = true;
            s.faults = FaultSpec::typical();
        }
        "disturbance" => disturbance(&mut s),
        "chirp" => chirp(&mut s),
        "load" => load_2link(&mut s, LoadLaw::Exponential),
        "load-sawtooth" => load_2link(&mut s, LoadLaw::Sawtooth),
        "load3" => load3(&mut s, LoadLaw::Exponential),
        "load3-sawtooth" => load3(&mut s, LoadLaw::Sawtooth),
        "load3-comanip" => load3_comanip(&mut s),
        "comanip" => comanip(&mut s),
        _ => return None,
    }
    Some(s)
}

/// `commissioning`: the procedure from the middle of the joints' ranges, as long as it lasts.
fn commissioning(s: &mut ScenarioSpec) {
    let c = CommissioningSpec::default();
    let lim = Limits::of(s.robot, &c);
    s.trajectory = TrajectorySpec {
        q0_rad: lim.middle().as_slice().to_vec(),
        lift_joints: vec![],
        commissioning: Some(c),
        ..TrajectorySpec::default()
    };
    s.duration_s = commissioning_duration_s(s);
}

/// `disturbance`: sines at 6, 7 and 8 Hz on joint 2.
fn disturbance(s: &mut ScenarioSpec) {
    s.human.enabled = true;
    s.disturbance.sines = [6.0, 7.0, 8.0]
        .iter()
        .map(|&f| SineDisturbance {
            joint: 2,
            amplitude_radps2: 1.0,
            freq_hz: f,
            phase_rad: 0.0,
        })
        .collect();
}

/// `chirp`: the single joint with a 6–8 Hz chirp.
fn chirp(s: &mut ScenarioSpec) {
    s.robot = Robot::SingleJoint;
    s.duration_s = 8.0;
    s.plant.mass_scale = 1.0;
    s.plant.friction_scale = 1.0;
    s.plant.link_bandwidth_hz = 0.0;
    s.trajectory = TrajectorySpec {
        q0_rad: vec![0.0],
        lift_joints: vec![],
        ..TrajectorySpec::default()
    };
    s.disturbance.chirps = vec![ChirpDisturbance {
        joint: 1,
        amplitude_radps2: 2.0,
        f0_hz: 6.0,
        f1_hz: 8.0,
        sweep_s: 8.0,
    }];
}

/// `load`, `load-sawtooth`: the 2-link arm holding the load of mass law `law`.
fn load_2link(s: &mut ScenarioSpec, law: LoadLaw) {
    s.robot = Robot::Arm2link;
    s.plant.mass_scale = 1.0;
    s.plant.friction_scale = 1.0;
    // Lichiardopol et al. assume rigid joints: stiff springs, light motors.
    s.plant.stiffness_nm_per_rad = vec![20_000.0, 20_000.0];
    s.plant.motor_inertia_kgm2 = vec![0.05, 0.05];
    s.plant.link_bandwidth_hz = 2.0;
    s.trajectory = TrajectorySpec {
        q0_rad: vec![0.5, 1.2],
        lift_joints: vec![],
        ..TrajectorySpec::default()
    };
    s.load = LoadSpec::paper002(law, 30.0);
    s.force = ForceSpec {
        fx_amplitude_n: 10.0,
        fy_amplitude_n: 10.0,
        freq_hz: 1.0,
    };
}

/// The rehabilitation robot's stiff torque-controlled SEAs, as `load3` drives them.
fn stiff_torque_drive(s: &mut ScenarioSpec) {
    s.plant.mass_scale = 1.0;
    s.plant.friction_scale = 1.0;
    s.plant.stiffness_nm_per_rad = vec![1e5, 1e5, 1e5];
    s.plant.motor_inertia_kgm2 = vec![0.05, 0.05, 0.05];
    s.plant.motor_coulomb_nm = vec![0.0, 0.0, 0.0];
    s.plant.motor_bandwidth_hz = 60.0;
    s.plant.drive = DriveMode::Torque;
}

/// `load3`, `load3-sawtooth`: the rehabilitation robot holding the load of mass law `law`.
fn load3(s: &mut ScenarioSpec, law: LoadLaw) {
    // Lichiardopol et al.'s loop on the rehabilitation robot: the estimator's torque is
    // applied through torque-controlled, nearly rigid SEAs (k_s = 1e5 N·m/rad, B = 0.05
    // kg·m²; the motor loop at 60 Hz, ζ = 0.7, gives a spring-torque loop at √((k_s +
    // K_p,m)/B) ≈ 1460 rad/s, well above the estimator's ρ ≤ 450 rad/s).
    stiff_torque_drive(s);
    s.duration_s = 6.0;
    // End effector at (0.63, 0.08) m, elbow bent: the estimation loop is a velocity loop
    // (the load creeps down at |u|/K_0), so start well inside the workspace.
    s.trajectory = TrajectorySpec {
        q0_rad: vec![1.2, -1.6, -0.4],
        lift_joints: vec![],
        ..TrajectorySpec::default()
    };
    s.load = LoadSpec::paper002(law, 0.0);
    s.force = ForceSpec {
        fx_amplitude_n: 10.0,
        fy_amplitude_n: 10.0,
        freq_hz: 1.0,
    };
}

/// `load3-comanip`: the rehabilitation robot with a constant leg, pushed by the operator.
fn load3_comanip(s: &mut ScenarioSpec) {
    // The drive and plant of `load3`.
    stiff_torque_drive(s);
    // Joint friction of Lichiardopol et al.'s comanipulation example (Sec. 5.2: a = 5
    // N·m·s, b = 2 N·m per joint), not modelled by the estimator.
    s.plant.link_viscous_nms = vec![5.0, 5.0, 5.0];
    s.plant.link_coulomb_nm = vec![2.0, 2.0, 2.0];
    s.duration_s = 6.0;
    s.trajectory = TrajectorySpec {
        q0_rad: vec![1.2, -1.6, -0.4],
        lift_joints: vec![],
        ..TrajectorySpec::default()
    };
    // A leg and foot of constant mass (Lichiardopol et al.'s Assumption 2), inside the
    // default gains' 3–15 kg.
    s.load = LoadSpec {
        law: LoadLaw::Constant,
        base_kg: 8.0,
        ..LoadSpec::default()
    };
    s.operator.enabled = true;
    s.operator.setpoint_m = [0.45, 0.30];
    // Passive while the gateway measures the weight (force.assist.weight_calibration_s).
    s.operator.start_s = 0.5;
}

/// `comanip`: the 2-link arm pushed by the operator.
fn comanip(s: &mut ScenarioSpec) {
    s.robot = Robot::Arm2link;
    s.duration_s = 8.0;
    s.plant.mass_scale = 1.0;
    s.plant.friction_scale = 1.0;
    // Lichiardopol et al., Sec. 5.2: a = 5 N·m·s, b = 2 N·m per joint (not in the
    // estimator).
    s.plant.link_viscous_nms = vec![5.0, 5.0];
    s.plant.link_coulomb_nm = vec![2.0, 2.0];
    // Stiff torque-controlled SEAs, as `load3`.
    s.plant.stiffness_nm_per_rad = vec![1e5, 1e5];
    s.plant.motor_inertia_kgm2 = vec![0.05, 0.05];
    s.plant.motor_coulomb_nm = vec![0.0, 0.0];
    s.plant.motor_bandwidth_hz = 60.0;
    s.plant.drive = DriveMode::Torque;
    // The paper's angles are absolute: (θ1, θ2) = (π/4, 0) is q = (π/4, −π/4).
    s.trajectory = TrajectorySpec {
        q0_rad: vec![core::f64::consts::FRAC_PI_4, -core::f64::consts::FRAC_PI_4],
        lift_joints: vec![],
        ..TrajectorySpec::default()
    };
    s.load = LoadSpec::paper002(LoadLaw::Exponential, 0.0);
    s.operator.enabled = true;
    // Sensors as every other scenario (VLX-60, 356A01): the gateway's assist runs on
    // its accelerometer-aided velocity (tests/integration/sim_comanip.rs).
}

/// Duration of a spec's commissioning procedure (s); the spec's own duration without one.
pub fn commissioning_duration_s(s: &ScenarioSpec) -> f64 {
    match &s.trajectory.commissioning {
        Some(c) => Program::layout(s.robot, &s.trajectory.q0_rad, c)
            .last()
            .map_or(s.duration_s, |seg| seg.t1_s),
        None => s.duration_s,
    }
}

/// Comma-separated built-in names.
pub fn known_names() -> String {
    BUILTIN
        .iter()
        .map(|(n, _)| *n)
        .collect::<Vec<_>>()
        .join(", ")
}

#[cfg(test)]
#[allow(clippy::expect_used, clippy::unwrap_used, clippy::panic)]
mod tests {
    use super::*;
    use crate::scenario::validate;

    #[test]
    fn all_builtins_validate() {
        for (name, _) in BUILTIN {
            let s = builtin_spec(name).expect("listed");
            assert_eq!(validate(&s), Ok(()), "{name}");
        }
        assert!(builtin_spec("nope").is_none());
    }
}
