//! The simulation engine of the rehabilitation robot (plant, scenarios, sensor models), used by
//! the `vcan-sim` program and, in-process, by `hodo-gateway demo` and the tests. It lives in the
//! library (not in the vcan-sim crate) because the gateway's own `demo` runs it in-process and
//! Cargo forbids a dependency cycle between the two packages. Like the core it is sans-IO:
//! time advances only through [`Simulator::step`].
//!
//! - [`plant`]: series-elastic planar chain, drive controller, RK4.
//! - [`sensors`]: Netzer VLX-60 and PCB 356A01 models, seeded random streams.
//! - [`scenario`]: built-in scenarios and TOML scenario files.
//! - [`engine`]: plant + inputs + sensors, one 1 kHz sample at a time (no frames).
//! - [`Simulator`]: the engine plus frames (through the DBC codec), bus timing and faults.
//!
//! ```no_run
//! use vcan_sim::{Scenario, Simulator};
//! let scenario = Scenario::builtin("case2")?;
//! let mut sim = Simulator::new(&scenario, 1)?;
//! let mut frames = Vec::with_capacity(64);
//! for _ in 0..1000 {
//!     frames.clear();
//!     let truth = sim.step(&mut frames); // frames of this sample, bus-time ordered
//!     # let _ = truth;
//! }
//! # Ok::<(), vcan_sim::SimError>(())
//! ```
//!
//! # Bus timing
//! Sample `k` is taken at `start + k·1 ms`. Its frames follow on the bus in the order motor
//! encoder, link encoder (joint 1, 2, 3), accelerometer 1, 2, 3, at
//! `latency + index·spacing + U(0, jitter)` after the sample instant (defaults 50, 40, 20 µs).
//! [`Simulator::step`] appends every frame whose bus time falls before the next sample
//! instant, sorted by time; late (faulted) frames come out in a later step. So the
//! concatenation of all steps' frames is time-ordered.
//!
//! # Faults (per frame, seeded, independent stream)
//! dropped; duplicated (second copy 5–25 µs later); late (1.5–5 ms); stuck (value frozen for
//! 10–100 samples while the counter runs); corrupted (one random payload bit flipped, or one
//! time in four the frame is one byte short); encoder error (Error = 1, Count = 0);
//! accelerometer overload (one axis at the rail with its Overload bit).

pub mod cli;
pub mod engine;
pub mod live;
pub mod operator;
pub mod plant;
pub mod scenario;
pub mod sensors;

use hodo_can::dbc::{Database, Message, SignalId};
use hodo_can::frame::{Frame, IfaceName, TimedFrame, Timestamp};
use engine::{Engine, SensorSample};
use scenario::ScenarioSpec;
use sensors::Stream;

/// Errors building a scenario or simulator.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SimError {
    /// No built-in scenario of that name.
    #[error("unknown scenario `{name}`; known: {known}")]
    UnknownScenario {
        /// Requested name.
        name: String,
        /// Comma-separated known names.
        known: String,
    },
    /// A scenario file is invalid.
    #[error("{origin}:{line}:{column}: {what}")]
    BadScenarioFile {
        /// File path.
        origin: String,
        /// 1-based line.
        line: usize,
        /// 1-based column.
        column: usize,
        /// What was expected.
        what: String,
    },
    /// The simulator could not be set up (invalid parameters, DBC catalogue missing a message).
    #[error("simulator setup: {0}")]
    Setup(String),
}

/// A named, documented, reproducible scenario.
#[derive(Debug, Clone, PartialEq)]
pub struct Scenario {
    /// Name (`case1`, `case2`, `disturbance`, `chirp`, `load`, …).
    pub name: String,
    /// One-line description.
    pub description: String,
    /// Every parameter (robot, plant, trajectory, inputs, sensors, faults).
    pub spec: ScenarioSpec,
}

impl Scenario {
    /// Built-in scenarios: `(name, one-line description)`.
    pub fn list() -> &'static [(&'static str, &'static str)] {
        scenario::BUILTIN
    }
    /// A built-in scenario by name.
    pub fn builtin(name: &str) -> Result<Self, SimError> {
        let spec = scenario::builtin_spec(name)
            .ok_or_else(|| SimError::UnknownScenario { name: name.to_string(), known: scenario::known_names() })?;
        Ok(Self::from_spec(spec))
    }
    /// A scenario described in TOML; `origin` names the file in errors.
    pub fn from_toml(text: &str, origin: &str) -> Result<Self, SimError> {
        Ok(Self::from_spec(scenario::parse_toml(text, origin)?))
    }
    /// A scenario from a spec (not validated until [`Simulator::new`]).
    pub fn from_spec(spec: ScenarioSpec) -> Self {
        Self { name: spec.name.clone(), description: spec.description.clone(), spec }
    }
    /// Number of joints of its robot.
    pub fn joints(&self) -> usize {
        scenario::robot_joints(self.spec.robot)
    }
    /// Default duration (s).
    pub fn duration_s(&self) -> f64 {
        self.spec.duration_s
    }
}

