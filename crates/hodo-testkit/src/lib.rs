//! Helpers shared by the workspace's tests and benchmarks, so that each lives once: float
//! comparison with Python's `math.isclose` semantics and RMS ([`num`]), temporary directories
//! ([`tmp`]), running a command into a closed pipe or `/dev/full` ([`stdout_edges`]), a counting
//! allocator for the no-allocation tests ([`alloc`]), and the repository's files ([`repo_path`]).
//! Behind features, with the dependencies of their layer: the pinned estimator configuration
//! (`estimation`), the simulated plant of the force tests (`plant`), the core's synthetic
//! sensor frames and stand-in estimator (`gateway`).
//!
//! Only tests and benchmarks depend on it, as a `[dev-dependencies]` entry; it is not published.
//! It does not depend on the root crate: the workspace's test build unifies its features, so
//! every crate's tests depend on all of its dependencies, and a change in a crate it depends on
//! rebuilds them.
//! A helper that cannot do its job panics: that stops the test that called it.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

pub mod alloc;
pub mod num;
pub mod stdout_edges;
pub mod tmp;

#[cfg(feature = "gateway")]
pub mod gateway;
#[cfg(feature = "estimation")]
pub mod pinned;
#[cfg(feature = "plant")]
pub mod plant;

pub use num::{isclose, isclose_abs, isclose_or_nan, rms};
pub use tmp::TempDir;

use std::path::{Path, PathBuf};

/// The repository's top directory (where `dbc/`, `config/` and `tests/data/` are), whichever
/// crate's test asks.
pub fn repo_root() -> &'static Path {
    // This crate is `crates/hodo-testkit`.
    Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/../.."))
}

/// `rel` (a path relative to the repository's top directory, e.g. `tests/data/logs/odd.log`).
pub fn repo_path(rel: &str) -> PathBuf {
    repo_root().join(rel)
}
