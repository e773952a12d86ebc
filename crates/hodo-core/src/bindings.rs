//! The role map resolved against the DBC files: for every message the core reads or writes, the
//! [`SignalId`] of each signal by its role, as named fields (built once by
//! [`crate::CoreParams::new`]; the per-frame paths only use the ids). Signal names come from the
//! serde tables of [`crate::roles`].

use crate::roles::{
    AccelSignals, AssistCommandSignals, EncoderSignals, EstimatesSignals, InteractionForceSignals,
    StatusSignals,
};
use hodo_can::dbc::{ByteOrder, Database, Message, Signal, SignalId, ValueKind};
use hodo_can::frame::CanId;
use hodo_model::MAX_JOINTS;

/// Which sensor of a joint.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SensorKind {
    /// Motor-side encoder.
    MotorEncoder,
    /// Link-side encoder.
    LinkEncoder,
    /// Link accelerometer.
    Accelerometer,
}

/// Errors resolving the role map against the DBC files.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum RoleError {
    /// A message named by the role map is not in its DBC.
    #[error("roles.{role}: no message `{name}` in {dbc}")]
    NoMessage {
        /// Dotted role key.
        role: String,
        /// Message name.
        name: String,
        /// DBC origin.
        dbc: String,
    },
    /// A signal is not in its message.
    #[error("roles.{role}: message `{message}` has no signal `{signal}`")]
    NoSignal {
        /// Dotted role key.
        role: String,
        /// Message name.
        message: String,
        /// Signal name.
        signal: String,
    },
    /// A message cannot play the role (e.g. two roles share an id).
    #[error("roles.{role}: {what}")]
    Unsuitable {
        /// Dotted role key.
        role: String,
        /// What is wrong.
        what: String,
    },
}

/// The message named `name` in `db`, for the role `role` (a dotted key under `roles.`).
pub(crate) fn message<'a>(
    db: &'a Database,
    role: &str,
    name: &str,
) -> Result<&'a Message, RoleError> {
    db.message_by_name(name)
        .ok_or_else(|| RoleError::NoMessage {
            role: role.into(),
            name: name.into(),
            dbc: db.origin.clone(),
        })
}

fn signal(m: &Message, role: &str, name: &str) -> Result<SignalId, RoleError> {
    m.signal(name).ok_or_else(|| RoleError::NoSignal {
        role: role.into(),
        message: m.name.clone(),
        signal: name.into(),
    })
}

/// An unsigned, unmultiplexed integer signal: what a count, a rolling counter or a CRC must be.
fn plain_unsigned_integer(s: &Signal) -> bool {
    s.kind == ValueKind::Integer && !s.signed && s.multiplexed_by.is_none()
}

/// The ids of `names`, in order; the first missing one is the error.
fn signals<const N: usize>(
    m: &Message,
    role: &str,
    names: [&str; N],
) -> Result<[SignalId; N], RoleError> {
    let ids = names
        .into_iter()
        .map(|n| signal(m, role, n))
        .collect::<Result<Vec<_>, _>>()?;
    ids.try_into().map_err(|_| RoleError::Unsuitable {
        role: role.into(),
        what: format!("expected {N} signals"),
    })
}

/// Signals of an encoder message.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) struct EncoderBinding {
    /// Absolute count.
    pub count: SignalId,
    /// Error flag.
    pub error: SignalId,
    /// Sample counter.
    pub counter: SignalId,
}

impl EncoderBinding {
    /// The count must be an unsigned, unmultiplexed integer signal of at most 32 bits: the
    /// absolute count is `0..resolution` (a `u32`), and a frame whose count could not be read
    /// as one would be dropped in every cycle.
    fn resolve(m: &Message, role: &str, s: &EncoderSignals) -> Result<Self, RoleError> {
        let count = signal(m, role, &s.count)?;
        let cs = &m.signals[count.index()];
        if !(plain_unsigned_integer(cs) && cs.size <= 32) {
            return Err(RoleError::Unsuitable {
                role: role.into(),
                what: format!(
                    "`{}.{}` must be an unsigned, unmultiplexed integer signal of at most 32 bits (the absolute encoder count), got a {}{}-bit {} signal{}",
                    m.name,
                    s.count,
                    if cs.signed { "signed " } else { "" },
                    cs.size,
                    match cs.kind {
                        ValueKind::Integer => "integer",
                        _ => "floating-point",
                    },
                    if cs.multiplexed_by.is_some() { ", multiplexed" } else { "" }
                ),
            });
        }
        Ok(Self {
            count,
            error: signal(m, role, &s.error)?,
            counter: signal(m, role, &s.counter)?,
        })
    }
}

