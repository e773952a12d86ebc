//! Robust interaction-force estimation with an unknown load (S. Lichiardopol, N. van de Wouw, H.
//! Nijmeijer, "Robust disturbance estimation for human–robotic comanipulation" (John Wiley & Sons,
//! 2013)), its gain verification, the NDOB baseline and the comanipulation assist mode.
//!
//! - [`robust`]: the estimator/controller (eq. 6–15, Remark 3), force and torque forms,
//!   numerical differentiation helper. Config/state split: [`robust::RobustParams`] +
//!   [`robust::RobustState`].
//! - [`lmi`]: Theorem 2 (eq. 17–21), settling time (Sec. 4.4), Theorem 4 (eq. 26–41), sampled
//!   loop check; [`lmi::GainReport`] implements `Display` for `check-config`.
//! - [`loop_model`]: the sampled assist loop as it runs (delays, sources, `τ_lin` feedback,
//!   command delay), its poles over the load and arm inertia ranges.
//! - [`ndob`]: Chen et al. (2000) nonlinear disturbance observer with a nominal load.
//! - [`assist`]: Sec. 4 estimation/amplification cycle with enable, validity, torque and rate
//!   limits, as a pure state machine.
//! - [`admittance`]: the assist for a robot with gravity in its plane (not Lichiardopol et al.'s):
//!   a virtual mass–damper driven by a momentum observer's human force, and a position loop.
//! - [`weight`]: the load's weight measured while the operator is passive and held by a
//!   gravity term, so that the assist amplifies the human's force only.
//! - [`velocity`]: accelerometer-aided joint velocity (encoder + 356A01 fusion) for the assist.
//! - [`policy`]: what the gateway accepts for a given estimation core (gravity-robot rules,
//!   the loop model's verdict): [`ForceParams::for_estimator`].
//! - [`pipeline`]: the per-cycle sequence of all of the above as one step, config/state split
//!   [`ForceParams`] + [`ForceState`].
//!
//! [`ForceConfig`] is the serde (TOML) form, validated once by [`ForceParams::from_config`]
//! into immutable parameters; errors name the dotted parameter path (`force.robust.gains[1]`).
//!
//! # Per-cycle use by the gateway core (1 kHz)
//! ```ignore
//! // once: let fp = ForceParams::from_config(&cfg.force, &model, dt_s)?;
//! //       let mut force = ForceState::new(&fp);
//! // on an AssistEnable frame: force.handle_enable(now_ns, enable_bit);
//! // per closed cycle, after the estimation core:
//! // (estimates: the estimation core's CycleOutput of the cycle, read in place)
//! let out = force.step(&fp, &ForceInput { estimates: &estimates, now_ns, inputs_ok });
//! // InteractionForce.Fx/Fy = out.force_n, ForceValid = out.force_valid
//! // InteractionForce.NdobFx/NdobFy = out.ndob_force_n, NdobForceValid = out.ndob_force_valid
//! // AssistCommand (when out.assist is Some): torque_nm, active, phase.bit(), limited
//! ```
//! [`ForceState::step`] documents the sequence inside the step (velocity and acceleration
//! sources, [`AssistState::plan`], [`RobustState::step`], [`AssistState::command`]).
//!
//! Note (Lichiardopol et al., Sec. 3.2): the estimator is an *estimation controller*; `F̂_E` is the
//! external force only while its torque `τ_lin + Jᵀ F̂` is applied (assist active, estimation
//! phase). With the loop open `K_0 η` integrates the load velocity and is not a force: the
//! pipeline then resets the state every cycle and reports `force_valid = false`.
#![forbid(unsafe_code)]
// `!(x > 0.0)` is deliberate throughout: it also rejects NaN. Index loops run over several
// fixed-size arrays at once.
#![allow(
    clippy::neg_cmp_op_on_partial_ord,
    clippy::needless_range_loop,
    clippy::nonminimal_bool
)]

pub mod admittance;
pub mod assist;
pub mod lmi;
pub mod loop_model;
pub mod ndob;
pub mod pipeline;
pub mod policy;
pub mod robust;
pub mod velocity;
pub mod weight;

use hodo_model::{ChainModel, MAX_JOINTS};

