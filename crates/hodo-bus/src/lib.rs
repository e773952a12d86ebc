//! CAN interfaces for the gateway's drivers: the [`Bus`] trait, its one SocketCAN implementation
//! ([`socketcan::SocketCanBus`]: open, frame conversion both ways, kernel receive timestamps) and
//! an in-memory bus with a virtual clock for tests ([`mem::MemBus`]).

pub mod mem;
pub mod socketcan;

use hodo_can::frame::{IfaceName, TimedFrame, Timestamp};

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
    /// Frames the kernel dropped from the receive queues so far (`SO_RXQ_OVFL`), a running
    /// total; 0 for a bus that cannot lose frames.
    fn rx_dropped(&self) -> u64 {
        0
    }
}
