//! # hodo-core
//!
//! The sans-IO core of the gateway: a state machine in the style of quinn-proto that turns
//! received sensor frames into output frames.
//!
//! What it does: it binds the DBC messages and signals to their roles ([`roles`], resolved by
//! [`CoreParams::new`]), assembles the sensor frames of one sample into a cycle and classifies
//! every received frame ([`FrameStats`]), runs the estimation pipeline of `hodo-estimation` once
//! per cycle ([`CycleEstimator`]) followed by the robust force and assist step of S. Lichiardopol,
//! N. van de Wouw, H. Nijmeijer, "Robust disturbance estimation for human–robotic comanipulation"
//! (John Wiley & Sons, 2013) ([`hodo_force::ForceState`]), applies the validity rules, and encodes
//! the output frames with their rolling counters and CRCs into a fixed-capacity transmit queue. The
//! [`drive`] module holds the one rule by which every driver feeds it.
//!
//! What it does not do: no sockets, clocks, threads, files or tokio types — time and frames are
//! passed in, frames are passed out; no DBC or TOML parsing (it takes a parsed
//! [`hodo_can::dbc::Database`] and the serde form of its config); no estimation numerics of its
//! own. No heap allocation and no panic per frame or cycle (fixed-capacity arrays and queue).
//!
//! # The path of a frame, layer by layer
//! 1. `hodo-bus`: `recvmsg` fills the kernel's `canfd_frame`, read straight into a [`Frame`](hodo_can::frame::Frame)
//!    (a candump log line parses straight into one in `hodo-can`); time is the kernel's stamp.
//! 2. Here: [`Gateway::handle_frame`] classifies it by id, reads its bound signals into the open
//!    cycle's slot (`assembly`); a closed cycle is one `CycleInput` for the estimator.
//! 3. `hodo-estimation` → `hodo-force`: the estimator's output feeds the force step; `emit`
//!    encodes the results into output frames, which the driver takes by [`Gateway::poll_transmit`].
//!
//! # The driver interface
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
//!   declared length, or a frame whose bound signals cannot all be read (a multiplexed signal
//!   its multiplexor does not select): `wrong_length`; its data is not used.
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
//! - **implausible counter**: a frame that would open a new cycle with a counter more than one
//!   sample ahead of the whole sample periods elapsed since the newest cycle opened (or, with
//!   none open, since the last one closed): `invalid_value`, dropped, unless a frame of another
//!   sensor carries the same counter (then the jump is genuine, e.g. a restarted node, and that
//!   frame opens the cycle).
//!   One frame whose counter bits are corrupted would otherwise move the reference ahead and
//!   make every genuine frame of the samples in between `late` (up to 127 samples lost).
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
//! (Message and signal names are those of the default role map; every one of them can be
//! renamed in `[roles]`, see [`roles`].) Per closed cycle, in this order: `Joint{1..n}_Estimates`, `InteractionForce` (`GmFx, GmFy`
//! from the GM observer; `Fx, Fy` from the robust estimator of Lichiardopol et al. when
//! `force.robust.enabled`, valid only while the assist loop is closed — with the loop open its
//! state is not a force (Lichiardopol et al., Sec. 3.2), so it is reset every cycle and
//! `ForceValid = 0`;
//! `NdobFx, NdobFy` from the NDOB baseline with its nominal load when `force.ndob.enabled`,
//! valid whenever its inputs are),
//! then `AssistCommand` when `force.assist.enabled` (zero torque with `Active = 0` while
//! inhibited: no operator `AssistEnable`, or invalid inputs; `AssistInhibited` in the status). Every
//! `status_period_ms` (time-based, so it keeps coming when the sensors stop; a jump of the time
//! passed in by more than `cycle.max_silence_ms` ends the session instead, see [`drive`]): `GatewayStatus`, with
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
//!
//! # Layout
//! - [`roles`]: the serde role map and cycle timing (`[roles]`, `[cycle]`).
//! - `bindings`: the role map resolved to the signal ids of each message, as named fields.
//! - `params`: [`CoreParams`] (timing and bindings), [`GatewayParams`], [`RoleError`].
//! - `assembly`: frame classification, open cycles, closing bookkeeping, [`FrameStats`].
//! - `emit`: encoding of the output frames with Counter and CRC, the transmit queue,
//!   [`Faults`].
//! - this module: the [`Gateway`] (validity rules, estimator and force steps, status windows),
//!   [`CycleEstimator`], [`GatewayStats`].
#![forbid(unsafe_code)]

