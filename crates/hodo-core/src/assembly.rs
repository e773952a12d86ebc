//! Cycle assembly: decoding and classifying the received frames, the open cycles (by sample
//! counter) and the closing bookkeeping (lost samples, health of each sensor). The rules are
//! those of the crate documentation ("Cycle assembly"); this module only decides, the
//! [`crate::Gateway`] runs the estimator and emits.

use crate::bindings::{AccelBinding, EncoderBinding, InputBinding, SensorBinding, SensorKind};
use crate::params::CoreParams;
use hodo_can::dbc::FrameReader;
use hodo_can::frame::{Frame, FrameKind, TimedFrame, Timestamp};
use hodo_estimation::sensors::{AccelSample, CycleInput, EncoderSample};
use hodo_model::MAX_JOINTS;

/// Sensors per joint: motor encoder, link encoder, accelerometer.
pub const SENSORS_PER_JOINT: usize = 3;
/// Maximum number of input sensor slots.
pub const MAX_SLOTS: usize = MAX_JOINTS * SENSORS_PER_JOINT;
/// Open cycles kept at once.
pub const OPEN_CYCLES: usize = 2;
/// Silence (in sample periods) after which the counter reference is forgotten.
pub const FORGET_AFTER_PERIODS: u64 = 64;

/// Per-class counts of received frames. Every received frame is in exactly one class.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct FrameStats {
    /// Used by a cycle (or the operator enable).
    pub used: u64,
    /// Identifier with no input role.
    pub unknown_id: u64,
    /// Remote frame, payload length ≠ the DBC's, or a bound signal its multiplexor does not
    /// select.
    pub wrong_length: u64,
    /// Used, but after a gap in that sensor's sample counter.
    pub counter_gap: u64,
    /// Second frame of a sensor for the same sample.
    pub duplicate: u64,
    /// Its cycle was already closed.
    pub late: u64,
    /// Error / overload / fault flag set, or a sample counter too far ahead of the time
    /// elapsed that no second sensor confirms (a corrupted counter; dropped).
    pub invalid_value: u64,
    /// SocketCAN error frame.
    pub error_frame: u64,
}

impl FrameStats {
    /// Sum of all classes (= frames received).
    pub fn total(&self) -> u64 {
        self.used
            + self.unknown_id
            + self.wrong_length
            + self.counter_gap
            + self.duplicate
            + self.late
            + self.invalid_value
            + self.error_frame
    }
}

/// A cycle being filled.
#[derive(Debug, Clone, Copy)]
struct OpenCycle {
    counter: u8,
    deadline: Timestamp,
    first_rx: Timestamp,
    /// Slots received (bit = slot).
    filled: u16,
    /// Slots received with an invalid value.
    invalid: u16,
    input: CycleInput,
}

/// A cycle as it closes: its input and what the status and the validity rules need to know.
#[derive(Debug, Clone, Copy)]
pub(crate) struct ClosedCycle {
    /// The estimator's input (`None` where a sensor is missing).
    pub input: CycleInput,
    /// Receive time of its first frame.
    pub first_rx: Timestamp,
    /// Whole samples lost since the previous closed cycle (`u32::MAX` when unknown, after the
    /// counter reference was forgotten); 0 for a successor.
    pub lost: u32,
    /// At least one sensor is missing.
    pub incomplete: bool,
    /// An encoder is missing.
    pub missing_encoder: bool,
    /// An accelerometer is missing.
    pub missing_accel: bool,
    /// An encoder reported an error.
    pub invalid_encoder: bool,
    /// An accelerometer reported overload or fault.
    pub invalid_accel: bool,
    /// Slots present with a valid value (bit = slot).
    ok: u16,
}

/// Input health of one closed cycle, per joint.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Health {
    /// Both encoders of the joint present and valid.
    pub encoders: [bool; MAX_JOINTS],
    /// The joint's accelerometer present and valid.
    pub accel: [bool; MAX_JOINTS],
    /// Every encoder of every joint present and valid.
    pub all_encoders: bool,
}

