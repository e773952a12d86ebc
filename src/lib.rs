//! # hodo-gateway
//!
//! CAN-bus gateway for a 3-joint series-elastic lower-limb rehabilitation robot. Each 1 ms it
//! decodes the dual Netzer VLX-60 encoders and PCB 356A01 accelerometers of every joint (layouts
//! in `dbc/`), computes the elastic joint torque, estimates the joint accelerations with the
//! high-order disturbance observer (HODO) and its comparison estimators, the external torque and
//! the human interaction force, and emits estimate frames back onto the bus.
//!
//! ## The crates (each depends only on those above it)
//! - `hodo-can`: the frame, the DBC codec, candump logs, bus load.
//! - `hodo-estimation`: model, sensors, observers, filters, the estimator pipeline, force.
//! - `hodo-core`: the sans-IO gateway state machine, `handle_frame(time, frame)` /
//!   `poll_transmit()`, and the rule by which drivers feed it (`hodo_core::drive`).
//! - `hodo-bus`: the `Bus` trait, the one SocketCAN adapter, the in-memory test bus.
//! - `vcan-sim`: the simulated robot (engine, library and binary).
//! - `hodo-gateway` (this crate): config loading, the live and replay drivers, the CLI.
//!
//! ## This crate
//! - [`config`]: the TOML config, validated into the immutable parameter structs of every layer.
//! - [`runtime`]: the live driver (tokio) around the core, log replay, real-time options.

pub mod config;
pub mod runtime;
