//! The core's own configuration, in its serde form (the `[cycle]` and `[roles]` tables of the
//! gateway's TOML): which message and signal plays which role, and the cycle timing. Resolved
//! against the DBC files by [`crate::CoreParams::new`].
//!
//! Every message and every signal the core reads or writes is named here; the defaults are the
//! catalogue names of `dbc/`. The signal tables (`[roles.encoder_signals]`,
//! `[roles.accelerometer_signals]`, `[roles.assist_enable_signals]` for the inputs;
//! `[roles.estimates_signals]`, `[roles.interaction_force_signals]`,
//! `[roles.assist_command_signals]`, `[roles.status_signals]` for the outputs) apply to every
//! message of their role. Unknown keys are errors.

use hodo_model::MAX_JOINTS;
use serde::{Deserialize, Serialize};

/// `[cycle]`: cycle assembly and health timing.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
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
    /// A silence longer than this (ms) between two inputs ends the session: one stale status,
    /// then the gateway resumes at the new time (see [`crate::drive`]).
    pub max_silence_ms: u64,
    /// The bus runs at this multiple of real time (a simulated bus slowed or sped up, as
    /// `demo --speed` and the VM tests run it; 1 on a robot): the sample period above is on the
    /// wall clock, so it is the estimator's `1/fs_hz` divided by `speed`.
    pub speed: f64,
}

impl Default for CycleConfig {
    fn default() -> Self {
        Self {
            sample_period_us: 1000,
            bounded_wait_us: 600,
            status_period_ms: 10,
            stale_timeout_ms: 5,
            max_silence_ms: 1000,
            speed: 1.0,
        }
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
    /// Signal names inside the operator's enable message.
    pub assist_enable_signals: AssistEnableSignals,
    /// Signal names inside every estimates message.
    pub estimates_signals: EstimatesSignals,
    /// Signal names inside the interaction force message.
    pub interaction_force_signals: InteractionForceSignals,
    /// Signal names inside the assist command message.
    pub assist_command_signals: AssistCommandSignals,
    /// Signal names inside the gateway status message.
    pub status_signals: StatusSignals,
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
            assist_enable_signals: AssistEnableSignals::default(),
            estimates_signals: EstimatesSignals::default(),
            interaction_force_signals: InteractionForceSignals::default(),
            assist_command_signals: AssistCommandSignals::default(),
            status_signals: StatusSignals::default(),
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
        Self {
            count: "Count".into(),
            error: "Error".into(),
            counter: "Counter".into(),
        }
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

/// Signal names of the operator's enable message (`[roles.assist_enable_signals]`). The message
/// is optional: without it in the gateway DBC, the assist never sees an enable; a frame of it
/// that lacks this signal is counted `wrong_length`.
#[derive(Debug, Clone, PartialEq, Eq, Deserialize, Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct AssistEnableSignals {
    /// Dead-man bit (1 = the operator enables the assist).
    pub enable: String,
}

impl Default for AssistEnableSignals {
    fn default() -> Self {
        Self {
            enable: "Enable".into(),
        }
    }
}

/// Signal names of a `Joint{i}_Estimates` message (`[roles.estimates_signals]`): the estimates
/// of one joint, each with its validity flag, then the rolling counter and the CRC.
#[derive(Debug, Clone, PartialEq, Eq, Deserialize, Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct EstimatesSignals {
    /// HODO acceleration before the output low-pass (rad/s²).
    pub hodo_raw: String,
    /// HODO acceleration (rad/s²).
    pub hodo: String,
    /// SOSML acceleration (rad/s²).
    pub sosml: String,
    /// Sliding-mode momentum observer acceleration (rad/s²).
    pub momentum: String,
    /// Accelerometer-derived acceleration (rad/s²).
    pub accelerometer: String,
    /// Joint torque from the two encoders (N·m).
    pub torque: String,
    /// External joint torque (N·m).
    pub ext_torque: String,
    /// Fused acceleration (HODO + accelerometers, `hodo_estimation::fusion`) (rad/s²).
    pub fused: String,
    /// Validity of `hodo_raw` and `hodo`.
    pub hodo_valid: String,
    /// Validity of `sosml`.
    pub sosml_valid: String,
    /// Validity of `momentum`.
    pub momentum_valid: String,
    /// Validity of `accelerometer`.
    pub accelerometer_valid: String,
    /// Validity of `torque`.
    pub torque_valid: String,
    /// Validity of `ext_torque`.
    pub ext_torque_valid: String,
    /// Validity of `fused`.
    pub fused_valid: String,
    /// Rolling counter (cycle index mod 256).
    pub counter: String,
    /// CRC-8 SAE J1850 over the bytes before it (the last byte).
    pub crc: String,
}

