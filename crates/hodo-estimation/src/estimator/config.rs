//! The serde (TOML) form of every estimation parameter ([`EstimatorConfig`] and its sections),
//! its defaults (the built-in rehabilitation robot, the single joint of Sec. IV of the HODO paper
//! (J. Zhang, P. Nie, Y. Chen, B. Zhang, "A Joint Acceleration Estimation Method Based on a
//! High-Order Disturbance Observer")) and the default observer gains ([`default_gains`]).
//! Validation is [`super::EstimatorParams::from_config`].

use crate::fusion::FusionConfig;
use crate::sensors::{AccelCalibration, EncoderCalibration, VelocityFilter};
use hodo_model::{ChainModel, LinkParams, MAX_JOINTS};

/// TOML form of every estimation parameter (robot model, calibrations, gains, filters). Every
/// section and field is optional and defaults to [`EstimatorConfig::rehab_default`]; unknown
/// fields are errors. Per-joint lists must have one entry per link.
///
/// # TOML form (every key optional; the values shown are the defaults)
/// ```toml
/// fs_hz = 1000.0
/// [robot]
/// gravity_mps2 = [0.0, -9.80665]
/// payload_kg = 0.0
/// links = [ { length_m = 0.40, mass_kg = 4.0, com_m = 0.18, inertia_kgm2 = 0.0633, viscous_nms = 0.5, coulomb_nm = 0.3 }, … ]
/// [[joints]]                      # one per link
/// stiffness_nm_per_rad = 800.0
/// zero_torque_offset_nm = 0.0
/// gear_ratio = 1.0
/// motor_encoder = { resolution_counts = 262144, zero_offset_counts = 1200, direction = 1 }
/// link_encoder = { resolution_counts = 262144, zero_offset_counts = 4000, direction = 1 }
/// accel = { sensitivity_mv_per_g = [5.12, 4.98, 5.05], conditioner_gain = 100.0, mounting_radius_m = 0.25, full_scale_v = 10.0 }
/// [velocity]
/// filter = { kind = "none" }      # or { kind = "first_order", cutoff_hz = 150.0 } / "butterworth2"
/// max_abs_rad_s = 50.0
/// [accelerometer]
/// gravity_compensation = true
/// discharge_time_constant_s = 0.5
/// [observer]
/// model_friction = true
/// coulomb_smoothing_rad_s = 0.01
/// external_torque_compensation = true
/// gm = { order = 3, cutoff_hz = [25.0, 25.0, 25.0] }   # or { km_per_s = [..] }: eq. 17's first order
/// sosml = { k1 = [..], k2 = [..], k3 = [..], k4 = [..] }
/// hodo = { k1 = [..], k2 = [..], k3 = [..], k4 = [..], k5 = [..], k6 = [..], l1_rad_s = [..] }
/// smo = { t1 = [..], t2 = [..], s1 = [..], s2 = [..] }
/// [output_filter]
/// order = 5
/// cutoff_hz = 50.0
/// [gm_force]
/// min_singular_value_m = 0.02
/// [fusion]
/// crossover_hz = 6.0
/// model_lowpass_hz = 60.0
/// accelerometer_lowpass_hz = 50.0
/// ```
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
    /// The fused acceleration estimate ([`crate::fusion`]).
    pub fusion: FusionConfig,
}

/// Nominal robot model.
#[derive(Debug, Clone, PartialEq, serde::Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct RobotConfig {
    /// Links from the base (1 to [`MAX_JOINTS`]).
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
    /// Subtract the gravity projection passed through the sensor's high-pass model. On by
    /// default: the rehabilitation robot moves in a vertical plane, and without it the
    /// AC-coupled 356A01 sees the changing gravity projection as 2–5 rad/s² of joint acceleration
    /// whenever the links rotate. Turn it off only for a robot whose plane is horizontal.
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

/// The generalized-momentum observer's low-pass of the momentum residual
/// ([`crate::observer::gm`]): either the paper's first order (`km_per_s`), or a Butterworth
/// (`order`, `cutoff_hz`; the default, 3 and 25 Hz, for either key left out). Giving `km_per_s`
/// with either of the others is refused.
#[derive(Debug, Clone, PartialEq, Default, serde::Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct GmConfig {
    /// `K_m` per joint (1/s) of the paper's first-order observer (eq. 17).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub km_per_s: Option<Vec<f64>>,
    /// Butterworth order (1..=16).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub order: Option<usize>,
    /// Butterworth cutoff per joint (Hz).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub cutoff_hz: Option<Vec<f64>>,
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

