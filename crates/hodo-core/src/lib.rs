//! The sans-IO gateway: a state machine in the style of quinn-proto. Time is passed in, frames are
//! passed in and out; no sockets, clocks, threads or tokio types; no heap allocation and no panic
//! per frame or cycle (fixed-capacity arrays and queue).
//!
//! ```text
//!   driver ──handle_frame(now, frame)──▶ Gateway ──poll_transmit()──▶ driver writes the frame
//!          ──handle_timeout(now)──────▶         ◀──poll_timeout()───  (deadline of the bounded wait
//!                                                                       or of the next status frame)
//! ```
//! The live driver (`hodo_gateway::runtime::live`) and the replay driver (`hodo_gateway::runtime::replay`)
//! use it identically: before handing over a frame received at `t`, they call
//! `handle_timeout(d)` for every deadline `d = poll_timeout() <= t`, passing `d` itself as the
//! time. Because every decision depends only on the sequence of those calls and their times (the
//! frames' receive timestamps and the deadlines), live and replay produce the same bytes.
//!
//! # Cycle assembly (by the sensor frames' sample `Counter`)
//! Each sensor frame carries the 8-bit index of its 1 kHz sample. The gateway keeps at most two
//! *open* cycles (sample counters), oldest first. A cycle opens with the first frame of a new
//! sample and its deadline is that frame's arrival `now + bounded_wait` (`cycle.bounded_wait_us`,
//! default 600 µs). It closes, producing one set of output frames, at the first of:
//! - all of its frames are in (and every older open cycle has closed: outputs stay in order);
//! - its deadline passes (`handle_timeout`);
//! - a frame of a third, newer sample arrives while two cycles are open (the oldest is closed at
//!   once, incomplete).
//!
//! Samples of different cycles are never mixed: a frame only ever fills the cycle whose counter it
//! carries. What happens to each kind of irregular frame, and how it is counted (every received
//! frame is counted in exactly one class of [`FrameStats`]):
//! - **error frame** (`CAN_ERR_FLAG`): counted `error_frame`, otherwise ignored.
//! - **unknown ID**: an identifier that plays no input role (this includes the gateway's own output
//!   messages and the simulator's truth frames when they share the bus): `unknown_id`.
//! - **wrong length**: a remote frame, or a payload length different from the DBC message's
//!   declared length: `wrong_length`; its data is not used.
//! - **missing**: the cycle closes at its deadline without that sensor; the sensor's input is
//!   `None` for this cycle, every estimate that depends on it is sent with its `*Valid` flag 0,
//!   `CyclesIncomplete` is incremented and the status fault bit `FaultStaleEncoder` /
//!   `FaultStaleAccel` is set for the current status window.
//! - **late**: a frame whose sample counter is not newer than the newest cycle seen and whose cycle
//!   is no longer open (already closed, or skipped): `late`, dropped (never mixed into another cycle).
//! - **duplicate**: a second frame of the same sensor for an open cycle: `duplicate`; the first one
//!   is kept.
//! - **reordered**: within a sample the order does not matter; across two consecutive samples the
//!   two open cycles absorb it (a frame of sample k+1 arriving before the last frame of sample k).
//! - **invalid value**: an encoder `Error` flag, an accelerometer `Overload*` or `SensorFault` flag:
//!   `invalid_value`; the sample is passed to the estimator marked invalid (so the cycle does not
//!   wait for it), the dependent estimates are invalid and `FaultInvalidEncoder` /
//!   `FaultInvalidAccel` is set for the status window.
//! - **counter gap**: a valid frame of a sensor whose counter is more than one ahead of that
//!   sensor's previous frame: counted `counter_gap` instead of `used` (its data *is* used).
//! - **used**: everything else of an input role, including the operator's `AssistEnable`.
//!
//! After a silence of more than 64 sample periods with no open cycle, the counter reference is
//! forgotten, so a restarted sensor node is accepted whatever its counter.
//!
//! **Gap**: a cycle whose sample counter is not the successor of the last closed cycle's (whole
//! samples lost), or the first cycle after such a silence, is announced to the estimator
//! ([`CycleEstimator::gap`], with the number of samples lost) before it runs, and counted
//! (`gaps=` in the counters). The estimator treats it as an outage of every sensor for that many
//! samples: a gap of up to [`hodo_estimation::sensors::MAX_BRIDGE_SAMPLES`] is bridged (velocity over the
//! elapsed periods, observers catch up), a longer one re-primes — no velocity difference or
//! observer step spans the gap as if it were one period; that cycle's dynamics-based estimates
//! are invalid and they are valid again from the next one
//! ([`hodo_estimation::estimator::RECOVERY_SAMPLES`]).
//!
//! # Validity and the staleness watchdog
//! An estimate is valid only if the estimator says so *and* its inputs of this very cycle are
//! present and valid: `Torque` needs both encoders of its joint; the observers (`Hodo`, `Sosml`,
//! `Momentum`, `ExtTorque`) and the GM force need every encoder (the dynamics couple all joints);
//! `AccelerometerAccel` of joint i also needs the accelerometers of links 1..=i. Non-finite
//! outputs are sent as 0 with their flag 0, the estimator is reset (fresh state) and
//! `FaultEstimator` is set. Per sensor, a watchdog reports the sensor stale in `GatewayStatus` when
//! its last fresh, valid sample is older than `cycle.stale_timeout_ms` (or it was never seen).
//!
//! # Outputs
//! Per closed cycle, in this order: `Joint{1..n}_Estimates`, `InteractionForce` (`GmFx, GmFy`
//! from the GM observer; `Fx, Fy` from the robust estimator of paper 002 when
//! `force.robust.enabled`, valid only while the assist loop is closed — with the loop open its
//! state is not a force (paper 002, Sec. 3.2), so it is reset every cycle and `ForceValid = 0`),
//! then `AssistCommand` when `force.assist.enabled` (zero torque with `Active = 0` while
//! inhibited: no operator `AssistEnable`, or invalid inputs; `AssistInhibited` in the status). Every
//! `status_period_ms` (time-based, so it keeps coming when the sensors stop): `GatewayStatus`, with
//! the fault bits latched over the window, running frame-class totals modulo 2^16 and the worst
//! latency of the window. Each output frame has a rolling `Counter` (the estimates and force
//! frames: the cycle index mod 256; the status: +1 per frame) and a CRC-8 SAE J1850 `Crc` in its
//! last byte over all bytes before it. Output frames are stamped with the time of the call that
//! produced them.
//!
//! # Latency
//! Per cycle, from the receive timestamp of the cycle's first frame to the `now` at which it was
//! closed (in the core the "write" is the `now` of the closing call; the live driver measures the
//! socket write separately).

