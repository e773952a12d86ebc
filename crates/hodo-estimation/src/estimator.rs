//! The per-cycle estimation pipeline for all joints: sensor values → joint angles → elastic
//! torque → GM, SOSML, HODO and sliding-mode momentum observers → Butterworth on every output
//! channel. Pure, allocation-free, never panics. The sans-IO [`hodo_core`] calls it once per
//! assembled 1 kHz cycle.
//!
//! API CONTRACT (stubs; the estimation-core issue fills the bodies and may add fields, but keeps
//! these names):
//! - [`EstimatorConfig`] is the serde (TOML) form; [`EstimatorParams::from_config`] validates it
//!   once into immutable parameters; [`EstimatorParams::rehab_default`] is the built-in robot.
//! - [`EstimatorState::new`] is a fresh state (reset = new state); [`EstimatorState::step`] runs
//!   one cycle.
//!
//! Additions by the estimation-core issue: [`Validity::position`] / [`Validity::velocity`],
//! [`JointEstimate::hodo_disturbance_rad_s2`], the full config tree, [`EstimatorParams`] fields
//! (notably `hurwitz`, the per-joint Appendix check that `check-config` prints, and `joint`, the
//! calibrations), [`EstimatorConfig::single_joint_sec4`], [`EstimatorParams::single_joint_sec4`],
//! [`RECOVERY_SAMPLES`] and [`default_gains`].
//!
//! # TOML form (every key optional; defaults = [`EstimatorConfig::rehab_default`])
//! ```toml
//! fs_hz = 1000.0
//! [robot]
//! gravity_mps2 = [0.0, -9.80665]
//! payload_kg = 0.0
//! links = [ { length_m = 0.40, mass_kg = 4.0, com_m = 0.18, inertia_kgm2 = 0.0633, viscous_nms = 0.5, coulomb_nm = 0.3 }, … ]
//! [[joints]]                      # one per link
//! stiffness_nm_per_rad = 800.0
//! zero_torque_offset_nm = 0.0
//! gear_ratio = 1.0
//! motor_encoder = { resolution_counts = 262144, zero_offset_counts = 1200, direction = 1 }
//! link_encoder = { resolution_counts = 262144, zero_offset_counts = 4000, direction = 1 }
//! accel = { sensitivity_mv_per_g = [5.12, 4.98, 5.05], conditioner_gain = 100.0, mounting_radius_m = 0.25, full_scale_v = 10.0 }
//! [velocity]
//! filter = { kind = "none" }      # or { kind = "first_order", cutoff_hz = 150.0 } / "butterworth2"
//! max_abs_rad_s = 50.0
//! [accelerometer]
//! gravity_compensation = false
//! discharge_time_constant_s = 0.5
//! [observer]
//! model_friction = true
//! coulomb_smoothing_rad_s = 0.01
//! external_torque_compensation = true
//! gm = { km_per_s = [50.0, 50.0, 50.0] }
//! sosml = { k1 = [..], k2 = [..], k3 = [..], k4 = [..] }
//! hodo = { k1 = [..], k2 = [..], k3 = [..], k4 = [..], k5 = [..], k6 = [..], l1_rad_s = [..] }
//! smo = { t1 = [..], t2 = [..], s1 = [..], s2 = [..] }
//! [output_filter]
//! order = 5
//! cutoff_hz = 50.0
//! [gm_force]
//! min_singular_value_m = 0.02
//! ```

use crate::filter::{SosCoeffs, SosFilter};
use crate::model::{ChainModel, JointVector, LinkParams, MAX_JOINTS};
use crate::observer::gm::{GmParams, GmState};
use crate::observer::hodo::{hurwitz_report, HodoParams, HodoState, HurwitzReport};
use crate::observer::smo::{SmoParams, SmoState};
use crate::observer::sosml::{SosmlParams, SosmlState};
use crate::observer::GainError;
use crate::sensors::{MAX_BRIDGE_SAMPLES, 
    elastic_torque_nm, joint_accels_from_tangential, AccelCalibration, EncoderCalibration, EncoderUnwrap, HighPassState, VelocityFilter,
    VelocityParams, VelocityState,
};

/// One encoder reading as decoded from its frame.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct EncoderSample {
    /// Absolute count within one turn.
    pub count: u32,
    /// The encoder's error flag.
    pub error: bool,
}

/// One accelerometer reading as decoded from its frame.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct AccelSample {
    /// Conditioned output voltages X (tangential), Y (radial), Z (normal to the plane), in V.
    pub volts: [f64; 3],
    /// Any axis overloaded.
    pub overload: bool,
    /// Sensor/conditioner fault.
    pub fault: bool,
}

/// Inputs of one joint in one cycle; `None` when the frame was missing or stale.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct JointInput {
    /// Motor-side encoder.
    pub motor: Option<EncoderSample>,
    /// Link-side encoder.
    pub link: Option<EncoderSample>,
    /// Link accelerometer.
    pub accel: Option<AccelSample>,
}

/// Inputs of one cycle.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct CycleInput {
    /// Per joint (first `n` used).
    pub joints: [JointInput; MAX_JOINTS],
}

/// Validity of each estimate of one joint.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Validity {
    /// HODO acceleration.
    pub hodo: bool,
    /// SOSML acceleration.
    pub sosml: bool,
    /// Momentum-observer acceleration.
    pub momentum: bool,
    /// Accelerometer-derived acceleration.
    pub accelerometer: bool,
    /// Dual-encoder torque.
    pub torque: bool,
    /// GM external torque.
    pub ext_torque: bool,
    /// Link angle `q_rad` (link encoder valid this cycle).
    pub position: bool,
    /// Velocity `dq_rad_s`.
    pub velocity: bool,
}

/// Estimates of one joint in one cycle (SI units). When a value is invalid it holds its last
/// valid value (0 before the first); consult [`Validity`].
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct JointEstimate {
    /// Link-side angle (rad).
    pub q_rad: f64,
    /// Filtered joint velocity (rad/s).
    pub dq_rad_s: f64,
    /// HODO acceleration before the low-pass (rad/s²).
    pub hodo_raw: f64,
    /// HODO acceleration, low-pass filtered.
    pub hodo: f64,
    /// SOSML acceleration, filtered.
    pub sosml: f64,
    /// Sliding-mode momentum-observer acceleration, filtered.
    pub momentum: f64,
    /// Accelerometer-derived acceleration, filtered.
    pub accelerometer: f64,
    /// Accelerometer-derived acceleration before the low-pass (rad/s²).
    pub accelerometer_raw: f64,
    /// Elastic joint torque (N·m).
    pub torque_nm: f64,
    /// GM-observer external torque (N·m).
    pub ext_torque_nm: f64,
    /// HODO lumped-disturbance observation `x̂₂` (rad/s², unfiltered).
    pub hodo_disturbance_rad_s2: f64,
    /// Validity flags.
    pub valid: Validity,
}

