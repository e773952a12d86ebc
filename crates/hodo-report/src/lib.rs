//! The numerics of `hodo-gateway report`: how good are the acceleration estimates on a
//! recorded log? (The first paper's Sec. V evaluation, as one command.)
//!
//! - [`collect`]: frames (log order) → a [`Recording`], one row per 1 kHz sample with a sensor
//!   frame, cut into sessions by silences.
//! - [`analysis`]: the zero-phase reference `q̈_ref` from the link encoder, the baseline, and
//!   per joint and estimate the error statistics against it and against the truth.
//! - [`compare`]: RMS / max / mean, lag, band errors over segments with margins.
//! - [`spectrum`]: amplitude spectra and band mean squares (FFT).
//!
//! No I/O: the binary reads the logs, feeds the frames, and writes Markdown, JSON and PNG.
//! Memory: a [`Recording`] has one row per sample with a sensor frame (never per sample of the
//! time span: a silence or a stray timestamp costs nothing), about 140 bytes per row for 3
//! joints (f32 values, as on the bus) plus the index that places frames (a hash map entry and
//! a frame hash per sensor, about 70 bytes) while collecting; truth adds 96 when present. The
//! analysis adds a few f64 copies of one joint at a time.
#![forbid(unsafe_code)]

pub mod analysis;
pub mod collect;
pub mod compare;
pub mod spectrum;

pub use analysis::{analyze, truth_angle_check, AngleCheck, JointData, Params, Report, Window};
pub use collect::{Collector, JointNames, Recording, TruthRow};

/// Errors of a report: each one says what is wrong with the input (no NaN tables).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ReportError {
    /// No sensor frame of the reported joints in the window.
    #[error("no sensor frames of the config's joints in the log (or in the --from/--to window): check --config (message names and ids) and the log's contents")]
    NoSensorFrames,
    /// Sensor frames of the joint, but none of its link encoder.
    #[error("joint {0}: sensor frames but no link encoder frame ({1}) in the log (or in the --from/--to window): check the config's link_encoder message against the log (`hodo-gateway dump`)")]
    NoLinkFrames(usize, String),
    /// Every link encoder reading of the (only) reported joints is invalid.
    #[error("joint {0}: every link encoder sample is invalid (error flag or count out of range): no reference can be computed")]
    AllInvalid(usize),
    /// No segment is long enough.
    #[error("window shorter than the filter needs: the longest run of valid link encoder samples has {longest} samples; the reference needs at least {needed} (sosfiltfilt padding {padlen}, margin {margin} samples at each end)")]
    TooShort {
        /// Longest segment (samples).
        longest: usize,
        /// Needed (samples).
        needed: usize,
        /// Filter padding (samples).
        padlen: usize,
        /// Margin (samples).
        margin: usize,
    },
    /// A joint that the recording does not have.
    #[error("joint {0} is not configured (the config has {1} joints)")]
    NoJoint(usize, usize),
    /// The configured filter cannot be designed or applied.
    #[error("filter: {0}")]
    Filter(String),
}
