//! Helpers for tests and benchmarks of the core: synthetic sensor frames encoded through the
//! DBC codec (by message/signal name, never by layout), and a deterministic stand-in estimator.
//!
//! Synthetic samples carry their sample index `k` in the data: encoder counts are
//! `(1000·k + 10·j + side) mod resolution` (side 0 motor, 1 link) and accelerometer `AxisX` is
//! `(k mod 256)·0.02 V`, so a test can check that a cycle never mixes samples.

use hodo_can::dbc::{Database, Message, MessageEncoder};
use hodo_can::frame::{IfaceName, TimedFrame, Timestamp};
use hodo_core::CycleEstimator;
use hodo_estimation::estimator::{CycleOutput, Validity};
use hodo_estimation::sensors::CycleInput;

/// Encoder resolution used by the synthetic counts.
pub const TEST_RESOLUTION: u64 = 262_144;

/// Whether the long tests (flood, soak) run at full length: `HODO_FULL_LENGTH=1`, which
/// `scripts/test-all` sets for them after the workspace run.
pub fn full_length() -> bool {
    std::env::var_os("HODO_FULL_LENGTH").is_some_and(|v| v == "1")
}

/// The built-in `gateway.dbc` (the output frames).
pub fn gateway_db() -> Database {
    Database::builtin()
        .expect("built-in DBC files")
        .into_iter()
        .find(|d| d.origin.ends_with("gateway.dbc"))
        .expect("gateway.dbc among the built-in DBC files")
}

/// Message `name` of the built-in `gateway.dbc`.
pub fn gateway_message(name: &str) -> Message {
    gateway_db()
        .message_by_name(name)
        .unwrap_or_else(|| panic!("gateway.dbc has no message {name}"))
        .clone()
}

/// Which sensor frames exist, in bus order: joint-major, motor, link, accelerometer.
#[derive(Debug, Clone)]
pub struct SensorFrames {
    msgs: Vec<(usize, usize, Message)>,
    iface: IfaceName,
}

impl SensorFrames {
    /// From the sensor DBC `db` and each joint's `[motor encoder, link encoder, accelerometer]`
    /// message names (a config's roles), the frames on `iface`. A name `db` lacks has no frame.
    pub fn new<S: AsRef<str>>(
        db: &Database,
        joints: impl IntoIterator<Item = [S; 3]>,
        iface: IfaceName,
    ) -> Self {
        let mut msgs = Vec::new();
        for (j, names) in joints.into_iter().enumerate() {
            for (side, name) in names.iter().enumerate() {
                if let Some(m) = db.message_by_name(name.as_ref()) {
                    msgs.push((j, side, m.clone()));
                }
            }
        }
        Self { msgs, iface }
    }

    /// Number of frames per sample.
    pub fn len(&self) -> usize {
        self.msgs.len()
    }

    /// Whether there are none.
    pub fn is_empty(&self) -> bool {
        self.msgs.is_empty()
    }

    /// Frame `i` (0..len) of sample `k`, stamped `t`.
    pub fn frame(&self, i: usize, k: u64, t: Timestamp) -> TimedFrame {
        self.frame_with(i, k, t, false)
    }

    /// Frame `i` of sample `k` with its error/fault flag set when `bad`.
    pub fn frame_with(&self, i: usize, k: u64, t: Timestamp, bad: bool) -> TimedFrame {
        let (j, side, m) = &self.msgs[i];
        let mut e = m.encoder();
        // A signal the message does not have is skipped.
        let set_raw = |e: &mut MessageEncoder<'_>, n: &str, v: i64| {
            if let Some(s) = m.signal(n) {
                let _ = e.set_raw(s, v);
            }
        };
        let set = |e: &mut MessageEncoder<'_>, n: &str, v: f64| {
            if let Some(s) = m.signal(n) {
                let _ = e.set(s, v);
            }
        };
        let counter = (k % 256) as i64;
        if *side < 2 {
            let count = (1000 * k + 10 * *j as u64 + *side as u64) % TEST_RESOLUTION;
            set_raw(&mut e, "Count", count as i64);
            set_raw(&mut e, "Error", i64::from(bad));
        } else {
            set(&mut e, "AxisX", (k % 256) as f64 * 0.02);
            set(&mut e, "AxisY", 0.1);
            set(&mut e, "AxisZ", -0.1);
            set_raw(&mut e, "SensorFault", i64::from(bad));
        }
        set_raw(&mut e, "Counter", counter);
        TimedFrame {
            time: t,
            iface: self.iface,
            frame: e.frame(),
        }
    }

    /// All frames of sample `k`, frame `i` at `t0 + i·spacing_ns`.
    pub fn sample(&self, k: u64, t0: Timestamp, spacing_ns: u64) -> Vec<TimedFrame> {
        (0..self.len())
            .map(|i| self.frame(i, k, Timestamp(t0.0 + i as u64 * spacing_ns)))
            .collect()
    }
}

/// The sample index tags found in a cycle input (`None` where a sensor is missing).
pub fn input_tags(input: &CycleInput, joints: usize) -> Vec<Option<u64>> {
    let mut out = Vec::new();
    for j in input.joints.iter().take(joints) {
        out.push(j.motor.map(|e| u64::from(e.count) / 1000));
        out.push(j.link.map(|e| u64::from(e.count) / 1000));
        out.push(j.accel.map(|a| (a.volts[0] / 0.02).round() as u64));
    }
    out
}

