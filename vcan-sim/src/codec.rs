//! The DBC side of the simulator: the messages and signals it uses (sensors, gateway and truth
//! databases of `dbc/`, resolved once by name) and the frames it builds from them or reads.

use crate::assist::AssistCmd;
use crate::truth::TruthSample;
use crate::SimError;
use hodo_can::dbc::{Database, EncodeError, Message, SignalId};
use hodo_can::frame::{Frame, TimedFrame};

#[derive(Debug, Clone, Copy)]
struct EncoderMsg {
    msg: usize,
    count: SignalId,
    error: SignalId,
    warning: SignalId,
    counter: SignalId,
}

#[derive(Debug, Clone, Copy)]
struct AccelMsg {
    msg: usize,
    axis: [SignalId; 3],
    overload: [SignalId; 3],
    fault: SignalId,
    counter: SignalId,
}

#[derive(Debug, Clone, Copy)]
struct TruthJointMsg {
    msg: usize,
    sig: [SignalId; 5],
    counter: SignalId,
}

#[derive(Debug, Clone, Copy)]
struct TruthEndMsg {
    msg: usize,
    sig: [SignalId; 3],
    counter: SignalId,
}

#[derive(Debug, Clone, Copy)]
struct AssistCmdMsg {
    msg: usize,
    torque: [SignalId; 3],
    active: SignalId,
    crc: SignalId,
}

#[derive(Debug, Clone, Copy)]
struct AssistEnableMsg {
    msg: usize,
    enable: SignalId,
    counter: SignalId,
}

/// The DBC messages and signals the simulator uses, resolved once by name.
#[derive(Debug, Clone)]
pub(crate) struct Codec {
    sensors: Database,
    gateway: Database,
    truth: Database,
    motor: [EncoderMsg; 3],
    link: [EncoderMsg; 3],
    accel: [AccelMsg; 3],
    truth_joint: [TruthJointMsg; 3],
    truth_end: TruthEndMsg,
    assist_cmd: AssistCmdMsg,
    assist_enable: AssistEnableMsg,
}

fn find<'a>(db: &'a Database, name: &str) -> Result<(usize, &'a Message), SimError> {
    db.messages
        .iter()
        .enumerate()
        .find(|(_, m)| m.name == name)
        .ok_or_else(|| SimError::Setup(format!("{}: no message `{name}`", db.origin)))
}

fn sig(db: &Database, m: &Message, name: &str) -> Result<SignalId, SimError> {
    m.signal(name).ok_or_else(|| {
        SimError::Setup(format!(
            "{}: message `{}` has no signal `{name}`",
            db.origin, m.name
        ))
    })
}

impl Codec {
    /// Resolve every message and signal of the built-in databases.
    pub(crate) fn new() -> Result<Self, SimError> {
        let dbs = Database::builtin().map_err(|e| SimError::Setup(e.to_string()))?;
        let pick = |suffix: &str| -> Result<Database, SimError> {
            dbs.iter()
                .find(|d| d.origin.ends_with(suffix))
                .cloned()
                .ok_or_else(|| SimError::Setup(format!("builtin DBC `{suffix}` missing")))
        };
        let (sensors, gateway, truth) = (
            pick("sensors.dbc")?,
            pick("gateway.dbc")?,
            pick("truth.dbc")?,
        );
        let enc = |j: usize, side: &str| -> Result<EncoderMsg, SimError> {
            let (msg, m) = find(&sensors, &format!("Joint{j}_{side}Encoder"))?;
            Ok(EncoderMsg {
                msg,
                count: sig(&sensors, m, "Count")?,
                error: sig(&sensors, m, "Error")?,
                warning: sig(&sensors, m, "Warning")?,
                counter: sig(&sensors, m, "Counter")?,
            })
        };
        let acc = |j: usize| -> Result<AccelMsg, SimError> {
            let (msg, m) = find(&sensors, &format!("Joint{j}_Accelerometer"))?;
            Ok(AccelMsg {
                msg,
                axis: [
                    sig(&sensors, m, "AxisX")?,
                    sig(&sensors, m, "AxisY")?,
                    sig(&sensors, m, "AxisZ")?,
                ],
                overload: [
                    sig(&sensors, m, "OverloadX")?,
                    sig(&sensors, m, "OverloadY")?,
                    sig(&sensors, m, "OverloadZ")?,
                ],
                fault: sig(&sensors, m, "SensorFault")?,
                counter: sig(&sensors, m, "Counter")?,
            })
        };
        let tj = |j: usize| -> Result<TruthJointMsg, SimError> {
            let (msg, m) = find(&truth, &format!("Truth_Joint{j}"))?;
            Ok(TruthJointMsg {
                msg,
                sig: [
                    sig(&truth, m, "Q")?,
                    sig(&truth, m, "Dq")?,
                    sig(&truth, m, "Ddq")?,
                    sig(&truth, m, "Tau")?,
                    sig(&truth, m, "TauExt")?,
                ],
                counter: sig(&truth, m, "Counter")?,
            })
        };
        let (msg, m) = find(&truth, "Truth_EndEffector")?;
        let truth_end = TruthEndMsg {
            msg,
            sig: [
                sig(&truth, m, "Fx")?,
                sig(&truth, m, "Fy")?,
                sig(&truth, m, "Mass")?,
            ],
            counter: sig(&truth, m, "Counter")?,
        };
        let (msg, m) = find(&gateway, "AssistCommand")?;
        let assist_cmd = AssistCmdMsg {
            msg,
            torque: [
                sig(&gateway, m, "Joint1Torque")?,
                sig(&gateway, m, "Joint2Torque")?,
                sig(&gateway, m, "Joint3Torque")?,
            ],
            active: sig(&gateway, m, "Active")?,
            crc: sig(&gateway, m, "Crc")?,
        };
        let (msg, m) = find(&gateway, "AssistEnable")?;
        let assist_enable = AssistEnableMsg {
            msg,
            enable: sig(&gateway, m, "Enable")?,
            counter: sig(&gateway, m, "Counter")?,
        };
        Ok(Self {
            motor: [enc(1, "Motor")?, enc(2, "Motor")?, enc(3, "Motor")?],
            link: [enc(1, "Link")?, enc(2, "Link")?, enc(3, "Link")?],
            accel: [acc(1)?, acc(2)?, acc(3)?],
            truth_joint: [tj(1)?, tj(2)?, tj(3)?],
            truth_end,
            assist_cmd,
            assist_enable,
            sensors,
            gateway,
            truth,
        })
    }