/// Estimates of one cycle.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct CycleOutput {
    /// Per joint (first `n` used).
    pub joints: [JointEstimate; MAX_JOINTS],
    /// `J^{-T} τ̂_ext` from the GM observer at the end effector (N), base frame: the least-squares
    /// solution `(J Jᵀ)⁻¹ J τ̂_ext` of `Jᵀ F = τ̂_ext`.
    pub gm_force_n: [f64; 2],
    /// Whether `gm_force_n` is valid (valid inputs, Jacobian not singular).
    pub gm_force_valid: bool,
}

// ───────────────────────────── configuration (TOML form) ─────────────────────────────

/// TOML form of every estimation parameter (robot model, calibrations, gains, filters). Every
/// section and field is optional and defaults to [`EstimatorConfig::rehab_default`]; unknown
/// fields are errors. Per-joint lists must have one entry per link.
#[derive(Debug, Clone, PartialEq, serde::Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct EstimatorConfig {
    /// Sample rate (Hz).
    pub fs_hz: f64,
    /// Nominal robot model `M̂, Ĉ, ĝ`.
    pub robot: RobotConfig,
    /// Per-joint sensor calibrations, one per link.
    pub joints: Vec<JointConfig>,
    /// Velocity estimation.
    pub velocity: VelocityConfig,
    /// Accelerometer processing.
    pub accelerometer: AccelerometerConfig,
    /// Observer gains and options.
    pub observer: ObserverConfig,
    /// The Butterworth low-pass on every output acceleration channel.
    pub output_filter: OutputFilterConfig,
    /// End-effector force from the GM external torque.
    pub gm_force: GmForceConfig,
}

/// Nominal robot model.
#[derive(Debug, Clone, PartialEq, serde::Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct RobotConfig {
    /// Links from the base (1 to 3).
    pub links: Vec<LinkParams>,
    /// Gravity vector in the base frame (m/s²).
    pub gravity_mps2: [f64; 2],
    /// Point mass at the end effector (kg).
    pub payload_kg: f64,
}

/// Sensors of one joint.
#[derive(Debug, Clone, Copy, PartialEq, serde::Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields)]
pub struct JointConfig {
    /// Spring stiffness `k_s` (N·m/rad).
    pub stiffness_nm_per_rad: f64,
    /// Zero-torque offset `τ₀` (N·m).
    #[serde(default)]
    pub zero_torque_offset_nm: f64,
    /// Gear ratio `N` between motor-side encoder and spring input.
    #[serde(default = "one")]
    pub gear_ratio: f64,
    /// Motor-side encoder.
    pub motor_encoder: EncoderCalibration,
    /// Link-side encoder.
    pub link_encoder: EncoderCalibration,
    /// The link's accelerometer.
    pub accel: AccelCalibration,
}

fn one() -> f64 {
    1.0
}

/// Velocity estimation.
#[derive(Debug, Clone, Copy, PartialEq, serde::Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct VelocityConfig {
    /// Low-pass after the backward difference.
    pub filter: VelocityFilter,
    /// Differences above this are encoder glitches (rad/s).
    pub max_abs_rad_s: f64,
}

/// Accelerometer processing.
#[derive(Debug, Clone, Copy, PartialEq, serde::Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct AccelerometerConfig {
    /// Subtract the gravity projection passed through the sensor's high-pass model.
    pub gravity_compensation: bool,
    /// Discharge time constant `τ_d` of the 356A01 + conditioner (s).
    pub discharge_time_constant_s: f64,
}

/// Observer options and per-joint gains (each list has one entry per joint).
#[derive(Debug, Clone, PartialEq, serde::Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct ObserverConfig {
    /// Include the nominal friction `b q̇ + f_c sat(q̇/ε)` in the model terms.
    pub model_friction: bool,
    /// `ε` of the smoothed Coulomb sign (rad/s).
    pub coulomb_smoothing_rad_s: f64,
    /// Compensate the GM external torque in the HODO (Sec. V-C, eq. 19).
    pub external_torque_compensation: bool,
    /// Generalized-momentum observer.
    pub gm: GmConfig,
    /// SOSML estimator.
    pub sosml: SosmlConfig,
    /// HODO estimator.
    pub hodo: HodoConfig,
    /// Sliding-mode momentum observer baseline.
    pub smo: SmoConfig,
}

/// GM gains.
#[derive(Debug, Clone, PartialEq, serde::Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields)]
pub struct GmConfig {
    /// `K_m` per joint (1/s).
    pub km_per_s: Vec<f64>,
}

/// SOSML gains per joint.
#[derive(Debug, Clone, PartialEq, serde::Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields)]
pub struct SosmlConfig {
    /// `K₁`.
    pub k1: Vec<f64>,
    /// `K₂`.
    pub k2: Vec<f64>,
    /// `K₃`.
    pub k3: Vec<f64>,
    /// `K₄`.
    pub k4: Vec<f64>,
}

/// HODO gains per joint.
#[derive(Debug, Clone, PartialEq, serde::Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields)]
pub struct HodoConfig {
    /// `K₁`.
    pub k1: Vec<f64>,
    /// `K₂`.
    pub k2: Vec<f64>,
    /// `K₃`.
    pub k3: Vec<f64>,
    /// `K₄`.
    pub k4: Vec<f64>,
    /// `K₅`.
    pub k5: Vec<f64>,
    /// `K₆`.
    pub k6: Vec<f64>,
    /// `L₁` of Assumption 1 (rad/s): the Hurwitz check covers `0 < |e₁| ≤ L₁`.
    pub l1_rad_s: Vec<f64>,
}

/// SMO gains per joint.
#[derive(Debug, Clone, PartialEq, serde::Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields)]
pub struct SmoConfig {
    /// `T₁`.
    pub t1: Vec<f64>,
    /// `T₂`.
    pub t2: Vec<f64>,
    /// `S₁`.
    pub s1: Vec<f64>,
    /// `S₂`.
    pub s2: Vec<f64>,
}

/// Output Butterworth.
#[derive(Debug, Clone, Copy, PartialEq, serde::Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct OutputFilterConfig {
    /// Order.
    pub order: usize,
    /// Cutoff (Hz).
    pub cutoff_hz: f64,
}

/// End-effector force from `τ̂_ext`.
#[derive(Debug, Clone, Copy, PartialEq, serde::Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct GmForceConfig {
    /// The force is invalid when the smallest singular value of `J` is below this (m).
    pub min_singular_value_m: f64,
}

