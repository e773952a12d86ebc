//! # hodo-can
//!
//! The CAN layer of hodo-gateway, shared by the gateway, the simulator and the inspection tools.
//!
//! - [`frame`]: the `Copy`, heap-free CAN / CAN FD frame, identifiers, timestamps, interface names.
//! - [`dbc`]: the one DBC codec, built once from the DBC files (the single source of truth for
//!   ids, layouts, scaling and units): decode, encode, CRC-8, glob selection over a catalogue.
//! - [`candump`]: candump log lines in and out (`candump -l` / `-L`), streaming readers.
//! - [`logs`]: Vector ASC and BLF, PEAK TRC logs read into the same frames, and the reader
//!   that tells a log's format from its content.
//! - [`busload`]: worst-case bus load of a catalogue at its documented bitrates.
//!
//! It depends on no I/O crate: files and sockets are opened by the callers.
#![forbid(unsafe_code)]

pub mod busload;
pub mod candump;
pub mod dbc;
pub mod frame;
pub mod logs;
