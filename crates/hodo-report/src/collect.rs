//! From frames to a [`Recording`]: one row per 1 kHz sample, per joint the link encoder count
//! and every estimate signal with its validity, plus truth and force.
//!
//! # Sample index
//! Every sensor frame carries the sample's 8-bit `Counter`. The first sensor frame's counter is
//! sample index `c₀` (so a `vcan-sim` log, whose first sample has counter 0, numbers its samples
//! as the simulator does and rows of its truth CSV line up: row n = sample n). A later sensor
//! frame with counter `c` at time `t` is the sample `s` with `s ≡ c (mod 256)` nearest to
//! `newest + (t − t_newest)/period`, where `newest` is the newest sample seen and `t_newest` the
//! time of its first frame: so silences of any length and frames reordered across two samples
//! are placed right, as long as the sensor clock and the log clock agree within 128 periods.
//!
//! # Gateway frames
//! The `Joint*_Estimates` frames carry the gateway's own cycle counter, not the sample's, and
//! the gateway sends them when the sample's cycle closes, after its sensor frames. An estimate
//! frame of joint j is therefore the estimate of the oldest sample after the one that joint's
//! previous estimate frame went to that had a sensor frame in the log, at most the newest sample
//! seen. A frame that finds no such sample (two frames for one sample) is counted in
//! [`Recording::unplaced_estimate_frames`] and dropped. `InteractionForce` is placed the same way.
//! Truth frames (`dbc/truth.dbc`) carry the sample's counter and are placed like sensor frames,
//! without moving the newest sample.
//!
//! # Estimate signals
//! Every signal of a joint's estimates message whose name contains `Accel` and does not end in
//! `Valid` is an acceleration estimate ([`is_accel_estimate`]); its validity flag is given by [`VALID_FLAGS`], else by the rule `<X>Accel…` →
//! `<X>Valid`; a signal whose flag is not in the message is valid whenever its frame is there.
//! So an estimate added to the DBC appears in the report without a code change.

use hodo_can::dbc::{Database, Message, SignalId};
use hodo_can::frame::{CanId, Frame, Timestamp};

/// Validity flag of each known acceleration estimate (signal name → flag name). Names not
/// listed follow [`valid_flag_name`]'s rule.
pub const VALID_FLAGS: &[(&str, &str)] = &[
    ("HodoAccel", "HodoValid"),
    ("HodoAccelRaw", "HodoValid"),
    ("SosmlAccel", "SosmlValid"),
    ("MomentumAccel", "MomentumValid"),
    ("AccelerometerAccel", "AccelerometerValid"),
    ("FusedAccel", "FusedValid"),
];

/// The validity flag of the estimate signal `name`: [`VALID_FLAGS`], else the part before the
/// last `Accel` followed by `Valid` (`FooAccelRaw` → `FooValid`).
pub fn valid_flag_name(name: &str) -> String {
    if let Some((_, f)) = VALID_FLAGS.iter().find(|(s, _)| *s == name) {
        return (*f).to_string();
    }
    match name.rfind("Accel") {
        Some(i) => format!("{}Valid", &name[..i]),
        None => format!("{name}Valid"),
    }
}

/// Whether a signal of an estimates message is an acceleration estimate: its name contains
/// `Accel` and it is not a flag (`…Valid`).
pub fn is_accel_estimate(name: &str) -> bool {
    name.contains("Accel") && !name.ends_with("Valid")
}

/// State of one sample of one column.
pub const MISSING: u8 = 0;
/// The frame was there but the value is flagged invalid (or not finite).
pub const INVALID: u8 = 1;
/// A valid value.
pub const VALID: u8 = 2;

/// One signal over the samples: its value (f32, as on the bus) and state.
#[derive(Debug, Clone, Default)]
pub struct Column {
    /// Signal name (`HodoAccel`).
    pub name: String,
    /// Name of its validity flag, when the message has it.
    pub valid_flag: Option<String>,
    /// Value per sample (0 when not [`VALID`]).
    pub values: Vec<f32>,
    /// [`MISSING`], [`INVALID`] or [`VALID`] per sample.
    pub state: Vec<u8>,
}