/// Default gains of the rehabilitation robot (per joint, identical for all joints), tuned at
/// 1 kHz with the 18-bit encoder quantization on the 3-link robot (`tests/estimator_rehab.rs`).
///
/// The sign gains are small: with velocity from differentiated quantized angles, the
/// discontinuous terms pass quantization noise, so the linear terms set the bandwidth. HODO:
/// `s³ + K₂s² + K₄s + K₆` with `K₆ = 0.45 K₂K₄` (Routh: `K₂K₄ > K₆`; Appendix: `K₂K₄ > 2K₆`
/// keeps `A` Hurwitz for every `L₁`). `K₂ = 450 /s`: higher gains track faster disturbances
/// (the Sec. IV-A test uses twice the bandwidth, `tests/paper_hodo.rs`) but pass more
/// velocity-quantization noise; lower gains lean on the nominal model, whose torque term carries
/// the quantization of both encoders times `k_s` (~0.015 N·m).
pub mod default_gains {
    /// HODO `[K1..K6]`.
    pub const HODO: [f64; 6] = [1.0, 450.0, 5.0, 1.75e4, 50.0, 0.45 * 450.0 * 1.75e4];
    /// SOSML `[K1..K4]`: same `K1, K2` as the HODO (same noise level).
    pub const SOSML: [f64; 4] = [1.0, 450.0, 5.0, 2.0e4];
    /// SMO `[T1, T2, S1, S2]` (momentum units: `S1` in N·m/s); `S2 = (T2/1.4)²`, damping ≈ 0.7.
    pub const SMO: [f64; 4] = [2.0, 450.0, 10.0, 1.0e5];
    /// GM `K_m` (1/s): 8 Hz corner.
    pub const GM_KM: f64 = 50.0;
    /// `L₁` (rad/s).
    pub const L1: f64 = 10.0;
}

impl Default for EstimatorConfig {
    fn default() -> Self {
        Self::rehab_default()
    }
}
impl Default for RobotConfig {
    fn default() -> Self {
        let m = ChainModel::rehab_3link();
        Self { links: m.links().to_vec(), gravity_mps2: m.gravity(), payload_kg: 0.0 }
    }
}
impl Default for VelocityConfig {
    fn default() -> Self {
        Self { filter: VelocityFilter::None, max_abs_rad_s: 50.0 }
    }
}
impl Default for AccelerometerConfig {
    fn default() -> Self {
        Self { gravity_compensation: false, discharge_time_constant_s: 0.5 }
    }
}
impl Default for OutputFilterConfig {
    fn default() -> Self {
        Self { order: 5, cutoff_hz: 50.0 }
    }
}
impl Default for GmForceConfig {
    fn default() -> Self {
        Self { min_singular_value_m: 0.02 }
    }
}
impl ObserverConfig {
    /// Default gains for `n` joints.
    pub fn defaults_for(n: usize) -> Self {
        use default_gains as d;
        let v = |x: f64| vec![x; n];
        Self {
            model_friction: true,
            coulomb_smoothing_rad_s: 0.01,
            external_torque_compensation: true,
            gm: GmConfig { km_per_s: v(d::GM_KM) },
            sosml: SosmlConfig { k1: v(d::SOSML[0]), k2: v(d::SOSML[1]), k3: v(d::SOSML[2]), k4: v(d::SOSML[3]) },
            hodo: HodoConfig {
                k1: v(d::HODO[0]),
                k2: v(d::HODO[1]),
                k3: v(d::HODO[2]),
                k4: v(d::HODO[3]),
                k5: v(d::HODO[4]),
                k6: v(d::HODO[5]),
                l1_rad_s: v(d::L1),
            },
            smo: SmoConfig { t1: v(d::SMO[0]), t2: v(d::SMO[1]), s1: v(d::SMO[2]), s2: v(d::SMO[3]) },
        }
    }
}
impl Default for ObserverConfig {
    fn default() -> Self {
        Self::defaults_for(3)
    }
}

impl EstimatorConfig {
    /// The built-in simulated 3-link rehabilitation robot with the calibration of `SENSORS.md`
    /// (nominal model = [`ChainModel::rehab_3link`]).
    pub fn rehab_default() -> Self {
        let motor_zero = [1200, 250_000, 77_777];
        let link_zero = [4000, 131_072, 9000];
        let motor_dir = [1, -1, 1];
        let stiffness = [800.0, 600.0, 300.0];
        let radius = [0.25, 0.22, 0.12];
        let sens = [[5.12, 4.98, 5.05], [4.91, 5.07, 5.00], [5.03, 5.10, 4.95]];
        let joints = (0..3)
            .map(|i| JointConfig {
                stiffness_nm_per_rad: stiffness[i],
                zero_torque_offset_nm: 0.0,
                gear_ratio: 1.0,
                motor_encoder: EncoderCalibration::vlx60(motor_zero[i], motor_dir[i]),
                link_encoder: EncoderCalibration::vlx60(link_zero[i], 1),
                accel: AccelCalibration { sensitivity_mv_per_g: sens[i], conditioner_gain: 100.0, mounting_radius_m: radius[i], full_scale_v: 10.0 },
            })
            .collect();
        Self {
            fs_hz: 1000.0,
            robot: RobotConfig::default(),
            joints,
            velocity: VelocityConfig::default(),
            accelerometer: AccelerometerConfig::default(),
            observer: ObserverConfig::defaults_for(3),
            output_filter: OutputFilterConfig::default(),
            gm_force: GmForceConfig::default(),
        }
    }

    /// The single-joint robot of the HODO paper, Sec. IV ([`ChainModel::single_joint_sec4`]):
    /// one joint, ideal encoders with zero offsets, default gains, no friction.
    pub fn single_joint_sec4() -> Self {
        let m = ChainModel::single_joint_sec4();
        let mut c = Self::rehab_default();
        c.robot = RobotConfig { links: m.links().to_vec(), gravity_mps2: m.gravity(), payload_kg: 0.0 };
        c.joints = vec![JointConfig {
            stiffness_nm_per_rad: 1000.0,
            zero_torque_offset_nm: 0.0,
            gear_ratio: 1.0,
            motor_encoder: EncoderCalibration::vlx60(0, 1),
            link_encoder: EncoderCalibration::vlx60(0, 1),
            accel: AccelCalibration { sensitivity_mv_per_g: [5.0; 3], conditioner_gain: 100.0, mounting_radius_m: 0.5, full_scale_v: 10.0 },
        }];
        c.observer = ObserverConfig::defaults_for(1);
        c
    }
}

// ───────────────────────────── validated parameters ─────────────────────────────

/// Errors validating an [`EstimatorConfig`].
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ParamError {
    /// A parameter is out of its valid range.
    #[error("{path}: {what}")]
    Invalid {
        /// Dotted path of the parameter, e.g. `observer.hodo.k1`.
        path: String,
        /// What is wrong and what was expected.
        what: String,
    },
}

