//! The immutable parameters of the gateway: the cycle timing and the role map resolved against
//! the DBC files ([`CoreParams`]), with the estimator and force parameters ([`GatewayParams`]).
//!
//! Each is checked here, once: [`CoreParams::new`] checks the timing ranges and the role map,
//! [`GatewayParams::new`] that the three parts fit together and that every gain passes its
//! check. A [`GatewayParams`] is the only thing [`crate::Gateway::new`] takes, and it cannot be
//! built from parts that fail a check.

use crate::bindings::{
    message, AssistBinding, EnableBinding, EstimatesBinding, ForceBinding, InputBinding, RoleError,
    SensorKind, StatusBinding,
};
use crate::roles::{CycleConfig, RolesConfig};
use hodo_can::dbc::Database;
use hodo_can::frame::IfaceName;
use hodo_estimation::estimator::EstimatorParams;
use hodo_force::ForceParams;
use hodo_model::MAX_JOINTS;

/// Why [`CoreParams::new`] refused a timing or role map.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum CoreParamError {
    /// A `[cycle]` value is out of its range.
    #[error("cycle.{key}: {what}")]
    Cycle {
        /// Key inside `[cycle]`.
        key: &'static str,
        /// What is wrong and what was expected.
        what: String,
    },
    /// The role map does not fit the DBC files.
    #[error(transparent)]
    Roles(#[from] RoleError),
}

impl CycleConfig {
    /// Check every timing range: the sample period within 100..=100000 µs, the bounded wait
    /// below two sample periods, the status period within 1..=10000 ms, the staleness timeout at
    /// least one sample period, and the silence that ends a session at least a status period
    /// and two sample periods but at most [`crate::drive::MAX_STATUS_PER_INPUT`] status periods
    /// (so that the statuses one input can release stay bounded).
    pub fn check(&self) -> Result<(), CoreParamError> {
        let bad = |key, what| Err(CoreParamError::Cycle { key, what });
        let c = self;
        if !(c.speed.is_finite() && (1e-3..=1e3).contains(&c.speed)) {
            return bad("speed", format!("{} is outside 0.001..=1000", c.speed));
        }
        if !(100..=100_000).contains(&c.sample_period_us) {
            return bad(
                "sample_period_us",
                format!("{} is outside 100..=100000 µs", c.sample_period_us),
            );
        }
        if c.bounded_wait_us == 0 || c.bounded_wait_us >= 2 * c.sample_period_us {
            return bad(
                "bounded_wait_us",
                format!(
                    "{} µs: expected 1 ..< 2 × sample_period_us = {} µs",
                    c.bounded_wait_us,
                    2 * c.sample_period_us
                ),
            );
        }
        if c.status_period_ms == 0 || c.status_period_ms > 10_000 {
            return bad(
                "status_period_ms",
                format!("{} is outside 1..=10000 ms", c.status_period_ms),
            );
        }
        if c.stale_timeout_ms == 0 || c.stale_timeout_ms.saturating_mul(1000) < c.sample_period_us {
            return bad(
                "stale_timeout_ms",
                format!(
                    "{} ms: expected at least one sample period",
                    c.stale_timeout_ms
                ),
            );
        }
        let per_input = crate::drive::MAX_STATUS_PER_INPUT as u64;
        let min_silence_ms = c
            .status_period_ms
            .max((2 * c.sample_period_us).div_ceil(1000));
        let max_silence_ms = c.status_period_ms * per_input;
        if !(min_silence_ms..=max_silence_ms).contains(&c.max_silence_ms) {
            return bad(
                "max_silence_ms",
                format!(
                    "{} ms: expected {min_silence_ms}..={max_silence_ms} ms (at least a status period and two sample periods, at most {per_input} status periods)",
                    c.max_silence_ms
                ),
            );
        }
        Ok(())
    }
}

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
    /// The bus's multiple of real time (`cycle.speed`, 1 on a robot).
    pub speed: f64,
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
    /// `gateway_iface`. The timing is checked by [`CycleConfig::check`], the joint count
    /// against `1..=MAX_JOINTS`.
    pub fn new(
        r: &RolesConfig,
        c: &CycleConfig,
        sdb: &Database,
        gdb: &Database,
        gateway_iface: IfaceName,
    ) -> Result<Self, CoreParamError> {
        c.check()?;
        let n = r.joints.len();
        if !(1..=MAX_JOINTS).contains(&n) {
            return Err(RoleError::Unsuitable {
                role: "joints".into(),
                what: format!("{n} joints: expected 1..={MAX_JOINTS}"),
            }
            .into());
        }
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
                    }
                    .into());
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
            speed: c.speed,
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