/// Default gains of the rehabilitation robot (per joint, identical for all joints) at 1 kHz with
/// the 18-bit encoder quantization (`crates/hodo-estimation/tests/estimator_rehab.rs`).
///
/// The sign gains are small: with velocity from differentiated quantized angles, the
/// discontinuous terms pass quantization noise (eq. 26: `K₁|κ|^½`), so the linear terms set the
/// bandwidth. Design procedure of the HODO:
/// 1. Equal noise with the SOSML: the same `K₁ = 1`, `K₂ = 450 /s`, the gains through which
///    the velocity noise enters both (eq. 26); `crates/hodo-estimation/tests/paper_hodo.rs`
///    (`default_hodo_gains_are_at_the_sosml_noise_level`) measures the filtered noise at rest as
///    in its Sec. IV-A test: HODO/SOSML within ±15 %.
/// 2. The linear part `s³ + K₂s² + K₄s + K₆` by its poles
///    ([`crate::observer::hodo::HodoParams::from_poles`]): a real pole at −428.46 rad/s and a
///    pair at 14.47 Hz with ζ = 0.1184, i.e. `K₄ = 1.75·10⁴`, `K₆ = 0.45 K₂K₄` (Routh: `K₂K₄ > K₆`;
///    Appendix: `K₂K₄ > 2K₆` together with `K₂K₃ ≥ 2K₅` keeps `A` Hurwitz for every `L₁`, since
///    then every coefficient of `g(σ) = K₁K₃ + (K₂K₃ − 2K₅)σ + K₁K₄σ² + (K₂K₄ − 2K₆)σ³` is
///    non-negative; here `K₂K₃ = 2250 ≥ 2K₅ = 100`). The pair sits inside the band of the
///    human's torques (≤ 8 Hz … 15 Hz) at low `K₄`, which keeps the velocity noise the observer's
///    second and third states integrate small. The critically damped alternative at the same
///    noise level ([`crate::observer::hodo::HodoParams::from_bandwidth`] at 15.9 Hz, poles
///    at −100 rad/s, `K₂ = 300`) was measured and is worse where it matters: on the prescribed
///    3-link motion of `crates/hodo-estimation/tests/estimator_rehab.rs` its filtered error is 0.128 rad/s² against
///    0.116 for these gains and 0.118 for a numerical double difference.
///
/// Higher gains track faster disturbances (the Sec. IV-A test uses twice the bandwidth) but pass
/// more velocity-quantization noise; lower gains lean on the nominal model, whose torque term
/// carries the quantization of both encoders times `k_s` (~0.015 N·m).
pub mod default_gains {
    /// Poles of the HODO's linear part: `(real pole rad/s, pair Hz, pair ζ)` for
    /// `HodoParams::from_poles` (they reproduce [`HODO`] to 1e-9 relative, tested).
    pub const HODO_POLES: (f64, f64, f64) = (
        428.459_833_031_576_2,
        14.474_268_101_902_31,
        0.118_424_780_580_056_4,
    );
    /// HODO `[K1..K6]`.
    pub const HODO: [f64; 6] = [1.0, 450.0, 5.0, 1.75e4, 50.0, 0.45 * 450.0 * 1.75e4];
    /// SOSML `[K1..K4]`: same `K1, K2` as the HODO (same noise level).
    pub const SOSML: [f64; 4] = [1.0, 450.0, 5.0, 2.0e4];
    /// SMO `[T1, T2, S1, S2]` (momentum units: `S1` in N·m/s); `S2 = (T2/1.4)²`, damping ≈ 0.7.
    pub const SMO: [f64; 4] = [2.0, 450.0, 10.0, 1.0e5];
    /// GM `K_m` (1/s) of the paper's first-order observer: 8 Hz corner.
    pub const GM_KM: f64 = 50.0;
    /// Order of the GM observer's Butterworth residual low-pass (the default form): the
    /// residual's noise rises at +20 dB/decade, the third order leaves −40 dB/decade of it.
    pub const GM_ORDER: usize = 3;
    /// Cutoff of that low-pass (Hz): 2.5 × the ~10 Hz upper bound of voluntary human effort
    /// (the observer module doc says how it was chosen).
    pub const GM_CUTOFF_HZ: f64 = 25.0;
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
        Self {
            links: m.links().to_vec(),
            gravity_mps2: m.gravity(),
            payload_kg: 0.0,
        }
    }
}
impl Default for VelocityConfig {
    fn default() -> Self {
        Self {
            filter: VelocityFilter::None,
            max_abs_rad_s: 50.0,
        }
    }
}
impl Default for AccelerometerConfig {
    fn default() -> Self {
        Self {
            gravity_compensation: true,
            discharge_time_constant_s: 0.5,
        }
    }
}
impl Default for OutputFilterConfig {
    fn default() -> Self {
        Self {
            order: 5,
            cutoff_hz: 50.0,
        }
    }
}
impl Default for GmForceConfig {
    fn default() -> Self {
        Self {
            min_singular_value_m: 0.02,
        }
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
            gm: GmConfig {
                km_per_s: None,
                order: Some(d::GM_ORDER),
                cutoff_hz: Some(v(d::GM_CUTOFF_HZ)),
            },
            sosml: SosmlConfig {
                k1: v(d::SOSML[0]),
                k2: v(d::SOSML[1]),
                k3: v(d::SOSML[2]),
                k4: v(d::SOSML[3]),
            },
            hodo: HodoConfig {
                k1: v(d::HODO[0]),
                k2: v(d::HODO[1]),
                k3: v(d::HODO[2]),
                k4: v(d::HODO[3]),
                k5: v(d::HODO[4]),
                k6: v(d::HODO[5]),
                l1_rad_s: v(d::L1),
            },
            smo: SmoConfig {
                t1: v(d::SMO[0]),
                t2: v(d::SMO[1]),
                s1: v(d::SMO[2]),
                s2: v(d::SMO[3]),
            },
        }
    }
}
impl Default for ObserverConfig {
    fn default() -> Self {
        Self::defaults_for(ChainModel::rehab_3link().joints())
    }
}