impl ClosedCycle {
    /// Which inputs of this cycle are present and valid, for the `joints` first joints.
    pub fn health(&self, inputs: &[InputBinding], joints: usize) -> Health {
        let mut motor_ok = [false; MAX_JOINTS];
        let mut link_ok = [false; MAX_JOINTS];
        let mut accel = [false; MAX_JOINTS];
        for (slot, r) in inputs.iter().enumerate() {
            let good = self.ok & (1 << slot) != 0;
            match r.sensor.kind() {
                SensorKind::Accelerometer => accel[r.joint] = good,
                SensorKind::MotorEncoder => motor_ok[r.joint] = good,
                SensorKind::LinkEncoder => link_ok[r.joint] = good,
            }
        }
        let mut encoders = [false; MAX_JOINTS];
        for j in 0..joints {
            encoders[j] = motor_ok[j] && link_ok[j];
        }
        let all_encoders = encoders[..joints].iter().all(|&b| b);
        Health {
            encoders,
            accel,
            all_encoders,
        }
    }
}

/// What a received frame was, for the gateway.
#[derive(Debug, Clone, Copy)]
pub(crate) enum Received {
    /// The operator's enable, with its bit.
    Enable(bool),
    /// A sensor frame that filled its cycle; opening that cycle closed the oldest open one
    /// first (`evicted`, to be run before any cycle [`Assembler::pop_complete`] returns).
    Sample {
        /// The cycle closed incomplete to make room.
        evicted: Option<ClosedCycle>,
    },
    /// Counted and dropped.
    Dropped,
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

fn decode_encoder(r: &FrameReader<'_>, b: &EncoderBinding) -> Option<(u8, EncoderSample)> {
    let count = r.raw(b.count)?;
    let error = r.raw(b.error)? != 0;
    let counter = r.raw(b.counter)?;
    let count = u32::try_from(count).ok()?;
    Some(((counter & 0xFF) as u8, EncoderSample { count, error }))
}

fn decode_accel(r: &FrameReader<'_>, b: &AccelBinding) -> Option<(u8, AccelSample)> {
    let counter = r.raw(b.counter)?;
    let [x, y, z] = b.axis;
    let volts = [r.signal(x)?, r.signal(y)?, r.signal(z)?];
    let [ox, oy, oz] = b.overload;
    let overload = r.raw(ox)? != 0 || r.raw(oy)? != 0 || r.raw(oz)? != 0;
    let fault = r.raw(b.fault)? != 0;
    Some((
        (counter & 0xFF) as u8,
        AccelSample {
            volts,
            overload,
            fault,
        },
    ))
}

/// Decode a sensor frame: `(counter, sample)`, or `None` when the codec refuses it.
fn decode(role: &InputBinding, f: &Frame) -> Option<(u8, Sample)> {
    // One kind/length check for all the signals of the frame.
    let r = role.message.reader(f).ok()?;
    match &role.sensor {
        SensorBinding::Accelerometer(b) => decode_accel(&r, b).map(|(c, a)| (c, Sample::Accel(a))),
        SensorBinding::MotorEncoder(b) | SensorBinding::LinkEncoder(b) => {
            decode_encoder(&r, b).map(|(c, e)| (c, Sample::Encoder(e)))
        }
    }
}

/// The open cycles and the per-sensor counter and freshness references.
#[derive(Debug, Clone)]
pub(crate) struct Assembler {
    open: [Option<OpenCycle>; OPEN_CYCLES],
    /// Counter and close time of the last closed cycle (`None` at start and after a silence).
    last_closed: Option<(u8, Timestamp)>,
    /// A cycle was ever closed.
    closed_any: bool,
    last_counter: [Option<u8>; MAX_SLOTS],
    last_fresh: [Option<Timestamp>; MAX_SLOTS],
    slots: usize,
    all_mask: u16,
    enc_mask: u16,
    /// A counter jump not yet confirmed: its counter and the slot bit of the frame that carried it.
    pending_jump: Option<(u8, u16)>,
}

impl Assembler {
    /// Nothing open, no reference.
    pub fn new(p: &CoreParams) -> Self {
        let n = p.inputs.len();
        let all_mask = if n >= 16 { u16::MAX } else { (1u16 << n) - 1 };
        let enc_mask = p
            .inputs
            .iter()
            .enumerate()
            .filter(|(_, r)| r.sensor.kind() != SensorKind::Accelerometer)
            .fold(0u16, |m, (i, _)| m | (1 << i));
        Self {
            open: [None; OPEN_CYCLES],
            last_closed: None,
            closed_any: false,
            last_counter: [None; MAX_SLOTS],
            last_fresh: [None; MAX_SLOTS],
            slots: n,
            all_mask,
            enc_mask,
            pending_jump: None,
        }
    }