pub use admittance::{
    AdmittanceConfig, AdmittanceInput, AdmittanceOutput, AdmittanceParams, AdmittanceState,
};
pub use assist::{
    AssistCommand, AssistParams, AssistPhase, AssistPlan, AssistState, AssistTorques, Inhibit,
};
pub use lmi::{GainCheckInput, GainReport};
pub use ndob::{NdobOutput, NdobParams, NdobState};
pub use pipeline::{ForceInput, ForceOutput, ForceState};
pub use robust::{
    EtaForm, LoadGravity, NumDiff, NumDiffParams, RobustInput, RobustOutput, RobustParams,
    RobustState,
};
pub use velocity::{AidedVelocity, AidedVelocityParams};
pub use weight::{LoadWeight, LoadWeightParams};

/// Largest supported estimator order `p`.
pub const MAX_ORDER: usize = 4;

/// A force/assist parameter is invalid; `path` is the dotted config path.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{path}: {what}")]
pub struct ForceParamError {
    /// Dotted path, e.g. `force.robust.gains[1]`.
    pub path: String,
    /// What is wrong and what was expected.
    pub what: String,
}

impl ForceParamError {
    /// Build an error.
    pub fn new(path: impl Into<String>, what: impl Into<String>) -> Self {
        Self {
            path: path.into(),
            what: what.into(),
        }
    }

    /// `value` itself when it is finite and `>= 0`, else the error naming `path`.
    pub fn non_negative(path: &str, value: f64) -> Result<f64, Self> {
        if value.is_finite() && value >= 0.0 {
            Ok(value)
        } else {
            Err(Self::new(
                path,
                format!("must be >= 0 and finite, got {value}"),
            ))
        }
    }
}

/// Source of the joint accelerations fed to the estimator.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Deserialize, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum AccelSource {
    /// HODO estimate (the HODO paper) from the estimation core.
    #[default]
    Hodo,
    /// Backward difference of the joint velocities ([`NumDiff`]).
    Numdiff,
}

/// Source of the joint velocities fed to the estimator.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Deserialize, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum VelocitySource {
    /// The estimation core's encoder velocity (backward difference of the link angle).
    #[default]
    Encoder,
    /// Link angle fused with the accelerometer-derived acceleration ([`velocity`]): the
    /// low-noise velocity the assist mode needs with real encoders.
    AccelerometerAided,
}

/// `[force.robust]`.
#[derive(Debug, Clone, PartialEq, serde::Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct RobustConfig {
    /// Run the estimator.
    pub enabled: bool,
    /// `cartesian` (`η^(p) = J^{-T} P_M`) or `torque` (Remark 3).
    pub form: EtaForm,
    /// `[K_0, K_1, …, K_p]`, `1 ≤ p ≤ 4`.
    pub gains: Vec<f64>,
    /// `M_min` (kg).
    pub mass_min_kg: f64,
    /// `M_max` (kg).
    pub mass_max_kg: f64,
    /// `hodo` or `numdiff`.
    pub acceleration: AccelSource,
    /// Low-pass time constant after numerical differentiation (s), 0 = none.
    pub numdiff_tau_s: f64,
    /// `encoder` or `accelerometer_aided`.
    pub velocity: VelocitySource,
    /// Bandwidth `f_c` of the accelerometer-aided velocity observer (Hz).
    pub velocity_bandwidth_hz: f64,
    /// Damping of the least-squares `J^{-T}` (m).
    pub damping_m: f64,
    /// Include the model's joint friction in `τ_lin`.
    pub model_friction: bool,
    /// `in_estimate` (default: `F̂_E` includes the load weight, the robot holds the load) or
    /// `in_model` (paper verbatim; only sensible in a horizontal plane).
    pub load_gravity: LoadGravity,
    /// `ρ` to verify in `check-config` (s⁻¹); absent → the largest found.
    pub rho_target: Option<f64>,
}

impl Default for RobustConfig {
    fn default() -> Self {
        Self {
            enabled: true,
            form: EtaForm::Cartesian,
            gains: vec![4000.0, -1.0],
            mass_min_kg: 3.0,
            mass_max_kg: 15.0,
            acceleration: AccelSource::Hodo,
            numdiff_tau_s: 0.0,
            velocity: VelocitySource::Encoder,
            velocity_bandwidth_hz: 3.0,
            damping_m: 0.0,
            model_friction: false,
            load_gravity: LoadGravity::InEstimate,
            rho_target: None,
        }
    }
}

