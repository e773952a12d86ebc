//! Integration tests against a real SocketCAN `vcan0` (`test = false`, so `cargo test` leaves them out; run by
//! `tests/vcan/run`, which boots a VM when the host kernel has no vcan).
//!
//! They run the built binaries (`hodo-gateway`, and `vcan-sim` next to it) and judge
//! correctness by sample counters, never by wall-clock rate; every wait has a timeout. The
//! simulator is slowed down (`VCAN_SPEED`, default 0.1) because the VM cannot carry 1 kHz.
//! Tests share vcan0, so they run one at a time.
#![allow(clippy::expect_used, clippy::unwrap_used, clippy::panic)]

mod can;
mod common;
mod session;
mod source;

mod assist;
mod bad_input;
mod demo;
mod flood;
mod iface;
mod infra;
mod inspect;
mod live_replay;
mod recreate;
mod signals;
mod sim_gateway;
