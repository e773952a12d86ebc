//! The simulation engine of the rehabilitation robot (plant, scenarios, sensor models), used by
//! the `vcan-sim` program and, in-process, by `hodo-gateway demo` and the tests. It lives in the
//! library (not in the vcan-sim crate) because the gateway's own `demo` runs it in-process and
//! Cargo forbids a dependency cycle between the two packages. Like the core it is sans-IO:
//! time advances only through [`Simulator::step`].
//!
//! API CONTRACT (stubs; the vcan-sim issue fills the bodies and may add items, but keeps these):

use crate::frame::{Timestamp, TimedFrame};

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
}

/// A named, documented, reproducible scenario.
#[derive(Debug, Clone, PartialEq)]
pub struct Scenario {
    /// Name (`case1`, `case2`, `disturbance`, `chirp`, `load`, …).
    pub name: String,
}

impl Scenario {
    /// Built-in scenarios: `(name, one-line description)`.
    pub fn list() -> &'static [(&'static str, &'static str)] {
        &[]
    }
    /// A built-in scenario by name.
    pub fn builtin(_name: &str) -> Result<Self, SimError> {
        todo!("vcan-sim issue")
    }
    /// A scenario described in TOML; `origin` names the file in errors.
    pub fn from_toml(_text: &str, _origin: &str) -> Result<Self, SimError> {
        todo!("vcan-sim issue")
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

/// The simulated robot with its sensors.
#[derive(Debug)]
pub struct Simulator {}

impl Simulator {
    /// A simulator for `scenario`, reproducible from `seed`.
    pub fn new(_scenario: &Scenario, _seed: u64) -> Result<Self, SimError> {
        todo!("vcan-sim issue")
    }
    /// Advance one 1 kHz sample. The sensor frames of this sample (with their bus times, after
    /// modelled latency, jitter and faults) are appended to `out`; returns the ground truth.
    pub fn step(&mut self, _out: &mut Vec<TimedFrame>) -> TruthSample {
        todo!("vcan-sim issue")
    }
    /// Feed a frame from the bus (the gateway's assist commands, the operator enable).
    pub fn handle_frame(&mut self, _frame: &TimedFrame) {
        todo!("vcan-sim issue")
    }
    /// Simulated time of the next sample.
    pub fn now(&self) -> Timestamp {
        todo!("vcan-sim issue")
    }
}