/// `[force.ndob]`: the NDOB baseline of Lichiardopol et al.'s comparison, emitted as
/// `InteractionForce.NdobFx/NdobFy` (on by default: it needs no assist loop, so every run has a
/// force estimate to compare with the GM observer's and, in simulation, with the truth).
#[derive(Debug, Clone, PartialEq, serde::Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct NdobConfig {
    /// Run the baseline.
    pub enabled: bool,
    /// Nominal load (kg).
    pub nominal_load_kg: f64,
    /// `L = c·I`, `c` in s⁻¹.
    pub gain_per_s: f64,
}

impl Default for NdobConfig {
    fn default() -> Self {
        Self {
            enabled: true,
            nominal_load_kg: 9.0,
            gain_per_s: 50.0,
        }
    }
}

/// `[force.assist]`.
#[derive(Debug, Clone, PartialEq, serde::Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct AssistConfig {
    /// Allow torque commands at all.
    pub enabled: bool,
    /// Cycle `T` (s).
    pub cycle_s: f64,
    /// Estimation phase `T_0` (s).
    pub estimation_s: f64,
    /// Desired amplification `Φ`.
    pub phi: f64,
    /// Torque limit per joint (N·m).
    pub max_torque_nm: [f64; MAX_JOINTS],
    /// Rate limit per joint (N·m/s).
    pub max_rate_nm_per_s: [f64; MAX_JOINTS],
    /// Enable-frame timeout (s).
    pub enable_timeout_s: f64,
    /// Load-weight calibration window `T_w` after every activation (s; [`weight`]): the
    /// operator is passive, the estimator holds the load and its weight is measured, then
    /// held by a gravity term. Used on a robot with gravity in its plane, where it must be
    /// positive (0 = none, refused there); ignored without gravity.
    pub weight_calibration_s: f64,
    /// Range of the arm's task-space inertia `Λ = (J M_R⁻¹ Jᵀ)⁻¹` over its workspace (kg), for
    /// the loop model ([`loop_model`]); the rehabilitation robot's is 0.6–8.5 kg.
    pub task_inertia_kg: [f64; 2],
    /// Sample → command in effect at the drive (s): sensor frames, computation and the
    /// command's bus time, for the loop model.
    pub command_delay_s: f64,
    /// Accept `enabled = true` with `law = "multiplexed"` on a robot with gravity in its plane
    /// (default `false`: refused there, because the assisted operator does not beat the human
    /// alone; README's assist section; `law = "admittance"` needs no override). Meant for
    /// simulation experiments such as `vcan-sim`'s `load3` scenarios; `phi` must still be 0.
    pub allow_on_gravity_robot: bool,
    /// Damping `D` of the amplification phase (N·s/m, [`assist`]), 0 = none (Lichiardopol et al.).
    pub damping_n_s_per_m: f64,
    /// Deadband `F_db` on the estimated human force (N, [`assist`]), 0 = none
    /// (Lichiardopol et al.).
    pub deadband_n: f64,
    /// The assist law: `multiplexed` (Lichiardopol et al., Sec. 4, [`assist`]) or `admittance`
    /// ([`admittance`]: a virtual mass–damper driven by the human-force estimate of a
    /// momentum observer, and a position loop, for robots with gravity in their plane).
    pub law: AssistLaw,
    /// `[force.assist.admittance]`: the parameters of `law = "admittance"`.
    pub admittance: AdmittanceConfig,
}

/// `force.assist.law`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Deserialize, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum AssistLaw {
    /// Lichiardopol et al., Sec. 4: estimation and amplification phases ([`assist`]).
    #[default]
    Multiplexed,
    /// The admittance law of [`admittance`].
    Admittance,
}

impl Default for AssistConfig {
    fn default() -> Self {
        Self {
            enabled: false,
            cycle_s: 0.050,
            estimation_s: 0.025,
            phi: 1.0,
            max_torque_nm: [40.0, 30.0, 15.0],
            max_rate_nm_per_s: [2e4; MAX_JOINTS],
            enable_timeout_s: 0.010,
            weight_calibration_s: 0.2,
            task_inertia_kg: [0.6, 8.5],
            command_delay_s: 0.0005,
            allow_on_gravity_robot: false,
            damping_n_s_per_m: 0.0,
            deadband_n: 0.0,
            law: AssistLaw::Multiplexed,
            admittance: AdmittanceConfig::default(),
        }
    }
}

