//! Scenario descriptions: the built-in scenarios of the papers and user TOML files.
//!
//! A scenario is a [`ScenarioSpec`]: which robot, how its true parameters differ from the
//! nominal ones (eq. 5 model disturbances), the trajectory, the human torques, lumped
//! disturbances, the load, the end-effector force, the sensor models and the fault rates. Every
//! field has a default, so a TOML file names only what it changes, optionally starting from a
//! built-in with `base = "case2"`.
//!
//! ```toml
//! base = "case2"
//! description = "case 2 with a 10 % heavier robot and faults"
//! duration_s = 20.0
//! [plant]
//! mass_scale = 1.10
//! [faults]
//! drop = 0.001
//! ```

mod builtin;
pub mod commissioning;
mod file;
mod validate;

pub use builtin::{builtin_spec, known_names, BUILTIN};
pub use file::{line_col, parse_toml, parse_toml_with_base};
pub use validate::validate;

use serde::{Deserialize, Serialize};

/// Which robot.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Robot {
    /// The 3-link sitting rehabilitation robot (`ChainModel::rehab_3link`).
    Rehab3link,
    /// The single-joint robot of the HODO paper's Sec. IV (`ChainModel::single_joint_sec4`).
    SingleJoint,
    /// The 2-link horizontal arm of Lichiardopol et al., Sec. 5.1.2
    /// (`ChainModel::arm_2link_paper2`).
    Arm2link,
}

/// What the drive does with its commands.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum DriveMode {
    /// The drive's own computed-torque controller tracks the trajectory; the gateway's
    /// AssistCommand torques (with `--assist`) are added to the motor torques.
    #[default]
    Position,
    /// Joint-torque mode: the gateway's AssistCommand torques (with `--assist`) are the desired
    /// elastic joint torques `τ_d` of the drive's inner motor (spring-deflection) loop, and the
    /// trajectory loop is off. While no fresh active command arrives the drive holds the static
    /// joint torque of the initial equilibrium (robot and load at `q0`, as a brake would). This
    /// is how a torque-controlled SEA robot takes the `τ = τ_lin + Jᵀ F̂` of Lichiardopol et al.
    Torque,
}

/// True-plant deviations and series-elastic actuator parameters.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PlantSpec {
    /// True link masses and inertias = nominal × this (eq. 5 model disturbance).
    pub mass_scale: f64,
    /// True link viscous/Coulomb friction = nominal × this.
    pub friction_scale: f64,
    /// Spring stiffness k_s per joint (N·m/rad).
    pub stiffness_nm_per_rad: Vec<f64>,
    /// Zero-torque offset τ_0 per joint (N·m).
    pub torque_offset_nm: Vec<f64>,
    /// Motor inertia at the spring input (kg·m²).
    pub motor_inertia_kgm2: Vec<f64>,
    /// Motor viscous damping (N·m·s/rad).
    pub motor_damping_nms: Vec<f64>,
    /// Motor Coulomb friction (N·m).
    pub motor_coulomb_nm: Vec<f64>,
    /// Gear ratio (motor encoder angle = ratio × θ_m).
    pub gear_ratio: Vec<f64>,
    /// Internal integration rate (Hz), a multiple of 1 kHz and ≥ 10 kHz.
    pub internal_hz: u32,
    /// Link-loop natural frequency of the drive's controller (Hz); 0 turns the drive off.
    pub link_bandwidth_hz: f64,
    /// Motor-loop natural frequency (Hz).
    pub motor_bandwidth_hz: f64,
    /// Position (trajectory) or joint-torque drive.
    pub drive: DriveMode,
    /// True link viscous friction per joint (N·m·s/rad), replacing the model's × `friction_scale`
    /// (empty: the model's).
    pub link_viscous_nms: Vec<f64>,
    /// True link Coulomb friction per joint (N·m), replacing the model's × `friction_scale`
    /// (empty: the model's).
    pub link_coulomb_nm: Vec<f64>,
    /// True link masses (kg), replacing the model's × `mass_scale` (empty: the model's).
    pub link_mass_kg: Vec<f64>,
    /// True distances of the links' centres of mass from their joints, along the link (m),
    /// replacing the model's (empty: the model's).
    pub link_com_m: Vec<f64>,
    /// True link inertias about their centres of mass (kg·m²), replacing the model's ×
    /// `mass_scale` (empty: the model's).
    pub link_inertia_kgm2: Vec<f64>,
}

