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

/// Everything the report reads from the logs, one row per sample.
#[derive(Debug, Clone, Default)]
pub struct Recording {
    /// Sample index of row 0.
    pub first_index: i64,
    /// Sample period (ns).
    pub period_ns: u64,
    /// Time of row 0's first sensor frame.
    pub first_time: Option<Timestamp>,
    /// A sensor frame of the row was in the log.
    pub seen: Vec<bool>,
    /// Per configured joint.
    pub joints: Vec<JointSeries>,
    /// Interaction force.
    pub force: ForceSeries,
    /// Sensor frames of the configured joints read.
    pub sensor_frames: u64,
    /// Estimate frames read.
    pub estimate_frames: u64,
    /// Truth frames read.
    pub truth_frames: u64,
    /// Estimate / force frames that found no sample to go to.
    pub unplaced_estimate_frames: u64,
    /// Frames placed more than [`MAX_BACK`] samples before the newest (dropped).
    pub too_old_frames: u64,
}

/// Frames older than this many samples before the newest are dropped.
pub const MAX_BACK: i64 = 128;

impl Recording {
    /// Number of rows.
    pub fn len(&self) -> usize {
        self.seen.len()
    }
    /// No rows.
    pub fn is_empty(&self) -> bool {
        self.seen.is_empty()
    }
    /// The row of sample index `s` (None before row 0).
    fn row(&self, s: i64) -> Option<usize> {
        usize::try_from(s - self.first_index).ok()
    }
    /// Add truth from the `vcan-sim` CSV: `r` is sample `n`'s (per joint ddq, tau, tau_ext;
    /// fx, fy); a sample outside the recording is ignored.
    pub fn set_truth_row(&mut self, n: usize, r: &TruthRow) {
        let Some(i) = self.row(n as i64).filter(|&i| i < self.len()) else {
            return;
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
        }
        self.force.truth_fx[i] = r.fx;
        self.force.truth_fy[i] = r.fy;
    }
    /// Truth is present for some sample.
    pub fn has_truth(&self) -> bool {
        self.joints
            .iter()
            .any(|j| j.truth_ddq.iter().any(|v| v.is_finite()))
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
    Sensor { joint: usize, link: bool },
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
    newest: Option<(i64, Timestamp)>,
    last_est: Vec<Option<i64>>,
    last_force: Option<i64>,
    rec: Recording,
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
    /// interaction-force message name; `period_ns` the sample period.
    pub fn new(
        dbs: &'a [Database],
        joints: &[JointNames],
        force: &str,
        period_ns: u64,
    ) -> Result<Self, CollectError> {
        let mut routes = Vec::new();
        let mut count = Vec::new();
        let mut est = Vec::new();
        let mut truth = Vec::new();
        let mut rec = Recording {
            period_ns: period_ns.max(1),
            ..Recording::default()
        };
        for (j, jn) in joints.iter().enumerate() {
            for s in &jn.sensors {
                let m = find(dbs, s).ok_or_else(|| CollectError::NoMessage(s.clone()))?;
                let link = *s == jn.link_encoder;
                routes.push(Route {
                    id: m.id,
                    msg: m,
                    kind: Kind::Sensor { joint: j, link },
                    counter: Some(sig(m, &jn.counter_signal)?),
                });
            }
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
            newest: None,
            last_est: vec![None; n],
            last_force: None,
            rec,
        })
    }

    fn grow_to(&mut self, row: usize) {
        let len = row + 1;
        if self.rec.seen.len() >= len {
            return;
        }
        self.rec.seen.resize(len, false);
        for j in &mut self.rec.joints {
            j.link_count.resize(len, NO_COUNT);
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
    }

    /// The sample index of counter `c` at time `t` (see the module doc); None before the first
    /// sensor frame.
    fn place(&self, c: u8, t: Timestamp) -> Option<i64> {
        let (newest, t_newest) = self.newest?;
        let dt_ns = t.as_nanos() as i128 - t_newest.as_nanos() as i128;
        let expect = newest as i128 * self.rec.period_ns as i128 + dt_ns;
        let expect = (expect as f64 / self.rec.period_ns as f64).round() as i64;
        let base = expect - expect.rem_euclid(256) + i64::from(c);
        // The candidate ≡ c (mod 256) nearest to `expect`.
        let s = [base - 256, base, base + 256]
            .into_iter()
            .min_by_key(|s| (s - expect).abs())
            .unwrap_or(base);
        Some(s)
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
            Kind::Sensor { joint, link } => {
                let Some(c) = counter else { return };
                let s = match self.place(c, time) {
                    None => {
                        self.rec.first_index = i64::from(c);
                        self.rec.first_time = Some(time);
                        self.newest = Some((i64::from(c), time));
                        i64::from(c)
                    }
                    Some(s) => s,
                };
                let Some(row) = self.checked_row(s) else {
                    return;
                };
                if let Some((n, _)) = self.newest {
                    if s > n {
                        self.newest = Some((s, time));
                    }
                }
                self.rec.sensor_frames += 1;
                self.rec.seen[row] = true;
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
                let Some(row) = self.next_row(self.last_est[j]) else {
                    self.rec.unplaced_estimate_frames += 1;
                    return;
                };
                self.last_est[j] = Some(row as i64 + self.rec.first_index);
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
                let Some(row) = self.next_row(self.last_force) else {
                    self.rec.unplaced_estimate_frames += 1;
                    return;
                };
                self.last_force = Some(row as i64 + self.rec.first_index);
                for ((_, x, y), (xs, ys, v)) in self.rec.force.estimates.iter_mut().zip(&self.force)
                {
                    let ok = v.is_none_or(|f| rd.raw(f) == Some(1));
                    x.set(row, rd.signal(*xs).unwrap_or(f64::NAN), ok);
                    y.set(row, rd.signal(*ys).unwrap_or(f64::NAN), ok);
                }
            }
            Kind::Truth(j) => {
                let Some(c) = counter else { return };
                let Some(row) = self.place(c, time).and_then(|s| self.checked_row(s)) else {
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
                let Some(c) = counter else { return };
                let Some(row) = self.place(c, time).and_then(|s| self.checked_row(s)) else {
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

    /// The row of sample `s`, growing the recording; None (counted) when it is more than
    /// [`MAX_BACK`] samples before the newest or before row 0.
    fn checked_row(&mut self, s: i64) -> Option<usize> {
        let newest = self.newest.map_or(s, |(n, _)| n);
        let Some(row) = self.rec.row(s).filter(|_| s >= newest - MAX_BACK) else {
            self.rec.too_old_frames += 1;
            return None;
        };
        self.grow_to(row);
        Some(row)
    }

    /// The oldest row after sample `last` that had a sensor frame, at most the newest.
    fn next_row(&self, last: Option<i64>) -> Option<usize> {
        let (newest, _) = self.newest?;
        let start = last.map_or(newest, |l| (l + 1).max(newest - MAX_BACK));
        (start..=newest)
            .filter_map(|s| self.rec.row(s))
            .find(|&r| self.rec.seen.get(r).copied().unwrap_or(false))
    }

    /// The recording so far.
    pub fn finish(self) -> Recording {
        self.rec
    }
}

#[cfg(test)]
#[path = "collect_tests.rs"]
mod tests;