/// `[force]`: the whole section.
#[derive(Debug, Clone, PartialEq, serde::Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct ForceConfig {
    /// The reported forces (robust and NDOB, `InteractionForce`) are valid only where the
    /// Jacobian's smallest singular value `σ_min(J)` is at least this (m): near a singular pose
    /// `J^{-T}` amplifies the torque's noise by `1/σ_min`. As the GM force's
    /// `[estimator.gm_force] min_singular_value_m`; 0 = only exactly singular poses.
    pub min_singular_value_m: f64,
    /// Robust estimator.
    pub robust: RobustConfig,
    /// NDOB baseline.
    pub ndob: NdobConfig,
    /// Assist mode.
    pub assist: AssistConfig,
}

impl Default for ForceConfig {
    fn default() -> Self {
        Self {
            min_singular_value_m: MIN_SINGULAR_VALUE_M,
            robust: RobustConfig::default(),
            ndob: NdobConfig::default(),
            assist: AssistConfig::default(),
        }
    }
}

/// Default of `[force] min_singular_value_m` (m), the GM force's default.
pub const MIN_SINGULAR_VALUE_M: f64 = 0.02;

/// Immutable, validated force parameters.
#[derive(Debug, Clone, PartialEq)]
pub struct ForceParams {
    /// Run the robust estimator.
    pub robust_enabled: bool,
    /// Robust estimator.
    pub robust: RobustParams,
    /// Acceleration source.
    pub acceleration: AccelSource,
    /// Numerical differentiation (used when `acceleration = numdiff`).
    pub numdiff: NumDiffParams,
    /// Velocity source.
    pub velocity: VelocitySource,
    /// Accelerometer-aided velocity observer (used when `velocity = accelerometer_aided`).
    pub aided_velocity: AidedVelocityParams,
    /// NDOB baseline, when enabled.
    pub ndob: Option<NdobParams>,
    /// Assist mode.
    pub assist: AssistParams,
    /// Load-weight calibration and gravity term of the assist ([`weight`]), on a robot with
    /// gravity in its plane.
    pub weight: Option<LoadWeightParams>,
    /// The admittance law's parameters, with `force.assist.law = "admittance"` ([`admittance`]).
    pub admittance: Option<AdmittanceParams>,
    /// `ρ` to verify.
    pub rho_target: Option<f64>,
    /// The reported forces are valid only where `σ_min(J)` is at least this (m).
    pub min_singular_value_m: f64,
}

/// `force.robust`'s damping and ρ target.
fn check_robust_scalars(r: &RobustConfig) -> Result<(), ForceParamError> {
    if !(r.damping_m.is_finite() && r.damping_m >= 0.0) {
        return Err(ForceParamError::new(
            "force.robust.damping_m",
            format!("must be >= 0 and finite, got {}", r.damping_m),
        ));
    }
    if let Some(t) = r.rho_target {
        if !(t.is_finite() && t > 0.0) {
            return Err(ForceParamError::new(
                "force.robust.rho_target",
                format!("must be positive and finite, got {t}"),
            ));
        }
    }
    Ok(())
}

/// `force.assist`'s law against `force.robust`, its calibration time, task inertia and
/// command delay.
fn check_assist(a: &AssistConfig, r: &RobustConfig) -> Result<(), ForceParamError> {
    if a.enabled && !r.enabled && a.law == AssistLaw::Multiplexed {
        return Err(ForceParamError::new(
            "force.assist.enabled",
            "assist needs force.robust.enabled = true",
        ));
    }
    if !(a.weight_calibration_s.is_finite()
        && a.weight_calibration_s >= 0.0
        && a.weight_calibration_s < 10.0)
    {
        return Err(ForceParamError::new(
            "force.assist.weight_calibration_s",
            format!("must be in [0, 10) s, got {}", a.weight_calibration_s),
        ));
    }
    let ti = a.task_inertia_kg;
    if !(ti[0].is_finite() && ti[1].is_finite() && ti[0] >= 0.0 && ti[1] >= ti[0]) {
        return Err(ForceParamError::new(
            "force.assist.task_inertia_kg",
            format!("must be [lo, hi] with 0 <= lo <= hi, finite, got {ti:?}"),
        ));
    }
    if !(a.command_delay_s.is_finite() && a.command_delay_s > 0.0 && a.command_delay_s < 0.1) {
        return Err(ForceParamError::new(
            "force.assist.command_delay_s",
            format!("must be in (0, 0.1) s, got {}", a.command_delay_s),
        ));
    }
    Ok(())
}