fn invalid(path: impl Into<String>, what: impl Into<String>) -> ParamError {
    ParamError::Invalid { path: path.into(), what: what.into() }
}

/// Sensor parameters of one joint (validated).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct JointParams {
    /// `k_s` (N·m/rad).
    pub stiffness_nm_per_rad: f64,
    /// `τ₀` (N·m).
    pub zero_torque_offset_nm: f64,
    /// `N`.
    pub gear_ratio: f64,
    /// Motor-side encoder.
    pub motor_encoder: EncoderCalibration,
    /// Link-side encoder.
    pub link_encoder: EncoderCalibration,
    /// Accelerometer.
    pub accel: AccelCalibration,
}

/// Immutable, validated estimation parameters.
#[derive(Debug, Clone, PartialEq)]
pub struct EstimatorParams {
    /// Number of joints.
    pub joints: usize,
    /// Sample period (s).
    pub dt_s: f64,
    /// Nominal model.
    pub model: ChainModel,
    /// Per-joint sensors (entries `≥ joints` copy joint 0 and are unused).
    pub joint: [JointParams; MAX_JOINTS],
    /// Velocity estimation.
    pub velocity: VelocityParams,
    /// Accelerometer gravity compensation on/off.
    pub gravity_compensation: bool,
    /// `(α, gain)` of the high-pass model ([`HighPassState::coefficients`]).
    pub highpass: (f64, f64),
    /// Friction modelled in the nominal terms.
    pub model_friction: bool,
    /// Coulomb smoothing `ε` (rad/s).
    pub coulomb_smoothing_rad_s: f64,
    /// External-torque compensation in the HODO.
    pub external_torque_compensation: bool,
    /// GM gains per joint.
    pub gm: [GmParams; MAX_JOINTS],
    /// SOSML gains per joint.
    pub sosml: [SosmlParams; MAX_JOINTS],
    /// HODO gains per joint.
    pub hodo: [HodoParams; MAX_JOINTS],
    /// SMO gains per joint.
    pub smo: [SmoParams; MAX_JOINTS],
    /// Appendix stability check per joint (what `check-config` prints).
    pub hurwitz: [HurwitzReport; MAX_JOINTS],
    /// Output Butterworth coefficients.
    pub output_filter: SosCoeffs,
    /// GM force singularity threshold (m).
    pub gm_force_min_singular_value_m: f64,
}

fn fill<T: Copy>(a: [Option<T>; MAX_JOINTS]) -> Result<[T; MAX_JOINTS], ParamError> {
    let first = a[0].ok_or_else(|| invalid("observer", "no joints"))?;
    Ok(a.map(|x| x.unwrap_or(first)))
}

fn per_joint<'a>(path: &str, v: &'a [f64], n: usize) -> Result<&'a [f64], ParamError> {
    if v.len() != n {
        return Err(invalid(path, format!("needs one value per joint ({n}), got {}", v.len())));
    }
    Ok(v)
}

