//! The per-cycle estimation pipeline for all joints: sensor samples → joint angles → elastic
//! torque → GM, SOSML, HODO and sliding-mode momentum observers → Butterworth on every output
//! channel. Pure, allocation-free, never panics. The sans-IO gateway (`hodo_core`) calls it once
//! per assembled 1 kHz cycle.
//!
//! Configuration, parameters and state are apart:
//! - [`EstimatorConfig`] is the serde (TOML) form, every key optional, defaults
//!   [`EstimatorConfig::rehab_default`] (the built-in robot) or
//!   [`EstimatorConfig::single_joint_sec4`]; [`default_gains`] are the default observer gains.
//! - [`EstimatorParams::from_config`] validates it once into immutable parameters (errors:
//!   [`ParamError`], naming the dotted path); [`EstimatorParams::rehab_default`] is the built-in
//!   robot. Per-joint parameters hold one entry per configured joint ([`PerJoint`]); `hurwitz` is
//!   the per-joint Appendix check that `check-config` prints.
//! - [`EstimatorState::new`] is a fresh state (reset = new state); [`EstimatorState::step`] runs
//!   one cycle from a [`CycleInput`](crate::sensors::CycleInput) (the samples of
//!   [`crate::sensors`]) to a [`CycleOutput`].
//!
//! # Pipeline of [`EstimatorState::step`] (one cycle, all joints)
//! 1. Encoders → `θ_motor`, `q` (unwrapped); Hooke's-law torque when both are valid.
//! 2. Velocity `q̇` from the link angle (backward difference + configured low-pass).
//! 3. If `q`, `q̇`, `τ` of **every** joint are valid (the nominal model couples the joints):
//!    `M̂(q)` (Cholesky), `Ĉ(q, q̇)`, `ĝ(q)`, `τ̂_f(q̇) = b q̇ + f_c sat(q̇/ε)` (if modelled), then
//!    per joint: GM with `F = τ + Ĉᵀq̇ − ĝ − τ̂_f`, `p = M̂ q̇`; `f = M̂⁻¹(τ − Ĉq̇ − ĝ − τ̂_f)`;
//!    `f* = f + M̂⁻¹ τ̂_ext` (with external-torque compensation, else `f`); HODO on `(q̇, f*)`,
//!    SOSML on `(q̇, f)`, SMO on `(p, F)` and its acceleration `M̂⁻¹(τ + σ − Ĉq̇ − ĝ − τ̂_f)`.
//! 4. Accelerometers → tangential m/s² (optionally gravity-compensated) → triangular solve.
//! 5. The same Butterworth on the HODO, SOSML, momentum and accelerometer channels of every
//!    joint (so the lags match); `hodo_raw` is the HODO before it.
//! 6. `gm_force_n = (J Jᵀ)⁻¹ J τ̂_ext` when `σ_min(J) ≥ threshold` (never for one joint).
//! 7. The fused acceleration ([`crate::fusion`]) from `hodo_raw` and `accelerometer_raw`, with
//!    its own filtering (not the output Butterworth); valid when both are.
//!
//! # Invalid inputs
//! Missing (`None`) or invalid inputs (error flag, overload, fault, NaN/∞, count or voltage out
//! of range, velocity glitch) mark the affected estimates invalid ([`Validity`]): torque needs
//! both encoders of its joint; every dynamics-based estimate needs all joints; the accelerometer
//! of joint `i` needs the readings and angles of links `1..=i`. During an outage the observer
//! states are **frozen** (not updated), so they stay finite.
//!
//! A **short outage** (at most [`crate::sensors::MAX_BRIDGE_SAMPLES`] cycles, e.g. one lost
//! frame or a few lost samples, see `hodo_core::CycleEstimator::gap`) is **bridged**: the
//! velocity is differenced against the last good angle over the elapsed periods, and on the
//! first good cycle the observers first catch up the missed steps on that cycle's measurements,
//! so their time stays aligned with the robot's and no re-seeding transient follows; the
//! estimates are valid again at once.
//!
//! After a **longer outage** the first good cycle re-primes the velocity; on the second
//! ([`RECOVERY_SAMPLES`]) the observers restart from their frozen disturbance estimates with
//! `x̂₁` re-seeded to the measured velocity/momentum and the GM integral re-based on the current
//! momentum (keeping its estimate), and the estimates are valid again. While a channel has no
//! input, its Butterworth **coasts** on its own last output (not the last raw input, whose one
//! repeated noise sample is a kick the filter rings on for ≈ 30 samples), so it stays finite and
//! continuous. Should a computed value ever be non-finite, the cycle's observer update is
//! discarded (state restored) and the estimates are marked invalid.

mod config;
mod params;
mod state;

pub use config::{
    default_gains, AccelerometerConfig, EstimatorConfig, GmConfig, GmForceConfig, HodoConfig,
    JointConfig, ObserverConfig, OutputFilterConfig, RobotConfig, SmoConfig, SosmlConfig,
    VelocityConfig,
};
pub use params::{EstimatorParams, JointParams, ParamError, PerJoint};
pub use state::EstimatorState;

use hodo_model::MAX_JOINTS;

/// Maximum number of cycles after good data returns until the dynamics-based estimates (HODO,
/// SOSML, momentum, GM) are valid again. A short outage (≤ [`crate::sensors::MAX_BRIDGE_SAMPLES`]
/// cycles) is bridged and valid on the 1st good cycle; after a longer link-encoder outage the
/// first good link angle only re-primes the velocity difference and the second gives a velocity,
/// so the observers run (and the estimates are valid) on the 2nd good cycle; after any other
/// outage (motor encoder) on the 1st. Accelerometer estimates: on the 1st good cycle, or with the
/// velocity.
pub const RECOVERY_SAMPLES: usize = 2;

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
    /// Fused acceleration ([`crate::fusion`]): HODO and accelerometer both valid.
    pub fused: bool,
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
    /// Complementary fusion of `hodo_raw` and `accelerometer_raw` ([`crate::fusion`]), with its
    /// own filtering (rad/s²).
    pub fused: f64,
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
    /// Per joint (the first `joints` of the parameters are used; the others stay default).
    pub joints: [JointEstimate; MAX_JOINTS],
    /// `J^{-T} τ̂_ext` from the GM observer at the end effector (N), base frame: the least-squares
    /// solution `(J Jᵀ)⁻¹ J τ̂_ext` of `Jᵀ F = τ̂_ext`.
    pub gm_force_n: [f64; 2],
    /// Whether `gm_force_n` is valid (valid inputs, Jacobian not singular).
    pub gm_force_valid: bool,
}