/// Ground truth of one 1 kHz sample (SI units; entries `≥ n` zero).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct TruthSample {
    /// Sample time (s since start).
    pub t_s: f64,
    /// Number of joints.
    pub joints: usize,
    /// Link angles (rad).
    pub q: [f64; 3],
    /// Link velocities (rad/s).
    pub dq: [f64; 3],
    /// Link accelerations (rad/s²).
    pub ddq: [f64; 3],
    /// Elastic joint torque (N·m).
    pub tau: [f64; 3],
    /// External joint torque (N·m).
    pub tau_ext: [f64; 3],
    /// External force at the end effector (N).
    pub force_n: [f64; 2],
    /// Load mass (kg).
    pub mass_kg: f64,
    /// The sample counter carried by this sample's sensor frames.
    pub counter: u8,
}

impl TruthSample {
    /// The truth CSV header for `n` joints:
    /// `t,q1..qn,dq1..dqn,ddq1..ddqn,tau1..taun,tau_ext1..tau_extn,fx,fy,mass`.
    pub fn csv_header(n: usize) -> String {
        let mut h = String::from("t");
        for name in ["q", "dq", "ddq", "tau", "tau_ext"] {
            for i in 1..=n {
                h.push_str(&format!(",{name}{i}"));
            }
        }
        h.push_str(",fx,fy,mass");
        h
    }
    /// One CSV row (full precision: shortest round-trip representation of each f64).
    pub fn write_csv_row<W: std::io::Write>(&self, out: &mut W) -> std::io::Result<()> {
        write!(out, "{}", self.t_s)?;
        let n = self.joints;
        for v in [&self.q, &self.dq, &self.ddq, &self.tau, &self.tau_ext] {
            for x in &v[..n] {
                write!(out, ",{x}")?;
            }
        }
        writeln!(out, ",{},{},{}", self.force_n[0], self.force_n[1], self.mass_kg)
    }
}

/// Options around a simulator: interfaces, epoch, assist.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SimOptions {
    /// Bus time of sample 0 (default 1700000000.000000 s, so logs are reproducible).
    pub start_time: Timestamp,
    /// Interface of the sensor frames (default `can0`).
    pub sensor_iface: IfaceName,
    /// Interface of the gateway bus: AssistCommand in, AssistEnable out (default `can1`).
    pub gateway_iface: IfaceName,
    /// Interface for truth frames (`dbc/truth.dbc`); `None`: no truth frames.
    pub truth_iface: Option<IfaceName>,
    /// Apply the gateway's AssistCommand torques to the motors.
    pub assist: bool,
    /// Send the operator's AssistEnable frame (Enable = 1) every sample.
    pub operator_enable: bool,
}

/// Default epoch of sample 0 (ns).
pub const DEFAULT_START_NS: u64 = 1_700_000_000_000_000_000;

impl Default for SimOptions {
    #[allow(clippy::expect_used)]
    fn default() -> Self {
        Self {
            start_time: Timestamp::from_nanos(DEFAULT_START_NS),
            sensor_iface: IfaceName::new("can0").expect("valid interface literal"),
            gateway_iface: IfaceName::new("can1").expect("valid interface literal"),
            truth_iface: None,
            assist: false,
            operator_enable: false,
        }
    }
}

/// Counts of what the simulator did (frames and injected faults).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct SimStats {
    /// Samples simulated.
    pub samples: u64,
    /// Sensor frames generated (before faults).
    pub sensor_frames: u64,
    /// Frames emitted (all interfaces, including duplicates).
    pub frames_out: u64,
    /// Dropped.
    pub dropped: u64,
    /// Duplicated.
    pub duplicated: u64,
    /// Delayed.
    pub late: u64,
    /// Stuck episodes started.
    pub stuck: u64,
    /// Corrupted.
    pub corrupted: u64,
    /// Encoder error flags injected.
    pub encoder_errors: u64,
    /// Accelerometer overloads (injected or from the rail).
    pub overloads: u64,
    /// Encoding errors (should stay 0).
    pub encode_errors: u64,
    /// AssistCommand frames accepted.
    pub assist_commands: u64,
    /// AssistCommand frames rejected (bad CRC or length).
    pub assist_rejected: u64,
}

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
struct Codec {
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
    m.signal(name).ok_or_else(|| SimError::Setup(format!("{}: message `{}` has no signal `{name}`", db.origin, m.name)))
}

impl Codec {
    fn new() -> Result<Self, SimError> {
        let dbs = Database::builtin().map_err(|e| SimError::Setup(e.to_string()))?;
        let pick = |suffix: &str| -> Result<Database, SimError> {
            dbs.iter()
                .find(|d| d.origin.ends_with(suffix))
                .cloned()
                .ok_or_else(|| SimError::Setup(format!("builtin DBC `{suffix}` missing")))
        };
        let (sensors, gateway, truth) = (pick("sensors.dbc")?, pick("gateway.dbc")?, pick("truth.dbc")?);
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
                axis: [sig(&sensors, m, "AxisX")?, sig(&sensors, m, "AxisY")?, sig(&sensors, m, "AxisZ")?],
                overload: [sig(&sensors, m, "OverloadX")?, sig(&sensors, m, "OverloadY")?, sig(&sensors, m, "OverloadZ")?],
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
            sig: [sig(&truth, m, "Fx")?, sig(&truth, m, "Fy")?, sig(&truth, m, "Mass")?],
            counter: sig(&truth, m, "Counter")?,
        };
        let (msg, m) = find(&gateway, "AssistCommand")?;
        let assist_cmd = AssistCmdMsg {
            msg,
            torque: [sig(&gateway, m, "Joint1Torque")?, sig(&gateway, m, "Joint2Torque")?, sig(&gateway, m, "Joint3Torque")?],
            active: sig(&gateway, m, "Active")?,
            crc: sig(&gateway, m, "Crc")?,
        };
        let (msg, m) = find(&gateway, "AssistEnable")?;
        let assist_enable = AssistEnableMsg { msg, enable: sig(&gateway, m, "Enable")?, counter: sig(&gateway, m, "Counter")? };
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
}