mod assembly;
mod bindings;
mod emit;
mod params;

pub mod drive;
pub mod histogram;
pub mod roles;

pub use assembly::{FrameStats, FORGET_AFTER_PERIODS, MAX_SLOTS, OPEN_CYCLES, SENSORS_PER_JOINT};
pub use bindings::{RoleError, SensorKind};
pub use emit::{Faults, QUEUE_CAPACITY};
pub use histogram::LatencyHistogram;
pub use params::{check_sample_rate, CoreParamError, CoreParams, GatewayParamError, GatewayParams};

use crate::assembly::{Assembler, ClosedCycle, Health, Received};
use crate::emit::{FrameQueue, Out, StatusReport};
use hodo_can::frame::{TimedFrame, Timestamp};
use hodo_estimation::estimator::{CycleOutput, EstimatorParams, EstimatorState};
use hodo_estimation::sensors::CycleInput;
use hodo_force::{ForceInput, ForceParams, ForceState};
use hodo_model::{LinkFrames, MAX_JOINTS};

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
    /// The link frames of the last step's joint angles, when it computed them: the force step
    /// of the cycle evaluates its models on them (default: none, the force step computes its
    /// own).
    fn frames(&self) -> Option<&LinkFrames> {
        None
    }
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
        Self {
            params: params.clone(),
            state: EstimatorState::new(params),
        }
    }
}

impl CycleEstimator for PipelineEstimator {
    fn step(&mut self, input: &CycleInput) -> CycleOutput {
        self.state.step(&self.params, input)
    }
    fn reset(&mut self) {
        self.state = EstimatorState::new(&self.params);
    }
    fn frames(&self) -> Option<&LinkFrames> {
        self.state.frames()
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
    /// Sessions ended by a silence longer than `cycle.max_silence_ms` ([`Gateway::end_session`]).
    pub silences: u64,
    /// Input frames whose time is before that of an earlier input frame.
    pub time_backward: u64,
    /// Frames the kernel dropped from the driver's socket receive queues (`SO_RXQ_OVFL`), as
    /// the driver reports them ([`Gateway::set_rx_overflow`]); never seen by the classifier,
    /// so not part of [`FrameStats::total`].
    pub rx_overflow: u64,
}

/// What the time of the next input means, against the inputs so far ([`Gateway::time_step`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TimeStep {
    /// Not before the last input frame, and within `cycle.max_silence_ms` of the last call.
    Forward,
    /// Before the last input frame, by `by_ns`.
    Backward {
        /// How far back (ns).
        by_ns: u64,
    },
    /// More than `cycle.max_silence_ms` after the last call into the core, by `gap_ns`: the
    /// session ends ([`Gateway::end_session`]).
    Silence {
        /// The silence (ns).
        gap_ns: u64,
    },
}

impl core::fmt::Display for GatewayStats {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        let s = &self.frames;
        write!(
            f,
            "frames: total={} used={} unknown_id={} wrong_length={} counter_gap={} duplicate={} late={} invalid_value={} error={}; \
             cycles={} incomplete={} out={} status={} queue_overflows={} encode_errors={} estimator_resets={} gaps={} rx_overflow={}",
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
            self.cycle_gaps,
            self.rx_overflow
        )
    }
}

/// The robust force estimator and the assist (Lichiardopol et al.): parameters and state.
#[derive(Debug, Clone)]
struct Force {
    p: ForceParams,
    state: ForceState,
}