pub mod drive;
pub mod histogram;
pub mod roles;

pub use histogram::LatencyHistogram;

use crate::roles::{CycleConfig, RolesConfig};
use hodo_can::dbc::{crc::crc8_j1850, Database, EncodeError, Message, MessageEncoder, SignalId};
use hodo_estimation::estimator::{AccelSample, CycleInput, CycleOutput, EncoderSample, EstimatorParams, EstimatorState};
use hodo_estimation::force::{AidedVelocity, AssistState, AssistTorques, ForceParams, NumDiff, RobustInput, RobustState, VelocitySource};
use hodo_can::frame::{CanId, FrameKind, IfaceName, TimedFrame, Timestamp};
use hodo_estimation::model::MAX_JOINTS;

/// Sensors per joint: motor encoder, link encoder, accelerometer.
pub const SENSORS_PER_JOINT: usize = 3;
/// Maximum number of input sensor slots.
pub const MAX_SLOTS: usize = MAX_JOINTS * SENSORS_PER_JOINT;
/// Capacity of the transmit queue (frames).
pub const QUEUE_CAPACITY: usize = 64;
/// Open cycles kept at once.
pub const OPEN_CYCLES: usize = 2;
/// Silence (in sample periods) after which the counter reference is forgotten.
pub const FORGET_AFTER_PERIODS: u64 = 64;

/// Most all-missing steps [`CycleEstimator::gap`] makes: one more than the estimator bridges, so
/// a longer gap always re-primes.
pub const GAP_STEPS_MAX: u32 = hodo_estimation::sensors::MAX_BRIDGE_SAMPLES + 1;

/// One estimator run per closed cycle. Implemented by the real pipeline ([`PipelineEstimator`]);
/// tests may plug in a deterministic stand-in.
pub trait CycleEstimator {
    /// Run one cycle.
    fn step(&mut self, input: &CycleInput) -> CycleOutput;
    /// Reset to a fresh state.
    fn reset(&mut self);
    /// `lost_samples` whole samples were lost between the previous cycle and the next one (a
    /// sample counter that skips; `u32::MAX` when unknown, after a silence long enough that the
    /// counter reference was forgotten): the next cycle must not be treated as the successor of
    /// the previous one, or every backward difference (velocity) and every observer step would
    /// span the gap as if it were one period. The default steps the estimator once per lost
    /// sample on an all-missing input — an outage of every sensor — discarding the outputs, at
    /// most [`GAP_STEPS_MAX`] times: a short gap is then bridged exactly like a short outage,
    /// and a longer one makes the estimator re-prime (see [`hodo_estimation::estimator::RECOVERY_SAMPLES`]).
    fn gap(&mut self, lost_samples: u32) {
        for _ in 0..lost_samples.min(GAP_STEPS_MAX) {
            let _ = self.step(&CycleInput::default());
        }
    }
}

/// The real estimation pipeline: [`EstimatorParams`] + [`EstimatorState`].
#[derive(Debug, Clone)]
pub struct PipelineEstimator {
    params: EstimatorParams,
    state: EstimatorState,
}

impl PipelineEstimator {
    /// A fresh pipeline for `params`.
    pub fn new(params: &EstimatorParams) -> Self {
        Self { params: params.clone(), state: EstimatorState::new(params) }
    }
}

impl CycleEstimator for PipelineEstimator {
    fn step(&mut self, input: &CycleInput) -> CycleOutput {
        self.state.step(&self.params, input)
    }
    fn reset(&mut self) {
        self.state = EstimatorState::new(&self.params);
    }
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

/// A resolved input slot.
#[derive(Debug, Clone)]
struct InputRole {
    id: CanId,
    message: Message,
    joint: usize,
    kind: SensorKind,
    /// Encoder: count, error, counter. Accelerometer: x, y, z, ovx, ovy, ovz, fault, counter.
    sigs: [SignalId; 8],
}

#[derive(Debug, Clone)]
struct EstimatesRole {
    message: Message,
    /// hodo_raw, hodo, sosml, momentum, accel, torque, ext_torque.
    values: [SignalId; 7],
    /// hodo, sosml, momentum, accelerometer, torque, ext_torque.
    valid: [SignalId; 6],
    counter: SignalId,
    crc: SignalId,
}

#[derive(Debug, Clone)]
struct ForceRole {
    message: Message,
    /// Fx, Fy, GmFx, GmFy.
    values: [SignalId; 4],
    force_valid: SignalId,
    gm_valid: SignalId,
    counter: SignalId,
    crc: SignalId,
}

#[derive(Debug, Clone)]
struct AssistRole {
    message: Message,
    /// Joint1Torque .. Joint3Torque.
    torque: [SignalId; MAX_JOINTS],
    active: SignalId,
    phase: SignalId,
    limited: SignalId,
    counter: SignalId,
    crc: SignalId,
}

#[derive(Debug, Clone)]
struct StatusRole {
    message: Message,
    cycle_counter: SignalId,
    /// StaleEncoder, StaleAccel, InvalidEncoder, InvalidAccel, InterfaceDown, Overrun, Estimator,
    /// AssistInhibited.
    faults: [SignalId; 8],
    joint_valid: [SignalId; MAX_JOINTS],
    force_valid: SignalId,
    assist_active: SignalId,
    /// Used, UnknownId, WrongLength, CounterGap, Duplicate, Late, InvalidValue, Error.
    frames: [SignalId; 8],
    worst_latency: SignalId,
    cycles_incomplete: SignalId,
    counter: SignalId,
    crc: SignalId,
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
    inputs: Vec<InputRole>,
    assist_enable: Option<(CanId, usize, Option<Message>, Option<SignalId>)>,
    assist_cmd: Option<AssistRole>,
    estimates: Vec<EstimatesRole>,
    force: ForceRole,
    status: StatusRole,
}

fn msg<'a>(db: &'a Database, role: &str, name: &str) -> Result<&'a Message, RoleError> {
    db.message_by_name(name).ok_or_else(|| RoleError::NoMessage { role: role.into(), name: name.into(), dbc: db.origin.clone() })
}