/// Most frames of one sample (6 encoders + 3 accelerometers, duplicates, truth, enable).
const MAX_SAMPLE_FRAMES: usize = 32;
/// Most delayed frames in flight.
const MAX_PENDING: usize = 64;
/// Sensor frame slots: 2 per joint encoder + 1 accelerometer per link.
const SLOTS: usize = 9;

#[derive(Debug, Clone, Copy, Default)]
struct Stuck {
    remaining: u32,
    count: u32,
    volts: [f64; 3],
}

/// The simulated robot with its sensors.
#[derive(Debug)]
pub struct Simulator {
    engine: Engine,
    codec: Codec,
    options: SimOptions,
    timing: Stream,
    faults_rng: Stream,
    pending: [Option<TimedFrame>; MAX_PENDING],
    stuck: [Stuck; SLOTS],
    last_truth: TruthSample,
    enable_counter: u8,
    /// Received AssistCommands not yet in effect (bus-time order) and the one in effect.
    assist_queue: [Option<AssistCmd>; MAX_QUEUED_CMDS],
    assist_current: Option<AssistCmd>,
    stats: SimStats,
}

/// A received AssistCommand.
#[derive(Debug, Clone, Copy, PartialEq)]
struct AssistCmd {
    time: Timestamp,
    torque: [f64; 3],
    active: bool,
}

/// Most AssistCommands waiting for their bus time.
const MAX_QUEUED_CMDS: usize = 8;

impl Simulator {
    /// A simulator for `scenario`, reproducible from `seed`.
    pub fn new(scenario: &Scenario, seed: u64) -> Result<Self, SimError> {
        Self::with_options(scenario, seed, SimOptions::default())
    }

    /// A simulator with explicit interfaces, epoch and assist options.
    pub fn with_options(scenario: &Scenario, seed: u64, options: SimOptions) -> Result<Self, SimError> {
        let engine = Engine::new(&scenario.spec, seed)?;
        Ok(Self {
            engine,
            codec: Codec::new()?,
            options,
            timing: Stream::new(seed, engine::streams::TIMING),
            faults_rng: Stream::new(seed, engine::streams::FAULTS),
            pending: [None; MAX_PENDING],
            stuck: [Stuck::default(); SLOTS],
            last_truth: TruthSample::default(),
            enable_counter: 0,
            assist_queue: [None; MAX_QUEUED_CMDS],
            assist_current: None,
            stats: SimStats::default(),
        })
    }

    /// Number of joints.
    pub fn joints(&self) -> usize {
        self.engine.joints()
    }
    /// The options.
    pub fn options(&self) -> &SimOptions {
        &self.options
    }
    /// The numerical engine (true state, calibrations).
    pub fn engine(&self) -> &Engine {
        &self.engine
    }
    /// What happened so far.
    pub fn stats(&self) -> SimStats {
        self.stats
    }
    /// The truth of the last sample.
    pub fn last_truth(&self) -> &TruthSample {
        &self.last_truth
    }

    /// Sample instant of sample `k`.
    fn sample_time(&self, k: u64) -> Timestamp {
        Timestamp::from_nanos(self.options.start_time.as_nanos().saturating_add(k.saturating_mul(1_000_000)))
    }

