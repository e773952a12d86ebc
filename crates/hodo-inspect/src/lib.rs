//! # hodo-inspect
//!
//! The inspection output of hodo-gateway, on top of the codec of `hodo-can`:
//!
//! - [`cantools`]: decoded frames printed byte for byte as `cantools decode --single-line`
//!   prints them ([`cantools::Renderer`]), with the Python value types cantools' decode gives
//!   each signal ([`cantools::PyValue`], [`cantools::SignalFormat`]).
//! - [`pyfmt`]: numbers as Python's `str()` prints them (`repr(float)` with `zmij`).
//! - [`dump`]: the output of `hodo-gateway dump`: log lines with their decoded text, or a CSV
//!   table ([`dump::Printer`], [`dump::LineRenderer`]).
//!
//! The codec itself knows nothing of Python or cantools: everything here is built from its
//! public API.
#![forbid(unsafe_code)]

pub mod cantools;
pub mod dump;
pub mod pyfmt;