impl Default for EstimatesSignals {
    fn default() -> Self {
        Self {
            hodo_raw: "HodoAccelRaw".into(),
            hodo: "HodoAccel".into(),
            sosml: "SosmlAccel".into(),
            momentum: "MomentumAccel".into(),
            accelerometer: "AccelerometerAccel".into(),
            torque: "Torque".into(),
            ext_torque: "ExtTorque".into(),
            fused: "FusedAccel".into(),
            hodo_valid: "HodoValid".into(),
            sosml_valid: "SosmlValid".into(),
            momentum_valid: "MomentumValid".into(),
            accelerometer_valid: "AccelerometerValid".into(),
            torque_valid: "TorqueValid".into(),
            ext_torque_valid: "ExtTorqueValid".into(),
            fused_valid: "FusedValid".into(),
            counter: "Counter".into(),
            crc: "Crc".into(),
        }
    }
}

/// Signal names of the interaction force message (`[roles.interaction_force_signals]`).
#[derive(Debug, Clone, PartialEq, Eq, Deserialize, Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct InteractionForceSignals {
    /// Robust estimate (Lichiardopol et al.), x (N).
    pub fx: String,
    /// Robust estimate (Lichiardopol et al.), y (N).
    pub fy: String,
    /// Generalized-momentum estimate, x (N).
    pub gm_fx: String,
    /// Generalized-momentum estimate, y (N).
    pub gm_fy: String,
    /// Validity of `fx`, `fy`.
    pub force_valid: String,
    /// Validity of `gm_fx`, `gm_fy`.
    pub gm_force_valid: String,
    /// NDOB baseline (nominal load), x (N).
    pub ndob_fx: String,
    /// NDOB baseline (nominal load), y (N).
    pub ndob_fy: String,
    /// Validity of `ndob_fx`, `ndob_fy`.
    pub ndob_force_valid: String,
    /// Rolling counter (cycle index mod 256).
    pub counter: String,
    /// CRC-8 SAE J1850 over the bytes before it (the last byte).
    pub crc: String,
}

impl Default for InteractionForceSignals {
    fn default() -> Self {
        Self {
            fx: "Fx".into(),
            fy: "Fy".into(),
            gm_fx: "GmFx".into(),
            gm_fy: "GmFy".into(),
            force_valid: "ForceValid".into(),
            gm_force_valid: "GmForceValid".into(),
            ndob_fx: "NdobFx".into(),
            ndob_fy: "NdobFy".into(),
            ndob_force_valid: "NdobForceValid".into(),
            counter: "Counter".into(),
            crc: "Crc".into(),
        }
    }
}

/// Signal names of the assist command message (`[roles.assist_command_signals]`). The message is
/// optional (no assist commands without it in the gateway DBC); when present, every signal is
/// required.
#[derive(Debug, Clone, PartialEq, Eq, Deserialize, Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct AssistCommandSignals {
    /// Torque command per joint, in joint order (N·m); all three are required.
    pub joint_torque: [String; MAX_JOINTS],
    /// The command is live.
    pub active: String,
    /// Assist phase bit (0 estimation, 1 amplification).
    pub phase: String,
    /// A torque or rate limit clipped some joint.
    pub limited: String,
    /// Rolling counter (+1 per frame).
    pub counter: String,
    /// CRC-8 SAE J1850 over the bytes before it (the last byte).
    pub crc: String,
}