    /// Whether a frame of slot `bit` whose counter is `ahead` samples ahead of the newest
    /// reference `(counter, time)` may open a new cycle at `now`: the counter may run at most
    /// one sample ahead of the whole sample periods elapsed since the reference (the one
    /// covers the arrival jitter of the next sample's first frame, up to a period early), so
    /// a single frame whose counter bits were corrupted cannot move the reference (every
    /// genuine frame of the samples in between would then be `late`: up to 127 samples lost).
    /// A larger jump (a sensor node that restarted with another counter) is accepted once a
    /// frame of a second sensor carries the same counter.
    fn plausible(
        &mut self,
        p: &CoreParams,
        now: Timestamp,
        r: (u8, Timestamp),
        counter: u8,
        bit: u16,
    ) -> bool {
        let ahead = u64::from(counter.wrapping_sub(r.0));
        let period = p.sample_period_ns.max(1);
        let elapsed = now.saturating_sub(r.1) / period;
        if ahead <= elapsed + 1 {
            self.pending_jump = None;
            return true;
        }
        match self.pending_jump {
            Some((c, first)) if c == counter && first != bit => {
                self.pending_jump = None;
                true
            }
            Some((c, _)) if c == counter => false,
            _ => {
                self.pending_jump = Some((counter, bit));
                false
            }
        }
    }

    /// Deadline of the oldest open cycle.
    pub fn oldest_deadline(&self) -> Option<Timestamp> {
        self.open[0].map(|c| c.deadline)
    }

    /// Close the oldest open cycle if its deadline is `<= now`; the flag says it was handled more
    /// than `late_after_ns` after its deadline.
    pub fn pop_due(&mut self, now: Timestamp, late_after_ns: u64) -> Option<(ClosedCycle, bool)> {
        let c = self.open[0]?;
        if c.deadline > now {
            return None;
        }
        let late = now.saturating_sub(c.deadline) > late_after_ns;
        self.close_oldest(now).map(|c| (c, late))
    }

    /// Close the oldest open cycle if all of its frames are in.
    pub fn pop_complete(&mut self, now: Timestamp) -> Option<ClosedCycle> {
        if self.open[0].is_some_and(|c| c.filled == self.all_mask) {
            self.close_oldest(now)
        } else {
            None
        }
    }

    fn close_oldest(&mut self, now: Timestamp) -> Option<ClosedCycle> {
        let c = self.open[0].take()?;
        self.open[0] = self.open[1].take();
        // Not the successor of the last closed cycle: whole samples were lost (or the counter
        // reference was forgotten after a silence, `last_closed == None` with cycles run).
        let lost = match self.last_closed {
            Some((prev, _)) => u32::from(c.counter.wrapping_sub(prev).wrapping_sub(1)),
            None if self.closed_any => u32::MAX,
            None => 0,
        };
        self.last_closed = Some((c.counter, now));
        self.closed_any = true;
        let missing = self.all_mask & !c.filled;
        Some(ClosedCycle {
            input: c.input,
            first_rx: c.first_rx,
            lost,
            incomplete: missing != 0,
            missing_encoder: missing & self.enc_mask != 0,
            missing_accel: missing & !self.enc_mask != 0,
            invalid_encoder: c.invalid & self.enc_mask != 0,
            invalid_accel: c.invalid & !self.enc_mask != 0,
            ok: c.filled & !c.invalid,
        })
    }

    /// Staleness watchdog at `t`: `(encoder, accelerometer)`, whether some sensor of that kind
    /// has no fresh, valid sample newer than `timeout_ns` (or never had one).
    pub fn stale(&self, t: Timestamp, timeout_ns: u64) -> (bool, bool) {
        let (mut enc, mut acc) = (false, false);
        for (slot, f) in self.last_fresh.iter().enumerate().take(self.slots) {
            if f.is_none_or(|f| t.saturating_sub(f) > timeout_ns) {
                if self.enc_mask & (1 << slot) != 0 {
                    enc = true;
                } else {
                    acc = true;
                }
            }
        }
        (enc, acc)
    }