impl Default for PlantSpec {
    fn default() -> Self {
        Self {
            mass_scale: 1.05,
            friction_scale: 1.2,
            stiffness_nm_per_rad: vec![800.0, 600.0, 300.0],
            torque_offset_nm: vec![0.0, 0.0, 0.0],
            motor_inertia_kgm2: vec![0.08, 0.06, 0.03],
            motor_damping_nms: vec![0.5, 0.4, 0.2],
            motor_coulomb_nm: vec![0.3, 0.2, 0.1],
            gear_ratio: vec![1.0, 1.0, 1.0],
            internal_hz: 10_000,
            link_bandwidth_hz: 3.0,
            motor_bandwidth_hz: 20.0,
            drive: DriveMode::Position,
            link_viscous_nms: Vec::new(),
            link_coulomb_nm: Vec::new(),
            link_mass_kg: Vec::new(),
            link_com_m: Vec::new(),
            link_inertia_kgm2: Vec::new(),
        }
    }
}

/// The desired joint trajectory.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TrajectorySpec {
    /// Initial (and hold) configuration (rad).
    pub q0_rad: Vec<f64>,
    /// Periodic lifting motion `q_j(t) = q0_j + A (1 − cos 2πt/T)/2` on these 1-based joints
    /// (empty: all joints hold).
    pub lift_joints: Vec<usize>,
    /// Lifting amplitude A (rad), per entry of `lift_joints`.
    pub lift_amplitude_rad: f64,
    /// Lifting period T (s).
    pub lift_period_s: f64,
    /// The commissioning procedure ([`commissioning`]), replacing the lifting motion: static
    /// poses, the excitation trajectory and the known-payload segment.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub commissioning: Option<commissioning::CommissioningSpec>,
}

impl Default for TrajectorySpec {
    fn default() -> Self {
        Self {
            q0_rad: vec![0.0, -1.4, 1.4],
            lift_joints: vec![2],
            lift_amplitude_rad: 1.0,
            lift_period_s: 4.0,
            commissioning: None,
        }
    }
}

/// Random human torques: smooth pushes with random onsets, durations, amplitudes and signs.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct HumanSpec {
    /// On/off.
    pub enabled: bool,
    /// Peak torque per joint (N·m); each push draws its amplitude uniformly in [0.3, 1] × this.
    pub amplitude_nm: Vec<f64>,
    /// Mean time between push onsets (s, exponential).
    pub mean_interval_s: f64,
    /// Push duration range (s); the sin² envelope of duration T has its main lobe below 2/T Hz.
    pub duration_s: [f64; 2],
    /// Highest frequency of the push content (Hz); the carrier is drawn below `max_freq_hz − 2/T`.
    pub max_freq_hz: f64,
}

impl Default for HumanSpec {
    fn default() -> Self {
        Self {
            enabled: false,
            amplitude_nm: vec![4.0, 6.0, 1.5],
            mean_interval_s: 1.2,
            duration_s: [0.3, 1.5],
            max_freq_hz: 8.0,
        }
    }
}

/// One sinusoidal lumped disturbance `d_j = A sin(2π f t + φ)` (rad/s²) on a 1-based joint.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SineDisturbance {
    /// 1-based joint.
    pub joint: usize,
    /// Amplitude (rad/s²).
    pub amplitude_radps2: f64,
    /// Frequency (Hz).
    pub freq_hz: f64,
    /// Phase (rad).
    #[serde(default)]
    pub phase_rad: f64,
}