/// Why [`GatewayParams::new`] refused parts that are each valid on their own.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum GatewayParamError {
    /// The role map and the estimator disagree on the number of joints.
    #[error("roles.joints: {roles} joints in the role map but the estimator has {estimator}")]
    JointCount {
        /// Joints of the role map.
        roles: usize,
        /// Joints of the estimator.
        estimator: usize,
    },
    /// The estimator integrates with another period than the cycle's.
    #[error("estimator.fs_hz = {fs_estimator_hz} Hz does not match cycle.sample_period_us = {sample_period_us} µs ({fs_cycle_hz} Hz on the bus, at cycle.speed = {speed}): the estimator would integrate with the wrong dt")]
    SampleRate {
        /// `1/dt` of the estimator (Hz).
        fs_estimator_hz: f64,
        /// The cycle's period (µs).
        sample_period_us: u64,
        /// `1e6 / sample_period_us` (Hz).
        fs_cycle_hz: f64,
        /// `cycle.speed`.
        speed: f64,
    },
    /// A joint's HODO gains fail the Hurwitz check of the HODO paper's Appendix.
    #[error("estimator.joints[{joint}]: the HODO gains are not Hurwitz over |e1| <= L1 (worst Re(eig) = {worst_real_part:.4e}); hodo-gateway check-config prints the check")]
    HodoGains {
        /// 0-based joint.
        joint: usize,
        /// Largest real part of the linearized error dynamics' eigenvalues.
        worst_real_part: f64,
    },
    /// The robust force's gains fail Theorem 2's check (or its side conditions, the sampled
    /// loop, or Theorem 4 with the assist).
    #[error("force.robust.gains: the robust force's gains fail the Theorem 2 check; hodo-gateway check-config prints the check")]
    RobustGains,
}

/// Everything the gateway needs: core timing/roles, the estimator and the force parameters,
/// checked to fit together with every gain verified ([`GatewayParams::new`]). The fields are
/// read through accessors, so verified parameters cannot be changed afterwards.
#[derive(Debug, Clone)]
pub struct GatewayParams {
    core: CoreParams,
    estimator: EstimatorParams,
    force: ForceParams,
}

impl GatewayParams {
    /// Check that the parts fit together (the joint count, the estimator's `dt` against the
    /// cycle's period within 1e-6 relative) and that every gain passes its check: each joint's
    /// HODO gains Hurwitz ([`EstimatorParams::hurwitz`]), and, with the robust force enabled,
    /// [`ForceParams::gain_report`] all ok.
    pub fn new(
        core: CoreParams,
        estimator: EstimatorParams,
        force: ForceParams,
    ) -> Result<Self, GatewayParamError> {
        if estimator.joints != core.joints {
            return Err(GatewayParamError::JointCount {
                roles: core.joints,
                estimator: estimator.joints,
            });
        }
        check_sample_rate(&core, &estimator)?;
        if let Some((joint, h)) = estimator
            .hurwitz
            .iter()
            .enumerate()
            .take(estimator.joints)
            .find(|(_, h)| !h.hurwitz)
        {
            return Err(GatewayParamError::HodoGains {
                joint,
                worst_real_part: h.worst_real_part,
            });
        }
        if force.robust_enabled && !force.gain_report().all_ok() {
            return Err(GatewayParamError::RobustGains);
        }
        Ok(Self {
            core,
            estimator,
            force,
        })
    }

    /// Timing and role map.
    pub fn core(&self) -> &CoreParams {
        &self.core
    }

    /// Estimator parameters.
    pub fn estimator(&self) -> &EstimatorParams {
        &self.estimator
    }

    /// Robust force estimator and assist mode (`[force]`).
    pub fn force(&self) -> &ForceParams {
        &self.force
    }
}

/// The estimator integrates with the cycle's period: `fs_hz × cycle.speed` is the bus's sample
/// rate `1e9 / sample_period_ns`, to the microsecond the period is rounded to (a part of
/// [`GatewayParams::new`], for a report that lists every failed check).
pub fn check_sample_rate(
    core: &CoreParams,
    estimator: &EstimatorParams,
) -> Result<(), GatewayParamError> {
    let fs_cycle_hz = 1e9 / core.sample_period_ns as f64;
    let fs_estimator_hz = 1.0 / estimator.dt_s;
    let fs_wall_hz = fs_estimator_hz * core.speed;
    // A sped-up or slowed bus rounds its period to whole microseconds: allow that rounding.
    let tol = (1e-6_f64).max(0.5e3 / core.sample_period_ns as f64);
    if !((fs_wall_hz - fs_cycle_hz).abs() <= tol * fs_cycle_hz) {
        return Err(GatewayParamError::SampleRate {
            fs_estimator_hz,
            sample_period_us: core.sample_period_ns / 1000,
            fs_cycle_hz,
            speed: core.speed,
        });
    }
    Ok(())
}
