//! # hodo-estimation
//!
//! The estimators of hodo-gateway, with no knowledge of frames, buses or time sources: plain
//! numbers in, plain numbers out, no heap allocation per step.
//!
//! Layers, lower first; a module uses only modules listed before it (the uses in brackets):
//! - [`model`]: planar-chain rigid-body dynamics `M, C, g, J, J̇` (paper 000, eq. 1) and
//!   [`model::MAX_JOINTS`] (none).
//! - [`filter`]: Butterworth design, causal and zero-phase filtering, matching SciPy (none).
//! - [`observer`]: generalized-momentum, SOSML, HODO and sliding-mode momentum observers, one
//!   scalar joint each (none).
//! - [`sensors`]: the sample types ([`sensors::CycleInput`]), counts → angles, Hooke's-law
//!   torque, velocity, accelerometer volts → joint accelerations (model, filter).
//! - [`estimator`]: the per-cycle pipeline over all joints (sensors → observers → filters), as
//!   config, validated parameters and state (model, filter, observer, sensors).
//! - [`force`]: robust interaction-force estimation (paper 002), NDOB baseline, assist mode
//!   (model).

pub mod estimator;
pub mod filter;
pub mod force;
pub mod fusion;
pub mod model;
pub mod observer;
pub mod sensors;