/// A linear chirp disturbance `d_j = A sin(2π (f0 t + (f1 − f0) t²/(2 T)))` for `t ≤ T`, then
/// continuing at `f1` with continuous phase (the HODO paper's Sec. IV: 6 → 8 Hz in 8 s, 2 rad/s²).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ChirpDisturbance {
    /// 1-based joint.
    pub joint: usize,
    /// Amplitude (rad/s²).
    pub amplitude_radps2: f64,
    /// Start frequency (Hz).
    pub f0_hz: f64,
    /// End frequency (Hz).
    pub f1_hz: f64,
    /// Sweep time T (s).
    pub sweep_s: f64,
}

/// Lumped disturbances added to the link accelerations.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct DisturbanceSpec {
    /// Sinusoids.
    pub sines: Vec<SineDisturbance>,
    /// Chirps.
    pub chirps: Vec<ChirpDisturbance>,
}

/// Load mass law at the end effector.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum LoadLaw {
    /// `m = base`.
    Constant,
    /// `m(t) = amplitude · e^(−t/tau) + base` (Lichiardopol et al.: 40 e^(−t/2) + 10).
    Exponential,
    /// Sawtooth from `base` to `base + amplitude` with period `period_s`
    /// (Lichiardopol et al., Fig. 10).
    Sawtooth,
}

/// The end-effector load.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct LoadSpec {
    /// Law.
    pub law: LoadLaw,
    /// Base mass (kg).
    pub base_kg: f64,
    /// Amplitude (kg).
    pub amplitude_kg: f64,
    /// Exponential time constant (s).
    pub tau_s: f64,
    /// Sawtooth period (s).
    pub period_s: f64,
    /// Payload the drive's controller assumes (kg).
    pub nominal_kg: f64,
}

impl Default for LoadSpec {
    fn default() -> Self {
        Self {
            law: LoadLaw::Constant,
            base_kg: 0.0,
            amplitude_kg: 0.0,
            tau_s: 2.0,
            period_s: 0.5,
            nominal_kg: 0.0,
        }
    }
}

impl LoadSpec {
    /// Lichiardopol et al.'s load (Sec. 5.1.2, Fig. 9–10): `m(t) = 40 e^(−t/2) + 10` kg, or the
    /// sawtooth between 10 and 50 kg with period 0.5 s; `nominal_kg` is what the drive's controller
    /// assumes.
    pub fn paper002(law: LoadLaw, nominal_kg: f64) -> Self {
        Self {
            law,
            base_kg: 10.0,
            amplitude_kg: 40.0,
            tau_s: 2.0,
            period_s: 0.5,
            nominal_kg,
        }
    }

    /// Load mass at time `t` (s).
    ///
    /// The sawtooth of Lichiardopol et al. is printed as `20(2(t/0.5 − ⌊t/0.5 − 0.5⌋) + 1) + 10`,
    /// which ranges over [50, 90) kg and contradicts the paper's own bounds `m ∈ [10, 50]`; the
    /// standard sawtooth `s = 2(x − ⌊x + ½⌋) ∈ [−1, 1)`, `x = t/0.5`, gives `m = 20 (s + 1) + 10 ∈
    /// [10, 50)`, which is what is implemented (generalised to `base + amplitude (s + 1)/2`).
    pub fn mass_kg(&self, t: f64) -> f64 {
        match self.law {
            LoadLaw::Constant => self.base_kg,
            LoadLaw::Exponential => self.amplitude_kg * (-t / self.tau_s).exp() + self.base_kg,
            LoadLaw::Sawtooth => {
                let x = t / self.period_s;
                let s = 2.0 * (x - (x + 0.5).floor());
                self.base_kg + self.amplitude_kg * (s + 1.0) / 2.0
            }
        }
    }
}

/// Cartesian force at the end effector `F = (Ax cos 2πft, Ay sin 2πft)` (N).
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ForceSpec {
    /// x amplitude (N).
    pub fx_amplitude_n: f64,
    /// y amplitude (N).
    pub fy_amplitude_n: f64,
    /// Frequency (Hz).
    pub freq_hz: f64,
}