impl Column {
    fn new(name: &str, valid_flag: Option<String>) -> Self {
        Self {
            name: name.to_string(),
            valid_flag,
            ..Self::default()
        }
    }
    fn grow(&mut self, len: usize) {
        self.values.resize(len, 0.0);
        self.state.resize(len, MISSING);
    }
    fn set(&mut self, i: usize, v: f64, valid: bool) {
        if valid && v.is_finite() {
            self.values[i] = v as f32;
            self.state[i] = VALID;
        } else {
            self.values[i] = 0.0;
            self.state[i] = INVALID;
        }
    }
    /// The value at `i` when valid.
    pub fn get(&self, i: usize) -> Option<f64> {
        (self.state[i] == VALID).then(|| f64::from(self.values[i]))
    }
}

/// Link encoder reading of one sample: `u32::MAX` = no frame; bit 31 set = error flag.
pub const NO_COUNT: u32 = u32::MAX;
/// Error flag bit in [`JointSeries::link_count`].
pub const COUNT_ERROR: u32 = 1 << 31;

/// One joint's columns.
#[derive(Debug, Clone, Default)]
pub struct JointSeries {
    /// Link encoder count per sample ([`NO_COUNT`], or the count with [`COUNT_ERROR`] set when
    /// the frame's error flag is).
    pub link_count: Vec<u32>,
    /// Acceleration estimates, in DBC order.
    pub estimates: Vec<Column>,
    /// Elastic torque (N·m).
    pub torque: Column,
    /// External torque (N·m).
    pub ext_torque: Column,
    /// True joint acceleration (rad/s²), NaN where absent; the three truth columns are empty
    /// when the recording has no truth.
    pub truth_ddq: Vec<f64>,
    /// True elastic torque (N·m), NaN where absent.
    pub truth_tau: Vec<f64>,
    /// True external torque (N·m), NaN where absent.
    pub truth_tau_ext: Vec<f64>,
    /// True link angle (rad), NaN where absent; empty unless the truth CSV gave it.
    pub truth_q: Vec<f64>,
}

impl JointSeries {
    /// Truth columns of `len` rows (they stay empty until truth arrives).
    fn grow_truth(&mut self, len: usize) {
        self.truth_ddq.resize(len, f64::NAN);
        self.truth_tau.resize(len, f64::NAN);
        self.truth_tau_ext.resize(len, f64::NAN);
    }
}

impl ForceSeries {
    fn grow_truth(&mut self, len: usize) {
        self.truth_fx.resize(len, f64::NAN);
        self.truth_fy.resize(len, f64::NAN);
    }
}

/// The force estimates and truth.
#[derive(Debug, Clone, Default)]
pub struct ForceSeries {
    /// Estimates as (name, x column, y column), in [`FORCE_SIGNALS`] order, those present.
    pub estimates: Vec<(String, Column, Column)>,
    /// True force x (N), NaN where absent (empty without truth).
    pub truth_fx: Vec<f64>,
    /// True force y (N), NaN where absent.
    pub truth_fy: Vec<f64>,
}

/// Force estimates of the interaction-force message: (name, x signal, y signal, validity flag).
pub const FORCE_SIGNALS: &[(&str, &str, &str, &str)] = &[
    ("robust", "Fx", "Fy", "ForceValid"),
    ("gm", "GmFx", "GmFy", "GmForceValid"),
    ("ndob", "NdobFx", "NdobFy", "NdobForceValid"),
];

/// How a session began.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case", tag = "kind")]
pub enum SessionStart {
    /// The first sensor frame.
    First,
    /// After a silence longer than `cycle.max_silence_ms` (ns).
    Silence {
        /// The silence (ns).
        gap_ns: u64,
    },
    /// The time went backward, out of every earlier session, by this much (ns).
    Backward {
        /// How far back from the previous sensor frame (ns).
        by_ns: u64,
    },
}

/// One session: sensor frames without a silence longer than `cycle.max_silence_ms` between them
/// (module doc).
#[derive(Debug, Clone, PartialEq, Eq, serde::Serialize)]
pub struct SessionInfo {
    /// Log time of its first sensor frame (ns).
    pub start_ns: u64,
    /// Sample index of its first sensor frame.
    pub start_sample: i64,
    /// How it began.
    pub start: SessionStart,
    /// Its newest sample.
    #[serde(skip)]
    pub newest: (i64, Timestamp),
    /// Latest log time of its sensor frames.
    #[serde(skip)]
    pub last_time: Timestamp,
    /// Sensor frames placed in it.
    pub sensor_frames: u64,
}

