//! # hodo-gateway
//!
//! CAN-bus gateway for a 3-joint series-elastic lower-limb rehabilitation robot. Each 1 ms it
//! decodes the dual Netzer VLX-60 encoders and PCB 356A01 accelerometers of every joint (layouts
//! in `dbc/`), computes the elastic joint torque, estimates the joint accelerations with the
//! high-order disturbance observer (HODO) and its comparison estimators, the external torque and
//! the human interaction force, and emits estimate frames back onto the bus.
//!
//! ## Layers (each a module; lower layers never depend on higher ones)
//! - [`frame`]: the `Copy`, heap-free CAN frame shared by everything.
//! - [`dbc`]: the one DBC codec, built once from the DBC files (the single source of truth).
//! - [`candump`]: candump log lines in and out.
//! - [`busload`]: worst-case bus load of a catalogue.
//! - [`model`]: planar-chain rigid-body dynamics `M, C, g, J, J̇`.
//! - [`sensors`]: counts → angles, Hooke's-law torque, accelerometer volts → joint accelerations.
//! - [`estimator`]: the per-cycle pipeline over all joints (sensors → observers → filters).
//! - [`sim`]: the simulated robot and its sensors (engine of `vcan-sim` and `demo`).
//! - [`observer`]: generalized-momentum, SOSML, HODO and sliding-mode momentum observers.
//! - [`filter`]: Butterworth design, causal and zero-phase filtering, matching SciPy.
//! - [`force`]: robust interaction-force estimation (second paper), NDOB baseline, assist mode.
//! - [`config`]: the TOML config, validated into immutable parameter structs.
//! - [`core`]: the sans-IO gateway state machine: `handle_frame(time, frame)` / `poll_transmit()`.
//! - [`runtime`]: thin SocketCAN/tokio adapter around [`core`] (live), and log replay.
//!
//! ## What this crate does not do
//! The core owns no sockets, clocks, threads or tokio types: time is passed in, frames are passed
//! in and out. Only [`runtime`] touches the operating system.

pub mod busload;
pub mod candump;
pub mod config;
pub mod core;
pub mod dbc;
pub mod estimator;
pub mod filter;
pub mod force;
pub mod frame;
pub mod model;
pub mod observer;
pub mod runtime;
pub mod sensors;
pub mod sim;
