//! An in-process bus: a bounded channel pair with a virtual clock, for tests and the demo.
//!
//! [`mem_bus`] returns the gateway's end ([`MemBus`], a [`Bus`]) and the robot's end
//! ([`MemPeer`]). The peer sends frames stamped with their bus time; the clock of the bus is the
//! time of the last frame the peer sent (pushed *before* the clock advances, so when the driver
//! sees the clock at `t`, every frame up to `t` is already in the channel). Events `Down`/`Up`
//! can be injected to exercise fault handling; from the moment the gateway has received a
//! `Down` until it receives the next `Up`, its writes fail with [`BusError::Down`] (as on a
//! SocketCAN interface that is down: what it sends meanwhile is lost). Dropping the peer closes
//! the bus.

use super::{Bus, BusError, BusEvent};
use hodo_can::frame::{TimedFrame, Timestamp};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Arc;
use tokio::sync::mpsc;

/// The gateway's end of the in-process bus.
#[derive(Debug)]
pub struct MemBus {
    rx: mpsc::Receiver<BusEvent>,
    tx_out: mpsc::UnboundedSender<TimedFrame>,
    clock: Arc<AtomicU64>,
    closed: bool,
    down: bool,
}

/// The robot's (or test's) end of the in-process bus.
#[derive(Debug)]
pub struct MemPeer {
    tx: mpsc::Sender<BusEvent>,
    /// Frames written by the gateway.
    pub rx_out: mpsc::UnboundedReceiver<TimedFrame>,
    clock: Arc<AtomicU64>,
}

/// A connected pair; the gateway-bound channel holds at most `capacity` events (the peer waits
/// when it is full, as a socket's receive buffer would drop: memory stays bounded).
pub fn mem_bus(capacity: usize) -> (MemBus, MemPeer) {
    let (tx, rx) = mpsc::channel(capacity.max(1));
    let (tx_out, rx_out) = mpsc::unbounded_channel();
    let clock = Arc::new(AtomicU64::new(0));
    (
        MemBus {
            rx,
            tx_out,
            clock: clock.clone(),
            closed: false,
            down: false,
        },
        MemPeer { tx, rx_out, clock },
    )
}

impl MemPeer {
    /// Send a frame; then advance the bus clock to its time. Returns false when the bus is gone.
    pub async fn send(&self, tf: TimedFrame) -> bool {
        let ok = self.tx.send(BusEvent::Frame(tf)).await.is_ok();
        self.clock.fetch_max(tf.time.as_nanos(), Ordering::SeqCst);
        ok
    }
    /// Inject an interface event.
    pub async fn event(&self, ev: BusEvent) -> bool {
        self.tx.send(ev).await.is_ok()
    }
    /// Close the bus (the gateway sees [`BusEvent::Closed`]) and keep the gateway's output.
    pub fn close(self) -> mpsc::UnboundedReceiver<TimedFrame> {
        self.rx_out
    }
    /// Advance the clock without a frame (time passes on a silent bus).
    pub fn advance_to(&self, t: Timestamp) {
        self.clock.fetch_max(t.as_nanos(), Ordering::SeqCst);
    }
}

impl MemBus {
    /// Track the interface state the gateway has been told about.
    fn note(&mut self, ev: BusEvent) -> BusEvent {
        match ev {
            BusEvent::Down(_) => self.down = true,
            BusEvent::Up(_) => self.down = false,
            _ => {}
        }
        ev
    }
}

impl Bus for MemBus {
    async fn recv(&mut self) -> BusEvent {
        if self.closed {
            return std::future::pending().await;
        }
        match self.rx.recv().await {
            Some(ev) => self.note(ev),
            None => {
                self.closed = true;
                BusEvent::Closed
            }
        }
    }
    fn try_recv(&mut self) -> Option<BusEvent> {
        if self.closed {
            return None;
        }
        match self.rx.try_recv() {
            Ok(ev) => Some(self.note(ev)),
            Err(mpsc::error::TryRecvError::Empty) => None,
            Err(mpsc::error::TryRecvError::Disconnected) => {
                self.closed = true;
                Some(BusEvent::Closed)
            }
        }
    }
    fn send(&mut self, frame: &TimedFrame) -> Result<(), BusError> {
        if self.down {
            return Err(BusError::Down(frame.iface));
        }
        // A dropped receiver just means nobody listens (as on a real bus).
        let _ = self.tx_out.send(*frame);
        Ok(())
    }
    fn now(&self) -> Timestamp {
        Timestamp(self.clock.load(Ordering::SeqCst))
    }
    fn real_time(&self) -> bool {
        false
    }
}