/// Everything the report reads from the logs: one row per sample that has a sensor frame, in
/// the order of the sample index (after [`Collector::finish`]).
#[derive(Debug, Clone, Default)]
pub struct Recording {
    /// The smallest sample index (time origin: "seconds since the first sample").
    pub first_index: i64,
    /// Sample period (ns).
    pub period_ns: u64,
    /// Time of the first sensor frame.
    pub first_time: Option<Timestamp>,
    /// Sample index of every row (increasing).
    pub sample: Vec<i64>,
    /// Session of every row ([`Recording::sessions`]).
    pub session: Vec<u32>,
    /// Two different frames of one sensor were read for the row's sample.
    pub conflict: Vec<bool>,
    /// Per configured joint.
    pub joints: Vec<JointSeries>,
    /// Interaction force.
    pub force: ForceSeries,
    /// The sessions, in the order they began.
    pub sessions: Vec<SessionInfo>,
    /// Sensor frames of the configured joints read.
    pub sensor_frames: u64,
    /// Link encoder message of every joint (config order).
    pub link_encoders: Vec<String>,
    /// Per joint and sensor message of the config (config order): frames read.
    pub sensor_counts: Vec<Vec<(String, u64)>>,
    /// Sensor frames identical to one already read for their sample (ignored).
    pub duplicate_frames: u64,
    /// Sensor frames that differ from the frame of the same sensor already read for their
    /// sample (their sample is excluded).
    pub conflicting_frames: u64,
    /// Sensor frames earlier than the sensor frame before them by more than one sample period
    /// (the time goes backward; frames of one sample may come in any order).
    pub backward_frames: u64,
    /// The first such step back: (log time of the frame, how far back in ns).
    pub first_backward: Option<(Timestamp, u64)>,
    /// Estimate frames read.
    pub estimate_frames: u64,
    /// Truth frames read.
    pub truth_frames: u64,
    /// Estimate / force frames that found no sample to go to.
    pub unplaced_estimate_frames: u64,
    /// Frames placed more than [`MAX_BACK`] samples before their session's newest (dropped).
    pub too_old_frames: u64,
}

/// Frames older than this many samples before the newest are dropped.
pub const MAX_BACK: i64 = 128;

impl Recording {
    /// Number of rows.
    pub fn len(&self) -> usize {
        self.sample.len()
    }
    /// No rows.
    pub fn is_empty(&self) -> bool {
        self.sample.is_empty()
    }
    /// The row of sample index `s`, if it has one.
    pub fn row_of_sample(&self, s: i64) -> Option<usize> {
        self.sample.binary_search(&s).ok()
    }
    /// Seconds since the first sample of row `r` (`r == len()`: one period after the last).
    pub fn time_s(&self, r: usize) -> f64 {
        let per = self.period_ns as f64 * 1e-9;
        match self.sample.get(r) {
            Some(s) => (s - self.first_index) as f64 * per,
            None => self
                .sample
                .last()
                .map_or(0.0, |s| (s - self.first_index + 1) as f64 * per),
        }
    }
    /// The first row at or after `t_s` seconds since the first sample.
    pub fn row_at_time(&self, t_s: f64) -> usize {
        let per = self.period_ns as f64 * 1e-9;
        let k = (t_s / per - 1e-9).ceil();
        let s = if k.is_finite() {
            self.first_index.saturating_add(k.clamp(-9e18, 9e18) as i64)
        } else {
            i64::MAX
        };
        self.sample.partition_point(|&x| x < s)
    }
    /// Rows `r - 1` and `r` are consecutive samples of one session.
    pub fn follows(&self, r: usize) -> bool {
        r > 0 && self.sample[r] == self.sample[r - 1] + 1 && self.session[r] == self.session[r - 1]
    }
    /// Samples without any sensor frame between rows `r - 1` and `r` of one session (0 across
    /// sessions: a silence is not counted as missing samples).
    pub fn gap_before(&self, r: usize) -> usize {
        if r == 0 || self.session[r] != self.session[r - 1] {
            return 0;
        }
        usize::try_from(self.sample[r] - self.sample[r - 1] - 1).unwrap_or(0)
    }
    /// Add truth from the `vcan-sim` CSV: `r` is sample `n`'s (per joint ddq, tau, tau_ext;
    /// fx, fy); a sample without a row is ignored. Returns whether it had a row.
    pub fn set_truth_row(&mut self, n: i64, r: &TruthRow) -> bool {
        let Some(i) = self.row_of_sample(n) else {
            return false;
        };
        let len = self.len();
        if self.force.truth_fx.is_empty() {
            self.force.grow_truth(len);
        }
        for (j, js) in self.joints.iter_mut().enumerate() {
            if js.truth_ddq.is_empty() {
                js.grow_truth(len);
            }
            if let (Some(a), Some(t), Some(e)) = (r.ddq.get(j), r.tau.get(j), r.tau_ext.get(j)) {
                js.truth_ddq[i] = *a;
                js.truth_tau[i] = *t;
                js.truth_tau_ext[i] = *e;
            }
            if let Some(q) = r.q.get(j) {
                js.truth_q.resize(len, f64::NAN);
                js.truth_q[i] = *q;
            }
        }
        self.force.truth_fx[i] = r.fx;
        self.force.truth_fy[i] = r.fy;
        true
    }
    /// Truth is present for some sample.
    pub fn has_truth(&self) -> bool {
        self.joints
            .iter()
            .any(|j| j.truth_ddq.iter().any(|v| v.is_finite()))
    }
    /// Reorder every row by `perm` (row `i` becomes old row `perm[i]`).
    fn permute(&mut self, perm: &[u32]) {
        fn p<T: Copy>(v: &mut Vec<T>, perm: &[u32]) {
            if v.len() == perm.len() {
                *v = perm.iter().map(|&k| v[k as usize]).collect();
            }
        }
        fn col(c: &mut Column, perm: &[u32]) {
            p(&mut c.values, perm);
            p(&mut c.state, perm);
        }
        p(&mut self.sample, perm);
        p(&mut self.session, perm);
        p(&mut self.conflict, perm);
        for j in &mut self.joints {
            p(&mut j.link_count, perm);
            for c in &mut j.estimates {
                col(c, perm);
            }
            col(&mut j.torque, perm);
            col(&mut j.ext_torque, perm);
            p(&mut j.truth_ddq, perm);
            p(&mut j.truth_tau, perm);
            p(&mut j.truth_tau_ext, perm);
            p(&mut j.truth_q, perm);
        }
        for (_, x, y) in &mut self.force.estimates {
            col(x, perm);
            col(y, perm);
        }
        p(&mut self.force.truth_fx, perm);
        p(&mut self.force.truth_fy, perm);
    }
}