impl EstimatorParams {
    /// Validate a config. Errors name the dotted path of the offending parameter.
    pub fn from_config(cfg: &EstimatorConfig) -> Result<Self, ParamError> {
        if !(cfg.fs_hz.is_finite() && cfg.fs_hz > 0.0) {
            return Err(invalid("fs_hz", format!("must be finite and > 0, got {}", cfg.fs_hz)));
        }
        let dt_s = 1.0 / cfg.fs_hz;
        let model = ChainModel::new(&cfg.robot.links, cfg.robot.gravity_mps2, cfg.robot.payload_kg).map_err(|e| {
            let path = match &e {
                crate::model::ModelError::BadLinkCount(_) => "robot.links".to_string(),
                crate::model::ModelError::BadParam { link: 0, .. } => "robot".to_string(),
                crate::model::ModelError::BadParam { link, what, .. } => format!("robot.links[{}].{what}", link - 1),
            };
            invalid(path, e.to_string())
        })?;
        let n = model.joints();
        if cfg.joints.len() != n {
            return Err(invalid("joints", format!("needs one entry per link ({n}), got {}", cfg.joints.len())));
        }
        let mut joint = [None; MAX_JOINTS];
        for (i, j) in cfg.joints.iter().enumerate() {
            let p = |f: &str| format!("joints[{i}].{f}");
            for (name, v) in [("stiffness_nm_per_rad", j.stiffness_nm_per_rad), ("gear_ratio", j.gear_ratio)] {
                if !(v.is_finite() && v > 0.0) {
                    return Err(invalid(p(name), format!("must be finite and > 0, got {v}")));
                }
            }
            if !j.zero_torque_offset_nm.is_finite() {
                return Err(invalid(p("zero_torque_offset_nm"), "must be finite"));
            }
            j.motor_encoder.check().map_err(|w| invalid(p("motor_encoder"), w))?;
            j.link_encoder.check().map_err(|w| invalid(p("link_encoder"), w))?;
            j.accel.check().map_err(|w| invalid(p("accel"), w))?;
            joint[i] = Some(JointParams {
                stiffness_nm_per_rad: j.stiffness_nm_per_rad,
                zero_torque_offset_nm: j.zero_torque_offset_nm,
                gear_ratio: j.gear_ratio,
                motor_encoder: j.motor_encoder,
                link_encoder: j.link_encoder,
                accel: j.accel,
            });
        }
        let j0 = joint[0].ok_or_else(|| invalid("joints", "at least one joint"))?;
        let joint = joint.map(|j| j.unwrap_or(j0));

        let velocity = VelocityParams::new(cfg.velocity.filter, dt_s, cfg.velocity.max_abs_rad_s).map_err(|w| invalid("velocity", w))?;
        let tau_d = cfg.accelerometer.discharge_time_constant_s;
        if !(tau_d.is_finite() && tau_d > 0.0) {
            return Err(invalid("accelerometer.discharge_time_constant_s", format!("must be finite and > 0, got {tau_d}")));
        }
        let o = &cfg.observer;
        if !(o.coulomb_smoothing_rad_s.is_finite() && o.coulomb_smoothing_rad_s > 0.0) {
            return Err(invalid("observer.coulomb_smoothing_rad_s", format!("must be finite and > 0, got {}", o.coulomb_smoothing_rad_s)));
        }
        let gain_err = |section: &str, i: usize, e: GainError| {
            let name = if e.name == "dt_s" { "fs_hz".to_string() } else { format!("observer.{section}.{}[{i}]", e.name) };
            invalid(name, format!("must be {}, got {}", e.rule, e.value))
        };
        let km = per_joint("observer.gm.km_per_s", &o.gm.km_per_s, n)?;
        let s = &o.sosml;
        let sk = [
            per_joint("observer.sosml.k1", &s.k1, n)?,
            per_joint("observer.sosml.k2", &s.k2, n)?,
            per_joint("observer.sosml.k3", &s.k3, n)?,
            per_joint("observer.sosml.k4", &s.k4, n)?,
        ];
        let h = &o.hodo;
        let hk = [
            per_joint("observer.hodo.k1", &h.k1, n)?,
            per_joint("observer.hodo.k2", &h.k2, n)?,
            per_joint("observer.hodo.k3", &h.k3, n)?,
            per_joint("observer.hodo.k4", &h.k4, n)?,
            per_joint("observer.hodo.k5", &h.k5, n)?,
            per_joint("observer.hodo.k6", &h.k6, n)?,
        ];
        let l1 = per_joint("observer.hodo.l1_rad_s", &h.l1_rad_s, n)?;
        let m = &o.smo;
        let mk = [
            per_joint("observer.smo.t1", &m.t1, n)?,
            per_joint("observer.smo.t2", &m.t2, n)?,
            per_joint("observer.smo.s1", &m.s1, n)?,
            per_joint("observer.smo.s2", &m.s2, n)?,
        ];
        let mut gm = [None; MAX_JOINTS];
        let mut sosml = [None; MAX_JOINTS];
        let mut hodo = [None; MAX_JOINTS];
        let mut smo = [None; MAX_JOINTS];
        let mut hurwitz = [None; MAX_JOINTS];
        for i in 0..n {
            gm[i] = Some(GmParams::new(km[i], dt_s).map_err(|e| gain_err("gm", i, GainError { name: "km_per_s", ..e }))?);
            sosml[i] = Some(SosmlParams::new([sk[0][i], sk[1][i], sk[2][i], sk[3][i]], dt_s).map_err(|e| gain_err("sosml", i, e))?);
            let hp = HodoParams::new([hk[0][i], hk[1][i], hk[2][i], hk[3][i], hk[4][i], hk[5][i]], dt_s).map_err(|e| gain_err("hodo", i, e))?;
            if !(l1[i].is_finite() && l1[i] > 0.0) {
                return Err(invalid(format!("observer.hodo.l1_rad_s[{i}]"), format!("must be finite and > 0, got {}", l1[i])));
            }
            let rep = hurwitz_report(&hp, l1[i]);
            if !rep.hurwitz {
                return Err(invalid(
                    format!("observer.hodo[{i}]"),
                    format!(
                        "appendix matrix A (eq. 28) is not Hurwitz on 0 < |e1| <= {} rad/s: worst eigenvalue real part {:.4e} at |e1| = {:.4e}, min Routh margin {:.4e}",
                        rep.l1_rad_s, rep.worst_real_part, rep.worst_at_e1, rep.min_routh_margin
                    ),
                ));
            }
            hodo[i] = Some(hp);
            hurwitz[i] = Some(rep);
            smo[i] = Some(SmoParams::new(mk[0][i], mk[1][i], mk[2][i], mk[3][i], dt_s).map_err(|e| gain_err("smo", i, e))?);
        }
        let output_filter = SosCoeffs::butterworth_lowpass(cfg.output_filter.order, cfg.output_filter.cutoff_hz, cfg.fs_hz)
            .map_err(|e| invalid("output_filter", e.to_string()))?;
        let sv = cfg.gm_force.min_singular_value_m;
        if !(sv.is_finite() && sv >= 0.0) {
            return Err(invalid("gm_force.min_singular_value_m", format!("must be finite and ≥ 0, got {sv}")));
        }
        Ok(Self {
            joints: n,
            dt_s,
            model,
            joint,
            velocity,
            gravity_compensation: cfg.accelerometer.gravity_compensation,
            highpass: HighPassState::coefficients(tau_d, dt_s),
            model_friction: o.model_friction,
            coulomb_smoothing_rad_s: o.coulomb_smoothing_rad_s,
            external_torque_compensation: o.external_torque_compensation,
            gm: fill(gm)?,
            sosml: fill(sosml)?,
            hodo: fill(hodo)?,
            smo: fill(smo)?,
            hurwitz: fill(hurwitz)?,
            output_filter,
            gm_force_min_singular_value_m: sv,
        })
    }
    /// The built-in simulated 3-link rehabilitation robot: `from_config(&rehab_default())`.
    pub fn rehab_default() -> Self {
        // The built-in config is valid by construction (tested); fall back to a panic-free
        // path is not possible without a value, so this is the one place we rely on it.
        #[allow(clippy::expect_used)]
        Self::from_config(&EstimatorConfig::rehab_default()).expect("built-in rehab config is valid")
    }
    /// The single-joint robot of Sec. IV: `from_config(&EstimatorConfig::single_joint_sec4())`.
    pub fn single_joint_sec4() -> Self {
        #[allow(clippy::expect_used)]
        Self::from_config(&EstimatorConfig::single_joint_sec4()).expect("built-in single-joint config is valid")
    }
}

// ───────────────────────────── per-cycle state ─────────────────────────────

/// Output channels that go through the Butterworth.
const CH_HODO: usize = 0;
const CH_SOSML: usize = 1;
const CH_MOMENTUM: usize = 2;
const CH_ACCEL: usize = 3;
const CHANNELS: usize = 4;

/// Maximum number of cycles after good data returns until the dynamics-based estimates (HODO,
/// SOSML, momentum, GM) are valid again. A short outage (≤ [`crate::sensors::MAX_BRIDGE_SAMPLES`]
/// cycles) is bridged and valid on the 1st good cycle; after a longer link-encoder outage the first good link angle
/// only re-primes the velocity difference and the second gives a velocity, so the observers run
/// (and the estimates are valid) on the 2nd good cycle; after any other outage (motor encoder)
/// on the 1st. Accelerometer estimates: on the 1st good cycle, or with the velocity.
pub const RECOVERY_SAMPLES: usize = 2;

#[derive(Debug, Clone, Copy)]
struct Observers {
    gm: [GmState; MAX_JOINTS],
    sosml: [SosmlState; MAX_JOINTS],
    hodo: [HodoState; MAX_JOINTS],
    smo: [SmoState; MAX_JOINTS],
}

