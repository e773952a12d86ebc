//! The root crate's integration tests, in one test binary: each module was a test binary of
//! its own, and each binary links the whole workspace (most of the test build's time). The tests
//! of one module run with `cargo test --test integration <module>::`, e.g.
//! `cargo test --test integration cli_dump::`.
//!
//! Beside it, binaries of their own: `core_alloc` (a counting `#[global_allocator]`), `flood`
//! and `soak` (long; `scripts/test-all` runs them again at full length) and `vcan` (a real
//! SocketCAN interface, `test = false`). Tests that exercise one library crate are in that
//! crate's `tests/`; helpers shared across crates are in `hodo-testkit`.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

mod support;

mod assist_load3;
mod assist_loop_model;
mod busload;
mod candump_time_range;
mod cli_check_config;
mod cli_demo;
mod cli_dump;
mod cli_dump_dbc_errors;
mod cli_dump_period;
mod cli_dump_time;
#[cfg(feature = "export")]
mod cli_export;
mod cli_filter;
mod cli_identify;
mod cli_output_errors;
mod cli_replay;
mod cli_report;
mod cli_report_inputs;
mod cli_run_logs;
mod cli_skip_bad;
mod cli_vendor_logs;
mod core_assembly;
mod core_force;
mod core_gap;
mod core_roles;
mod core_rx_overflow;
mod core_silence;
mod dbc_cantools;
mod estimator_ext_torque;
mod force_load3;
mod fusion_target;
mod readme;
mod runtime_live_replay;
mod sim_comanip;