/// A deterministic stand-in estimator: outputs derived from the input counts, every channel a
/// distinct value (see [`TagEstimator::expected`]), so a test can check that each decoded signal
/// carries its own channel. Optionally records every input, and optionally clears the validity
/// flags in a per-cycle pattern ([`TagEstimator::flag_pattern`]).
#[derive(Debug, Default, Clone)]
pub struct TagEstimator {
    /// Inputs seen (only when `record`).
    pub inputs: Vec<CycleInput>,
    /// Record inputs.
    pub record: bool,
    /// Resets seen.
    pub resets: u64,
    /// Return NaN for HODO of joint 1 at this step index.
    pub nan_at: Option<u64>,
    /// Gaps announced ([`CycleEstimator::gap`]); not recorded as inputs.
    pub gaps: u64,
    /// Clear validity flags by [`TagEstimator::valid_at`] instead of all valid.
    pub flag_pattern: bool,
    steps: u64,
}

/// The stand-in's values of one joint, in the order of `Joint{i}_Estimates`' signals:
/// `HodoAccelRaw, HodoAccel, SosmlAccel, MomentumAccel, AccelerometerAccel, Torque, ExtTorque`.
/// Distinct eighths above the motor count `m` (exact in float32 for counts below 2²⁰), the
/// accelerometer's X volts, and `m − l` for the torque.
pub fn tag_values(m: f64, l: f64, accel_x_v: f64) -> [f64; 8] {
    [
        m + 0.125,
        m + 0.25,
        m + 0.375,
        m + 0.5,
        accel_x_v + 1000.0,
        m - l,
        m + 0.625,
        m + 0.75,
    ]
}

/// Names of the value signals of `Joint{i}_Estimates`, in [`tag_values`]' order.
pub const ESTIMATE_VALUES: [&str; 8] = [
    "HodoAccelRaw",
    "HodoAccel",
    "SosmlAccel",
    "MomentumAccel",
    "AccelerometerAccel",
    "Torque",
    "ExtTorque",
    "FusedAccel",
];

/// Names of the validity flags of `Joint{i}_Estimates`, in [`TagEstimator::valid_at`]'s channel
/// order (the two HODO values share `HodoValid`).
pub const ESTIMATE_FLAGS: [&str; 7] = [
    "HodoValid",
    "SosmlValid",
    "MomentumValid",
    "AccelerometerValid",
    "TorqueValid",
    "ExtTorqueValid",
    "FusedValid",
];

/// The stand-in's GM force `[Fx, Fy]` (N): distinct components of opposite signs.
pub const TAG_GM_FORCE_N: [f64; 2] = [1.0, -2.0];

impl TagEstimator {
    /// A recording stand-in.
    pub fn recording() -> Self {
        Self {
            record: true,
            ..Self::default()
        }
    }

    /// A recording stand-in whose flags follow [`TagEstimator::valid_at`].
    pub fn patterned() -> Self {
        Self {
            record: true,
            flag_pattern: true,
            ..Self::default()
        }
    }

    /// With [`TagEstimator::flag_pattern`]: whether channel `c` (0 HODO, 1 SOSML, 2 momentum,
    /// 3 accelerometer, 4 torque, 5 external torque, 6 fused) of joint `j` is valid at step
    /// `k`: bit `c` of `k + 7j` modulo 128, so over 128 cycles every combination of flags occurs
    /// once per joint.
    pub fn valid_at(k: u64, j: usize, c: usize) -> bool {
        ((k + 7 * j as u64) % 128) >> c & 1 == 1
    }
}

impl CycleEstimator for TagEstimator {
    fn step(&mut self, input: &CycleInput) -> CycleOutput {
        if self.record {
            self.inputs.push(*input);
        }
        let mut out = CycleOutput::default();
        let k = self.steps;
        let pattern = self.flag_pattern;
        for (jn, (e, j)) in out.joints.iter_mut().zip(input.joints.iter()).enumerate() {
            let m = j.motor.map_or(0.0, |e| f64::from(e.count));
            let l = j.link.map_or(0.0, |e| f64::from(e.count));
            let v = tag_values(m, l, j.accel.map_or(0.0, |a| a.volts[0]));
            e.hodo_raw = v[0];
            e.hodo = v[1];
            e.sosml = v[2];
            e.momentum = v[3];
            e.accelerometer = v[4];
            e.torque_nm = v[5];
            e.ext_torque_nm = v[6];
            e.fused = v[7];
            let on = |c: usize| !pattern || Self::valid_at(k, jn, c);
            e.valid = Validity {
                hodo: on(0),
                sosml: on(1),
                momentum: on(2),
                accelerometer: on(3),
                torque: on(4),
                ext_torque: on(5),
                fused: on(6),
                position: true,
                velocity: true,
            };
        }
        if self.nan_at == Some(self.steps) {
            out.joints[0].hodo = f64::NAN;
        }
        out.gm_force_n = TAG_GM_FORCE_N;
        out.gm_force_valid = !pattern || k % 3 != 0;
        self.steps += 1;
        out
    }
    fn reset(&mut self) {
        self.resets += 1;
    }
    fn gap(&mut self, _lost_samples: u32) {
        self.gaps += 1;
    }
}