    /// Advance one 1 kHz sample. The sensor frames of this sample (with their bus times, after
    /// modelled latency, jitter and faults) are appended to `out`; returns the ground truth.
    ///
    /// The interval after the previous sample is integrated first, with the assist commands
    /// [`Simulator::handle_frame`] received meanwhile applied from their bus time on (at the
    /// internal step), as the drive applies a command when it arrives; then sample `k` is taken.
    pub fn step(&mut self, out: &mut Vec<TimedFrame>) -> TruthSample {
        let k = self.engine.sample_index();
        let t_k = self.sample_time(k);
        if k > 0 {
            let t_prev = self.sample_time(k - 1).as_nanos();
            let sub_ns = 1_000_000 / u64::from(self.engine.substeps().max(1));
            let (options, queue, current) = (&self.options, &mut self.assist_queue, &mut self.assist_current);
            self.engine.finish_interval(|j| {
                let t = Timestamp::from_nanos(t_prev + u64::from(j) * sub_ns);
                Self::advance_commands(queue, current, t);
                Self::applied(options, current, t)
            });
        }
        Self::advance_commands(&mut self.assist_queue, &mut self.assist_current, t_k);
        let (assist, applied) = Self::applied(&self.options, &self.assist_current, t_k);
        self.engine.assist_torque_nm = assist;
        self.engine.assist_active = applied;
        let n = self.engine.joints();
        let (truth, sample) = self.engine.take_sample();
        self.last_truth = truth;
        self.stats.samples += 1;

        let mut buf = [None::<TimedFrame>; MAX_SAMPLE_FRAMES];
        let mut used = 0usize;
        self.sensor_frames(&sample, t_k, &mut buf, &mut used);
        let ns = |us: f64| (us * 1e3).max(0.0) as u64;
        let sensors = &self.engine.spec().sensors;
        let after_sensors = ns(sensors.latency_us + (2 * n + n) as f64 * sensors.frame_spacing_us);
        if let Some(iface) = self.options.truth_iface {
            let t = Timestamp::from_nanos(t_k.as_nanos() + after_sensors);
            self.truth_frames(&truth, t, iface, &mut buf, &mut used);
        }
        if self.options.operator_enable {
            let t = Timestamp::from_nanos(t_k.as_nanos() + after_sensors + 20_000);
            self.enable_frame(t, &mut buf, &mut used);
        }
        // Merge with delayed frames that are now due; keep the rest pending.
        let next = self.sample_time(k + 1);
        for p in self.pending.iter_mut() {
            if let Some(f) = *p {
                if f.time < next && used < MAX_SAMPLE_FRAMES {
                    buf[used] = Some(f);
                    used += 1;
                    *p = None;
                }
            }
        }
        let mut emit = [None::<TimedFrame>; MAX_SAMPLE_FRAMES];
        let mut m = 0;
        for f in buf.iter().take(used).flatten() {
            if f.time >= next {
                if let Some(slot) = self.pending.iter_mut().find(|p| p.is_none()) {
                    *slot = Some(*f);
                }
            } else {
                emit[m] = Some(*f);
                m += 1;
            }
        }
        // Insertion sort by time (stable: equal times keep generation order).
        for i in 1..m {
            let mut j = i;
            while j > 0 && emit[j - 1].map(|f| f.time) > emit[j].map(|f| f.time) {
                emit.swap(j - 1, j);
                j -= 1;
            }
        }
        for f in emit.iter().take(m).flatten() {
            out.push(*f);
        }
        self.stats.frames_out += m as u64;
        truth
    }

    /// Make the queued commands with bus time `≤ t` current (in arrival order).
    fn advance_commands(queue: &mut [Option<AssistCmd>; MAX_QUEUED_CMDS], current: &mut Option<AssistCmd>, t: Timestamp) {
        for slot in queue.iter_mut() {
            match *slot {
                Some(c) if c.time <= t => {
                    *current = Some(c);
                    *slot = None;
                }
                Some(_) => break,
                None => {}
            }
        }
        // Keep the queue packed (oldest first).
        let mut w = 0;
        for r in 0..MAX_QUEUED_CMDS {
            if let Some(c) = queue[r] {
                queue[r] = None;
                queue[w] = Some(c);
                w += 1;
            }
        }
    }

    /// The motor torque the drive applies at `t` from the current command: commands older than
    /// 20 ms are ignored (the drive falls back to zero assist / its hold torque).
    fn applied(options: &SimOptions, current: &Option<AssistCmd>, t: Timestamp) -> (hodo_estimation::model::JointVector, bool) {
        let mut assist = hodo_estimation::model::JointVector::zeros();
        match current {
            Some(c) if options.assist && c.active && t.saturating_sub(c.time) <= 20_000_000 => {
                for i in 0..3 {
                    assist[i] = c.torque[i];
                }
                (assist, true)
            }
            _ => (assist, false),
        }
    }

    fn push(buf: &mut [Option<TimedFrame>; MAX_SAMPLE_FRAMES], used: &mut usize, f: TimedFrame) {
        if *used < MAX_SAMPLE_FRAMES {
            buf[*used] = Some(f);
            *used += 1;
        }
    }