/// Signals of an accelerometer message.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) struct AccelBinding {
    /// Axis voltages X, Y, Z.
    pub axis: [SignalId; 3],
    /// Overload flags X, Y, Z.
    pub overload: [SignalId; 3],
    /// Sensor / conditioner fault flag.
    pub fault: SignalId,
    /// Sample counter.
    pub counter: SignalId,
}

impl AccelBinding {
    fn resolve(m: &Message, role: &str, s: &AccelSignals) -> Result<Self, RoleError> {
        Ok(Self {
            axis: signals(
                m,
                role,
                [&s.axis_x, &s.axis_y, &s.axis_z].map(String::as_str),
            )?,
            overload: signals(
                m,
                role,
                [&s.overload_x, &s.overload_y, &s.overload_z].map(String::as_str),
            )?,
            fault: signal(m, role, &s.fault)?,
            counter: signal(m, role, &s.counter)?,
        })
    }
}

/// A sensor with the signals of its message.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum SensorBinding {
    /// Motor-side encoder.
    MotorEncoder(EncoderBinding),
    /// Link-side encoder.
    LinkEncoder(EncoderBinding),
    /// Link accelerometer.
    Accelerometer(AccelBinding),
}

impl SensorBinding {
    /// Which sensor it is.
    pub fn kind(&self) -> SensorKind {
        match self {
            Self::MotorEncoder(_) => SensorKind::MotorEncoder,
            Self::LinkEncoder(_) => SensorKind::LinkEncoder,
            Self::Accelerometer(_) => SensorKind::Accelerometer,
        }
    }
}

/// One input sensor slot: its message, joint and signals.
#[derive(Debug, Clone)]
pub(crate) struct InputBinding {
    /// Identifier of its frames.
    pub id: CanId,
    /// Its DBC message.
    pub message: Message,
    /// Joint index (0-based).
    pub joint: usize,
    /// Which sensor, with its signals.
    pub sensor: SensorBinding,
}

impl InputBinding {
    /// Resolve the sensor `kind` of joint `joint` played by message `m`.
    pub fn resolve(
        m: &Message,
        role: &str,
        joint: usize,
        kind: SensorKind,
        enc: &EncoderSignals,
        acc: &AccelSignals,
    ) -> Result<Self, RoleError> {
        let sensor = match kind {
            SensorKind::MotorEncoder => {
                SensorBinding::MotorEncoder(EncoderBinding::resolve(m, role, enc)?)
            }
            SensorKind::LinkEncoder => {
                SensorBinding::LinkEncoder(EncoderBinding::resolve(m, role, enc)?)
            }
            SensorKind::Accelerometer => {
                SensorBinding::Accelerometer(AccelBinding::resolve(m, role, acc)?)
            }
        };
        Ok(Self {
            id: m.id,
            message: m.clone(),
            joint,
            sensor,
        })
    }
}

/// The operator's enable input. `enable` is `None` when the message has no such signal (its
/// frames are then counted `wrong_length`).
#[derive(Debug, Clone)]
pub(crate) struct EnableBinding {
    /// Identifier of its frames.
    pub id: CanId,
    /// Its DBC message.
    pub message: Message,
    /// The dead-man bit.
    pub enable: Option<SignalId>,
}

impl EnableBinding {
    /// The enable message `m` with its signal `enable` (optional).
    pub fn resolve(m: &Message, enable: &str) -> Self {
        Self {
            id: m.id,
            message: m.clone(),
            enable: m.signal(enable),
        }
    }
}

/// An output message with its rolling counter and CRC signals.
#[derive(Debug, Clone)]
pub(crate) struct OutputFrame {
    /// Its DBC message (at least 2 bytes: a Counter and the Crc byte).
    pub message: Message,
    /// Rolling counter.
    pub counter: SignalId,
    /// CRC-8 SAE J1850 over the bytes before it.
    pub crc: SignalId,
}