fn sigs<const N: usize>(m: &Message, role: &str, names: [&str; N]) -> Result<[SignalId; N], RoleError> {
    m.signals_by_name(names).map_err(|n| RoleError::NoSignal { role: role.into(), message: m.name.clone(), signal: n.into() })
}

fn output(db: &Database, role: &str, name: &str) -> Result<Message, RoleError> {
    let m = msg(db, role, name)?;
    if m.len < 2 {
        return Err(RoleError::Unsuitable { role: role.into(), what: format!("`{name}` is too short for a Counter and a Crc byte") });
    }
    Ok(m.clone())
}

impl CoreParams {
    /// Resolve the role map against the DBC files of the two buses: `sensors_db` holds the
    /// sensor messages, `gateway_db` the outputs and the operator's enable. Output frames are
    /// stamped with `gateway_iface`. The timing is taken as given (range checks are the
    /// config loader's).
    pub fn new(r: &RolesConfig, c: &CycleConfig, sdb: &Database, gdb: &Database, gateway_iface: IfaceName) -> Result<Self, RoleError> {
        let es = &r.encoder_signals;
        let asg = &r.accelerometer_signals;
        let mut inputs = Vec::new();
        let mut estimates = Vec::new();
        for (j, jr) in r.joints.iter().enumerate() {
            for (kind, key, name) in [
                (SensorKind::MotorEncoder, "motor_encoder", &jr.motor_encoder),
                (SensorKind::LinkEncoder, "link_encoder", &jr.link_encoder),
                (SensorKind::Accelerometer, "accelerometer", &jr.accelerometer),
            ] {
                let role = format!("joints[{j}].{key}");
                let m = msg(sdb, &role, name)?;
                let s = match kind {
                    SensorKind::Accelerometer => sigs(
                        m,
                        &role,
                        [&asg.axis_x, &asg.axis_y, &asg.axis_z, &asg.overload_x, &asg.overload_y, &asg.overload_z, &asg.fault, &asg.counter]
                            .map(String::as_str),
                    )?,
                    _ => {
                        let [a, b, c] = sigs(m, &role, [es.count.as_str(), es.error.as_str(), es.counter.as_str()])?;
                        [a, b, c, c, c, c, c, c]
                    }
                };
                if inputs.iter().any(|i: &InputRole| i.id == m.id) {
                    return Err(RoleError::Unsuitable { role, what: format!("`{name}` ({}) already plays another role", m.id) });
                }
                inputs.push(InputRole { id: m.id, message: m.clone(), joint: j, kind, sigs: s });
            }
            let role = format!("joints[{j}].estimates");
            let m = output(gdb, &role, &jr.estimates)?;
            let values = sigs(&m, &role, ["HodoAccelRaw", "HodoAccel", "SosmlAccel", "MomentumAccel", "AccelerometerAccel", "Torque", "ExtTorque"])?;
            let valid = sigs(&m, &role, ["HodoValid", "SosmlValid", "MomentumValid", "AccelerometerValid", "TorqueValid", "ExtTorqueValid"])?;
            let [counter, crc] = sigs(&m, &role, ["Counter", "Crc"])?;
            estimates.push(EstimatesRole { message: m, values, valid, counter, crc });
        }
        let m = output(gdb, "interaction_force", &r.interaction_force)?;
        let values = sigs(&m, "interaction_force", ["Fx", "Fy", "GmFx", "GmFy"])?;
        let [force_valid, gm_valid, counter, crc] = sigs(&m, "interaction_force", ["ForceValid", "GmForceValid", "Counter", "Crc"])?;
        let force = ForceRole { message: m, values, force_valid, gm_valid, counter, crc };
        let m = output(gdb, "status", &r.status)?;
        let faults = sigs(
            &m,
            "status",
            [
                "FaultStaleEncoder",
                "FaultStaleAccel",
                "FaultInvalidEncoder",
                "FaultInvalidAccel",
                "FaultInterfaceDown",
                "FaultOverrun",
                "FaultEstimator",
                "AssistInhibited",
            ],
        )?;
        let jv = sigs(&m, "status", ["Joint1Valid", "Joint2Valid", "Joint3Valid"])?;
        let frames = sigs(
            &m,
            "status",
            [
                "FramesUsed",
                "FramesUnknownId",
                "FramesWrongLength",
                "FramesCounterGap",
                "FramesDuplicate",
                "FramesLate",
                "FramesInvalidValue",
                "FramesError",
            ],
        )?;
        let [cycle_counter, force_valid, assist_active, worst_latency, cycles_incomplete, counter, crc] =
            sigs(&m, "status", ["CycleCounter", "ForceValid", "AssistActive", "WorstLatency", "CyclesIncomplete", "Counter", "Crc"])?;
        let status = StatusRole {
            message: m,
            cycle_counter,
            faults,
            joint_valid: jv,
            force_valid,
            assist_active,
            frames,
            worst_latency,
            cycles_incomplete,
            counter,
            crc,
        };
        let assist_enable = gdb.message_by_name(&r.assist_enable).map(|m| {
            let en = m.signal("Enable");
            (m.id, m.len, Some(m.clone()), en)
        });
        let assist_cmd = match gdb.message_by_name(&r.assist_command) {
            Some(m) => {
                let torque = sigs(m, "assist_command", ["Joint1Torque", "Joint2Torque", "Joint3Torque"])?;
                let [active, phase, limited, counter, crc] = sigs(m, "assist_command", ["Active", "Phase", "Limited", "Counter", "Crc"])?;
                Some(AssistRole { message: m.clone(), torque, active, phase, limited, counter, crc })
            }
            None => None,
        };
        Ok(Self {
            gateway_iface,
            joints: r.joints.len(),
            sample_period_ns: c.sample_period_us * 1_000,
            bounded_wait_ns: c.bounded_wait_us * 1_000,
            status_period_ns: c.status_period_ms * 1_000_000,
            stale_timeout_ns: c.stale_timeout_ms * 1_000_000,
            inputs,
            assist_enable,
            assist_cmd,
            estimates,
            force,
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

/// Per-class counts of received frames. Every received frame is in exactly one class.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct FrameStats {
    /// Used by a cycle (or the operator enable).
    pub used: u64,
    /// Identifier with no input role.
    pub unknown_id: u64,
    /// Remote frame or payload length ≠ the DBC's.
    pub wrong_length: u64,
    /// Used, but after a gap in that sensor's sample counter.
    pub counter_gap: u64,
    /// Second frame of a sensor for the same sample.
    pub duplicate: u64,
    /// Its cycle was already closed.
    pub late: u64,
    /// Error / overload / fault flag set.
    pub invalid_value: u64,
    /// SocketCAN error frame.
    pub error_frame: u64,
}

impl FrameStats {
    /// Sum of all classes (= frames received).
    pub fn total(&self) -> u64 {
        self.used + self.unknown_id + self.wrong_length + self.counter_gap + self.duplicate + self.late + self.invalid_value + self.error_frame
    }
}

/// Gateway counters.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct GatewayStats {
    /// Received frames by class.
    pub frames: FrameStats,
    /// Cycles closed.
    pub cycles: u64,
    /// Cycles closed with at least one sensor missing.
    pub cycles_incomplete: u64,
    /// Output frames queued.
    pub frames_out: u64,
    /// Status frames queued.
    pub status_frames: u64,
    /// Output frames dropped because the transmit queue was full.
    pub queue_overflows: u64,
    /// Output frames that failed to encode (sent with the value zeroed and invalid).
    pub encode_errors: u64,
    /// Estimator resets after a non-finite output.
    pub estimator_resets: u64,
    /// Cycles that did not follow the previous one (whole samples lost, or a silence): the
    /// estimator was told ([`CycleEstimator::gap`]) and re-primes.
    pub cycle_gaps: u64,
}

impl core::fmt::Display for GatewayStats {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        let s = &self.frames;
        write!(
            f,
            "frames: total={} used={} unknown_id={} wrong_length={} counter_gap={} duplicate={} late={} invalid_value={} error={}; \
             cycles={} incomplete={} out={} status={} queue_overflows={} encode_errors={} estimator_resets={} gaps={}",
            s.total(),
            s.used,
            s.unknown_id,
            s.wrong_length,
            s.counter_gap,
            s.duplicate,
            s.late,
            s.invalid_value,
            s.error_frame,
            self.cycles,
            self.cycles_incomplete,
            self.frames_out,
            self.status_frames,
            self.queue_overflows,
            self.encode_errors,
            self.estimator_resets,
            self.cycle_gaps
        )
    }
}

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

#[derive(Debug, Clone, Copy)]
struct OpenCycle {
    counter: u8,
    deadline: Timestamp,
    first_rx: Timestamp,
    filled: u16,
    invalid: u16,
    input: CycleInput,
}

/// Fixed-capacity FIFO of output frames.
#[derive(Debug, Clone)]
struct FrameQueue {
    buf: [Option<TimedFrame>; QUEUE_CAPACITY],
    head: usize,
    len: usize,
}

impl FrameQueue {
    fn new() -> Self {
        Self { buf: [None; QUEUE_CAPACITY], head: 0, len: 0 }
    }
    fn push(&mut self, f: TimedFrame) -> bool {
        if self.len == QUEUE_CAPACITY {
            return false;
        }
        self.buf[(self.head + self.len) % QUEUE_CAPACITY] = Some(f);
        self.len += 1;
        true
    }
    fn pop(&mut self) -> Option<TimedFrame> {
        if self.len == 0 {
            return None;
        }
        let f = self.buf[self.head].take();
        self.head = (self.head + 1) % QUEUE_CAPACITY;
        self.len -= 1;
        f
    }
}

/// Sink for encoded frames (split from the gateway to keep borrows apart).
struct Out<'a> {
    queue: &'a mut FrameQueue,
    stats: &'a mut GatewayStats,
    faults: &'a mut Faults,
    iface: IfaceName,
    now: Timestamp,
}