    fn sensor_frames(&mut self, s: &SensorSample, t_k: Timestamp, buf: &mut [Option<TimedFrame>; MAX_SAMPLE_FRAMES], used: &mut usize) {
        let n = s.joints;
        let counter = (s.index % 256) as i64;
        let spec = self.engine.spec();
        let (lat, spacing, jitter) = (spec.sensors.latency_us, spec.sensors.frame_spacing_us, spec.sensors.jitter_us);
        let faults = spec.faults.clone();
        let iface = self.options.sensor_iface;
        let mut index = 0usize;
        for slot in 0..(3 * n) {
            let offset_us = lat + index as f64 * spacing + if jitter > 0.0 { self.timing.range(0.0, jitter) } else { 0.0 };
            index += 1;
            let time = Timestamp::from_nanos(t_k.as_nanos() + (offset_us * 1e3) as u64);
            self.stats.sensor_frames += 1;
            // Value faults first (stuck, encoder error, overload), then the frame is built.
            let st = &mut self.stuck[slot];
            let start_stuck = self.faults_rng.chance(faults.stuck);
            let frame = if slot < 2 * n {
                let joint = slot / 2;
                let motor = slot % 2 == 0;
                let mut count = if motor { s.motor_count[joint] } else { s.link_count[joint] };
                if st.remaining > 0 {
                    st.remaining -= 1;
                    count = st.count;
                } else if start_stuck {
                    st.remaining = 10 + self.faults_rng.below(91);
                    st.count = count;
                    self.stats.stuck += 1;
                }
                let mut error = 0;
                if self.faults_rng.chance(faults.encoder_error) {
                    error = 1;
                    count = 0;
                    self.stats.encoder_errors += 1;
                }
                let warn = s.encoder_warning[joint][usize::from(!motor)];
                let m = if motor { self.codec.motor[joint] } else { self.codec.link[joint] };
                let msg = &self.codec.sensors.messages[m.msg];
                let mut e = msg.encoder();
                let r = e
                    .set_raw(m.count, count as i64)
                    .and_then(|e| e.set_raw(m.error, error))
                    .and_then(|e| e.set_raw(m.warning, i64::from(warn)))
                    .and_then(|e| e.set_raw(m.counter, counter))
                    .map(|e| e.frame());
                r
            } else {
                let link = slot - 2 * n;
                let mut volts = s.accel_volts[link];
                let mut over = s.accel_overload[link];
                if st.remaining > 0 {
                    st.remaining -= 1;
                    volts = st.volts;
                } else if start_stuck {
                    st.remaining = 10 + self.faults_rng.below(91);
                    st.volts = volts;
                    self.stats.stuck += 1;
                }
                if self.faults_rng.chance(faults.overload) {
                    let ax = self.faults_rng.below(3) as usize;
                    volts[ax] = engine::ACCEL_RAIL_V.copysign(if volts[ax] == 0.0 { 1.0 } else { volts[ax] });
                    over[ax] = true;
                }
                if over.iter().any(|&o| o) {
                    self.stats.overloads += 1;
                }
                let a = self.codec.accel[link];
                let msg = &self.codec.sensors.messages[a.msg];
                let mut e = msg.encoder();
                let mut r = Ok(&mut e);
                for ax in 0..3 {
                    r = r.and_then(|e| e.set(a.axis[ax], volts[ax].clamp(-engine::ACCEL_RAIL_V, engine::ACCEL_RAIL_V)));
                    r = r.and_then(|e| e.set_raw(a.overload[ax], i64::from(over[ax])));
                }
                r.and_then(|e| e.set_raw(a.fault, 0)).and_then(|e| e.set_raw(a.counter, counter)).map(|e| e.frame())
            };
            let Ok(mut frame) = frame else {
                self.stats.encode_errors += 1;
                continue;
            };
            // Frame faults.
            if self.faults_rng.chance(faults.drop) {
                self.stats.dropped += 1;
                continue;
            }
            if self.faults_rng.chance(faults.corrupt) {
                frame = self.corrupt(frame);
                self.stats.corrupted += 1;
            }
            let mut tf = TimedFrame { time, iface, frame };
            if self.faults_rng.chance(faults.late) {
                let delay_ns = (self.faults_rng.range(1.5, 5.0) * 1e6) as u64;
                tf.time = Timestamp::from_nanos(time.as_nanos() + delay_ns);
                self.stats.late += 1;
            }
            Self::push(buf, used, tf);
            if self.faults_rng.chance(faults.duplicate) {
                let d = (self.faults_rng.range(5.0, 25.0) * 1e3) as u64;
                Self::push(buf, used, TimedFrame { time: Timestamp::from_nanos(tf.time.as_nanos() + d), ..tf });
                self.stats.duplicated += 1;
            }
        }
    }

    fn corrupt(&mut self, frame: Frame) -> Frame {
        let data = frame.data();
        let mut bytes = [0u8; hodo_can::frame::MAX_DATA_LEN];
        bytes[..data.len()].copy_from_slice(data);
        let len = data.len();
        if len == 0 {
            return frame;
        }
        let truncate = self.faults_rng.below(4) == 0;
        let new_len = if truncate { len - 1 } else { len };
        if !truncate {
            let bit = self.faults_rng.below((len * 8) as u32) as usize;
            bytes[bit / 8] ^= 1 << (bit % 8);
        }
        let rebuilt = if frame.is_fd() {
            Frame::fd(frame.id(), &bytes[..new_len], frame.flags())
        } else {
            Frame::classic(frame.id(), &bytes[..new_len])
        };
        rebuilt.unwrap_or(frame)
    }

    fn truth_frames(&mut self, t: &TruthSample, time: Timestamp, iface: IfaceName, buf: &mut [Option<TimedFrame>; MAX_SAMPLE_FRAMES], used: &mut usize) {
        let counter = i64::from(t.counter);
        for j in 0..t.joints {
            let m = self.codec.truth_joint[j];
            let msg = &self.codec.truth.messages[m.msg];
            let mut e = msg.encoder();
            let vals = [t.q[j], t.dq[j], t.ddq[j], t.tau[j], t.tau_ext[j]];
            let mut r = Ok(&mut e);
            for (s, v) in m.sig.iter().zip(vals) {
                r = r.and_then(|e| e.set(*s, v));
            }
            match r.and_then(|e| e.set_raw(m.counter, counter)).map(|e| e.frame()) {
                Ok(frame) => Self::push(buf, used, TimedFrame { time: Timestamp::from_nanos(time.as_nanos() + j as u64 * 30_000), iface, frame }),
                Err(_) => self.stats.encode_errors += 1,
            }
        }
        let m = self.codec.truth_end;
        let msg = &self.codec.truth.messages[m.msg];
        let mut e = msg.encoder();
        let r = e
            .set(m.sig[0], t.force_n[0])
            .and_then(|e| e.set(m.sig[1], t.force_n[1]))
            .and_then(|e| e.set(m.sig[2], t.mass_kg))
            .and_then(|e| e.set_raw(m.counter, counter))
            .map(|e| e.frame());
        match r {
            Ok(frame) => Self::push(buf, used, TimedFrame { time: Timestamp::from_nanos(time.as_nanos() + 3 * 30_000), iface, frame }),
            Err(_) => self.stats.encode_errors += 1,
        }
    }

