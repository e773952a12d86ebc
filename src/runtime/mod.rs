//! Thin drivers around the sans-IO [`hodo_core::Gateway`]: the only place that touches the
//! operating system (sockets, clocks, signals, scheduler).
//!
//! - [`replay`]: runs the core over a candump log, writing its output frames as a candump log.
//! - [`live`]: the tokio loop over a `hodo_bus::Bus` (`hodo_bus::socketcan` in production,
//!   `hodo_bus::mem::MemBus` in tests).
//! - [`rt`]: real-time options (SCHED_FIFO, CPU affinity, mlockall) and the probe of the CPUs
//!   this process may use.
//!
//! Both drivers feed the core by the same rule, [`hodo_core::drive::feed_frame`]: before a frame received at `t`,
//! every deadline `d = poll_timeout() <= t` is handled with `handle_timeout(d)`; at the end of the
//! input, [`hodo_core::drive::flush_cycles`] closes the cycles still open at their own deadlines. So for the same
//! frames with the same timestamps, live and replay emit the same output frames, byte for byte.

pub mod live;
pub mod replay;
pub mod rt;