/// The emulated human operator of Lichiardopol et al., Sec. 5.2 (eq. 55; `crate::operator`):
/// per Cartesian direction `F_H = sat_{±F_max}(K_d (T_d s + 1)/(T_PL s + 1) (x_d − x))` on the
/// true load position `x`, run once per 1 kHz sample (Tustin) and held over the sample; the force
/// acts at the end effector in addition to [`ForceSpec`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct OperatorSpec {
    /// On/off.
    pub enabled: bool,
    /// Set point `x_d` (m).
    pub setpoint_m: [f64; 2],
    /// `K_d` (N/m).
    pub kd_n_per_m: f64,
    /// `T_d` (s).
    pub td_s: f64,
    /// `T_PL` (s).
    pub tpl_s: f64,
    /// `F_max` (N).
    pub saturation_n: f64,
    /// The operator is passive (no force, filter at rest) before this time (s).
    pub start_s: f64,
}

impl Default for OperatorSpec {
    fn default() -> Self {
        Self {
            enabled: false,
            setpoint_m: [0.5, 0.5],
            kd_n_per_m: 250.0,
            td_s: 1.0,
            tpl_s: 1.0 / core::f64::consts::TAU,
            saturation_n: 250.0,
            start_s: 0.0,
        }
    }
}

/// Sensor model parameters.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SensorSpec {
    /// Encoder resolution (counts/turn).
    pub encoder_resolution: u32,
    /// Motor-encoder zero offsets (counts).
    pub motor_zero_offset: Vec<u32>,
    /// Link-encoder zero offsets (counts).
    pub link_zero_offset: Vec<u32>,
    /// Motor-encoder directions (±1).
    pub motor_direction: Vec<i8>,
    /// Link-encoder directions (±1).
    pub link_direction: Vec<i8>,
    /// Encoder noise amplitude A (rad); σ = A √0.5.
    pub encoder_noise_rad: f64,
    /// Probability per encoder frame of the Warning (signal low) bit.
    pub encoder_warning_rate: f64,
    /// Accelerometer distances from the joints (m).
    pub accel_radius_m: Vec<f64>,
    /// Sensitivities (mV/g), per link [X, Y, Z].
    pub accel_sensitivity_mv_per_g: Vec<[f64; 3]>,
    /// Conditioner gain.
    pub accel_gain: f64,
    /// Piezo discharge time constant τ_d (s).
    pub accel_tau_d_s: f64,
    /// White noise per axis (m/s² rms).
    pub accel_noise_mps2: f64,
    /// Structural mode frequency per link (Hz); 0 disables.
    pub vibration_hz: Vec<f64>,
    /// Structural mode damping ratio.
    pub vibration_zeta: f64,
    /// Coupling κ from tangential acceleration to the mode.
    pub vibration_coupling: f64,
    /// White excitation of the mode (m/s² rms, drawn per 1 kHz sample).
    pub vibration_excitation_mps2: f64,
    /// Bus time of the first frame after the sample instant (µs).
    pub latency_us: f64,
    /// Spacing between consecutive frames of one sample (µs).
    pub frame_spacing_us: f64,
    /// Uniform jitter added to each frame (µs).
    pub jitter_us: f64,
}

impl Default for SensorSpec {
    fn default() -> Self {
        Self {
            encoder_resolution: 262_144,
            motor_zero_offset: vec![1200, 250_000, 77_777],
            link_zero_offset: vec![4000, 131_072, 9000],
            motor_direction: vec![1, -1, 1],
            link_direction: vec![1, 1, 1],
            encoder_noise_rad: 2.618e-5,
            encoder_warning_rate: 0.0,
            accel_radius_m: vec![0.25, 0.22, 0.12],
            accel_sensitivity_mv_per_g: vec![
                [5.12, 4.98, 5.05],
                [4.91, 5.07, 5.00],
                [5.03, 5.10, 4.95],
            ],
            accel_gain: 100.0,
            accel_tau_d_s: 0.5,
            accel_noise_mps2: 0.03,
            vibration_hz: vec![55.0, 65.0, 75.0],
            vibration_zeta: 0.02,
            vibration_coupling: 0.02,
            vibration_excitation_mps2: 0.002,
            latency_us: 50.0,
            frame_spacing_us: 40.0,
            jitter_us: 20.0,
        }
    }
}