    fn enable_frame(&mut self, time: Timestamp, buf: &mut [Option<TimedFrame>; MAX_SAMPLE_FRAMES], used: &mut usize) {
        let m = self.codec.assist_enable;
        let msg = &self.codec.gateway.messages[m.msg];
        let mut e = msg.encoder();
        let r = e.set_raw(m.enable, 1).and_then(|e| e.set_raw(m.counter, i64::from(self.enable_counter))).map(|e| e.frame());
        self.enable_counter = self.enable_counter.wrapping_add(1);
        match r {
            Ok(frame) => Self::push(buf, used, TimedFrame { time, iface: self.options.gateway_iface, frame }),
            Err(_) => self.stats.encode_errors += 1,
        }
    }

    /// Feed a frame from the bus (the gateway's assist commands, the operator enable).
    /// AssistCommand frames with a bad length or CRC are ignored (counted in [`SimStats`]).
    pub fn handle_frame(&mut self, frame: &TimedFrame) {
        let m = self.codec.assist_cmd;
        let msg = &self.codec.gateway.messages[m.msg];
        if frame.frame.id() != msg.id {
            return;
        }
        let data = frame.frame.data();
        let crc_ok = data.len() == msg.len
            && msg.decode_raw(&frame.frame, m.crc).ok().flatten()
                == Some(i64::from(hodo_can::dbc::crc::crc8_j1850(&data[..msg.len - 1])));
        if !crc_ok {
            self.stats.assist_rejected += 1;
            return;
        }
        let mut torque = [0.0; 3];
        for (t, s) in torque.iter_mut().zip(m.torque) {
            *t = msg.decode_signal(&frame.frame, s).ok().flatten().filter(|v| v.is_finite()).unwrap_or(0.0);
        }
        let active = msg.decode_raw(&frame.frame, m.active).ok().flatten() == Some(1);
        let cmd = AssistCmd { time: frame.time, torque: if active { torque } else { [0.0; 3] }, active };
        // Queued in bus-time order; a full queue drops its oldest entry.
        let q = &mut self.assist_queue;
        if q[MAX_QUEUED_CMDS - 1].is_some() {
            if let Some(c) = q[0] {
                self.assist_current = Some(c);
            }
            q.rotate_left(1);
            q[MAX_QUEUED_CMDS - 1] = None;
        }
        let mut pos = q.iter().position(|c| c.is_none()).unwrap_or(MAX_QUEUED_CMDS - 1);
        while pos > 0 && q[pos - 1].is_some_and(|c| c.time > cmd.time) {
            q[pos] = q[pos - 1];
            pos -= 1;
        }
        q[pos] = Some(cmd);
        self.stats.assist_commands += 1;
    }

