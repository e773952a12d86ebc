//! # hodo-estimation
//!
//! The estimators of hodo-gateway, with no knowledge of frames, buses or time sources: plain
//! numbers in, plain numbers out, no heap allocation per step.
//!
//! Layers, lower first; a module uses only modules listed before it (the uses in brackets):
//! - [`filter`]: Butterworth design, causal and zero-phase filtering, matching SciPy (none).
//! - [`observer`]: generalized-momentum, SOSML, HODO and sliding-mode momentum observers, one
//!   scalar joint each (none).
//! - [`sensors`]: the sample types ([`sensors::CycleInput`]), counts → angles, Hooke's-law
//!   torque, velocity, accelerometer volts → joint accelerations (filter).
//! - [`fusion`]: the fused acceleration of HODO, SOSML and the accelerometers (sensors).
//! - [`estimator`]: the per-cycle pipeline over all joints (sensors → observers → filters), as
//!   config, validated parameters and state (filter, observer, sensors, fusion).
//!
//! The robot model is [`hodo_model`]'s; the interaction force and the assist, which consume this
//! crate's output, are `hodo-force`'s.
#![forbid(unsafe_code)]

pub mod estimator;
pub mod filter;
pub mod fusion;
pub mod observer;
pub mod sensors;