/// The load-weight calibration of `force.assist` (none without gravity in the robot's plane);
/// refused where the assist needs it and cannot have it.
fn load_weight(
    a: &AssistConfig,
    r: &RobustConfig,
    model: &ChainModel,
    dt_s: f64,
) -> Result<Option<LoadWeightParams>, ForceParamError> {
    let g = model.gravity();
    let gravity_in_plane = g[0] != 0.0 || g[1] != 0.0;
    let weight = LoadWeightParams::new(g, a.weight_calibration_s, dt_s);
    if a.enabled && gravity_in_plane {
        if weight.is_none() {
            return Err(ForceParamError::new(
                "force.assist.weight_calibration_s",
                format!("must be at least 2 samples on a robot with gravity in its plane, got {} s: without the load-weight calibration the amplification phase applies Psi times the load's weight (the estimate holds F_E + m g) and drives the load down", a.weight_calibration_s),
            ));
        }
        if r.load_gravity == LoadGravity::InModel && a.law == AssistLaw::Multiplexed {
            return Err(ForceParamError::new(
                "force.robust.load_gravity",
                "in_model cancels only F_E and lets the load fall on a robot with gravity in its plane; the assist needs in_estimate",
            ));
        }
    }
    Ok(weight)
}

impl ForceParams {
    /// Validate `cfg` for the robot `model` (without load) at the gateway period `dt_s`.
    pub fn from_config(
        cfg: &ForceConfig,
        model: &ChainModel,
        dt_s: f64,
    ) -> Result<Self, ForceParamError> {
        let r = &cfg.robust;
        check_robust_scalars(r)?;
        let robust =
            RobustParams::new(*model, r.form, &r.gains, dt_s, r.mass_min_kg, r.mass_max_kg)?
                .with_damping_m(r.damping_m)
                .with_model_friction(r.model_friction)
                .with_load_gravity(r.load_gravity);
        let numdiff = NumDiffParams::new(dt_s, r.numdiff_tau_s)?;
        let aided_velocity = AidedVelocityParams::from_bandwidth(r.velocity_bandwidth_hz, dt_s)?;
        let ndob = if cfg.ndob.enabled {
            Some(
                NdobParams::new(*model, cfg.ndob.nominal_load_kg, cfg.ndob.gain_per_s, dt_s)?
                    .with_min_singular_value_m(cfg.min_singular_value_m)?,
            )
        } else {
            None
        };
        let a = &cfg.assist;
        let assist = AssistParams::new(
            a.enabled,
            a.cycle_s,
            a.estimation_s,
            a.phi,
            a.max_torque_nm,
            a.max_rate_nm_per_s,
            a.enable_timeout_s,
            dt_s,
            model.joints(),
        )?
        .with_damping_n_s_per_m(a.damping_n_s_per_m)?
        .with_deadband_n(a.deadband_n)?;
        check_assist(a, r)?;
        let weight = load_weight(a, r, model, dt_s)?;
        Ok(Self {
            robust_enabled: r.enabled,
            robust,
            acceleration: r.acceleration,
            numdiff,
            velocity: r.velocity,
            aided_velocity,
            ndob,
            assist,
            weight: if a.enabled { weight } else { None },
            admittance: match a.law {
                AssistLaw::Admittance => Some(AdmittanceParams::from_config(
                    &a.admittance,
                    model,
                    dt_s,
                    cfg.min_singular_value_m,
                )?),
                AssistLaw::Multiplexed => None,
            },
            rho_target: r.rho_target,
            min_singular_value_m: ForceParamError::non_negative(
                "force.min_singular_value_m",
                cfg.min_singular_value_m,
            )?,
        })
    }

    /// Defaults for the built-in rehabilitation robot at 1 kHz.
    pub fn rehab_default() -> Result<Self, ForceParamError> {
        Self::from_config(&ForceConfig::default(), &ChainModel::rehab_3link(), 1e-3)
    }

    /// Gain verification of the configured estimator (Theorem 2 and, with assist's `T_0`,
    /// Theorem 4).
    pub fn gain_report(&self) -> GainReport {
        lmi::verify(&GainCheckInput::from_params(
            &self.robust,
            self.rho_target,
            Some(self.assist.estimation_s()),
        ))
    }
}

#[cfg(test)]
#[allow(clippy::expect_used, clippy::unwrap_used)]
mod tests {
    use super::*;