impl EstimatorConfig {
    /// The built-in simulated 3-link rehabilitation robot with the calibration of `SENSORS.md`
    /// (nominal model = [`ChainModel::rehab_3link`]).
    pub fn rehab_default() -> Self {
        // Per joint from the base; the robot's chain uses all `MAX_JOINTS` links.
        let motor_zero: [u32; MAX_JOINTS] = [1200, 250_000, 77_777];
        let link_zero: [u32; MAX_JOINTS] = [4000, 131_072, 9000];
        let motor_dir: [i32; MAX_JOINTS] = [1, -1, 1];
        let stiffness: [f64; MAX_JOINTS] = [800.0, 600.0, 300.0];
        let radius: [f64; MAX_JOINTS] = [0.25, 0.22, 0.12];
        let sens: [[f64; 3]; MAX_JOINTS] =
            [[5.12, 4.98, 5.05], [4.91, 5.07, 5.00], [5.03, 5.10, 4.95]];
        let robot = RobotConfig::default();
        let n = robot.links.len().min(MAX_JOINTS);
        let joints = (0..n)
            .map(|i| JointConfig {
                stiffness_nm_per_rad: stiffness[i],
                zero_torque_offset_nm: 0.0,
                gear_ratio: 1.0,
                motor_encoder: EncoderCalibration::vlx60(motor_zero[i], motor_dir[i]),
                link_encoder: EncoderCalibration::vlx60(link_zero[i], 1),
                accel: AccelCalibration {
                    sensitivity_mv_per_g: sens[i],
                    conditioner_gain: 100.0,
                    mounting_radius_m: radius[i],
                    full_scale_v: 10.0,
                },
            })
            .collect();
        Self {
            fs_hz: 1000.0,
            robot,
            joints,
            velocity: VelocityConfig::default(),
            accelerometer: AccelerometerConfig::default(),
            observer: ObserverConfig::defaults_for(n),
            output_filter: OutputFilterConfig::default(),
            gm_force: GmForceConfig::default(),
            fusion: FusionConfig::default(),
        }
    }

    /// The single-joint robot of the HODO paper, Sec. IV ([`ChainModel::single_joint_sec4`]):
    /// one joint, ideal encoders with zero offsets, default gains, no friction.
    pub fn single_joint_sec4() -> Self {
        let m = ChainModel::single_joint_sec4();
        let mut c = Self::rehab_default();
        c.robot = RobotConfig {
            links: m.links().to_vec(),
            gravity_mps2: m.gravity(),
            payload_kg: 0.0,
        };
        c.joints = vec![JointConfig {
            stiffness_nm_per_rad: 1000.0,
            zero_torque_offset_nm: 0.0,
            gear_ratio: 1.0,
            motor_encoder: EncoderCalibration::vlx60(0, 1),
            link_encoder: EncoderCalibration::vlx60(0, 1),
            accel: AccelCalibration {
                sensitivity_mv_per_g: [5.0; 3],
                conditioner_gain: 100.0,
                mounting_radius_m: 0.5,
                full_scale_v: 10.0,
            },
        }];
        c.observer = ObserverConfig::defaults_for(1);
        c
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::estimator::{EstimatorParams, ParamError};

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
        assert_eq!(
            c.velocity.filter,
            VelocityFilter::FirstOrder { cutoff_hz: 150.0 }
        );
        assert!(!c.observer.external_torque_compensation);
        // `gear_ratio` absent: 1 (direct drive), not 0.
        assert_eq!(c.joints[0].gear_ratio, 1.0);
        assert_eq!(
            c.observer.hodo,
            EstimatorConfig::rehab_default().observer.hodo
        );
        // One joint listed for a 3-link robot: rejected with its path.
        let e = EstimatorParams::from_config(&c).unwrap_err();
        assert!(
            matches!(&e, ParamError::Invalid { path, .. } if path == "joints"),
            "{e}"
        );
    }

    #[test]
    fn rehab_default_has_one_joint_entry_per_link() {
        let c = EstimatorConfig::rehab_default();
        assert_eq!(c.joints.len(), c.robot.links.len());
        assert_eq!(c.observer, ObserverConfig::default());
    }
}
