//! Helpers shared by the integration tests (`mod support;` in a test file): the binary under
//! test, temporary files that are removed, and float comparison.
//!
//! The counting allocator (`counting_alloc.rs`), the core's test kit (`testkit.rs`) and the
//! pinned estimator config (`pinned.rs`) are included separately, with `#[path]`, by the tests
//! that need them: the first installs a global allocator, the others need the gateway's or the
//! estimator's config.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)] // a test helper that cannot do its job stops the test
#![allow(dead_code)] // each test crate uses a part of it

pub mod num;
pub mod stdout_edges;
pub mod tmp;

#[allow(unused_imports)] // not every test crate compares floats
pub use num::isclose;
#[allow(unused_imports)]
pub use tmp::TempDir;

use std::process::Command;

/// The `hodo-gateway` binary built for this test run.
pub fn hodo_gateway() -> Command {
    Command::new(env!("CARGO_BIN_EXE_hodo-gateway"))
}
