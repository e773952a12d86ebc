//! hodo-identify's integration tests in one binary (`cargo test -p hodo-identify --test identify
//! robots::`): the robots of `vcan-sim/scenarios/robot-*.toml` identified against their truth
//! (`robots`), and the identified config in use (`identified_in_use`), on the simulated
//! commissioning runs of `common`.

#![allow(clippy::expect_used, clippy::unwrap_used, clippy::panic)]

mod common;
mod identified_in_use;
mod robots;