/// One row of truth (the `vcan-sim` CSV).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct TruthRow {
    /// Joint accelerations (rad/s²).
    pub ddq: Vec<f64>,
    /// Elastic torques (N·m).
    pub tau: Vec<f64>,
    /// External torques (N·m).
    pub tau_ext: Vec<f64>,
    /// Link angles (rad).
    pub q: Vec<f64>,
    /// End-effector force x (N).
    pub fx: f64,
    /// End-effector force y (N).
    pub fy: f64,
}

/// Message names of one joint's roles (from the config).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct JointNames {
    /// Sensor messages of the joint (encoders, accelerometer): they set the sample clock.
    pub sensors: Vec<String>,
    /// The link encoder message.
    pub link_encoder: String,
    /// Count signal of the link encoder.
    pub count_signal: String,
    /// Error flag signal of the link encoder.
    pub error_signal: String,
    /// Sample counter signal of the sensor messages.
    pub counter_signal: String,
    /// The estimates message.
    pub estimates: String,
    /// Truth message (`Truth_Joint<n>`).
    pub truth: String,
}

/// Errors building a collector.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum CollectError {
    /// A message of the config is not in the DBC.
    #[error("message {0} is not in the DBC files")]
    NoMessage(String),
    /// A signal of the config is not in its message.
    #[error("message {0} has no signal {1}")]
    NoSignal(String, String),
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Kind {
    Sensor {
        joint: usize,
        link: bool,
        slot: usize,
    },
    Estimates(usize),
    Truth(usize),
    TruthForce,
    Force,
}

#[derive(Debug)]
struct Route<'a> {
    id: CanId,
    msg: &'a Message,
    kind: Kind,
    /// The sample counter signal (sensor and truth messages).
    counter: Option<SignalId>,
}

#[derive(Debug)]
struct EstSigs {
    /// (value signal, validity flag signal) per estimate column.
    accel: Vec<(SignalId, Option<SignalId>)>,
    torque: Option<(SignalId, Option<SignalId>)>,
    ext: Option<(SignalId, Option<SignalId>)>,
}

