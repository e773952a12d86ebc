//! The per-cycle estimation pipeline for all joints: sensor values → joint angles → elastic
//! torque → GM, SOSML, HODO and sliding-mode momentum observers → Butterworth on every output
//! channel. Pure, allocation-free, never panics. The sans-IO [`crate::core`] calls it once per
//! assembled 1 kHz cycle.
//!
//! API CONTRACT (stubs; the estimation-core issue fills the bodies and may add fields, but keeps
//! these names):
//! - [`EstimatorConfig`] is the serde (TOML) form; [`EstimatorParams::from_config`] validates it
//!   once into immutable parameters; [`EstimatorParams::rehab_default`] is the built-in robot.
//! - [`EstimatorState::new`] is a fresh state (reset = new state); [`EstimatorState::step`] runs
//!   one cycle.

use crate::model::MAX_JOINTS;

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
}

/// Estimates of one joint in one cycle (SI units).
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
    /// Elastic joint torque (N·m).
    pub torque_nm: f64,
    /// GM-observer external torque (N·m).
    pub ext_torque_nm: f64,
    /// Validity flags.
    pub valid: Validity,
}

/// Estimates of one cycle.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct CycleOutput {
    /// Per joint (first `n` used).
    pub joints: [JointEstimate; MAX_JOINTS],
    /// `J^{-T} τ̂_ext` from the GM observer at the end effector (N), base frame.
    pub gm_force_n: [f64; 2],
    /// Whether `gm_force_n` is valid (valid inputs, Jacobian not singular).
    pub gm_force_valid: bool,
}

/// TOML form of every estimation parameter (robot model, calibrations, gains, filters).
#[derive(Debug, Clone, PartialEq, Default, serde::Deserialize, serde::Serialize)]
pub struct EstimatorConfig {}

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

/// Immutable, validated estimation parameters.
#[derive(Debug, Clone, PartialEq)]
pub struct EstimatorParams {
    /// Number of joints.
    pub joints: usize,
    /// Sample period (s).
    pub dt_s: f64,
}

impl EstimatorParams {
    /// Validate a config.
    pub fn from_config(_cfg: &EstimatorConfig) -> Result<Self, ParamError> {
        todo!("estimation-core issue")
    }
    /// The built-in simulated 3-link rehabilitation robot.
    pub fn rehab_default() -> Self {
        todo!("estimation-core issue")
    }
}

/// Per-channel estimator state. Reset = a fresh state.
#[derive(Debug, Clone)]
pub struct EstimatorState {}

impl EstimatorState {
    /// Fresh state for these parameters.
    pub fn new(_p: &EstimatorParams) -> Self {
        todo!("estimation-core issue")
    }
    /// Run one cycle. Never panics; missing/invalid inputs mark estimates invalid.
    pub fn step(&mut self, _p: &EstimatorParams, _input: &CycleInput) -> CycleOutput {
        todo!("estimation-core issue")
    }
}