impl Out<'_> {
    /// Encode `m` with `fill`, then Counter and CRC; queue it.
    fn emit(&mut self, m: &Message, counter_sig: SignalId, counter: u8, crc_sig: SignalId, fill: impl FnOnce(&mut MessageEncoder<'_>) -> Result<(), EncodeError>) {
        let mut enc = m.encoder();
        if fill(&mut enc).is_err() {
            self.stats.encode_errors += 1;
        }
        if enc.set_raw(counter_sig, i64::from(counter)).is_err() {
            self.stats.encode_errors += 1;
        }
        let len = m.len;
        let crc = crc8_j1850(&enc.payload()[..len.saturating_sub(1)]);
        if enc.set_raw(crc_sig, i64::from(crc)).is_err() {
            self.stats.encode_errors += 1;
        }
        let tf = TimedFrame { time: self.now, iface: self.iface, frame: enc.frame() };
        if self.queue.push(tf) {
            self.stats.frames_out += 1;
        } else {
            self.stats.queue_overflows += 1;
            self.faults.overrun = true;
        }
    }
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

/// The robust force estimator and the assist state machine (paper 002), run after the
/// estimator each cycle when `force.robust.enabled`.
#[derive(Debug, Clone)]
struct ForceChannel {
    p: ForceParams,
    robust: RobustState,
    assist: AssistState,
    numdiff: NumDiff,
    aided: [AidedVelocity; MAX_JOINTS],
}

/// The sans-IO gateway state machine (see the module doc).
#[derive(Debug)]
pub struct Gateway<E = PipelineEstimator> {
    p: CoreParams,
    est: E,
    force: Option<ForceChannel>,
    assist_active: bool,
    assist_inhibited: bool,
    open: [Option<OpenCycle>; OPEN_CYCLES],
    last_closed: Option<(u8, Timestamp)>,
    last_counter: [Option<u8>; MAX_SLOTS],
    last_fresh: [Option<Timestamp>; MAX_SLOTS],
    next_status: Option<Timestamp>,
    queue: FrameQueue,
    stats: GatewayStats,
    window: Faults,
    window_worst_latency_ns: u64,
    hist: LatencyHistogram,
    status_counter: u8,
    assist_counter: u8,
    last_joint_valid: [bool; MAX_JOINTS],
    last_force_valid: bool,
    iface_down: bool,
    all_mask: u16,
    enc_mask: u16,
}

impl Gateway<PipelineEstimator> {
    /// A fresh gateway with the real estimation pipeline.
    pub fn new(params: &GatewayParams) -> Self {
        let mut gw = Self::with_estimator(&params.core, PipelineEstimator::new(&params.estimator));
        if params.force.robust_enabled {
            let p = params.force.clone();
            gw.force = Some(ForceChannel { robust: RobustState::new(&p.robust), assist: AssistState::new(), numdiff: NumDiff::new(), aided: [AidedVelocity::new(); MAX_JOINTS], p });
        }
        gw
    }
}

impl<E: CycleEstimator> Gateway<E> {
    /// A fresh gateway with a given estimator.
    pub fn with_estimator(params: &CoreParams, est: E) -> Self {
        let n = params.inputs.len();
        let all_mask = if n >= 16 { u16::MAX } else { (1u16 << n) - 1 };
        let enc_mask = params
            .inputs
            .iter()
            .enumerate()
            .filter(|(_, r)| r.kind != SensorKind::Accelerometer)
            .fold(0u16, |m, (i, _)| m | (1 << i));
        Self {
            p: params.clone(),
            est,
            force: None,
            assist_active: false,
            assist_inhibited: false,
            open: [None; OPEN_CYCLES],
            last_closed: None,
            last_counter: [None; MAX_SLOTS],
            last_fresh: [None; MAX_SLOTS],
            next_status: None,
            queue: FrameQueue::new(),
            stats: GatewayStats::default(),
            window: Faults::default(),
            window_worst_latency_ns: 0,
            hist: LatencyHistogram::default(),
            status_counter: 0,
            assist_counter: 0,
            last_joint_valid: [false; MAX_JOINTS],
            last_force_valid: false,
            iface_down: false,
            all_mask,
            enc_mask,
        }
    }

    /// Counters so far.
    pub fn stats(&self) -> &GatewayStats {
        &self.stats
    }

    /// Latency histogram so far (cycle's first frame → close).
    pub fn latency(&self) -> &LatencyHistogram {
        &self.hist
    }

    /// The estimator.
    pub fn estimator(&self) -> &E {
        &self.est
    }

    /// The parameters.
    pub fn params(&self) -> &CoreParams {
        &self.p
    }

    /// The driver reports an interface down (`true`) or back up (`false`); latched into the
    /// status window's `FaultInterfaceDown`, and into every following window until one starts
    /// with the interface up (so the first status frame sent after the interface returns has
    /// `FaultInterfaceDown = 1`: the ones emitted while it was down could not be sent).
    pub fn set_interface_down(&mut self, down: bool) {
        self.iface_down = down;
        self.window.interface_down |= down;
    }

    /// The driver reports that it handled a deadline late (timer or scheduling overrun).
    pub fn note_overrun(&mut self) {
        self.window.overrun = true;
    }

    /// The next deadline at which [`Self::handle_timeout`] must be called: the oldest open
    /// cycle's bounded wait or the next status frame, whichever is first.
    pub fn poll_timeout(&self) -> Option<Timestamp> {
        let c = self.open[0].map(|c| c.deadline);
        match (c, self.next_status) {
            (Some(a), Some(b)) => Some(a.min(b)),
            (a, b) => a.or(b),
        }
    }

    /// Deadline of the oldest open cycle, if any (used to flush at the end of the input).
    pub fn next_cycle_deadline(&self) -> Option<Timestamp> {
        self.open[0].map(|c| c.deadline)
    }

    /// The next output frame, in order.
    pub fn poll_transmit(&mut self) -> Option<TimedFrame> {
        self.queue.pop()
    }

    /// Close cycles whose bounded wait has passed and emit the status frame when due.
    pub fn handle_timeout(&mut self, now: Timestamp) {
        while let Some(c) = self.open[0] {
            if c.deadline > now {
                break;
            }
            if now.saturating_sub(c.deadline) > self.p.sample_period_ns {
                self.window.overrun = true;
            }
            self.close_oldest(now);
        }
        if let Some(t) = self.next_status {
            if t <= now {
                self.emit_status(t);
                let next = Timestamp(t.0 + self.p.status_period_ns);
                self.next_status = Some(if next <= now { Timestamp(now.0 + self.p.status_period_ns) } else { next });
            }
        }
    }

    /// Handle one received frame at time `now` (its receive timestamp, in replay the log time).
    pub fn handle_frame(&mut self, now: Timestamp, tf: &TimedFrame) {
        if self.next_status.is_none() {
            self.next_status = Some(Timestamp(now.0 + self.p.status_period_ns));
        }
        self.handle_timeout(now);
        let f = &tf.frame;
        let st = &mut self.stats.frames;
        if f.kind() == FrameKind::Error {
            st.error_frame += 1;
            return;
        }
        let id = f.id();
        let Some(slot) = self.p.inputs.iter().position(|r| r.id == id) else {
            match &self.p.assist_enable {
                Some((aid, len, m, en)) if *aid == id => {
                    let bit = m.as_ref().zip(*en).and_then(|(m, en)| m.decode_raw(f, en).ok().flatten());
                    match bit {
                        Some(b) if f.kind() == FrameKind::Data && f.len() == *len => {
                            st.used += 1;
                            if let Some(fc) = self.force.as_mut() {
                                fc.assist.handle_enable(tf.time.0, b != 0);
                            }
                        }
                        _ => st.wrong_length += 1,
                    }
                }
                _ => st.unknown_id += 1,
            }
            return;
        };
        let role = &self.p.inputs[slot];
        if f.kind() != FrameKind::Data || f.len() != role.message.len {
            st.wrong_length += 1;
            return;
        }
        let Some((counter, sample)) = decode(role, f) else {
            st.wrong_length += 1;
            return;
        };
        // Forget the counter reference after a long silence.
        if self.open[0].is_none() {
            if let Some((_, t)) = self.last_closed {
                if now.saturating_sub(t) > FORGET_AFTER_PERIODS * self.p.sample_period_ns {
                    self.last_closed = None;
                    self.last_counter = [None; MAX_SLOTS];
                }
            }
        }
        // Locate its cycle.
        let bit = 1u16 << slot;
        let idx = match self.open.iter().position(|c| c.is_some_and(|c| c.counter == counter)) {
            Some(i) => {
                if self.open[i].is_some_and(|c| c.filled & bit != 0) {
                    self.stats.frames.duplicate += 1;
                    return;
                }
                i
            }
            None => {
                let newest = self.open.iter().rev().flatten().next().map(|c| c.counter).or(self.last_closed.map(|(c, _)| c));
                if let Some(r) = newest {
                    if (counter.wrapping_sub(r) as i8) <= 0 {
                        self.stats.frames.late += 1;
                        return;
                    }
                }
                if self.open[OPEN_CYCLES - 1].is_some() {
                    self.close_oldest(now);
                }
                let i = self.open.iter().position(Option::is_none).unwrap_or(OPEN_CYCLES - 1);
                self.open[i] = Some(OpenCycle {
                    counter,
                    deadline: Timestamp(now.0 + self.p.bounded_wait_ns),
                    first_rx: tf.time,
                    filled: 0,
                    invalid: 0,
                    input: CycleInput::default(),
                });
                i
            }
        };
        // Classify and fill.
        let valid = sample.is_valid();
        let gap = self.last_counter[slot].is_some_and(|c| (counter.wrapping_sub(c) as i8) > 1);
        if self.last_counter[slot].is_none_or(|c| (counter.wrapping_sub(c) as i8) > 0) {
            self.last_counter[slot] = Some(counter);
        }
        let st = &mut self.stats.frames;
        if !valid {
            st.invalid_value += 1;
        } else if gap {
            st.counter_gap += 1;
        } else {
            st.used += 1;
        }
        let role = &self.p.inputs[slot];
        if valid {
            self.last_fresh[slot] = Some(tf.time);
        }
        if let Some(c) = self.open[idx].as_mut() {
            c.filled |= bit;
            if !valid {
                c.invalid |= bit;
            }
            let j = &mut c.input.joints[role.joint];
            match sample {
                Sample::Encoder(e) if role.kind == SensorKind::MotorEncoder => j.motor = Some(e),
                Sample::Encoder(e) => j.link = Some(e),
                Sample::Accel(a) => j.accel = Some(a),
            }
        }
        // Close complete cycles, oldest first.
        while self.open[0].is_some_and(|c| c.filled == self.all_mask) {
            self.close_oldest(now);
        }
    }

    fn close_oldest(&mut self, now: Timestamp) {
        let Some(c) = self.open[0].take() else { return };
        self.open[0] = self.open[1].take();
        // Not the successor of the last closed cycle: whole samples were lost (or the counter
        // reference was forgotten after a silence, `last_closed == None` with cycles run).
        let lost = match self.last_closed {
            Some((prev, _)) => u32::from(c.counter.wrapping_sub(prev).wrapping_sub(1)),
            None if self.stats.cycles > 0 => u32::MAX,
            None => 0,
        };
        if lost > 0 {
            self.est.gap(lost);
            self.stats.cycle_gaps += 1;
        }
        self.last_closed = Some((c.counter, now));
        let cycle_index = self.stats.cycles;
        self.stats.cycles += 1;
        let missing = self.all_mask & !c.filled;
        if missing != 0 {
            self.stats.cycles_incomplete += 1;
            self.window.stale_encoder |= missing & self.enc_mask != 0;
            self.window.stale_accel |= missing & !self.enc_mask != 0;
        }
        self.window.invalid_encoder |= c.invalid & self.enc_mask != 0;
        self.window.invalid_accel |= c.invalid & !self.enc_mask != 0;
        let lat = now.saturating_sub(c.first_rx);
        self.hist.record(lat);
        self.window_worst_latency_ns = self.window_worst_latency_ns.max(lat);

        // Input health of this very cycle.
        let ok = c.filled & !c.invalid;
        let n = self.p.joints;
        let mut motor_ok = [false; MAX_JOINTS];
        let mut link_ok = [false; MAX_JOINTS];
        let mut acc_ok = [false; MAX_JOINTS];
        for (slot, r) in self.p.inputs.iter().enumerate() {
            let good = ok & (1 << slot) != 0;
            match r.kind {
                SensorKind::Accelerometer => acc_ok[r.joint] = good,
                SensorKind::MotorEncoder => motor_ok[r.joint] = good,
                SensorKind::LinkEncoder => link_ok[r.joint] = good,
            }
        }
        let mut enc_ok = [false; MAX_JOINTS];
        for j in 0..n {
            enc_ok[j] = motor_ok[j] && link_ok[j];
        }
        let enc_all = enc_ok[..n].iter().all(|&b| b);
        let mut out = self.est.step(&c.input);
        let mut nonfinite = false;
        let mut acc_chain = true;
        for (j, e) in out.joints.iter_mut().enumerate().take(n) {
            acc_chain &= acc_ok[j];
            let v = &mut e.valid;
            v.torque &= enc_ok[j];
            v.hodo &= enc_all;
            v.sosml &= enc_all;
            v.momentum &= enc_all;
            v.ext_torque &= enc_all;
            v.accelerometer &= enc_all && acc_chain;
            for (val, ok) in [
                (e.hodo, v.hodo),
                (e.sosml, v.sosml),
                (e.momentum, v.momentum),
                (e.accelerometer, v.accelerometer),
                (e.torque_nm, v.torque),
                (e.ext_torque_nm, v.ext_torque),
            ] {
                nonfinite |= ok && !val.is_finite();
            }
        }
        out.gm_force_valid &= enc_all;
        nonfinite |= out.gm_force_valid && !(out.gm_force_n[0].is_finite() && out.gm_force_n[1].is_finite());
        if nonfinite {
            self.est.reset();
            self.stats.estimator_resets += 1;
            self.window.estimator = true;
        }

        let counter = cycle_index as u8;
        let mut o = Out { queue: &mut self.queue, stats: &mut self.stats, faults: &mut self.window, iface: self.p.gateway_iface, now };
        for (j, role) in self.p.estimates.iter().enumerate().take(n) {
            let e = &out.joints[j];
            let mut valid = e.valid;
            o.emit(&role.message, role.counter, counter, role.crc, |enc| {
                let v = &mut valid;
                let ok = [
                    put(enc, role.values[0], e.hodo_raw) & v.hodo,
                    put(enc, role.values[1], e.hodo) & v.hodo,
                    put(enc, role.values[2], e.sosml) & v.sosml,
                    put(enc, role.values[3], e.momentum) & v.momentum,
                    put(enc, role.values[4], e.accelerometer) & v.accelerometer,
                    put(enc, role.values[5], e.torque_nm) & v.torque,
                    put(enc, role.values[6], e.ext_torque_nm) & v.ext_torque,
                ];
                let flags = [ok[0] && ok[1] && !nonfinite, ok[2] && !nonfinite, ok[3] && !nonfinite, ok[4] && !nonfinite, ok[5], ok[6] && !nonfinite];
                v.hodo = flags[0];
                v.sosml = flags[1];
                v.momentum = flags[2];
                v.accelerometer = flags[3];
                v.torque = flags[4];
                v.ext_torque = flags[5];
                for (s, b) in role.valid.iter().zip(flags) {
                    flag(enc, *s, b)?;
                }
                Ok(())
            });
            self.last_joint_valid[j] = valid.hodo && valid.torque;
        }
        // Robust force and assist (paper 002), when enabled.
        let inputs_ok = enc_all && out.joints.iter().take(n).all(|e| e.valid.hodo) && !nonfinite;
        let mut force_n = [0.0; 2];
        let mut force_valid = false;
        let mut cmd = None;
        if let Some(fc) = self.force.as_mut() {
            let mut q = hodo_estimation::model::JointVector::zeros();
            let mut dq = hodo_estimation::model::JointVector::zeros();
            let mut hodo = hodo_estimation::model::JointVector::zeros();
            for j in 0..n.min(3) {
                let e = &out.joints[j];
                q[j] = e.q_rad;
                dq[j] = e.dq_rad_s;
                hodo[j] = e.hodo;
                if fc.p.velocity == VelocitySource::AccelerometerAided {
                    if inputs_ok {
                        dq[j] = fc.aided[j].step(&fc.p.aided_velocity, q[j], e.valid.accelerometer.then_some(e.accelerometer_raw), dq[j]);
                    } else {
                        fc.aided[j] = AidedVelocity::new();
                    }
                }
            }
            let nd = fc.numdiff.step(&fc.p.numdiff, &dq);
            let ddq = match fc.p.acceleration {
                hodo_estimation::force::AccelSource::Numdiff => nd,
                _ => hodo,
            };
            let plan = fc.assist.plan(&fc.p.assist, now.0, inputs_ok);
            // With the assist loop open the estimator's state is not a force (paper 002, Sec.
            // 3.2): keep it fresh and flag the force invalid.
            if plan.restart || !plan.active {
                fc.robust = RobustState::new(&fc.p.robust);
            }
            let est = fc.robust.step(&fc.p.robust, &RobustInput { q, dq, ddq }, plan.hold_estimate());
            let c = fc.assist.command(
                &fc.p.assist,
                &plan,
                &AssistTorques { valid: est.valid && inputs_ok, tau_lin_nm: est.tau_lin_nm, control_nm: est.control_torque_nm, estimate_nm: est.estimate_torque_nm },
            );
            force_n = est.force_n;
            force_valid = est.valid && est.force_valid && inputs_ok && plan.active && force_n.iter().all(|x| x.is_finite());
            self.assist_active = c.active;
            self.assist_inhibited = fc.p.assist.enabled() && c.inhibited();
            if fc.p.assist.enabled() {
                cmd = Some(c);
            }
        }
        let f = &self.p.force;
        let gm_ok = out.gm_force_valid && !nonfinite;
        let mut gm_sent = false;
        let mut fv_sent = false;
        o.emit(&f.message, f.counter, counter, f.crc, |enc| {
            let a = put(enc, f.values[0], force_n[0]);
            let b = put(enc, f.values[1], force_n[1]);
            fv_sent = force_valid && a && b;
            let c = put(enc, f.values[2], out.gm_force_n[0]);
            let d = put(enc, f.values[3], out.gm_force_n[1]);
            gm_sent = gm_ok && c && d;
            flag(enc, f.force_valid, fv_sent)?;
            flag(enc, f.gm_valid, gm_sent)
        });
        self.last_force_valid = fv_sent;
        if let (Some(c), Some(r)) = (cmd, self.p.assist_cmd.as_ref()) {
            let counter = self.assist_counter;
            self.assist_counter = self.assist_counter.wrapping_add(1);
            o.emit(&r.message, r.counter, counter, r.crc, |enc| {
                for (s, t) in r.torque.iter().zip(c.torque_nm) {
                    put(enc, *s, if c.active { t } else { 0.0 });
                }
                flag(enc, r.active, c.active)?;
                flag(enc, r.phase, c.phase.bit())?;
                flag(enc, r.limited, c.limited)
            });
        }
    }

    fn emit_status(&mut self, t: Timestamp) {
        // Watchdog: a sensor whose last fresh sample is too old (or never seen) is stale.
        for (slot, r) in self.p.inputs.iter().enumerate() {
            let stale = self.last_fresh[slot].is_none_or(|f| t.saturating_sub(f) > self.p.stale_timeout_ns);
            if stale {
                match r.kind {
                    SensorKind::Accelerometer => self.window.stale_accel = true,
                    _ => self.window.stale_encoder = true,
                }
            }
        }
        self.window.interface_down |= self.iface_down;
        let w = self.window;
        let s = self.stats;
        let worst_us = (self.window_worst_latency_ns / 1_000).min(u64::from(u16::MAX));
        let jv = self.last_joint_valid;
        let force_valid = self.last_force_valid;
        let (assist_active, assist_inhibited) = (self.assist_active, self.assist_inhibited);
        let counter = self.status_counter;
        self.status_counter = self.status_counter.wrapping_add(1);
        let st = &self.p.status;
        let mut o = Out { queue: &mut self.queue, stats: &mut self.stats, faults: &mut self.window, iface: self.p.gateway_iface, now: t };
        o.emit(&st.message, st.counter, counter, st.crc, |enc| {
            enc.set_raw(st.cycle_counter, (s.cycles & 0xFFFF_FFFF) as i64)?;
            let bits = [w.stale_encoder, w.stale_accel, w.invalid_encoder, w.invalid_accel, w.interface_down, w.overrun, w.estimator, assist_inhibited];
            for (sig, b) in st.faults.iter().zip(bits) {
                flag(enc, *sig, b)?;
            }
            for (sig, b) in st.joint_valid.iter().zip(jv) {
                flag(enc, *sig, b)?;
            }
            flag(enc, st.force_valid, force_valid)?;
            flag(enc, st.assist_active, assist_active)?;
            let fs = s.frames;
            let counts = [fs.used, fs.unknown_id, fs.wrong_length, fs.counter_gap, fs.duplicate, fs.late, fs.invalid_value, fs.error_frame];
            for (sig, c) in st.frames.iter().zip(counts) {
                enc.set_raw(*sig, (c & 0xFFFF) as i64)?;
            }
            enc.set_raw(st.worst_latency, worst_us as i64)?;
            enc.set_raw(st.cycles_incomplete, (s.cycles_incomplete & 0xFFFF) as i64)?;
            Ok(())
        });
        self.stats.status_frames += 1;
        self.window = Faults::default();
        // An interface still down carries into the next window: the status frames sent while
        // it is down are lost with it, and the first one after it is back must still say so.
        self.window.interface_down = self.iface_down;
        self.window_worst_latency_ns = 0;
    }
}

#[derive(Debug, Clone, Copy)]
enum Sample {
    Encoder(EncoderSample),
    Accel(AccelSample),
}

impl Sample {
    fn is_valid(&self) -> bool {
        match self {
            Self::Encoder(e) => !e.error,
            Self::Accel(a) => !a.overload && !a.fault && a.volts.iter().all(|v| v.is_finite()),
        }
    }
}

/// Decode a sensor frame: `(counter, sample)`, or `None` when the codec refuses it.
fn decode(role: &InputRole, f: &hodo_can::frame::Frame) -> Option<(u8, Sample)> {
    // One kind/length check for all the signals of the frame.
    let r = role.message.reader(f).ok()?;
    let raw = |s: SignalId| r.raw(s);
    let phys = |s: SignalId| r.signal(s);
    match role.kind {
        SensorKind::Accelerometer => {
            let s = role.sigs;
            let counter = raw(s[7])?;
            let volts = [phys(s[0])?, phys(s[1])?, phys(s[2])?];
            let overload = raw(s[3])? != 0 || raw(s[4])? != 0 || raw(s[5])? != 0;
            let fault = raw(s[6])? != 0;
            Some(((counter & 0xFF) as u8, Sample::Accel(AccelSample { volts, overload, fault })))
        }
        _ => {
            let s = role.sigs;
            let count = raw(s[0])?;
            let error = raw(s[1])? != 0;
            let counter = raw(s[2])?;
            let count = u32::try_from(count).ok()?;
            Some(((counter & 0xFF) as u8, Sample::Encoder(EncoderSample { count, error })))
        }
    }
}