/// Per-channel estimator state. Reset = a fresh state.
///
/// # Pipeline of [`EstimatorState::step`] (one cycle, all joints)
/// 1. Encoders → `θ_motor`, `q` (unwrapped); Hooke's-law torque when both are valid.
/// 2. Velocity `q̇` from the link angle (backward difference + configured low-pass).
/// 3. If `q`, `q̇`, `τ` of **every** joint are valid (the nominal model couples the joints):
///    `M̂(q)` (Cholesky), `Ĉ(q, q̇)`, `ĝ(q)`, `τ̂_f(q̇) = b q̇ + f_c sat(q̇/ε)` (if modelled), then
///    per joint: GM with `F = τ + Ĉᵀq̇ − ĝ − τ̂_f`, `p = M̂ q̇`; `f = M̂⁻¹(τ − Ĉq̇ − ĝ − τ̂_f)`;
///    `f* = f + M̂⁻¹ τ̂_ext` (with external-torque compensation, else `f`); HODO on `(q̇, f*)`,
///    SOSML on `(q̇, f)`, SMO on `(p, F)` and its acceleration `M̂⁻¹(τ + σ − Ĉq̇ − ĝ − τ̂_f)`.
/// 4. Accelerometers → tangential m/s² (optionally gravity-compensated) → triangular solve.
/// 5. The same Butterworth on the HODO, SOSML, momentum and accelerometer channels of every
///    joint (so the lags match); `hodo_raw` is the HODO before it.
/// 6. `gm_force_n = (J Jᵀ)⁻¹ J τ̂_ext` when `σ_min(J) ≥ threshold` (never for one joint).
///
/// # Invalid inputs
/// Missing (`None`) or invalid inputs (error flag, overload, fault, NaN/∞, count or voltage out
/// of range, velocity glitch) mark the affected estimates invalid: torque needs both encoders
/// of its joint; every dynamics-based estimate needs all joints; the accelerometer of joint `i`
/// needs the readings and angles of links `1..=i`. During an outage the observer states are
/// **frozen** (not updated), so they stay finite.
///
/// A **short outage** (at most [`crate::sensors::MAX_BRIDGE_SAMPLES`] cycles, e.g. one lost
/// frame or a few lost samples, see [`hodo_core::CycleEstimator::gap`]) is **bridged**: the
/// velocity is differenced against the last good angle over the elapsed periods, and on the
/// first good cycle the observers first catch up the missed steps on that cycle's measurements,
/// so their time stays aligned with the robot's; the estimates are valid again at once. (Found
/// in a replay with one joint-1 link frame dropped every 22 samples: freezing and re-seeding
/// raised the filtered HODO RMS error from 0.39 to 3.2 rad/s²; bridging with a coasting filter,
/// below, gives 0.59.)
///
/// After a **longer outage** the first good cycle re-primes the velocity; on the second
/// ([`RECOVERY_SAMPLES`]) the observers restart from their frozen disturbance estimates with
/// `x̂₁` re-seeded to the measured velocity/momentum and the GM integral re-based on the current
/// momentum (keeping its estimate), and the estimates are valid again. While a channel has no
/// input, its Butterworth **coasts** on its own last output (not the last raw input, whose one
/// repeated noise sample is a kick the filter rings on for ≈ 30 samples), so it stays finite and
/// continuous. Should a computed value ever be non-finite, the cycle's observer
/// update is discarded (state restored) and the estimates are marked invalid.
#[derive(Debug, Clone)]
pub struct EstimatorState {
    motor: [EncoderUnwrap; MAX_JOINTS],
    link: [EncoderUnwrap; MAX_JOINTS],
    vel: [VelocityState; MAX_JOINTS],
    highpass: [HighPassState; MAX_JOINTS],
    obs: Observers,
    started: bool,
    was_valid: bool,
    /// Cycles the observers missed since they last ran (while `was_valid` held before them).
    missed: u32,
    filters: [[SosFilter; CHANNELS]; MAX_JOINTS],
    filter_primed: [[bool; CHANNELS]; MAX_JOINTS],
    filter_in: [[f64; CHANNELS]; MAX_JOINTS],
    last: CycleOutput,
}

impl EstimatorState {
    /// Fresh state for these parameters.
    pub fn new(p: &EstimatorParams) -> Self {
        let f = SosFilter::new(p.output_filter);
        Self {
            motor: [EncoderUnwrap::default(); MAX_JOINTS],
            link: [EncoderUnwrap::default(); MAX_JOINTS],
            vel: [VelocityState::default(); MAX_JOINTS],
            highpass: [HighPassState::default(); MAX_JOINTS],
            obs: Observers {
                gm: [GmState::default(); MAX_JOINTS],
                sosml: [SosmlState::default(); MAX_JOINTS],
                hodo: [HodoState::default(); MAX_JOINTS],
                smo: [SmoState::default(); MAX_JOINTS],
            },
            started: false,
            was_valid: false,
            missed: 0,
            filters: [[f; CHANNELS]; MAX_JOINTS],
            filter_primed: [[false; CHANNELS]; MAX_JOINTS],
            filter_in: [[0.0; CHANNELS]; MAX_JOINTS],
            last: CycleOutput::default(),
        }
    }

    /// The HODO state of joint `i` (for tests and diagnostics).
    pub fn hodo_state(&self, i: usize) -> Option<&HodoState> {
        self.obs.hodo.get(i)
    }

