//! The immutable parameters of the gateway: the cycle timing and the role map resolved against
//! the DBC files ([`CoreParams`]), with the estimator and force parameters ([`GatewayParams`]).

use crate::bindings::{
    message, AssistBinding, EnableBinding, EstimatesBinding, ForceBinding, InputBinding, RoleError,
    SensorKind, StatusBinding,
};
use crate::roles::{CycleConfig, RolesConfig};
use hodo_can::dbc::Database;
use hodo_can::frame::IfaceName;
use hodo_estimation::estimator::EstimatorParams;
use hodo_force::ForceParams;

/// Immutable parameters of the core: timing and the role map resolved against the DBC files.
#[derive(Debug, Clone)]
pub struct CoreParams {
    /// Interface the output frames are stamped with.
    pub gateway_iface: IfaceName,
    /// Number of joints.
    pub joints: usize,
    /// Sample period (ns).
    pub sample_period_ns: u64,
    /// Bounded wait after a cycle's first frame (ns).
    pub bounded_wait_ns: u64,
    /// Status period (ns).
    pub status_period_ns: u64,
    /// Staleness watchdog timeout (ns).
    pub stale_timeout_ns: u64,
    /// Longest silence between two inputs that does not end the session (ns).
    pub max_silence_ns: u64,
    /// Input sensor slots, joint-major: motor encoder, link encoder, accelerometer.
    pub(crate) inputs: Vec<InputBinding>,
    /// The operator's enable, when the gateway DBC has the message.
    pub(crate) assist_enable: Option<EnableBinding>,
    /// The assist command, when the gateway DBC has the message.
    pub(crate) assist_command: Option<AssistBinding>,
    /// Per joint.
    pub(crate) estimates: Vec<EstimatesBinding>,
    pub(crate) interaction_force: ForceBinding,
    pub(crate) status: StatusBinding,
}

impl CoreParams {
    /// Resolve the role map against the DBC files of the two buses: `sdb` holds the sensor
    /// messages, `gdb` the outputs and the operator's enable. Output frames are stamped with
    /// `gateway_iface`. The timing is taken as given (range checks are the config loader's).
    pub fn new(
        r: &RolesConfig,
        c: &CycleConfig,
        sdb: &Database,
        gdb: &Database,
        gateway_iface: IfaceName,
    ) -> Result<Self, RoleError> {
        let mut inputs: Vec<InputBinding> = Vec::new();
        let mut estimates = Vec::new();
        for (j, jr) in r.joints.iter().enumerate() {
            for (kind, key, name) in [
                (SensorKind::MotorEncoder, "motor_encoder", &jr.motor_encoder),
                (SensorKind::LinkEncoder, "link_encoder", &jr.link_encoder),
                (
                    SensorKind::Accelerometer,
                    "accelerometer",
                    &jr.accelerometer,
                ),
            ] {
                let role = format!("joints[{j}].{key}");
                let m = message(sdb, &role, name)?;
                let input = InputBinding::resolve(
                    m,
                    &role,
                    j,
                    kind,
                    &r.encoder_signals,
                    &r.accelerometer_signals,
                )?;
                if inputs.iter().any(|i| i.id == m.id) {
                    return Err(RoleError::Unsuitable {
                        role,
                        what: format!("`{name}` ({}) already plays another role", m.id),
                    });
                }
                inputs.push(input);
            }
            estimates.push(EstimatesBinding::resolve(
                gdb,
                &format!("joints[{j}].estimates"),
                &jr.estimates,
                &r.estimates_signals,
            )?);
        }
        let interaction_force = ForceBinding::resolve(
            gdb,
            "interaction_force",
            &r.interaction_force,
            &r.interaction_force_signals,
        )?;
        let status = StatusBinding::resolve(gdb, "status", &r.status, &r.status_signals)?;
        let assist_enable = gdb
            .message_by_name(&r.assist_enable)
            .map(|m| EnableBinding::resolve(m, &r.assist_enable_signals.enable));
        let assist_command = match gdb.message_by_name(&r.assist_command) {
            Some(m) => Some(AssistBinding::resolve(
                m,
                "assist_command",
                &r.assist_command_signals,
            )?),
            None => None,
        };
        Ok(Self {
            gateway_iface,
            joints: r.joints.len(),
            sample_period_ns: c.sample_period_us * 1_000,
            bounded_wait_ns: c.bounded_wait_us * 1_000,
            status_period_ns: c.status_period_ms * 1_000_000,
            stale_timeout_ns: c.stale_timeout_ms * 1_000_000,
            max_silence_ns: c.max_silence_ms.saturating_mul(1_000_000),
            inputs,
            assist_enable,
            assist_command,
            estimates,
            interaction_force,
            status,
        })
    }

    /// Number of input sensor slots (3 per joint).
    pub fn slots(&self) -> usize {
        self.inputs.len()
    }

    /// Output frames per closed cycle.
    pub fn frames_per_cycle(&self) -> usize {
        self.estimates.len() + 1
    }
}

/// Everything the gateway needs: core timing/roles, the estimator and the force parameters.
#[derive(Debug, Clone)]
pub struct GatewayParams {
    /// Timing and role map.
    pub core: CoreParams,
    /// Estimator parameters.
    pub estimator: EstimatorParams,
    /// Robust force estimator and assist mode (`[force]`).
    pub force: ForceParams,
}