/// Builds a [`Recording`] from frames given in log order.
#[derive(Debug)]
pub struct Collector<'a> {
    routes: Vec<Route<'a>>,
    count: Vec<(SignalId, SignalId)>,
    est: Vec<EstSigs>,
    truth: Vec<[Option<SignalId>; 3]>,
    truth_force: [Option<SignalId>; 2],
    force: Vec<(SignalId, SignalId, Option<SignalId>)>,
    max_silence_ns: u64,
    /// Sensor slots (sensor messages of all joints) per row.
    slots: usize,
    /// Per row and slot: a hash of the frame read (0 = none).
    hashes: Vec<u32>,
    /// Row of every sample (rows in arrival order until [`Self::finish`]).
    index: std::collections::HashMap<i64, u32>,
    /// Sessions by (start time, id).
    by_start: std::collections::BTreeSet<(u64, u32)>,
    /// The session of the latest sensor frame.
    current: Option<u32>,
    /// Log time of the previous sensor frame.
    latest: Option<Timestamp>,
    last_est: Vec<Option<(u32, i64)>>,
    last_force: Option<(u32, i64)>,
    rec: Recording,
}

/// FNV-1a of a frame's id and data, never 0.
fn frame_hash(f: &Frame) -> u32 {
    let mut h: u32 = 0x811c_9dc5;
    for b in f.id().raw().to_le_bytes().iter().chain(f.data()) {
        h ^= u32::from(*b);
        h = h.wrapping_mul(0x0100_0193);
    }
    h.max(1)
}

fn find<'a>(dbs: &'a [Database], name: &str) -> Option<&'a Message> {
    dbs.iter().find_map(|d| d.message_by_name(name))
}

fn sig(m: &Message, name: &str) -> Result<SignalId, CollectError> {
    m.signal(name)
        .ok_or_else(|| CollectError::NoSignal(m.name.clone(), name.to_string()))
}

impl<'a> Collector<'a> {
    /// A collector for `joints` (config order) over the messages of `dbs`; `force` is the
    /// interaction-force message name; `period_ns` the sample period; `max_silence_ns` the
    /// longest silence within a session (`cycle.max_silence_ms`).
    pub fn new(
        dbs: &'a [Database],
        joints: &[JointNames],
        force: &str,
        period_ns: u64,
        max_silence_ns: u64,
    ) -> Result<Self, CollectError> {
        let mut slots = 0;
        let mut routes = Vec::new();
        let mut count = Vec::new();
        let mut est = Vec::new();
        let mut truth = Vec::new();
        let mut rec = Recording {
            period_ns: period_ns.max(1),
            ..Recording::default()
        };
        for (j, jn) in joints.iter().enumerate() {
            let mut counts = Vec::new();
            for s in &jn.sensors {
                let m = find(dbs, s).ok_or_else(|| CollectError::NoMessage(s.clone()))?;
                let link = *s == jn.link_encoder;
                routes.push(Route {
                    id: m.id,
                    msg: m,
                    kind: Kind::Sensor {
                        joint: j,
                        link,
                        slot: slots,
                    },
                    counter: Some(sig(m, &jn.counter_signal)?),
                });
                slots += 1;
                counts.push((s.clone(), 0));
            }
            rec.sensor_counts.push(counts);
            rec.link_encoders.push(jn.link_encoder.clone());
            let link = find(dbs, &jn.link_encoder)
                .ok_or_else(|| CollectError::NoMessage(jn.link_encoder.clone()))?;
            count.push((sig(link, &jn.count_signal)?, sig(link, &jn.error_signal)?));
            let m = find(dbs, &jn.estimates)
                .ok_or_else(|| CollectError::NoMessage(jn.estimates.clone()))?;
            routes.push(Route {
                id: m.id,
                msg: m,
                kind: Kind::Estimates(j),
                counter: None,
            });
            let with_flag = |name: &str| -> Option<(SignalId, Option<SignalId>)> {
                let s = m.signal(name)?;
                Some((s, m.signal(&format!("{name}Valid"))))
            };
            let mut js = JointSeries::default();
            let mut accel = Vec::new();
            for sid in m.signal_ids() {
                let Some(s) = m.signal_by_id(sid) else {
                    continue;
                };
                if !is_accel_estimate(&s.name) {
                    continue;
                }
                let flag = valid_flag_name(&s.name);
                let fid = m.signal(&flag);
                accel.push((sid, fid));
                js.estimates
                    .push(Column::new(&s.name, fid.map(|_| flag.clone())));
            }
            js.torque = Column::new("Torque", Some("TorqueValid".into()));
            js.ext_torque = Column::new("ExtTorque", Some("ExtTorqueValid".into()));
            est.push(EstSigs {
                accel,
                torque: with_flag("Torque"),
                ext: with_flag("ExtTorque"),
            });
            rec.joints.push(js);
            match find(dbs, &jn.truth) {
                Some(t) => {
                    routes.push(Route {
                        id: t.id,
                        msg: t,
                        kind: Kind::Truth(j),
                        counter: t.signal("Counter"),
                    });
                    truth.push([t.signal("Ddq"), t.signal("Tau"), t.signal("TauExt")]);
                }
                None => truth.push([None; 3]),
            }
        }
        let mut truth_force = [None; 2];
        if let Some(t) = find(dbs, "Truth_EndEffector") {
            routes.push(Route {
                id: t.id,
                msg: t,
                kind: Kind::TruthForce,
                counter: t.signal("Counter"),
            });
            truth_force = [t.signal("Fx"), t.signal("Fy")];
        }
        let mut fsig = Vec::new();
        if let Some(m) = find(dbs, force) {
            routes.push(Route {
                id: m.id,
                msg: m,
                kind: Kind::Force,
                counter: None,
            });
            for (name, x, y, v) in FORCE_SIGNALS {
                if let (Some(xs), Some(ys)) = (m.signal(x), m.signal(y)) {
                    fsig.push((xs, ys, m.signal(v)));
                    rec.force.estimates.push((
                        (*name).to_string(),
                        Column::new(x, Some((*v).to_string())),
                        Column::new(y, Some((*v).to_string())),
                    ));
                }
            }
        }
        routes.sort_by_key(|r| r.id);
        let n = joints.len();
        Ok(Self {
            routes,
            count,
            est,
            truth,
            truth_force,
            force: fsig,
            max_silence_ns,
            slots,
            hashes: Vec::new(),
            index: std::collections::HashMap::new(),
            by_start: std::collections::BTreeSet::new(),
            current: None,
            latest: None,
            last_est: vec![None; n],
            last_force: None,
            rec,
        })
    }