    /// Run one cycle. Never panics; missing/invalid inputs mark estimates invalid.
    pub fn step(&mut self, p: &EstimatorParams, input: &CycleInput) -> CycleOutput {
        let n = p.joints.min(MAX_JOINTS);
        let mut out = self.last;
        out.gm_force_valid = false;
        for e in out.joints.iter_mut() {
            e.valid = Validity::default();
        }

        // 1–2. Encoders, torque, velocity.
        let mut q = [0.0; MAX_JOINTS];
        let mut dq = [0.0; MAX_JOINTS];
        let mut tau = [0.0; MAX_JOINTS];
        let mut q_ok = [false; MAX_JOINTS];
        let mut all_ok = true;
        for i in 0..n {
            let jp = &p.joint[i];
            let ji = &input.joints[i];
            let th_m = self.motor[i].angle_rad(&jp.motor_encoder, ji.motor);
            let ql = self.link[i].angle_rad(&jp.link_encoder, ji.link);
            let v = self.vel[i].step(&p.velocity, ql);
            let e = &mut out.joints[i];
            if let Some(x) = ql {
                q[i] = x;
                q_ok[i] = true;
                e.q_rad = x;
                e.valid.position = true;
            }
            if let Some(x) = v {
                dq[i] = x;
                e.dq_rad_s = x;
                e.valid.velocity = true;
            }
            let t = match (th_m, ql) {
                (Some(m), Some(l)) => Some(elastic_torque_nm(jp.stiffness_nm_per_rad, jp.gear_ratio, jp.zero_torque_offset_nm, m, l)),
                _ => None,
            };
            if let Some(x) = t.filter(|x| x.is_finite()) {
                tau[i] = x;
                e.torque_nm = x;
                e.valid.torque = true;
            }
            all_ok &= e.valid.position && e.valid.velocity && e.valid.torque;
        }

        // 3. Observers.
        let mut raw = [[None::<f64>; CHANNELS]; MAX_JOINTS];
        if all_ok {
            // A short outage after valid running (≤ MAX_BRIDGE_SAMPLES cycles) is bridged: the
            // observers first catch up the missed steps on this cycle's measurements (the
            // velocity is then the mean over the outage, see `VelocityState::step`), so their
            // clocks stay aligned with the robot's and no re-seeding transient follows.
            let catch_up = if self.started && (1..=MAX_BRIDGE_SAMPLES).contains(&self.missed) { self.missed } else { 0 };
            if catch_up > 0 {
                self.was_valid = true;
            }
            let mut res = None;
            for _ in 0..=catch_up {
                res = self.run_observers(p, n, &q, &dq, &tau);
                if res.is_none() {
                    break;
                }
            }
            self.missed = 0;
            if let Some(res) = res {
                for i in 0..n {
                    let e = &mut out.joints[i];
                    e.hodo_raw = res.hodo[i];
                    e.hodo_disturbance_rad_s2 = res.dist[i];
                    e.ext_torque_nm = res.ext[i];
                    e.valid.hodo = true;
                    e.valid.sosml = true;
                    e.valid.momentum = true;
                    e.valid.ext_torque = true;
                    raw[i][CH_HODO] = Some(res.hodo[i]);
                    raw[i][CH_SOSML] = Some(res.sosml[i]);
                    raw[i][CH_MOMENTUM] = Some(res.momentum[i]);
                }
                if let Some(f) = gm_force(p, n, &res.jacobian, &res.ext) {
                    out.gm_force_n = f;
                    out.gm_force_valid = true;
                }
                self.was_valid = true;
            } else {
                self.was_valid = false;
            }
        } else {
            if self.was_valid || self.missed > 0 {
                self.missed = self.missed.saturating_add(1);
            }
            self.was_valid = false;
        }

        // 4. Accelerometers.
        let mut a_t = [None; MAX_JOINTS];
        let g = p.model.gravity();
        let mut theta = 0.0;
        for i in 0..n {
            if !(q_ok[i] && out.joints[i].valid.velocity) {
                break;
            }
            theta += q[i];
            let hp = if p.gravity_compensation {
                // −g·u⊥(θ) with u⊥ = (−sin θ, cos θ).
                let x = g[0] * theta.sin() - g[1] * theta.cos();
                self.highpass[i].step(p.highpass.0, p.highpass.1, x)
            } else {
                0.0
            };
            match p.joint[i].accel.tangential_mps2(input.joints[i].accel) {
                Some(a) => a_t[i] = Some(a - hp),
                None => break,
            }
        }
        let lengths = link_lengths(p);
        let radii = [p.joint[0].accel.mounting_radius_m, p.joint[1].accel.mounting_radius_m, p.joint[2].accel.mounting_radius_m];
        let acc = joint_accels_from_tangential(n, &lengths, &radii, &q, &dq, &a_t);
        for i in 0..n {
            if let Some(a) = acc[i] {
                raw[i][CH_ACCEL] = Some(a);
                out.joints[i].accelerometer_raw = a;
                out.joints[i].valid.accelerometer = true;
            }
        }

        // 5. The same Butterworth on every output acceleration channel.
        for i in 0..n {
            for ch in 0..CHANNELS {
                if let Some(x) = raw[i][ch] {
                    if !self.filter_primed[i][ch] {
                        self.filters[i][ch].set_steady_state(x);
                        self.filter_primed[i][ch] = true;
                    }
                    self.filter_in[i][ch] = x;
                } else if self.filter_primed[i][ch] {
                    // No input this cycle: the filter coasts on its own last output (held in
                    // `out` from the previous cycle). Holding the last *raw* input instead
                    // would repeat one noise sample, a low-frequency kick the filter rings on.
                    let e = &out.joints[i];
                    let y_prev = match ch {
                        CH_HODO => e.hodo,
                        CH_SOSML => e.sosml,
                        CH_MOMENTUM => e.momentum,
                        _ => e.accelerometer,
                    };
                    if y_prev.is_finite() {
                        self.filter_in[i][ch] = y_prev;
                    }
                }
                if self.filter_primed[i][ch] {
                    let y = self.filters[i][ch].step(self.filter_in[i][ch]);
                    let e = &mut out.joints[i];
                    match ch {
                        CH_HODO => e.hodo = y,
                        CH_SOSML => e.sosml = y,
                        CH_MOMENTUM => e.momentum = y,
                        _ => e.accelerometer = y,
                    }
                }
            }
        }
        self.last = out;
        out
    }

    fn run_observers(&mut self, p: &EstimatorParams, n: usize, q: &[f64; 3], dq: &[f64; 3], tau: &[f64; 3]) -> Option<ObserverResult> {
        let qv = JointVector::from_column_slice(q);
        let dqv = JointVector::from_column_slice(dq);
        let tv = JointVector::from_column_slice(tau);
        let model = &p.model;
        let terms = model.dynamics_terms(&qv, &dqv);
        let (m, c, gq) = (terms.m, terms.c, terms.g);
        let chol = m.cholesky()?;
        let mut fr = JointVector::zeros();
        if p.model_friction {
            for (i, l) in model.links().iter().enumerate() {
                let s = (dq[i] / p.coulomb_smoothing_rad_s).clamp(-1.0, 1.0);
                fr[i] = l.viscous_nms * dq[i] + l.coulomb_nm * s;
            }
        }
        let base = tv - c * dqv - gq - fr;
        let f_gm = tv + c.transpose() * dqv - gq - fr;
        let mom = m * dqv;
        if !(base.iter().all(|x| x.is_finite()) && f_gm.iter().all(|x| x.is_finite()) && mom.iter().all(|x| x.is_finite())) {
            return None;
        }
        let backup = self.obs;
        let o = &mut self.obs;
        if !self.started {
            for i in 0..n {
                o.hodo[i] = HodoState::new(dq[i]);
                o.sosml[i] = SosmlState::new(dq[i]);
                o.smo[i] = SmoState::new(mom[i]);
                o.gm[i] = GmState::default();
            }
        } else if !self.was_valid {
            for i in 0..n {
                o.hodo[i].x.x1 = dq[i];
                o.sosml[i].x.x1 = dq[i];
                o.smo[i].x.x1 = mom[i];
                o.gm[i].restart_keep_estimate(&p.gm[i], mom[i]);
            }
        }
        let mut ext = JointVector::zeros();
        for i in 0..n {
            ext[i] = o.gm[i].step(&p.gm[i], mom[i], f_gm[i]);
        }
        let f = chol.solve(&base);
        let f_star = if p.external_torque_compensation { chol.solve(&(base + ext)) } else { f };
        let mut r = ObserverResult::default();
        let mut sigma = JointVector::zeros();
        for i in 0..n {
            let h = o.hodo[i].step(&p.hodo[i], dq[i], f_star[i]);
            r.hodo[i] = h.accel_rad_s2;
            r.dist[i] = h.disturbance_rad_s2;
            r.sosml[i] = o.sosml[i].step(&p.sosml[i], dq[i], f[i]).accel_rad_s2;
            sigma[i] = o.smo[i].step(&p.smo[i], mom[i], f_gm[i]);
            r.ext[i] = ext[i];
        }
        let mom_acc = chol.solve(&(base + sigma));
        for i in 0..n {
            r.momentum[i] = mom_acc[i];
        }
        let finite = (0..n).all(|i| {
            r.hodo[i].is_finite() && r.sosml[i].is_finite() && r.momentum[i].is_finite() && r.ext[i].is_finite() && r.dist[i].is_finite()
        });
        if !finite {
            self.obs = backup;
            return None;
        }
        self.started = true;
        r.jacobian = terms.jacobian;
        Some(r)
    }
}