    /// The frame of joint `joint`'s motor (`motor`) or link encoder.
    pub(crate) fn encoder_frame(
        &self,
        joint: usize,
        motor: bool,
        count: u32,
        error: i64,
        warning: bool,
        counter: i64,
    ) -> Result<Frame, EncodeError> {
        let m = if motor {
            self.motor[joint]
        } else {
            self.link[joint]
        };
        let msg = &self.sensors.messages[m.msg];
        let mut e = msg.encoder();
        e.set_raw(m.count, count as i64)
            .and_then(|e| e.set_raw(m.error, error))
            .and_then(|e| e.set_raw(m.warning, i64::from(warning)))
            .and_then(|e| e.set_raw(m.counter, counter))
            .map(|e| e.frame())
    }

    /// The accelerometer frame of link `link`: volts per axis (clamped to the rail) and their
    /// overload bits.
    pub(crate) fn accel_frame(
        &self,
        link: usize,
        volts: [f64; 3],
        over: [bool; 3],
        counter: i64,
    ) -> Result<Frame, EncodeError> {
        let a = self.accel[link];
        let msg = &self.sensors.messages[a.msg];
        let mut e = msg.encoder();
        let mut r = Ok(&mut e);
        for ax in 0..3 {
            r = r.and_then(|e| {
                e.set(
                    a.axis[ax],
                    volts[ax].clamp(-crate::engine::ACCEL_RAIL_V, crate::engine::ACCEL_RAIL_V),
                )
            });
            r = r.and_then(|e| e.set_raw(a.overload[ax], i64::from(over[ax])));
        }
        r.and_then(|e| e.set_raw(a.fault, 0))
            .and_then(|e| e.set_raw(a.counter, counter))
            .map(|e| e.frame())
    }

    /// The truth frame of joint `j` (`dbc/truth.dbc`).
    pub(crate) fn truth_joint_frame(
        &self,
        t: &TruthSample,
        j: usize,
    ) -> Result<Frame, EncodeError> {
        let m = self.truth_joint[j];
        let msg = &self.truth.messages[m.msg];
        let mut e = msg.encoder();
        let vals = [t.q[j], t.dq[j], t.ddq[j], t.tau[j], t.tau_ext[j]];
        let mut r = Ok(&mut e);
        for (s, v) in m.sig.iter().zip(vals) {
            r = r.and_then(|e| e.set(*s, v));
        }
        r.and_then(|e| e.set_raw(m.counter, i64::from(t.counter)))
            .map(|e| e.frame())
    }

    /// The end-effector truth frame (force, load mass).
    pub(crate) fn truth_end_frame(&self, t: &TruthSample) -> Result<Frame, EncodeError> {
        let m = self.truth_end;
        let msg = &self.truth.messages[m.msg];
        let mut e = msg.encoder();
        e.set(m.sig[0], t.force_n[0])
            .and_then(|e| e.set(m.sig[1], t.force_n[1]))
            .and_then(|e| e.set(m.sig[2], t.mass_kg))
            .and_then(|e| e.set_raw(m.counter, i64::from(t.counter)))
            .map(|e| e.frame())
    }

    /// The operator's AssistEnable frame (Enable = 1).
    pub(crate) fn enable_frame(&self, counter: u8) -> Result<Frame, EncodeError> {
        let m = self.assist_enable;
        let msg = &self.gateway.messages[m.msg];
        let mut e = msg.encoder();
        e.set_raw(m.enable, 1)
            .and_then(|e| e.set_raw(m.counter, i64::from(counter)))
            .map(|e| e.frame())
    }

    /// An AssistCommand from a received frame: `None` for another message, `Some(None)` for
    /// one with a bad length or CRC (CRC-8/SAE J1850 over the payload before the CRC byte).
    /// Torques that do not decode to a finite value count as 0; an inactive command carries
    /// zero torques.
    pub(crate) fn assist_command(&self, frame: &TimedFrame) -> Option<Option<AssistCmd>> {
        let m = self.assist_cmd;
        let msg = &self.gateway.messages[m.msg];
        if frame.frame.id() != msg.id {
            return None;
        }
        let data = frame.frame.data();
        let crc_ok = data.len() == msg.len
            && msg.decode_raw(&frame.frame, m.crc).ok().flatten()
                == Some(i64::from(hodo_can::dbc::crc::crc8_j1850(
                    &data[..msg.len - 1],
                )));
        if !crc_ok {
            return Some(None);
        }
        let mut torque = [0.0; 3];
        for (t, s) in torque.iter_mut().zip(m.torque) {
            *t = msg
                .decode_signal(&frame.frame, s)
                .ok()
                .flatten()
                .filter(|v| v.is_finite())
                .unwrap_or(0.0);
        }
        let active = msg.decode_raw(&frame.frame, m.active).ok().flatten() == Some(1);
        Some(Some(AssistCmd {
            time: frame.time,
            torque: if active { torque } else { [0.0; 3] },
            active,
        }))
    }
}
