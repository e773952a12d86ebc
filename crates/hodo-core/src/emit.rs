//! Encoding of the output frames: the estimates of a joint, the interaction force, the assist
//! command and the gateway status, each completed with its rolling `Counter` and its CRC-8 SAE
//! J1850 `Crc` (last byte, over every byte before it), then queued for transmission. A value
//! that is not finite or does not encode is sent as 0 with its validity flag 0; a frame that
//! does not encode is counted (`encode_errors`), a frame that finds the queue full is counted
//! (`queue_overflows`) and sets the window's overrun fault.

use crate::assembly::FrameStats;
use crate::bindings::{AssistBinding, EstimatesBinding, ForceBinding, OutputFrame, StatusBinding};
use crate::GatewayStats;
use hodo_can::dbc::{crc::crc8_j1850, EncodeError, MessageEncoder, SignalId};
use hodo_can::frame::{IfaceName, TimedFrame, Timestamp};
use hodo_estimation::estimator::{JointEstimate, Validity};
use hodo_force::AssistCommand;
use hodo_model::MAX_JOINTS;

/// Capacity of the transmit queue (frames).
pub const QUEUE_CAPACITY: usize = 64;

/// The transmit queue: output frames in order, fixed capacity.
pub(crate) type FrameQueue = heapless::Deque<TimedFrame, QUEUE_CAPACITY>;

/// Fault bits latched over one status window.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Faults {
    /// An encoder frame missing in a cycle, or an encoder stale at the status time.
    pub stale_encoder: bool,
    /// Same for an accelerometer.
    pub stale_accel: bool,
    /// An encoder reported an error.
    pub invalid_encoder: bool,
    /// An accelerometer reported overload or fault.
    pub invalid_accel: bool,
    /// An interface was down (reported by the driver).
    pub interface_down: bool,
    /// A cycle closed late or the transmit queue overflowed.
    pub overrun: bool,
    /// The estimator was reset after a non-finite output.
    pub estimator: bool,
}

/// Sink for encoded frames (split from the gateway to keep borrows apart).
pub(crate) struct Out<'a> {
    pub queue: &'a mut FrameQueue,
    pub stats: &'a mut GatewayStats,
    pub faults: &'a mut Faults,
    pub iface: IfaceName,
    /// Time the frames are stamped with.
    pub now: Timestamp,
}