    /// Classify the frame `tf` received at `now` (counted in `st`) and fill its cycle, in three
    /// stages: [`classify`] (what the frame is), [`Self::locate`] (which open cycle it
    /// belongs to, opening one if need be) and [`Self::fill`] (its sample into that cycle).
    pub fn receive(
        &mut self,
        p: &CoreParams,
        now: Timestamp,
        tf: &TimedFrame,
        st: &mut FrameStats,
    ) -> Received {
        let s = match classify(p, &tf.frame, st) {
            Classified::Sample(s) => s,
            Classified::Settled(r) => return r,
        };
        self.forget_after_silence(p, now);
        let Some((idx, evicted)) = self.locate(p, now, tf.time, s.slot, s.counter, st) else {
            return Received::Dropped;
        };
        self.fill(&p.inputs[s.slot], idx, s, tf.time, st);
        Received::Sample { evicted }
    }

    /// Forget the counter reference after a long silence (nothing open and the last cycle
    /// closed more than [`FORGET_AFTER_PERIODS`] periods before `now`).
    #[inline]
    fn forget_after_silence(&mut self, p: &CoreParams, now: Timestamp) {
        if self.open[0].is_some() {
            return;
        }
        if let Some((_, t)) = self.last_closed {
            if now.saturating_sub(t) > FORGET_AFTER_PERIODS * p.sample_period_ns {
                self.last_closed = None;
                self.last_counter = [None; MAX_SLOTS];
            }
        }
    }

    /// The open cycle of the sample `counter` of `slot` received at `now` (first frame stamped
    /// `rx`): its index and the cycle evicted to open it, or `None` when the frame is dropped
    /// (counted in `st`: a duplicate, late, or an implausible counter jump).
    #[inline]
    fn locate(
        &mut self,
        p: &CoreParams,
        now: Timestamp,
        rx: Timestamp,
        slot: usize,
        counter: u8,
        st: &mut FrameStats,
    ) -> Option<(usize, Option<ClosedCycle>)> {
        let bit = 1u16 << slot;
        if let Some(i) = self
            .open
            .iter()
            .position(|c| c.is_some_and(|c| c.counter == counter))
        {
            if self.open[i].is_some_and(|c| c.filled & bit != 0) {
                st.duplicate += 1;
                return None;
            }
            return Some((i, None));
        }
        // The newest reference: the newest open cycle (since it opened) or the last closed one
        // (since it closed).
        let newest = self
            .open
            .iter()
            .rev()
            .flatten()
            .next()
            .map(|c| {
                (
                    c.counter,
                    Timestamp(c.deadline.0.saturating_sub(p.bounded_wait_ns)),
                )
            })
            .or(self.last_closed);
        if let Some(r) = newest {
            if (counter.wrapping_sub(r.0) as i8) <= 0 {
                st.late += 1;
                return None;
            }
            if !self.plausible(p, now, r, counter, bit) {
                st.invalid_value += 1;
                return None;
            }
        }
        Some(self.open_cycle(p, now, rx, counter))
    }

    /// Open the cycle of sample `counter` at `now` (first frame stamped `rx`), closing the
    /// oldest open one first when all are in use: its index and the evicted cycle.
    #[inline]
    fn open_cycle(
        &mut self,
        p: &CoreParams,
        now: Timestamp,
        rx: Timestamp,
        counter: u8,
    ) -> (usize, Option<ClosedCycle>) {
        let evicted = if self.open[OPEN_CYCLES - 1].is_some() {
            self.close_oldest(now)
        } else {
            None
        };
        let i = self
            .open
            .iter()
            .position(Option::is_none)
            .unwrap_or(OPEN_CYCLES - 1);
        self.open[i] = Some(OpenCycle {
            counter,
            deadline: Timestamp(now.0 + p.bounded_wait_ns),
            first_rx: rx,
            filled: 0,
            invalid: 0,
            input: CycleInput::default(),
        });
        (i, evicted)
    }