impl OutputFrame {
    /// The output message `name` of `db` for the role `role`: long enough for a Counter and a
    /// Crc byte.
    fn message<'a>(db: &'a Database, role: &str, name: &str) -> Result<&'a Message, RoleError> {
        let m = message(db, role, name)?;
        if m.len < 2 {
            return Err(RoleError::Unsuitable {
                role: role.into(),
                what: format!("`{name}` is too short for a Counter and a Crc byte"),
            });
        }
        Ok(m)
    }

    /// `m` with its signals `counter` and `crc`: the counter an unsigned integer of at least 8
    /// bits (it runs 0–255), the CRC an unsigned 8-bit integer filling the last byte (the
    /// CRC-8 covers the bytes before it), neither multiplexed. Anything else would fail to
    /// encode in every cycle, or protect the wrong bytes.
    fn resolve(m: &Message, role: &str, counter: &str, crc: &str) -> Result<Self, RoleError> {
        let (c, k) = (signal(m, role, counter)?, signal(m, role, crc)?);
        let unsuitable = |what: String| RoleError::Unsuitable {
            role: role.into(),
            what,
        };
        let cs = &m.signals[c.index()];
        if !(plain_unsigned_integer(cs) && cs.size >= 8) {
            return Err(unsuitable(format!(
                "`{}.{counter}` must be an unsigned, unmultiplexed integer signal of at least 8 bits (the rolling counter runs 0-255), got {}{} bits",
                m.name,
                if cs.signed { "signed " } else { "" },
                cs.size
            )));
        }
        let ks = &m.signals[k.index()];
        let last_byte = (m.len as u32).saturating_sub(1) * 8;
        let in_last_byte = match ks.byte_order {
            ByteOrder::LittleEndian => ks.start_bit == last_byte,
            ByteOrder::BigEndian => ks.start_bit == last_byte + 7,
        };
        if !(plain_unsigned_integer(ks) && ks.size == 8 && in_last_byte) {
            return Err(unsuitable(format!(
                "`{}.{crc}` must be an unsigned, unmultiplexed 8-bit signal filling the last byte (start bit {last_byte}|8@1+ or {}|8@0+: the CRC-8 covers the bytes before it), got start bit {}, {} bits",
                m.name,
                last_byte + 7,
                ks.start_bit,
                ks.size
            )));
        }
        Ok(Self {
            counter: c,
            crc: k,
            message: m.clone(),
        })
    }
}

/// Validity flag signals of an estimates message.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) struct EstimatesValidBinding {
    pub hodo: SignalId,
    pub sosml: SignalId,
    pub momentum: SignalId,
    pub accelerometer: SignalId,
    pub torque: SignalId,
    pub ext_torque: SignalId,
    pub fused: SignalId,
}

/// A `Joint{i}_Estimates` output.
#[derive(Debug, Clone)]
pub(crate) struct EstimatesBinding {
    pub frame: OutputFrame,
    pub hodo_raw: SignalId,
    pub hodo: SignalId,
    pub sosml: SignalId,
    pub momentum: SignalId,
    pub accelerometer: SignalId,
    pub torque: SignalId,
    pub ext_torque: SignalId,
    pub fused: SignalId,
    pub valid: EstimatesValidBinding,
}

impl EstimatesBinding {
    /// Resolve the estimates message `name` of `db`.
    pub fn resolve(
        db: &Database,
        role: &str,
        name: &str,
        s: &EstimatesSignals,
    ) -> Result<Self, RoleError> {
        let m = OutputFrame::message(db, role, name)?;
        let sig = |n: &str| signal(m, role, n);
        let (hodo_raw, hodo, sosml, momentum, accelerometer, torque, ext_torque) = (
            sig(&s.hodo_raw)?,
            sig(&s.hodo)?,
            sig(&s.sosml)?,
            sig(&s.momentum)?,
            sig(&s.accelerometer)?,
            sig(&s.torque)?,
            sig(&s.ext_torque)?,
        );
        let valid = EstimatesValidBinding {
            hodo: sig(&s.hodo_valid)?,
            sosml: sig(&s.sosml_valid)?,
            momentum: sig(&s.momentum_valid)?,
            accelerometer: sig(&s.accelerometer_valid)?,
            torque: sig(&s.torque_valid)?,
            ext_torque: sig(&s.ext_torque_valid)?,
            fused: sig(&s.fused_valid)?,
        };
        let fused = sig(&s.fused)?;
        let frame = OutputFrame::resolve(m, role, &s.counter, &s.crc)?;
        Ok(Self {
            hodo_raw,
            hodo,
            sosml,
            momentum,
            accelerometer,
            torque,
            ext_torque,
            fused,
            valid,
            frame,
        })
    }
}

/// The signals of one force estimate of `InteractionForce`.
#[derive(Debug, Clone, Copy)]
pub(crate) struct ForceSignals {
    pub x: SignalId,
    pub y: SignalId,
    pub valid: SignalId,
}

/// The `InteractionForce` output.
#[derive(Debug, Clone)]
pub(crate) struct ForceBinding {
    pub frame: OutputFrame,
    /// Robust (Lichiardopol et al.), generalized-momentum and NDOB estimates, in that order.
    pub estimates: [ForceSignals; 3],
}

impl ForceBinding {
    /// Resolve the interaction force message `name` of `db`.
    pub fn resolve(
        db: &Database,
        role: &str,
        name: &str,
        s: &InteractionForceSignals,
    ) -> Result<Self, RoleError> {
        let m = OutputFrame::message(db, role, name)?;
        let sig = |n: &str| signal(m, role, n);
        let est = |x: &str, y: &str, v: &str| -> Result<ForceSignals, RoleError> {
            Ok(ForceSignals {
                x: sig(x)?,
                y: sig(y)?,
                valid: sig(v)?,
            })
        };
        let estimates = [
            est(&s.fx, &s.fy, &s.force_valid)?,
            est(&s.gm_fx, &s.gm_fy, &s.gm_force_valid)?,
            est(&s.ndob_fx, &s.ndob_fy, &s.ndob_force_valid)?,
        ];
        let frame = OutputFrame::resolve(m, role, &s.counter, &s.crc)?;
        Ok(Self { frame, estimates })
    }
}