impl Out<'_> {
    /// Encode `f` with `fill`, then Counter and CRC; queue it.
    fn emit(
        &mut self,
        f: &OutputFrame,
        counter: u8,
        fill: impl FnOnce(&mut MessageEncoder<'_>) -> Result<(), EncodeError>,
    ) {
        let m = &f.message;
        let mut enc = m.encoder();
        if fill(&mut enc).is_err() {
            self.stats.encode_errors += 1;
        }
        if enc.set_raw(f.counter, i64::from(counter)).is_err() {
            self.stats.encode_errors += 1;
        }
        let len = m.len;
        let crc = crc8_j1850(&enc.payload()[..len.saturating_sub(1)]);
        if enc.set_raw(f.crc, i64::from(crc)).is_err() {
            self.stats.encode_errors += 1;
        }
        let tf = TimedFrame {
            time: self.now,
            iface: self.iface,
            frame: enc.frame(),
        };
        if self.queue.push_back(tf).is_ok() {
            self.stats.frames_out += 1;
        } else {
            self.stats.queue_overflows += 1;
            self.faults.overrun = true;
        }
    }

    /// `Joint{i}_Estimates` of one joint: the values of `e` with their flags `e.valid`, each
    /// cleared when its value does not encode and, except the torque, when the cycle's outputs
    /// were not finite (`nonfinite`). Returns the flags as sent.
    pub fn estimates(
        &mut self,
        b: &EstimatesBinding,
        counter: u8,
        e: &JointEstimate,
        nonfinite: bool,
    ) -> Validity {
        let mut valid = e.valid;
        self.emit(&b.frame, counter, |enc| {
            let v = &mut valid;
            let ok = [
                put(enc, b.hodo_raw, e.hodo_raw) & v.hodo,
                put(enc, b.hodo, e.hodo) & v.hodo,
                put(enc, b.sosml, e.sosml) & v.sosml,
                put(enc, b.momentum, e.momentum) & v.momentum,
                put(enc, b.accelerometer, e.accelerometer) & v.accelerometer,
                put(enc, b.torque, e.torque_nm) & v.torque,
                put(enc, b.ext_torque, e.ext_torque_nm) & v.ext_torque,
                put(enc, b.fused, e.fused) & v.fused,
            ];
            v.hodo = ok[0] && ok[1] && !nonfinite;
            v.sosml = ok[2] && !nonfinite;
            v.momentum = ok[3] && !nonfinite;
            v.accelerometer = ok[4] && !nonfinite;
            v.torque = ok[5];
            v.ext_torque = ok[6] && !nonfinite;
            v.fused = ok[7] && !nonfinite;
            let f = &b.valid;
            for (s, on) in [
                (f.hodo, v.hodo),
                (f.sosml, v.sosml),
                (f.momentum, v.momentum),
                (f.accelerometer, v.accelerometer),
                (f.torque, v.torque),
                (f.ext_torque, v.ext_torque),
                (f.fused, v.fused),
            ] {
                flag(enc, s, on)?;
            }
            Ok(())
        });
        valid
    }

    /// `InteractionForce`: per estimate (robust, GM, NDOB, in [`ForceBinding::estimates`]'
    /// order) its force `(x, y)` in N and its validity, each flag cleared when a value does not
    /// encode. Returns the robust force flag as sent.
    pub fn force(
        &mut self,
        b: &ForceBinding,
        counter: u8,
        estimates: [([f64; 2], bool); 3],
    ) -> bool {
        let mut sent = [false; 3];
        self.emit(&b.frame, counter, |enc| {
            for ((s, (f, valid)), sent) in b.estimates.iter().zip(estimates).zip(&mut sent) {
                let x = put(enc, s.x, f[0]);
                let y = put(enc, s.y, f[1]);
                *sent = valid && x && y;
                flag(enc, s.valid, *sent)?;
            }
            Ok(())
        });
        sent[0]
    }

    /// `AssistCommand`: the torques of `c` (zero while inactive), `Active`, `Phase`, `Limited`.
    pub fn assist(&mut self, b: &AssistBinding, counter: u8, c: &AssistCommand) {
        self.emit(&b.frame, counter, |enc| {
            for (s, t) in b.joint_torque.iter().zip(c.torque_nm) {
                put(enc, *s, if c.active { t } else { 0.0 });
            }
            flag(enc, b.active, c.active)?;
            flag(enc, b.phase, c.phase.bit())?;
            flag(enc, b.limited, c.limited)
        });
    }

    /// `GatewayStatus` of one window.
    pub fn status(&mut self, b: &StatusBinding, counter: u8, s: &StatusReport) {
        self.emit(&b.frame, counter, |enc| {
            enc.set_raw(b.cycle_counter, (s.cycles & 0xFFFF_FFFF) as i64)?;
            let (w, f) = (&s.faults, &b.faults);
            for (sig, on) in [
                (f.stale_encoder, w.stale_encoder),
                (f.stale_accel, w.stale_accel),
                (f.invalid_encoder, w.invalid_encoder),
                (f.invalid_accel, w.invalid_accel),
                (f.interface_down, w.interface_down),
                (f.overrun, w.overrun),
                (f.estimator, w.estimator),
                (f.assist_inhibited, s.assist_inhibited),
            ] {
                flag(enc, sig, on)?;
            }
            for (sig, on) in b.joint_valid.iter().zip(s.joint_valid) {
                flag(enc, *sig, on)?;
            }
            flag(enc, b.force_valid, s.force_valid)?;
            flag(enc, b.assist_active, s.assist_active)?;
            let (fs, c) = (&s.frames, &b.frames);
            for (sig, n) in [
                (c.used, fs.used),
                (c.unknown_id, fs.unknown_id),
                (c.wrong_length, fs.wrong_length),
                (c.counter_gap, fs.counter_gap),
                (c.duplicate, fs.duplicate),
                (c.late, fs.late),
                (c.invalid_value, fs.invalid_value),
                (c.error_frame, fs.error_frame),
            ] {
                enc.set_raw(sig, (n & 0xFFFF) as i64)?;
            }
            enc.set_raw(b.worst_latency, s.worst_latency_us as i64)?;
            enc.set_raw(b.cycles_incomplete, (s.cycles_incomplete & 0xFFFF) as i64)?;
            enc.set_raw(b.rx_overflow, (s.rx_overflow & 0xFFFF) as i64)?;
            Ok(())
        });
    }
}

/// The content of one `GatewayStatus` frame.
#[derive(Debug, Clone, Copy)]
pub(crate) struct StatusReport {
    /// Cycles closed so far.
    pub cycles: u64,
    /// Fault bits of the window.
    pub faults: Faults,
    /// The assist is enabled in the config but not commanding.
    pub assist_inhibited: bool,
    /// Per joint: the last cycle's HODO and torque were sent valid.
    pub joint_valid: [bool; MAX_JOINTS],
    /// The last cycle's robust force was sent valid.
    pub force_valid: bool,
    /// The assist is commanding.
    pub assist_active: bool,
    /// Frame-class totals so far.
    pub frames: FrameStats,
    /// Worst latency of the window (µs, saturated to 16 bits).
    pub worst_latency_us: u64,
    /// Incomplete cycles so far.
    pub cycles_incomplete: u64,
    /// Frames dropped by the kernel from the receive queues so far.
    pub rx_overflow: u64,
}

/// Set a float signal: a non-finite or unencodable value is sent as 0 and reported `false`.
fn put(enc: &mut MessageEncoder<'_>, s: SignalId, v: f64) -> bool {
    if v.is_finite() && enc.set(s, v).is_ok() {
        true
    } else {
        let _ = enc.set(s, 0.0);
        false
    }
}

fn flag(enc: &mut MessageEncoder<'_>, s: SignalId, b: bool) -> Result<(), EncodeError> {
    enc.set_raw(s, i64::from(b)).map(|_| ())
}
