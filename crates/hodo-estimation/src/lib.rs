//! # hodo-estimation
//!
//! The estimators of hodo-gateway, with no knowledge of frames, buses or time sources: plain
//! numbers in, plain numbers out, no heap allocation per step.
//!
//! Layers, lower first (a module only uses the ones above it):
//! - [`model`]: planar-chain rigid-body dynamics `M, C, g, J, J̇` (paper 000, eq. 1).
//! - [`filter`]: Butterworth design, causal and zero-phase filtering, matching SciPy.
//! - [`observer`]: generalized-momentum, SOSML, HODO and sliding-mode momentum observers.
//! - [`sensors`]: the sample types, counts → angles, Hooke's-law torque, accelerometer volts →
//!   joint accelerations.
//! - [`estimator`]: the per-cycle pipeline over all joints (sensors → observers → filters).
//! - [`force`]: robust interaction-force estimation (paper 002), NDOB baseline, assist mode.

pub mod estimator;
pub mod filter;
pub mod force;
pub mod model;
pub mod observer;
pub mod sensors;