/// The sans-IO gateway state machine (see the crate doc).
#[derive(Debug)]
pub struct Gateway<E = PipelineEstimator> {
    p: CoreParams,
    est: E,
    force: Option<Force>,
    asm: Assembler,
    assist_active: bool,
    assist_inhibited: bool,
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
    /// The latest `now` of any call (frame or timeout).
    last_now: Option<Timestamp>,
    /// The latest time of an input frame.
    last_rx: Option<Timestamp>,
}

impl Gateway<PipelineEstimator> {
    /// A fresh gateway with the real estimation pipeline, and the force step when
    /// `force.robust.enabled` or `force.ndob.enabled`.
    pub fn new(params: &GatewayParams) -> Self {
        let mut gw =
            Self::with_estimator(params.core(), PipelineEstimator::new(params.estimator()));
        if params.force().robust_enabled || params.force().ndob.is_some() {
            gw.force = Some(Force {
                state: ForceState::new(params.force()),
                p: params.force().clone(),
            });
        }
        gw
    }
}

impl<E: CycleEstimator> Gateway<E> {
    /// A fresh gateway with a given estimator (and no force step).
    pub fn with_estimator(params: &CoreParams, est: E) -> Self {
        Self {
            asm: Assembler::new(params),
            p: params.clone(),
            est,
            force: None,
            assist_active: false,
            assist_inhibited: false,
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
            last_now: None,
            last_rx: None,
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

    /// The driver reports the total of frames the kernel dropped from its receive queues so
    /// far (`SO_RXQ_OVFL`); a total below the one already known is ignored (the count never
    /// goes back). Sent in every following `GatewayStatus` (`FramesRxOverflow`).
    pub fn set_rx_overflow(&mut self, total: u64) {
        self.stats.rx_overflow = self.stats.rx_overflow.max(total);
    }

    /// The driver reports that it handled a deadline late (timer or scheduling overrun).
    pub fn note_overrun(&mut self) {
        self.window.overrun = true;
    }

    /// The next deadline at which [`Self::handle_timeout`] must be called: the oldest open
    /// cycle's bounded wait or the next status frame, whichever is first.
    pub fn poll_timeout(&self) -> Option<Timestamp> {
        match (self.asm.oldest_deadline(), self.next_status) {
            (Some(a), Some(b)) => Some(a.min(b)),
            (a, b) => a.or(b),
        }
    }

    /// Deadline of the oldest open cycle, if any (used to flush at the end of the input).
    pub fn next_cycle_deadline(&self) -> Option<Timestamp> {
        self.asm.oldest_deadline()
    }

    /// The next output frame, in order.
    pub fn poll_transmit(&mut self) -> Option<TimedFrame> {
        self.queue.pop_front()
    }

    /// What an input at `t` means for the session: [`TimeStep::Silence`] when `t` is more than
    /// `cycle.max_silence_ms` after the latest `now` the core was called with (a driver then
    /// ends the session, see [`crate::drive::handle_deadlines_until`]), [`TimeStep::Backward`]
    /// when `t` is before the latest input frame (counted in [`GatewayStats::time_backward`] by
    /// [`Self::handle_frame`]).
    pub fn time_step(&self, t: Timestamp) -> TimeStep {
        match (self.last_now, self.last_rx) {
            (Some(last), _) if t.0 > last.0.saturating_add(self.p.max_silence_ns) => {
                TimeStep::Silence {
                    gap_ns: t.0 - last.0,
                }
            }
            (_, Some(rx)) if t < rx => TimeStep::Backward { by_ns: rx.0 - t.0 },
            _ => TimeStep::Forward,
        }
    }

    /// End the session after a silence: one status frame at the end of the allowed silence
    /// (`cycle.max_silence_ms` after the latest `now`; every sensor is stale by then), carrying
    /// the faults of the dead time; the next input frame starts the status clock anew at its own
    /// time. Close the open cycles first (at their own deadlines, [`Self::next_cycle_deadline`]).
    pub fn end_session(&mut self) {
        if let (Some(last), Some(_)) = (self.last_now, self.next_status) {
            let at = Timestamp(last.0.saturating_add(self.p.max_silence_ns));
            self.next_status = Some(at);
            self.handle_timeout(at);
        }
        self.next_status = None;
        self.stats.silences += 1;
    }

    /// Close cycles whose bounded wait has passed and emit the status frame when due (at most
    /// one per call: after a late call the status clock restarts at `now`).
    pub fn handle_timeout(&mut self, now: Timestamp) {
        self.last_now = Some(self.last_now.map_or(now, |l| l.max(now)));
        while let Some((c, late)) = self.asm.pop_due(now, self.p.sample_period_ns) {
            if late {
                self.window.overrun = true;
            }
            self.close(now, &c);
        }
        if let Some(t) = self.next_status {
            if t <= now {
                self.emit_status(t);
                let next = Timestamp(t.0.saturating_add(self.p.status_period_ns));
                self.next_status = Some(if next <= now {
                    Timestamp(now.0.saturating_add(self.p.status_period_ns))
                } else {
                    next
                });
            }
        }
    }

    /// Handle one received frame at time `now` (its receive timestamp, in replay the log time).
    pub fn handle_frame(&mut self, now: Timestamp, tf: &TimedFrame) {
        match self.last_rx {
            Some(rx) if now < rx => self.stats.time_backward += 1,
            _ => self.last_rx = Some(now),
        }
        if self.next_status.is_none() {
            self.next_status = Some(Timestamp(now.0.saturating_add(self.p.status_period_ns)));
        }
        self.handle_timeout(now);
        match self.asm.receive(&self.p, now, tf, &mut self.stats.frames) {
            Received::Enable(on) => {
                if let Some(f) = self.force.as_mut() {
                    f.state.handle_enable(tf.time.0, on);
                }
            }
            Received::Sample { evicted } => {
                if let Some(c) = evicted {
                    self.close(now, &c);
                }
                // Close complete cycles, oldest first.
                while let Some(c) = self.asm.pop_complete(now) {
                    self.close(now, &c);
                }
            }
            Received::Dropped => {}
        }
    }

    /// Run a closed cycle: estimator, validity, force step; queue its output frames.
    fn close(&mut self, now: Timestamp, c: &ClosedCycle) {
        if c.lost > 0 {
            self.est.gap(c.lost);
            self.stats.cycle_gaps += 1;
        }
        let cycle_index = self.stats.cycles;
        self.stats.cycles += 1;
        if c.incomplete {
            self.stats.cycles_incomplete += 1;
        }
        self.window.stale_encoder |= c.missing_encoder;
        self.window.stale_accel |= c.missing_accel;
        self.window.invalid_encoder |= c.invalid_encoder;
        self.window.invalid_accel |= c.invalid_accel;
        let lat = now.saturating_sub(c.first_rx);
        self.hist.record(lat);
        self.window_worst_latency_ns = self.window_worst_latency_ns.max(lat);

        let n = self.p.joints;
        let health = c.health(&self.p.inputs, n);
        let mut out = self.est.step(&c.input);
        let nonfinite = restrict_validity(&mut out, &health, n);
        if nonfinite {
            self.est.reset();
            self.stats.estimator_resets += 1;
            self.window.estimator = true;
        }

        let counter = cycle_index as u8;
        let mut o = Out {
            queue: &mut self.queue,
            stats: &mut self.stats,
            faults: &mut self.window,
            iface: self.p.gateway_iface,
            now,
        };
        for (j, b) in self.p.estimates.iter().enumerate().take(n) {
            let sent = o.estimates(b, counter, &out.joints[j], nonfinite);
            self.last_joint_valid[j] = sent.hodo && sent.torque;
        }
        // Robust force and assist (Lichiardopol et al.), when enabled.
        let inputs_ok =
            health.all_encoders && out.joints.iter().take(n).all(|e| e.valid.hodo) && !nonfinite;
        let mut force_n = [0.0; 2];
        let mut force_valid = false;
        let (mut ndob_force_n, mut ndob_valid) = ([0.0; 2], false);
        let mut cmd = None;
        if let Some(f) = self.force.as_mut() {
            let input = ForceInput {
                estimates: &out,
                now_ns: now.0,
                inputs_ok,
            };
            let r = f.state.step_with_frames(&f.p, &input, self.est.frames());
            force_n = r.force_n;
            force_valid = r.force_valid;
            ndob_force_n = r.ndob_force_n;
            ndob_valid = r.ndob_force_valid;
            self.assist_active = r.assist.is_some_and(|a| a.active);
            self.assist_inhibited = r.assist.is_some_and(|a| a.inhibited());
            cmd = r.assist;
        }
        let gm_valid = out.gm_force_valid && !nonfinite;
        self.last_force_valid = o.force(
            &self.p.interaction_force,
            counter,
            [
                (force_n, force_valid),
                (out.gm_force_n, gm_valid),
                (ndob_force_n, ndob_valid),
            ],
        );
        if let (Some(a), Some(b)) = (cmd, self.p.assist_command.as_ref()) {
            let counter = self.assist_counter;
            self.assist_counter = self.assist_counter.wrapping_add(1);
            o.assist(b, counter, &a);
        }
    }

    fn emit_status(&mut self, t: Timestamp) {
        // Watchdog: a sensor whose last fresh sample is too old (or never seen) is stale.
        let (stale_encoder, stale_accel) = self.asm.stale(t, self.p.stale_timeout_ns);
        self.window.stale_encoder |= stale_encoder;
        self.window.stale_accel |= stale_accel;
        self.window.interface_down |= self.iface_down;
        let report = StatusReport {
            cycles: self.stats.cycles,
            faults: self.window,
            assist_inhibited: self.assist_inhibited,
            joint_valid: self.last_joint_valid,
            force_valid: self.last_force_valid,
            assist_active: self.assist_active,
            frames: self.stats.frames,
            worst_latency_us: (self.window_worst_latency_ns / 1_000).min(u64::from(u16::MAX)),
            cycles_incomplete: self.stats.cycles_incomplete,
            rx_overflow: self.stats.rx_overflow,
        };
        let counter = self.status_counter;
        self.status_counter = self.status_counter.wrapping_add(1);
        let mut o = Out {
            queue: &mut self.queue,
            stats: &mut self.stats,
            faults: &mut self.window,
            iface: self.p.gateway_iface,
            now: t,
        };
        o.status(&self.p.status, counter, &report);
        self.stats.status_frames += 1;
        self.window = Faults::default();
        // An interface still down carries into the next window: the status frames sent while
        // it is down are lost with it, and the first one after it is back must still say so.
        self.window.interface_down = self.iface_down;
        self.window_worst_latency_ns = 0;
    }
}

/// The validity rules of one cycle (crate doc, "Validity"): an estimate of the `n` joints stays
/// valid only if its inputs of this very cycle are present and valid (`h`). Returns whether a
/// valid output is not finite.
fn restrict_validity(out: &mut CycleOutput, h: &Health, n: usize) -> bool {
    let mut nonfinite = false;
    let mut acc_chain = true;
    for (j, e) in out.joints.iter_mut().enumerate().take(n) {
        acc_chain &= h.accel[j];
        let v = &mut e.valid;
        v.torque &= h.encoders[j];
        v.hodo &= h.all_encoders;
        v.sosml &= h.all_encoders;
        v.momentum &= h.all_encoders;
        v.ext_torque &= h.all_encoders;
        v.accelerometer &= h.all_encoders && acc_chain;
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
    out.gm_force_valid &= h.all_encoders;
    nonfinite |=
        out.gm_force_valid && !(out.gm_force_n[0].is_finite() && out.gm_force_n[1].is_finite());
    nonfinite
}