/// The `AssistCommand` output.
#[derive(Debug, Clone)]
pub(crate) struct AssistBinding {
    pub frame: OutputFrame,
    /// Torque per joint, in joint order.
    pub joint_torque: [SignalId; MAX_JOINTS],
    pub active: SignalId,
    pub phase: SignalId,
    pub limited: SignalId,
}

impl AssistBinding {
    /// Resolve the assist command message `m`.
    pub fn resolve(m: &Message, role: &str, s: &AssistCommandSignals) -> Result<Self, RoleError> {
        let joint_torque = signals(m, role, s.joint_torque.each_ref().map(String::as_str))?;
        let (active, phase, limited) = (
            signal(m, role, &s.active)?,
            signal(m, role, &s.phase)?,
            signal(m, role, &s.limited)?,
        );
        let frame = OutputFrame::resolve(m, role, &s.counter, &s.crc)?;
        Ok(Self {
            joint_torque,
            active,
            phase,
            limited,
            frame,
        })
    }
}

/// Fault bit signals of the status message.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) struct FaultBinding {
    pub stale_encoder: SignalId,
    pub stale_accel: SignalId,
    pub invalid_encoder: SignalId,
    pub invalid_accel: SignalId,
    pub interface_down: SignalId,
    pub overrun: SignalId,
    pub estimator: SignalId,
    pub assist_inhibited: SignalId,
}

/// Frame-class total signals of the status message.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) struct FrameCountBinding {
    pub used: SignalId,
    pub unknown_id: SignalId,
    pub wrong_length: SignalId,
    pub counter_gap: SignalId,
    pub duplicate: SignalId,
    pub late: SignalId,
    pub invalid_value: SignalId,
    pub error_frame: SignalId,
}

/// The `GatewayStatus` output.
#[derive(Debug, Clone)]
pub(crate) struct StatusBinding {
    pub frame: OutputFrame,
    pub cycle_counter: SignalId,
    pub faults: FaultBinding,
    /// Per joint, in joint order.
    pub joint_valid: [SignalId; MAX_JOINTS],
    pub force_valid: SignalId,
    pub assist_active: SignalId,
    pub frames: FrameCountBinding,
    pub worst_latency: SignalId,
    pub cycles_incomplete: SignalId,
    pub rx_overflow: SignalId,
}

impl StatusBinding {
    /// Resolve the status message `name` of `db`.
    pub fn resolve(
        db: &Database,
        role: &str,
        name: &str,
        s: &StatusSignals,
    ) -> Result<Self, RoleError> {
        let m = OutputFrame::message(db, role, name)?;
        let sig = |n: &str| signal(m, role, n);
        let faults = FaultBinding {
            stale_encoder: sig(&s.fault_stale_encoder)?,
            stale_accel: sig(&s.fault_stale_accel)?,
            invalid_encoder: sig(&s.fault_invalid_encoder)?,
            invalid_accel: sig(&s.fault_invalid_accel)?,
            interface_down: sig(&s.fault_interface_down)?,
            overrun: sig(&s.fault_overrun)?,
            estimator: sig(&s.fault_estimator)?,
            assist_inhibited: sig(&s.assist_inhibited)?,
        };
        let joint_valid = signals(m, role, s.joint_valid.each_ref().map(String::as_str))?;
        let frames = FrameCountBinding {
            used: sig(&s.frames_used)?,
            unknown_id: sig(&s.frames_unknown_id)?,
            wrong_length: sig(&s.frames_wrong_length)?,
            counter_gap: sig(&s.frames_counter_gap)?,
            duplicate: sig(&s.frames_duplicate)?,
            late: sig(&s.frames_late)?,
            invalid_value: sig(&s.frames_invalid_value)?,
            error_frame: sig(&s.frames_error)?,
        };
        let (cycle_counter, force_valid, assist_active) = (
            sig(&s.cycle_counter)?,
            sig(&s.force_valid)?,
            sig(&s.assist_active)?,
        );
        let (worst_latency, cycles_incomplete, rx_overflow) = (
            sig(&s.worst_latency)?,
            sig(&s.cycles_incomplete)?,
            sig(&s.frames_rx_overflow)?,
        );
        let frame = OutputFrame::resolve(m, role, &s.counter, &s.crc)?;
        Ok(Self {
            frame,
            cycle_counter,
            faults,
            joint_valid,
            force_valid,
            assist_active,
            frames,
            worst_latency,
            cycles_incomplete,
            rx_overflow,
        })
    }
}