    /// A new row for sample `s` in session `sess` (rows in arrival order until `finish`).
    fn new_row(&mut self, s: i64, sess: u32) -> usize {
        let row = self.rec.sample.len();
        self.index.insert(s, row as u32);
        self.rec.sample.push(s);
        self.rec.session.push(sess);
        self.rec.conflict.push(false);
        self.hashes.resize(self.hashes.len() + self.slots, 0);
        let len = row + 1;
        for j in &mut self.rec.joints {
            j.link_count.push(NO_COUNT);
            for c in &mut j.estimates {
                c.grow(len);
            }
            j.torque.grow(len);
            j.ext_torque.grow(len);
            if !j.truth_ddq.is_empty() {
                j.grow_truth(len);
            }
        }
        for (_, x, y) in &mut self.rec.force.estimates {
            x.grow(len);
            y.grow(len);
        }
        if !self.rec.force.truth_fx.is_empty() {
            self.rec.force.grow_truth(len);
        }
        row
    }

    /// The sample index of counter `c` at time `t`, extrapolated from the sample `(n, tn)`: the
    /// index ≡ c (mod 256) nearest to `n + (t − tn)/period`.
    fn place_from(&self, (n, tn): (i64, Timestamp), c: u8, t: Timestamp) -> i64 {
        let per = self.rec.period_ns as i128;
        let dt_ns = t.as_nanos() as i128 - tn.as_nanos() as i128;
        let expect = i128::from(n) * per + dt_ns;
        let expect = (expect as f64 / per as f64).round();
        let expect = expect.clamp(-4e18, 4e18) as i64;
        let base = expect - expect.rem_euclid(256) + i64::from(c);
        [base - 256, base, base + 256]
            .into_iter()
            .min_by_key(|s| (s - expect).abs())
            .unwrap_or(base)
    }

    /// The session whose time span (widened by the silence allowed) holds `t`: the current one
    /// first, else the latest one that began before `t`.
    fn session_at(&self, t: Timestamp) -> Option<u32> {
        let w = self.max_silence_ns;
        let holds = |k: u32| {
            let s = &self.rec.sessions[k as usize];
            t.0.saturating_add(w) >= s.start_ns && t.0 <= s.last_time.0.saturating_add(w)
        };
        if let Some(c) = self.current.filter(|&c| holds(c)) {
            return Some(c);
        }
        let k = self
            .by_start
            .range(..=(t.0.saturating_add(w), u32::MAX))
            .next_back()
            .map(|&(_, k)| k)?;
        holds(k).then_some(k)
    }