    /// The assist's range checks, each at a value just outside: the error names the key.
    #[test]
    fn assist_ranges_are_refused_naming_the_key() {
        let model = ChainModel::rehab_3link();
        let check = |f: &dyn Fn(&mut AssistConfig), key: &str| {
            let mut c = ForceConfig::default();
            f(&mut c.assist);
            let e = ForceParams::from_config(&c, &model, 1e-3).expect_err(key);
            assert_eq!(e.path, key, "{e}");
        };
        check(
            &|a| a.task_inertia_kg = [5.0, 1.0],
            "force.assist.task_inertia_kg",
        );
        check(
            &|a| a.task_inertia_kg = [-1.0, 2.0],
            "force.assist.task_inertia_kg",
        );
        check(
            &|a| a.task_inertia_kg = [f64::NAN, 2.0],
            "force.assist.task_inertia_kg",
        );
        check(&|a| a.command_delay_s = 0.0, "force.assist.command_delay_s");
        check(&|a| a.command_delay_s = 0.1, "force.assist.command_delay_s");
        check(
            &|a| a.weight_calibration_s = -1e-3,
            "force.assist.weight_calibration_s",
        );
        check(
            &|a| a.weight_calibration_s = 10.0,
            "force.assist.weight_calibration_s",
        );
        let c = ForceConfig {
            min_singular_value_m: -1e-3,
            ..ForceConfig::default()
        };
        let e = ForceParams::from_config(&c, &model, 1e-3).expect_err("negative");
        assert_eq!(e.path, "force.min_singular_value_m", "{e}");
        // The edges that are inside.
        let mut c = ForceConfig::default();
        c.assist.task_inertia_kg = [0.0, 0.0];
        c.assist.weight_calibration_s = 0.0;
        ForceParams::from_config(&c, &model, 1e-3).expect("lo = hi = 0, no calibration");
        // `rho_target`: positive and finite, or absent (cargo-mutants: `t > 0` → `t < 0`
        // refused every positive value and took the negative ones).
        for t in [0.0, -1.0, f64::NAN, f64::INFINITY] {
            let mut c = ForceConfig::default();
            c.robust.rho_target = Some(t);
            let e = ForceParams::from_config(&c, &model, 1e-3).expect_err("refused");
            assert_eq!(e.path, "force.robust.rho_target", "{t}: {e}");
        }
        let mut c = ForceConfig::default();
        c.robust.rho_target = Some(100.0);
        ForceParams::from_config(&c, &model, 1e-3).expect("a positive target");
        // `damping_m`: finite and ≥ 0; 0 (the default) is inside (cargo-mutants: `finite && ≥ 0`
        // as `||` took −0.01 and ∞).
        for d in [-0.01, f64::INFINITY, f64::NAN] {
            let mut c = ForceConfig::default();
            c.robust.damping_m = d;
            let e = ForceParams::from_config(&c, &model, 1e-3).expect_err("refused");
            assert_eq!(e.path, "force.robust.damping_m", "{d}: {e}");
        }
    }

    #[test]
    fn default_config_round_trips_and_validates() {
        let text = toml::to_string(&ForceConfig::default()).expect("serialize");
        let back: ForceConfig = toml::from_str(&text).expect("parse");
        assert_eq!(back, ForceConfig::default());
        let p = ForceParams::rehab_default().expect("valid");
        let rep = p.gain_report();
        assert!(rep.all_ok(), "{rep}");
        assert!(rep.estimation_exceeds_settling == Some(true), "{rep}");
    }

    #[test]
    fn unknown_fields_and_bad_values_name_the_path() {
        let e = toml::from_str::<ForceConfig>("[robust]\ngain = [1.0]\n").unwrap_err();
        assert!(e.to_string().contains("gain"), "{e}");
        let cfg: ForceConfig =
            toml::from_str("[robust]\ngains = [1000.0, -1.0]\nmass_min_kg = 0.5\n").expect("parse");
        let e = ForceParams::from_config(&cfg, &ChainModel::rehab_3link(), 1e-3).unwrap_err();
        assert_eq!(e.path, "force.robust.gains[1]", "{e}");
        let cfg: ForceConfig = toml::from_str("[assist]\nestimation_s = 0.06\n").expect("parse");
        let e = ForceParams::from_config(&cfg, &ChainModel::rehab_3link(), 1e-3).unwrap_err();
        assert_eq!(e.path, "force.assist.estimation_s");
        let cfg: ForceConfig =
            toml::from_str("[assist]\nmax_rate_nm_per_s = [1.0, 0.0, 1.0]\n").expect("parse");
        let e = ForceParams::from_config(&cfg, &ChainModel::rehab_3link(), 1e-3).unwrap_err();
        assert_eq!(e.path, "force.assist.max_rate_nm_per_s[1]");
    }
}