    /// Simulated time of the next sample.
    pub fn now(&self) -> Timestamp {
        self.sample_time(self.engine.sample_index())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use hodo_can::dbc::Database;
    use core::f64::consts::TAU;

    fn db(name: &str) -> Database {
        let all = Database::builtin().expect("builtin dbc");
        all.into_iter().find(|d| d.origin.ends_with(name)).expect("dbc present")
    }

    fn decode(db: &Database, f: &Frame, sig: &str) -> f64 {
        let m = db.message_by_id(f.id()).expect("known id");
        let s = m.signal(sig).expect("signal");
        m.decode_signal(f, s).expect("decodes").expect("present")
    }

    fn run(s: &Scenario, seed: u64, samples: usize) -> (Vec<TruthSample>, Vec<Vec<TimedFrame>>) {
        let mut sim = Simulator::new(s, seed).expect("sim");
        let mut truth = Vec::new();
        let mut frames = Vec::new();
        for _ in 0..samples {
            let mut out = Vec::new();
            truth.push(sim.step(&mut out));
            frames.push(out);
        }
        (truth, frames)
    }

    /// Angle an ideal gateway reads from a count, with the SENSORS.md calibration (written out
    /// here independently of the simulator's tables), unwrapped near `near`.
    fn angle(count: f64, offset: f64, dir: f64, near: f64) -> f64 {
        let res = 262_144.0;
        let a = ((count - offset) * dir).rem_euclid(res) / res * TAU;
        a + ((near - a) / TAU).round() * TAU
    }

    #[test]
    fn frames_decode_to_the_truth() {
        let sensors = db("sensors.dbc");
        let s = Scenario::builtin("case2").expect("case2");
        let (truth, frames) = run(&s, 11, 2000);
        let motor_off = [1200.0, 250_000.0, 77_777.0];
        let link_off = [4000.0, 131_072.0, 9000.0];
        let motor_dir = [1.0, -1.0, 1.0];
        let ks = [800.0, 600.0, 300.0];
        let quantum = TAU / 262_144.0;
        let noise_bound = 6.0 * 2.618e-5 * 0.5f64.sqrt();
        let mut checked = 0;
        for (tr, fs) in truth.iter().zip(&frames) {
            assert_eq!(fs.len(), 9, "9 sensor frames per sample without faults");
            assert!(fs.windows(2).all(|w| w[0].time <= w[1].time));
            let t_k = DEFAULT_START_NS + (tr.t_s * 1e9).round() as u64;
            for f in fs {
                assert_eq!(f.iface.as_str(), "can0");
                assert!(f.time.as_nanos() > t_k && f.time.as_nanos() < t_k + 1_000_000);
                assert_eq!(decode(&sensors, &f.frame, "Counter") as u8, tr.counter);
                assert!(f.frame.is_fd());
            }
            for j in 0..3 {
                let m = sensors.message_by_name(&format!("Joint{}_MotorEncoder", j + 1)).expect("msg");
                let l = sensors.message_by_name(&format!("Joint{}_LinkEncoder", j + 1)).expect("msg");
                let fm = fs.iter().find(|f| f.frame.id() == m.id).expect("motor frame");
                let fl = fs.iter().find(|f| f.frame.id() == l.id).expect("link frame");
                let q = angle(decode(&sensors, &fl.frame, "Count"), link_off[j], 1.0, tr.q[j]);
                assert!((q - tr.q[j]).abs() <= quantum / 2.0 + noise_bound, "joint {j}: q {q} vs {}", tr.q[j]);
                let theta = angle(decode(&sensors, &fm.frame, "Count"), motor_off[j], motor_dir[j], tr.q[j]);
                let tau = ks[j] * (theta - q);
                assert!((tau - tr.tau[j]).abs() <= ks[j] * (quantum + 2.0 * noise_bound), "joint {j}: τ {tau} vs {}", tr.tau[j]);
                assert_eq!(decode(&sensors, &fm.frame, "Error"), 0.0);
                checked += 1;
            }
        }
        assert_eq!(checked, 6000);
    }

    #[test]
    fn accelerometer_frames_carry_the_modelled_volts() {
        let sensors = db("sensors.dbc");
        let s = Scenario::builtin("case1").expect("case1");
        let mut sim = Simulator::new(&s, 2).expect("sim");
        let mut engine = Engine::new(&s.spec, 2).expect("engine");
        let msg = sensors.message_by_name("Joint2_Accelerometer").expect("msg");
        for _ in 0..3000 {
            let mut out = Vec::new();
            sim.step(&mut out);
            let (_, sample) = engine.step_sample();
            let f = out.iter().find(|f| f.frame.id() == msg.id).expect("frame");
            for (ax, name) in ["AxisX", "AxisY", "AxisZ"].iter().enumerate() {
                let v = decode(&sensors, &f.frame, name);
                assert!((v - sample.accel_volts[1][ax]).abs() <= 0.0001 + 1e-12, "{v} vs {}", sample.accel_volts[1][ax]);
            }
        }
    }

    #[test]
    fn same_seed_same_frames_different_seed_different() {
        let s = Scenario::builtin("case2-faults").expect("s");
        let (t1, f1) = run(&s, 5, 1500);
        let (t2, f2) = run(&s, 5, 1500);
        let (_, f3) = run(&s, 6, 1500);
        assert_eq!(t1, t2);
        assert_eq!(f1, f2);
        assert_ne!(f1, f3);
    }

    #[test]
    fn fault_rates_roughly_as_configured() {
        let mut s = Scenario::builtin("case1").expect("s");
        let p = 0.01;
        s.spec.faults = scenario::FaultSpec { drop: p, duplicate: p, late: p, stuck: 0.002, corrupt: p, encoder_error: p, overload: p };
        let mut sim = Simulator::new(&s, 3).expect("sim");
        let mut all = Vec::new();
        for _ in 0..4000 {
            sim.step(&mut all);
        }
        let st = sim.stats();
        let n = st.sensor_frames as f64;
        assert_eq!(st.sensor_frames, 36_000);
        let within = |count: u64, expect: f64| {
            let sigma = expect.sqrt();
            (count as f64 - expect).abs() < 4.0 * sigma + 1.0
        };
        assert!(within(st.dropped, p * n), "dropped {}", st.dropped);
        let kept = n - st.dropped as f64;
        assert!(within(st.duplicated, p * kept), "dup {}", st.duplicated);
        assert!(within(st.late, p * kept), "late {}", st.late);
        assert!(within(st.corrupted, p * kept), "corrupt {}", st.corrupted);
        assert!(within(st.encoder_errors, p * 24_000.0), "enc err {}", st.encoder_errors);
        assert!(within(st.overloads, p * 12_000.0), "overload {}", st.overloads);
        assert!(st.stuck > 20 && st.stuck < 80, "stuck {}", st.stuck);
        // The log stays time-ordered with late frames, and every frame count adds up.
        assert!(all.windows(2).all(|w| w[0].time <= w[1].time));
        let pending = st.sensor_frames - st.dropped + st.duplicated - all.len() as u64;
        assert!(pending < 64, "frames still in flight: {pending}");
        // Encoder error frames decode with Error = 1.
        let sensors = db("sensors.dbc");
        let errors = all
            .iter()
            .filter(|f| {
                let m = sensors.message_by_id(f.frame.id()).expect("id");
                m.name.contains("Encoder")
                    && m.signal("Error").and_then(|s| m.decode_raw(&f.frame, s).ok().flatten()) == Some(1)
            })
            .count();
        assert!(errors as f64 > 0.5 * p * 24_000.0, "{errors}");
    }

    #[test]
    fn faults_are_off_in_the_named_scenarios() {
        for (name, _) in Scenario::list() {
            let s = Scenario::builtin(name).expect("s");
            assert_eq!(s.spec.faults.any(), *name == "case2-faults", "{name}");
        }
    }

    #[test]
    fn truth_frames_and_operator_enable() {
        let truth_db = db("truth.dbc");
        let gw = db("gateway.dbc");
        let s = Scenario::builtin("load").expect("load");
        let opts = SimOptions {
            truth_iface: IfaceName::new("vcan9"),
            operator_enable: true,
            ..SimOptions::default()
        };
        let mut sim = Simulator::with_options(&s, 1, opts).expect("sim");
        for k in 0..300u32 {
            let mut out = Vec::new();
            let tr = sim.step(&mut out);
            // 2-link arm: 4 sensor frames + 2 truth joints + end effector + enable.
            assert_eq!(out.len(), 2 * 3 + 2 + 1 + 1);
            let ee = truth_db.message_by_name("Truth_EndEffector").expect("m");
            let f = out.iter().find(|f| f.frame.id() == ee.id).expect("truth frame");
            assert_eq!(f.iface.as_str(), "vcan9");
            assert!((decode(&truth_db, &f.frame, "Mass") - tr.mass_kg).abs() < 1e-5 * tr.mass_kg);
            assert!((decode(&truth_db, &f.frame, "Fx") - tr.force_n[0]).abs() < 1e-5);
            let j1 = truth_db.message_by_name("Truth_Joint1").expect("m");
            let f = out.iter().find(|f| f.frame.id() == j1.id).expect("truth frame");
            assert!((decode(&truth_db, &f.frame, "Q") - tr.q[0]).abs() < 1e-6);
            let en = gw.message_by_name("AssistEnable").expect("m");
            let f = out.iter().find(|f| f.frame.id() == en.id).expect("enable frame");
            assert_eq!(f.iface.as_str(), "can1");
            assert_eq!(decode(&gw, &f.frame, "Enable"), 1.0);
            assert_eq!(decode(&gw, &f.frame, "Counter") as u32, k % 256);
        }
    }

    fn assist_frame(gw: &Database, torque2: f64, active: bool, good_crc: bool) -> Frame {
        let m = gw.message_by_name("AssistCommand").expect("m");
        let mut e = m.encoder();
        e.set(m.signal("Joint2Torque").expect("s"), torque2).expect("set");
        e.set_raw(m.signal("Active").expect("s"), i64::from(active)).expect("set");
        let crc = hodo_can::dbc::crc::crc8_j1850(&e.payload()[..15]) ^ u8::from(!good_crc);
        e.set_raw(m.signal("Crc").expect("s"), i64::from(crc)).expect("set");
        e.frame()
    }

    #[test]
    fn assist_commands_move_the_robot_only_when_enabled() {
        let gw = db("gateway.dbc");
        let s = Scenario::builtin("case1").expect("s");
        let run_with = |assist: bool, good_crc: bool| {
            let opts = SimOptions { assist, ..SimOptions::default() };
            let mut sim = Simulator::with_options(&s, 1, opts).expect("sim");
            let mut last = TruthSample::default();
            for _ in 0..500 {
                let f = TimedFrame { time: sim.now(), iface: opts.gateway_iface, frame: assist_frame(&gw, 5.0, true, good_crc) };
                sim.handle_frame(&f);
                let mut out = Vec::new();
                last = sim.step(&mut out);
            }
            (last, sim.stats())
        };
        let (base, _) = run_with(false, true);
        let (pushed, st) = run_with(true, true);
        let (rejected, st_bad) = run_with(true, false);
        assert_eq!(st.assist_commands, 500);
        assert_eq!(st_bad.assist_rejected, 500);
        // +5 N·m on joint 2's motor: the link-loop stiffness (≈ 0.1 kg·m² · (2π·3)²) yields
        // a positive deviation of a few hundredths of a radian.
        assert!(pushed.q[1] - base.q[1] > 0.01, "{} vs {}", pushed.q[1], base.q[1]);
        assert_eq!(rejected.q, base.q);
    }

    #[test]
    fn now_advances_by_one_millisecond() {
        let s = Scenario::builtin("chirp").expect("s");
        let mut sim = Simulator::new(&s, 1).expect("sim");
        assert_eq!(sim.now().as_nanos(), DEFAULT_START_NS);
        let mut out = Vec::new();
        for _ in 0..3 {
            sim.step(&mut out);
        }
        assert_eq!(sim.now().as_nanos(), DEFAULT_START_NS + 3_000_000);
        assert_eq!(out.len(), 9, "single joint: 3 frames per sample");
    }

    #[test]
    fn truth_csv_header() {
        assert_eq!(
            TruthSample::csv_header(3),
            "t,q1,q2,q3,dq1,dq2,dq3,ddq1,ddq2,ddq3,tau1,tau2,tau3,tau_ext1,tau_ext2,tau_ext3,fx,fy,mass"
        );
        assert_eq!(TruthSample::csv_header(1), "t,q1,dq1,ddq1,tau1,tau_ext1,fx,fy,mass");
    }

    #[test]
    fn unknown_scenario_lists_known() {
        match Scenario::builtin("case9") {
            Err(SimError::UnknownScenario { known, .. }) => {
                for (n, _) in Scenario::list() {
                    assert!(known.contains(n));
                }
            }
            other => panic!("{other:?}"),
        }
    }
}