    /// Place a sensor frame (counter `c`, time `t`): its session (begun here when no session
    /// holds `t`) and sample index.
    fn place_sensor(&mut self, c: u8, t: Timestamp) -> (u32, i64) {
        if let Some(k) = self.session_at(t) {
            let s = self.place_from(self.rec.sessions[k as usize].newest, c, t);
            return (k, s);
        }
        let (s, start) = match (self.current, self.latest) {
            (None, _) | (_, None) => {
                self.rec.first_time = Some(t);
                (i64::from(c), SessionStart::First)
            }
            (Some(_), Some(latest)) => {
                // Extrapolate from the latest session that began before `t`, else (t before
                // every session) from the first session's start.
                let from = self
                    .by_start
                    .range(..=(t.0, u32::MAX))
                    .next_back()
                    .map(|&(_, k)| self.rec.sessions[k as usize].newest)
                    .unwrap_or_else(|| {
                        let f = &self.rec.sessions[0];
                        (f.start_sample, Timestamp(f.start_ns))
                    });
                let start = if t > latest {
                    SessionStart::Silence {
                        gap_ns: t.0 - latest.0,
                    }
                } else {
                    SessionStart::Backward {
                        by_ns: latest.0 - t.0,
                    }
                };
                (self.place_from(from, c, t), start)
            }
        };
        let k = self.rec.sessions.len() as u32;
        self.rec.sessions.push(SessionInfo {
            start_ns: t.0,
            start_sample: s,
            start,
            newest: (s, t),
            last_time: t,
            sensor_frames: 0,
        });
        self.by_start.insert((t.0, k));
        (k, s)
    }

