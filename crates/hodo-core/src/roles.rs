//! The core's own configuration, in its serde form (the `[cycle]` and `[roles]` tables of the
//! gateway's TOML): which message and signal plays which role, and the cycle timing. Resolved
//! against the DBC files by [`crate::CoreParams::new`].

use serde::{Deserialize, Serialize};

/// `[cycle]`: cycle assembly and health timing.
#[derive(Debug, Clone, PartialEq, Eq, Deserialize, Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct CycleConfig {
    /// Nominal sample period of the sensor nodes (µs).
    pub sample_period_us: u64,
    /// Bounded wait after the first frame of a sample (µs); must be < 2 sample periods.
    pub bounded_wait_us: u64,
    /// `GatewayStatus` period (ms).
    pub status_period_ms: u64,
    /// Per-sensor staleness watchdog (ms).
    pub stale_timeout_ms: u64,
}

impl Default for CycleConfig {
    fn default() -> Self {
        Self { sample_period_us: 1000, bounded_wait_us: 600, status_period_ms: 10, stale_timeout_ms: 5 }
    }
}

/// `[roles]`: the role map. Defaults are the catalogue names of `dbc/`.
#[derive(Debug, Clone, PartialEq, Eq, Deserialize, Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct RolesConfig {
    /// Per joint, in joint order (1..=3).
    pub joints: Vec<JointRoles>,
    /// Signal names inside every encoder message.
    pub encoder_signals: EncoderSignals,
    /// Signal names inside every accelerometer message.
    pub accelerometer_signals: AccelSignals,
    /// Output message of the interaction force.
    pub interaction_force: String,
    /// Output message of the gateway status.
    pub status: String,
    /// Input message of the operator's dead-man enable.
    pub assist_enable: String,
    /// Output message of the assist torque commands.
    pub assist_command: String,
}

impl Default for RolesConfig {
    fn default() -> Self {
        Self {
            joints: (1..=3).map(JointRoles::catalogue).collect(),
            encoder_signals: EncoderSignals::default(),
            accelerometer_signals: AccelSignals::default(),
            interaction_force: "InteractionForce".into(),
            status: "GatewayStatus".into(),
            assist_enable: "AssistEnable".into(),
            assist_command: "AssistCommand".into(),
        }
    }
}

/// The messages of one joint (`[[roles.joints]]`).
#[derive(Debug, Clone, PartialEq, Eq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct JointRoles {
    /// Motor-side encoder message (sensor bus).
    pub motor_encoder: String,
    /// Link-side encoder message (sensor bus).
    pub link_encoder: String,
    /// Link accelerometer message (sensor bus).
    pub accelerometer: String,
    /// Estimates output message (gateway bus).
    pub estimates: String,
}

impl JointRoles {
    /// The catalogue names of joint `j` (1-based).
    pub fn catalogue(j: usize) -> Self {
        Self {
            motor_encoder: format!("Joint{j}_MotorEncoder"),
            link_encoder: format!("Joint{j}_LinkEncoder"),
            accelerometer: format!("Joint{j}_Accelerometer"),
            estimates: format!("Joint{j}_Estimates"),
        }
    }
}

/// Signal names of an encoder message.
#[derive(Debug, Clone, PartialEq, Eq, Deserialize, Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct EncoderSignals {
    /// Absolute count.
    pub count: String,
    /// Error flag (1 = position invalid).
    pub error: String,
    /// Sample counter.
    pub counter: String,
}

impl Default for EncoderSignals {
    fn default() -> Self {
        Self { count: "Count".into(), error: "Error".into(), counter: "Counter".into() }
    }
}

/// Signal names of an accelerometer message.
#[derive(Debug, Clone, PartialEq, Eq, Deserialize, Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct AccelSignals {
    /// Tangential axis voltage.
    pub axis_x: String,
    /// Radial axis voltage.
    pub axis_y: String,
    /// Normal axis voltage.
    pub axis_z: String,
    /// Overload flag X.
    pub overload_x: String,
    /// Overload flag Y.
    pub overload_y: String,
    /// Overload flag Z.
    pub overload_z: String,
    /// Sensor / conditioner fault flag.
    pub fault: String,
    /// Sample counter.
    pub counter: String,
}

impl Default for AccelSignals {
    fn default() -> Self {
        Self {
            axis_x: "AxisX".into(),
            axis_y: "AxisY".into(),
            axis_z: "AxisZ".into(),
            overload_x: "OverloadX".into(),
            overload_y: "OverloadY".into(),
            overload_z: "OverloadZ".into(),
            fault: "SensorFault".into(),
            counter: "Counter".into(),
        }
    }
}