/// Fault rates (probability per frame, except `stuck`: per frame, start of a stuck episode).
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct FaultSpec {
    /// Frame not sent.
    pub drop: f64,
    /// Frame sent twice.
    pub duplicate: f64,
    /// Frame delayed by 1.5–5 ms.
    pub late: f64,
    /// Sensor value frozen for 10–100 ms (counter keeps running).
    pub stuck: f64,
    /// One payload bit flipped, or (one time in four) the frame truncated by one byte.
    pub corrupt: f64,
    /// Encoder Error flag set (count invalid).
    pub encoder_error: f64,
    /// Accelerometer overload (one axis railed and flagged).
    pub overload: f64,
}

impl FaultSpec {
    /// The rates of the `case2-faults` scenario.
    pub fn typical() -> Self {
        Self {
            drop: 1e-3,
            duplicate: 5e-4,
            late: 5e-4,
            stuck: 1e-4,
            corrupt: 5e-4,
            encoder_error: 2e-4,
            overload: 2e-4,
        }
    }
    /// Any fault enabled?
    pub fn any(&self) -> bool {
        [
            self.drop,
            self.duplicate,
            self.late,
            self.stuck,
            self.corrupt,
            self.encoder_error,
            self.overload,
        ]
        .iter()
        .any(|&p| p > 0.0)
    }
}

/// Everything that defines a scenario.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ScenarioSpec {
    /// Built-in scenario to start from (TOML files only).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub base: Option<String>,
    /// Name.
    pub name: String,
    /// One-line description.
    pub description: String,
    /// Default duration for the CLI (s).
    pub duration_s: f64,
    /// Robot.
    pub robot: Robot,
    /// Plant.
    pub plant: PlantSpec,
    /// Trajectory.
    pub trajectory: TrajectorySpec,
    /// Human torques.
    pub human: HumanSpec,
    /// Lumped disturbances.
    pub disturbance: DisturbanceSpec,
    /// Load.
    pub load: LoadSpec,
    /// End-effector force.
    pub force: ForceSpec,
    /// Emulated human operator at the end effector.
    pub operator: OperatorSpec,
    /// Sensors.
    pub sensors: SensorSpec,
    /// Faults.
    pub faults: FaultSpec,
}

impl Default for ScenarioSpec {
    fn default() -> Self {
        Self {
            base: None,
            name: "custom".into(),
            description: String::new(),
            duration_s: 10.0,
            robot: Robot::Rehab3link,
            plant: PlantSpec::default(),
            trajectory: TrajectorySpec::default(),
            human: HumanSpec::default(),
            disturbance: DisturbanceSpec::default(),
            load: LoadSpec::default(),
            force: ForceSpec::default(),
            operator: OperatorSpec::default(),
            sensors: SensorSpec::default(),
            faults: FaultSpec::default(),
        }
    }
}

/// Number of joints of a robot.
pub fn robot_joints(r: Robot) -> usize {
    match r {
        Robot::Rehab3link => 3,
        Robot::SingleJoint => 1,
        Robot::Arm2link => 2,
    }
}

#[cfg(test)]
#[allow(clippy::expect_used, clippy::unwrap_used, clippy::panic)]
mod tests {
    use super::*;

    #[test]
    fn load_laws_match_paper_002() {
        let mut l = builtin_spec("load").expect("load").load;
        for t in [0.0, 0.5, 1.0, 2.0, 5.0, 10.0] {
            let expect = 40.0 * f64::exp(-t / 2.0) + 10.0;
            assert!((l.mass_kg(t) - expect).abs() < 1e-12);
        }
        l.law = LoadLaw::Sawtooth;
        assert!((l.mass_kg(0.0) - 30.0).abs() < 1e-12);
        assert!((l.mass_kg(0.125) - 40.0).abs() < 1e-12);
        assert!((l.mass_kg(0.2499) - 49.992).abs() < 1e-9);
        assert!((l.mass_kg(0.25) - 10.0).abs() < 1e-12);
        for k in 0..1000 {
            let m = l.mass_kg(k as f64 * 0.00731);
            assert!((10.0..50.0).contains(&m));
        }
    }
}