impl Default for AssistCommandSignals {
    fn default() -> Self {
        Self {
            joint_torque: [
                "Joint1Torque".into(),
                "Joint2Torque".into(),
                "Joint3Torque".into(),
            ],
            active: "Active".into(),
            phase: "Phase".into(),
            limited: "Limited".into(),
            counter: "Counter".into(),
            crc: "Crc".into(),
        }
    }
}

/// Signal names of the gateway status message (`[roles.status_signals]`).
#[derive(Debug, Clone, PartialEq, Eq, Deserialize, Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct StatusSignals {
    /// Cycles closed (mod 2^32).
    pub cycle_counter: String,
    /// A sensor frame missing in a cycle, or an encoder stale, in the window.
    pub fault_stale_encoder: String,
    /// Same for an accelerometer.
    pub fault_stale_accel: String,
    /// An encoder reported an error in the window.
    pub fault_invalid_encoder: String,
    /// An accelerometer reported overload or fault in the window.
    pub fault_invalid_accel: String,
    /// An interface was down in the window.
    pub fault_interface_down: String,
    /// A deadline was handled late or the transmit queue overflowed in the window.
    pub fault_overrun: String,
    /// The estimator was reset after a non-finite output in the window.
    pub fault_estimator: String,
    /// The assist is enabled in the config but not commanding.
    pub assist_inhibited: String,
    /// Per joint, in joint order: the last cycle's HODO and torque were valid; all three are
    /// required.
    pub joint_valid: [String; MAX_JOINTS],
    /// The last cycle's robust force was valid.
    pub force_valid: String,
    /// The assist is commanding.
    pub assist_active: String,
    /// Running total of frames used (mod 2^16).
    pub frames_used: String,
    /// Running total of frames with an unknown identifier (mod 2^16).
    pub frames_unknown_id: String,
    /// Running total of frames of the wrong length (mod 2^16).
    pub frames_wrong_length: String,
    /// Running total of frames after a counter gap (mod 2^16).
    pub frames_counter_gap: String,
    /// Running total of duplicate frames (mod 2^16).
    pub frames_duplicate: String,
    /// Running total of late frames (mod 2^16).
    pub frames_late: String,
    /// Running total of frames with an invalid value (mod 2^16).
    pub frames_invalid_value: String,
    /// Running total of error frames (mod 2^16).
    pub frames_error: String,
    /// Running total of frames the kernel dropped from the receive queues (mod 2^16).
    pub frames_rx_overflow: String,
    /// Worst latency of the window (µs).
    pub worst_latency: String,
    /// Running total of incomplete cycles (mod 2^16).
    pub cycles_incomplete: String,
    /// Rolling counter (+1 per frame).
    pub counter: String,
    /// CRC-8 SAE J1850 over the bytes before it (the last byte).
    pub crc: String,
}

impl Default for StatusSignals {
    fn default() -> Self {
        Self {
            cycle_counter: "CycleCounter".into(),
            fault_stale_encoder: "FaultStaleEncoder".into(),
            fault_stale_accel: "FaultStaleAccel".into(),
            fault_invalid_encoder: "FaultInvalidEncoder".into(),
            fault_invalid_accel: "FaultInvalidAccel".into(),
            fault_interface_down: "FaultInterfaceDown".into(),
            fault_overrun: "FaultOverrun".into(),
            fault_estimator: "FaultEstimator".into(),
            assist_inhibited: "AssistInhibited".into(),
            joint_valid: [
                "Joint1Valid".into(),
                "Joint2Valid".into(),
                "Joint3Valid".into(),
            ],
            force_valid: "ForceValid".into(),
            assist_active: "AssistActive".into(),
            frames_used: "FramesUsed".into(),
            frames_unknown_id: "FramesUnknownId".into(),
            frames_wrong_length: "FramesWrongLength".into(),
            frames_counter_gap: "FramesCounterGap".into(),
            frames_duplicate: "FramesDuplicate".into(),
            frames_late: "FramesLate".into(),
            frames_invalid_value: "FramesInvalidValue".into(),
            frames_error: "FramesError".into(),
            frames_rx_overflow: "FramesRxOverflow".into(),
            worst_latency: "WorstLatency".into(),
            cycles_incomplete: "CyclesIncomplete".into(),
            counter: "Counter".into(),
            crc: "Crc".into(),
        }
    }
}