#[derive(Debug, Clone, Copy, Default)]
struct ObserverResult {
    hodo: [f64; MAX_JOINTS],
    dist: [f64; MAX_JOINTS],
    sosml: [f64; MAX_JOINTS],
    momentum: [f64; MAX_JOINTS],
    ext: [f64; MAX_JOINTS],
    jacobian: nalgebra::Matrix2x3<f64>,
}

fn link_lengths(p: &EstimatorParams) -> [f64; MAX_JOINTS] {
    let mut l = [0.0; MAX_JOINTS];
    for (i, link) in p.model.links().iter().enumerate().take(MAX_JOINTS) {
        l[i] = link.length_m;
    }
    l
}

/// `(J Jᵀ)⁻¹ J τ̂_ext`, or `None` for one joint or when `σ_min(J)` is below the threshold.
fn gm_force(p: &EstimatorParams, n: usize, j: &nalgebra::Matrix2x3<f64>, ext: &[f64; 3]) -> Option<[f64; 2]> {
    if n < 2 {
        return None;
    }
    let a = j * j.transpose();
    let (a11, a12, a22) = (a[(0, 0)], a[(0, 1)], a[(1, 1)]);
    let tr = a11 + a22;
    let det = a11 * a22 - a12 * a12;
    let disc = (0.25 * tr * tr - det).max(0.0).sqrt();
    let lam_min = 0.5 * tr - disc;
    if !(lam_min.is_finite() && lam_min > 0.0 && lam_min.sqrt() >= p.gm_force_min_singular_value_m) || det <= 0.0 {
        return None;
    }
    let b = j * JointVector::from_column_slice(ext);
    let fx = (a22 * b[0] - a12 * b[1]) / det;
    let fy = (a11 * b[1] - a12 * b[0]) / det;
    (fx.is_finite() && fy.is_finite()).then_some([fx, fy])
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn default_config_roundtrips_through_toml() {
        let c = EstimatorConfig::rehab_default();
        let text = toml::to_string(&c).unwrap();
        let back: EstimatorConfig = toml::from_str(&text).unwrap();
        assert_eq!(back, c);
        let empty: EstimatorConfig = toml::from_str("").unwrap();
        assert_eq!(empty, c);
        assert!(toml::from_str::<EstimatorConfig>("bogus = 1").is_err());
        assert!(toml::from_str::<EstimatorConfig>("[observer]\nbogus = 1").is_err());
    }

    #[test]
    fn partial_toml_overrides_defaults() {
        let text = r#"
            fs_hz = 1000.0
            [velocity]
            filter = { kind = "first_order", cutoff_hz = 150.0 }
            [observer]
            external_torque_compensation = false
            gm = { km_per_s = [40.0, 40.0, 40.0] }
            [[joints]]
            stiffness_nm_per_rad = 800.0
            motor_encoder = { resolution_counts = 262144, zero_offset_counts = 1200, direction = 1 }
            link_encoder = { resolution_counts = 262144, zero_offset_counts = 4000, direction = 1 }
            accel = { sensitivity_mv_per_g = [5.12, 4.98, 5.05], conditioner_gain = 100.0, mounting_radius_m = 0.25, full_scale_v = 10.0 }
        "#;
        let c: EstimatorConfig = toml::from_str(text).unwrap();
        assert_eq!(c.velocity.filter, VelocityFilter::FirstOrder { cutoff_hz: 150.0 });
        assert!(!c.observer.external_torque_compensation);
        assert_eq!(c.observer.hodo, EstimatorConfig::rehab_default().observer.hodo);
        // One joint listed for a 3-link robot: rejected with its path.
        let e = EstimatorParams::from_config(&c).unwrap_err();
        assert!(matches!(&e, ParamError::Invalid { path, .. } if path == "joints"), "{e}");
    }

    #[test]
    fn errors_name_the_dotted_path() {
        let mut c = EstimatorConfig::rehab_default();
        c.observer.hodo.k3[1] = -1.0;
        let e = EstimatorParams::from_config(&c).unwrap_err();
        assert!(matches!(&e, ParamError::Invalid { path, .. } if path == "observer.hodo.k3[1]"), "{e}");
        let mut c = EstimatorConfig::rehab_default();
        c.observer.sosml.k1.pop();
        let e = EstimatorParams::from_config(&c).unwrap_err();
        assert!(matches!(&e, ParamError::Invalid { path, .. } if path == "observer.sosml.k1"), "{e}");
        let mut c = EstimatorConfig::rehab_default();
        c.joints[2].link_encoder.direction = 0;
        let e = EstimatorParams::from_config(&c).unwrap_err();
        assert!(matches!(&e, ParamError::Invalid { path, .. } if path == "joints[2].link_encoder"), "{e}");
        let mut c = EstimatorConfig::rehab_default();
        c.observer.hodo.k5[0] = 1e9;
        let e = EstimatorParams::from_config(&c).unwrap_err();
        assert!(matches!(&e, ParamError::Invalid { path, .. } if path == "observer.hodo[0]"), "{e}");
        let mut c = EstimatorConfig::rehab_default();
        c.robot.links[1].mass_kg = f64::NAN;
        let e = EstimatorParams::from_config(&c).unwrap_err();
        assert!(matches!(&e, ParamError::Invalid { path, .. } if path == "robot.links[1].mass_kg"), "{e}");
    }

    #[test]
    fn default_gains_pass_the_appendix_check() {
        let p = EstimatorParams::rehab_default();
        for r in &p.hurwitz[..p.joints] {
            assert!(r.hurwitz && r.worst_real_part < 0.0 && r.min_routh_margin > 0.0, "{r:?}");
        }
        let s = EstimatorParams::single_joint_sec4();
        assert_eq!(s.joints, 1);
    }
}
