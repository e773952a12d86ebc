//! Thin drivers around the sans-IO [`crate::core::Gateway`]: the only place that touches the
//! operating system (sockets, clocks, signals, scheduler).
//!
//! - [`replay`]: runs the core over a candump log, writing its output frames as a candump log.
//! - [`live`]: the tokio loop over a [`Bus`] (SocketCAN in production, [`mem::MemBus`] in tests).
//! - [`socketcan`]: the SocketCAN [`Bus`] (CAN FD + classic, kernel receive timestamps,
//!   `SO_RCVBUF`, interface down/up/re-created handling).
//! - [`rt`]: real-time options (SCHED_FIFO, CPU affinity, mlockall).
//!
//! Both drivers feed the core by the same rule, [`feed_frame`]: before a frame received at `t`,
//! every deadline `d = poll_timeout() <= t` is handled with `handle_timeout(d)`; at the end of the
//! input, [`flush_cycles`] closes the cycles still open at their own deadlines. So for the same
//! frames with the same timestamps, live and replay emit the same output frames, byte for byte.

pub mod live;
pub mod mem;
pub mod replay;
pub mod rt;
pub mod socketcan;

use crate::core::{CycleEstimator, Gateway};
use crate::frame::{IfaceName, TimedFrame, Timestamp};

/// Something that happened on a bus.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum BusEvent {
    /// A frame was received (with its receive timestamp).
    Frame(TimedFrame),
    /// An interface went down or disappeared.
    Down(IfaceName),
    /// An interface is back (reopened).
    Up(IfaceName),
    /// The bus is gone for good (in-memory peer dropped); the driver ends.
    Closed,
}

/// Errors writing to a bus.
#[derive(Debug, thiserror::Error)]
pub enum BusError {
    /// The interface is down or missing; the frame was dropped.
    #[error("interface {0} is down")]
    Down(IfaceName),
    /// No socket for the frame's interface.
    #[error("no socket for interface {0}")]
    NoSuchInterface(IfaceName),
    /// Another I/O error.
    #[error("{iface}: {source}")]
    Io {
        /// Interface.
        iface: IfaceName,
        /// Underlying error.
        #[source]
        source: std::io::Error,
    },
}

/// A set of CAN interfaces the live driver reads from and writes to.
#[allow(async_fn_in_trait)]
pub trait Bus {
    /// Wait for the next event. Must be cancel-safe (used in `select!`).
    async fn recv(&mut self) -> BusEvent;
    /// The next event if one is ready now.
    fn try_recv(&mut self) -> Option<BusEvent>;
    /// Write a frame on its interface (`frame.iface`) without blocking (a full buffer is an
    /// error: the 1 kHz loop never waits for the bus).
    fn send(&mut self, frame: &TimedFrame) -> Result<(), BusError>;
    /// The bus clock, in the time base of the receive timestamps.
    fn now(&self) -> Timestamp;
    /// Whether [`Bus::now`] is a real clock (false for a virtual test clock): timer lateness is
    /// only reported as overrun on a real clock.
    fn real_time(&self) -> bool;
}

/// Handle every deadline `d = poll_timeout() <= t`, at `d` itself; `sink` gets the outputs.
pub fn handle_deadlines_until<E: CycleEstimator>(gw: &mut Gateway<E>, t: Timestamp, sink: &mut impl FnMut(TimedFrame)) {
    while let Some(d) = gw.poll_timeout() {
        if d > t {
            break;
        }
        gw.handle_timeout(d);
        while let Some(o) = gw.poll_transmit() {
            sink(o);
        }
    }
}

/// Feed one received frame to the core: first every deadline `<= frame.time`
/// ([`handle_deadlines_until`]), then the frame. `sink` receives the output frames in order.
pub fn feed_frame<E: CycleEstimator>(gw: &mut Gateway<E>, tf: &TimedFrame, mut sink: impl FnMut(TimedFrame)) {
    handle_deadlines_until(gw, tf.time, &mut sink);
    gw.handle_frame(tf.time, tf);
    while let Some(o) = gw.poll_transmit() {
        sink(o);
    }
}

/// End of input: close every open cycle at its own deadline (emitting any status due before it).
pub fn flush_cycles<E: CycleEstimator>(gw: &mut Gateway<E>, mut sink: impl FnMut(TimedFrame)) {
    while let Some(d) = gw.next_cycle_deadline() {
        gw.handle_timeout(d);
        while let Some(o) = gw.poll_transmit() {
            sink(o);
        }
    }
}