    /// Take one frame (log order).
    pub fn push(&mut self, time: Timestamp, frame: &Frame) {
        let Ok(k) = self.routes.binary_search_by_key(&frame.id(), |r| r.id) else {
            return;
        };
        let (msg, kind, counter) = (
            self.routes[k].msg,
            self.routes[k].kind,
            self.routes[k].counter,
        );
        let Ok(rd) = msg.reader(frame) else { return };
        let counter = counter.and_then(|s| rd.raw(s)).map(|c| c as u8);
        match kind {
            Kind::Sensor { joint, link, slot } => {
                let Some(c) = counter else { return };
                if let Some(l) = self.latest {
                    if time.0.saturating_add(self.rec.period_ns) < l.0 {
                        self.rec.backward_frames += 1;
                        self.rec.first_backward.get_or_insert((time, l.0 - time.0));
                    }
                }
                let (sess, s) = self.place_sensor(c, time);
                self.latest = Some(time);
                let info = &mut self.rec.sessions[sess as usize];
                if s < info.newest.0 - MAX_BACK {
                    self.rec.too_old_frames += 1;
                    return;
                }
                if s > info.newest.0 {
                    info.newest = (s, time);
                }
                info.last_time = info.last_time.max(time);
                info.sensor_frames += 1;
                self.current = Some(sess);
                let row = match self.index.get(&s) {
                    Some(&r) => r as usize,
                    None => self.new_row(s, sess),
                };
                self.rec.sensor_frames += 1;
                let k = slot - self.first_slot(joint);
                if let Some(n) = self.rec.sensor_counts[joint].get_mut(k) {
                    n.1 += 1;
                }
                let h = frame_hash(frame);
                let old = &mut self.hashes[row * self.slots + slot];
                if *old == h {
                    self.rec.duplicate_frames += 1;
                    return;
                }
                if *old != 0 {
                    self.rec.conflicting_frames += 1;
                    self.rec.conflict[row] = true;
                    return;
                }
                *old = h;
                if link {
                    let (cnt, err) = self.count[joint];
                    if let (Some(v), Some(e)) = (rd.raw(cnt), rd.raw(err)) {
                        let v = (v as u32) & !COUNT_ERROR;
                        self.rec.joints[joint].link_count[row] =
                            if e != 0 { v | COUNT_ERROR } else { v };
                    }
                }
            }
            Kind::Estimates(j) => {
                self.rec.estimate_frames += 1;
                let Some((sess, sample, row)) = self.next_row(self.last_est[j]) else {
                    self.rec.unplaced_estimate_frames += 1;
                    return;
                };
                self.last_est[j] = Some((sess, sample));
                let flag = |f: Option<SignalId>| f.is_none_or(|f| rd.raw(f) == Some(1));
                let es = &self.est[j];
                let js = &mut self.rec.joints[j];
                for (c, (s, f)) in js.estimates.iter_mut().zip(&es.accel) {
                    c.set(row, rd.signal(*s).unwrap_or(f64::NAN), flag(*f));
                }
                if let Some((s, f)) = es.torque {
                    js.torque
                        .set(row, rd.signal(s).unwrap_or(f64::NAN), flag(f));
                }
                if let Some((s, f)) = es.ext {
                    js.ext_torque
                        .set(row, rd.signal(s).unwrap_or(f64::NAN), flag(f));
                }
            }
            Kind::Force => {
                let Some((sess, sample, row)) = self.next_row(self.last_force) else {
                    self.rec.unplaced_estimate_frames += 1;
                    return;
                };
                self.last_force = Some((sess, sample));
                for ((_, x, y), (xs, ys, v)) in self.rec.force.estimates.iter_mut().zip(&self.force)
                {
                    let ok = v.is_none_or(|f| rd.raw(f) == Some(1));
                    x.set(row, rd.signal(*xs).unwrap_or(f64::NAN), ok);
                    y.set(row, rd.signal(*ys).unwrap_or(f64::NAN), ok);
                }
            }
            Kind::Truth(j) => {
                let Some(row) = counter.and_then(|c| self.truth_row(c, time)) else {
                    return;
                };
                self.rec.truth_frames += 1;
                let [a, t, e] = self.truth[j];
                let len = self.rec.len();
                let js = &mut self.rec.joints[j];
                if js.truth_ddq.is_empty() {
                    js.grow_truth(len);
                }
                let get = |s: Option<SignalId>| s.and_then(|s| rd.signal(s)).unwrap_or(f64::NAN);
                js.truth_ddq[row] = get(a);
                js.truth_tau[row] = get(t);
                js.truth_tau_ext[row] = get(e);
            }
            Kind::TruthForce => {
                let [x, y] = self.truth_force;
                let Some(row) = counter.and_then(|c| self.truth_row(c, time)) else {
                    return;
                };
                let get = |s: Option<SignalId>| s.and_then(|s| rd.signal(s)).unwrap_or(f64::NAN);
                if self.rec.force.truth_fx.is_empty() {
                    let len = self.rec.len();
                    self.rec.force.grow_truth(len);
                }
                self.rec.force.truth_fx[row] = get(x);
                self.rec.force.truth_fy[row] = get(y);
            }
        }
    }

    /// The first sensor slot of `joint`.
    fn first_slot(&self, joint: usize) -> usize {
        self.rec.sensor_counts[..joint].iter().map(Vec::len).sum()
    }

    /// The row of a truth frame (counter `c` at `t`): placed like a sensor frame, in the
    /// session that holds `t`, without moving it; None when its sample has no sensor frame.
    fn truth_row(&self, c: u8, t: Timestamp) -> Option<usize> {
        let k = self.session_at(t)?;
        let s = self.place_from(self.rec.sessions[k as usize].newest, c, t);
        self.index.get(&s).map(|&r| r as usize)
    }

    /// The oldest sample of the current session after the estimate frame's previous sample
    /// `last` (when in that session) that had a sensor frame, at most the newest, and at most
    /// [`MAX_BACK`] samples before it.
    fn next_row(&self, last: Option<(u32, i64)>) -> Option<(u32, i64, usize)> {
        let sess = self.current?;
        let (newest, _) = self.rec.sessions[sess as usize].newest;
        let start = match last {
            Some((k, l)) if k == sess => (l + 1).max(newest - MAX_BACK),
            _ => newest,
        };
        (start..=newest).find_map(|s| self.index.get(&s).map(|&r| (sess, s, r as usize)))
    }

    /// The recording, its rows in the order of the sample index.
    pub fn finish(mut self) -> Recording {
        let mut perm: Vec<u32> = (0..self.rec.len() as u32).collect();
        perm.sort_by_key(|&k| self.rec.sample[k as usize]);
        self.rec.permute(&perm);
        self.rec.first_index = self.rec.sample.first().copied().unwrap_or(0);
        self.rec
    }
}

#[cfg(test)]
#[path = "collect_tests.rs"]
mod tests;