    /// Count the sample `s` (of `role`, received at `rx`) as used, after a gap or invalid,
    /// update its slot's counter and freshness references, and put it into the open cycle
    /// `idx`.
    #[inline]
    fn fill(
        &mut self,
        role: &InputBinding,
        idx: usize,
        s: SensorSample,
        rx: Timestamp,
        st: &mut FrameStats,
    ) {
        let SensorSample {
            slot,
            counter,
            sample,
        } = s;
        let bit = 1u16 << slot;
        let valid = sample.is_valid();
        let gap = self.last_counter[slot].is_some_and(|c| (counter.wrapping_sub(c) as i8) > 1);
        if self.last_counter[slot].is_none_or(|c| (counter.wrapping_sub(c) as i8) > 0) {
            self.last_counter[slot] = Some(counter);
        }
        if !valid {
            st.invalid_value += 1;
        } else if gap {
            st.counter_gap += 1;
        } else {
            st.used += 1;
        }
        if valid {
            self.last_fresh[slot] = Some(rx);
        }
        if let Some(c) = self.open[idx].as_mut() {
            c.filled |= bit;
            if !valid {
                c.invalid |= bit;
            }
            let j = &mut c.input.joints[role.joint];
            match sample {
                Sample::Encoder(e) if role.sensor.kind() == SensorKind::MotorEncoder => {
                    j.motor = Some(e)
                }
                Sample::Encoder(e) => j.link = Some(e),
                Sample::Accel(a) => j.accel = Some(a),
            }
        }
    }
}

/// A decoded sensor frame: its input slot, sample counter and sample.
#[derive(Debug, Clone, Copy)]
struct SensorSample {
    slot: usize,
    counter: u8,
    sample: Sample,
}

/// A received frame after [`classify`]: a decoded sensor sample, or a frame already settled
/// (the operator's enable, or dropped).
enum Classified {
    Sample(SensorSample),
    Settled(Received),
}

/// What the frame `f` is, by its kind, id and length, counted in `st` unless it is a sensor
/// sample (which [`Assembler::locate`] and [`Assembler::fill`] count).
#[inline]
fn classify(p: &CoreParams, f: &Frame, st: &mut FrameStats) -> Classified {
    if f.kind() == FrameKind::Error {
        st.error_frame += 1;
        return Classified::Settled(Received::Dropped);
    }
    let id = f.id();
    let Some(slot) = p.inputs.iter().position(|r| r.id == id) else {
        return Classified::Settled(classify_other(p, f, st));
    };
    let role = &p.inputs[slot];
    if f.kind() != FrameKind::Data || f.len() != role.message.len {
        st.wrong_length += 1;
        return Classified::Settled(Received::Dropped);
    }
    match decode(role, f) {
        Some((counter, sample)) => Classified::Sample(SensorSample {
            slot,
            counter,
            sample,
        }),
        None => {
            st.wrong_length += 1;
            Classified::Settled(Received::Dropped)
        }
    }
}

/// A frame of no input slot: the operator's enable (when it has the DBC's length and its
/// bit decodes), or dropped as of the wrong length or an unknown id.
#[inline]
fn classify_other(p: &CoreParams, f: &Frame, st: &mut FrameStats) -> Received {
    let id = f.id();
    match &p.assist_enable {
        Some(en) if en.id == id => {
            let bit = en
                .enable
                .and_then(|s| en.message.decode_raw(f, s).ok().flatten());
            match bit {
                Some(b) if f.kind() == FrameKind::Data && f.len() == en.message.len => {
                    st.used += 1;
                    Received::Enable(b != 0)
                }
                _ => {
                    st.wrong_length += 1;
                    Received::Dropped
                }
            }
        }
        _ => {
            st.unknown_id += 1;
            Received::Dropped
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The total is the plain sum of the classes: with a distinct power of two in each, every
    /// class shows in its own bit (cargo-mutants: one `+` as `*` passed, the tests' counts of
    /// two classes being equal, 2 and 2).
    #[test]
    fn the_total_is_the_sum_of_every_class() {
        let s = FrameStats {
            used: 1,
            unknown_id: 2,
            wrong_length: 4,
            counter_gap: 8,
            duplicate: 16,
            late: 32,
            invalid_value: 64,
            error_frame: 128,
        };
        assert_eq!(s.total(), 255);
        assert_eq!(FrameStats::default().total(), 0);
    }
}
