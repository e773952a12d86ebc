//! The one SocketCAN adapter: used by the gateway's live driver ([`SocketCanBus`]), live
//! `dump` and the simulator's live mode alike.
//! - [`open`]: a CAN FD raw socket (classic frames too), non-blocking, kernel receive
//!   timestamps (`SO_TIMESTAMPNS`), receive / send buffer and error frames as the caller's
//!   [`SocketSetup`] says; [`read`] one frame with its receive time, [`wait_readable`].
//! - [`from_kernel`] / [`to_kernel`]: the frame conversion both ways, the kernel's
//!   `canfd_frame` ⇄ our `Frame` with nothing between (the rules: module `convert`).
//! - [`to_ts`] / [`system_now`]: the time base of the kernel timestamps (ns since the UNIX
//!   epoch); a frame the kernel sent without a timestamp gets [`system_now`] and is counted.
//! - [`link_state`] / [`iface_is_up`]: the interface by name.
//!
//! # The bus
//! [`SocketCanBus`] is the [`Bus`] of the live driver: one socket per distinct interface in a
//! tokio `AsyncFd`, error frames enabled, `SO_RCVBUF` raised.
//!
//! # Interface down, removed, re-created
//! The socket is bound to the interface's index. The kernel tells such a socket (net/can/raw.c,
//! `raw_notify`): on `NETDEV_DOWN` it sets `sk_err = ENETDOWN`, on `NETDEV_UNREGISTER` (the
//! interface deleted) `sk_err = ENODEV` and unbinds it; a read then returns that error once.
//! Such an error comes as `EPOLLERR` without `EPOLLIN`, which a tokio *readable* wait never
//! sees, so the read waits for readable **or error** readiness. In addition, the bus checks the
//! interface by name (`SIOCGIFINDEX`, `SIOCGIFFLAGS`; no allocation) every [`LINK_CHECK_UP`]
//! while it is up (a fallback for a missed error and for a delete + re-create between two
//! reads) and every [`REOPEN_BACKOFF`] while it is down. The check runs on a deadline kept in
//! the bus, so it fires even though the live driver drops and re-creates the `recv` future on
//! every cycle and status deadline (the 10 ms status period is shorter than the backoff).
//! - `ENETDOWN` (link set down): [`BusEvent::Down`]; the socket is kept (it is still bound and
//!   receives again once the link is up; frames queued before the error are still read).
//! - `ENODEV`, another read error, or a changed index (removed / re-created): the socket is
//!   dropped, [`BusEvent::Down`].
//! - Down and the check finds the interface up: the kept socket (same index) or a new one
//!   opened by name (so a re-created interface, with a new index, is picked up):
//!   [`BusEvent::Up`]. So the gateway resumes within one [`REOPEN_BACKOFF`] (+ open time) of the
//!   interface returning.
//! - A write that fails with `ENETDOWN` / `ENODEV` marks the interface down the same way (the
//!   event is delivered by the next `recv` / `try_recv`); a full buffer (`EAGAIN`, `ENOBUFS`) is
//!   only an error for that frame. While down, writes fail with [`BusError::Down`] at once.

mod convert;
mod socket;

pub use convert::{from_kernel, to_kernel, CANFD_MTU, CAN_MTU};
pub use socket::{
    ctl_socket, iface_is_up, link_state, open, read, system_now, to_ts, wait_readable, write,
    Received, SocketSetup,
};
/// The socket type of [`open`] (one raw socket for CAN FD and classic frames).
pub use socketcan::CanFdSocket;

use super::{Bus, BusError, BusEvent};
use hodo_can::frame::{IfaceName, TimedFrame, Timestamp};
use std::os::unix::net::UnixDatagram;
use std::time::Duration;
use tokio::io::unix::AsyncFd;
use tokio::io::Interest;

/// Interface check period while an interface is down (reopen poll).
pub const REOPEN_BACKOFF: Duration = Duration::from_millis(20);
/// Interface check period while every interface is up (fallback to the socket errors).
pub const LINK_CHECK_UP: Duration = Duration::from_millis(100);

struct Port {
    name: IfaceName,
    /// The socket (non-blocking), `None` after the interface disappeared.
    sock: Option<AsyncFd<CanFdSocket>>,
    /// Index the socket is bound to.
    ifindex: i32,
    /// Last reported state (false between a `Down` and the next `Up`).
    up: bool,
    /// The socket's last `SO_RXQ_OVFL` count (the kernel's running total for this socket,
    /// modulo 2^32; 0 for a new socket).
    rx_dropped_last: u32,
}

impl std::fmt::Debug for Port {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Port")
            .field("name", &self.name)
            .field("open", &self.sock.is_some())
            .field("ifindex", &self.ifindex)
            .field("up", &self.up)
            .finish()
    }
}

/// Events waiting to be delivered: at most a `Down` and an `Up` per port between two reads
/// (two ports), with room to spare; one more is counted in [`SocketCanBus::events_dropped`].
const PENDING: usize = 8;

/// The SocketCAN bus.
#[derive(Debug)]
pub struct SocketCanBus {
    ports: Vec<Port>,
    rcvbuf_bytes: usize,
    /// The socket for the interface queries (`None` only without interfaces).
    ctl: Option<UnixDatagram>,
    /// When the interfaces are checked next (see the module doc).
    next_check: tokio::time::Instant,
    pending: heapless::Deque<BusEvent, PENDING>,
    /// Frames received without a kernel timestamp (clock fallback used).
    pub untimestamped: u64,
    /// Received frames that could not be represented (never expected).
    pub unconvertible: u64,
    /// Interface checks done (link state polls).
    pub link_checks: u64,
    /// Interface events not delivered because the pending queue was full (never expected).
    pub events_dropped: u64,
    /// Frames the kernel dropped from the sockets' receive queues because they were full
    /// (`SO_RXQ_OVFL`), summed over the sockets: known when the next frame is read on the
    /// socket ([`Bus::rx_dropped`]).
    pub rx_dropped: u64,
}

/// The setup of the bus's sockets.
fn bus_setup(rcvbuf_bytes: usize) -> SocketSetup {
    SocketSetup {
        rcvbuf_bytes: Some(rcvbuf_bytes),
        sndbuf_bytes: None,
        error_frames: true,
    }
}

fn open_socket(name: &IfaceName, rcvbuf: usize) -> std::io::Result<AsyncFd<CanFdSocket>> {
    let s = open(name.as_str(), &bus_setup(rcvbuf))?;
    // Not `AsyncFd::new` / `with_interest` (deprecated, unsound) nor socketcan's tokio socket
    // (it waits for readable only, which misses the socket errors: module doc).
    // SAFETY: `s` owns its descriptor, which stays open and the same until the AsyncFd (which
    // owns `s`) is dropped; `as_raw_fd` always returns it.
    Ok(unsafe { AsyncFd::register_with_interest(s, Interest::READABLE | Interest::ERROR) }?)
}

/// How a socket error is handled.
fn is_transient(e: &std::io::Error) -> bool {
    matches!(
        e.kind(),
        std::io::ErrorKind::WouldBlock | std::io::ErrorKind::Interrupted
    )
}

impl SocketCanBus {
    /// Open the interfaces (duplicates shared). Fails when one cannot be opened at start.
    pub fn open(ifaces: &[IfaceName], rcvbuf_bytes: usize) -> Result<Self, BusError> {
        let mut ports: Vec<Port> = Vec::new();
        let mut ctl = None;
        for name in ifaces {
            if ports.iter().any(|p| p.name == *name) {
                continue;
            }
            let c = match ctl.take() {
                Some(c) => c,
                None => ctl_socket().map_err(|source| BusError::Io {
                    iface: *name,
                    source,
                })?,
            };
            let sock = open_socket(name, rcvbuf_bytes).map_err(|source| BusError::Io {
                iface: *name,
                source,
            })?;
            let ifindex = link_state(&c, name).map_or(0, |(i, _)| i);
            ctl = Some(c);
            ports.push(Port {
                name: *name,
                sock: Some(sock),
                ifindex,
                up: true,
                rx_dropped_last: 0,
            });
        }
        if ports.len() > 2 {
            return Err(BusError::Io {
                iface: ports[2].name,
                source: std::io::Error::other("at most two distinct interfaces"),
            });
        }
        let next_check = tokio::time::Instant::now() + LINK_CHECK_UP;
        Ok(Self {
            ports,
            rcvbuf_bytes,
            ctl,
            next_check,
            pending: heapless::Deque::new(),
            untimestamped: 0,
            unconvertible: 0,
            link_checks: 0,
            events_dropped: 0,
            rx_dropped: 0,
        })
    }

    fn push_event(&mut self, ev: BusEvent) {
        if self.pending.push_back(ev).is_err() {
            self.events_dropped += 1;
        }
    }

    fn pop_event(&mut self) -> Option<BusEvent> {
        self.pending.pop_front()
    }

    /// A frame read on port `i` as an event (counting the clock fallback and what cannot be
    /// represented).
    fn event(&mut self, i: usize, r: Received) -> Option<BusEvent> {
        if !r.kernel_time {
            self.untimestamped += 1;
        }
        if let (Some(n), Some(p)) = (r.rx_dropped, self.ports.get_mut(i)) {
            self.rx_dropped += u64::from(n.wrapping_sub(p.rx_dropped_last));
            p.rx_dropped_last = n;
        }
        match r.frame {
            Some(frame) => Some(BusEvent::Frame(TimedFrame {
                time: r.time,
                iface: self.ports[i].name,
                frame,
            })),
            None => {
                self.unconvertible += 1;
                None
            }
        }
    }

    /// A socket error on port `i`: mark it down (queueing [`BusEvent::Down`] once); drop the
    /// socket unless the error is `ENETDOWN` (link down, the binding stays valid).
    fn fail(&mut self, i: usize, e: &std::io::Error) {
        let p = &mut self.ports[i];
        if e.raw_os_error() != Some(libc::ENETDOWN) {
            p.sock = None;
        }
        if p.up {
            tracing::warn!("{}: {e}", p.name);
            p.up = false;
            let name = p.name;
            self.push_event(BusEvent::Down(name));
            self.next_check = tokio::time::Instant::now() + REOPEN_BACKOFF;
        }
    }

    /// Check every interface by name; queue the resulting events.
    fn check_links(&mut self) {
        self.link_checks += 1;
        for i in 0..self.ports.len() {
            let Some(ctl) = self.ctl.as_ref() else { return };
            let state = link_state(ctl, &self.ports[i].name);
            let p = &mut self.ports[i];
            let name = p.name;
            let same = state.is_some_and(|(idx, _)| idx == p.ifindex);
            if p.up {
                match state {
                    Some((_, true)) if same => {}
                    _ => {
                        tracing::warn!(
                            "{name}: {}",
                            if state.is_none() {
                                "interface gone"
                            } else if !same {
                                "interface re-created"
                            } else {
                                "interface down"
                            }
                        );
                        if !same {
                            p.sock = None;
                        }
                        p.up = false;
                        self.push_event(BusEvent::Down(name));
                    }
                }
            }
            let p = &mut self.ports[i];
            if !p.up {
                if let Some((idx, true)) = state {
                    if !(same && p.sock.is_some()) {
                        p.sock = None;
                        match open_socket(&name, self.rcvbuf_bytes) {
                            Ok(s) => {
                                p.sock = Some(s);
                                p.ifindex = idx;
                                p.rx_dropped_last = 0;
                            }
                            Err(e) => {
                                tracing::debug!("{name}: reopen failed: {e}");
                                continue;
                            }
                        }
                    }
                    p.up = true;
                    self.push_event(BusEvent::Up(name));
                }
            }
        }
        let period = if self.ports.iter().all(|p| p.up) {
            LINK_CHECK_UP
        } else {
            REOPEN_BACKOFF
        };
        self.next_check = tokio::time::Instant::now() + period;
    }

    /// One non-blocking read on port `i`.
    fn read_now(&mut self, i: usize) -> Option<BusEvent> {
        let r = {
            let sock = self.ports[i].sock.as_ref()?;
            read(sock.get_ref())
        };
        match r {
            Ok(r) => self.event(i, r),
            Err(e) if is_transient(&e) => None,
            Err(e) => {
                self.fail(i, &e);
                self.pop_event()
            }
        }
    }
}

/// Wait until port `p`'s socket is readable or has an error; then read (non-blocking).
async fn read_port(p: Option<&Port>) -> std::io::Result<Received> {
    let Some(s) = p.and_then(|p| p.sock.as_ref()) else {
        return std::future::pending().await;
    };
    loop {
        let mut g = s.ready(Interest::READABLE | Interest::ERROR).await?;
        match g.try_io(|inner| read(inner.get_ref())) {
            Ok(r) => return r,
            Err(_would_block) => continue,
        }
    }
}

impl Bus for SocketCanBus {
    async fn recv(&mut self) -> BusEvent {
        loop {
            if let Some(ev) = self.pop_event() {
                return ev;
            }
            let check = self.next_check;
            let (i, r) = tokio::select! {
                r = read_port(self.ports.first()) => (0, r),
                r = read_port(self.ports.get(1)) => (1, r),
                _ = tokio::time::sleep_until(check) => {
                    self.check_links();
                    continue;
                }
            };
            match r {
                Ok(r) => {
                    if let Some(ev) = self.event(i, r) {
                        return ev;
                    }
                }
                Err(e) if is_transient(&e) => {}
                Err(e) => self.fail(i, &e),
            }
        }
    }

    fn try_recv(&mut self) -> Option<BusEvent> {
        if let Some(ev) = self.pop_event() {
            return Some(ev);
        }
        for i in 0..self.ports.len() {
            if let Some(ev) = self.read_now(i) {
                return Some(ev);
            }
        }
        None
    }

    fn rx_dropped(&self) -> u64 {
        self.rx_dropped
    }

    fn send(&mut self, tf: &TimedFrame) -> Result<(), BusError> {
        let Some(i) = self.ports.iter().position(|p| p.name == tf.iface) else {
            return Err(BusError::NoSuchInterface(tf.iface));
        };
        let port = &self.ports[i];
        let Some(s) = port.sock.as_ref().filter(|_| port.up) else {
            return Err(BusError::Down(tf.iface));
        };
        // A frame that cannot be sent (never one of the gateway's own): nothing written.
        match write(s.get_ref(), &tf.frame) {
            Ok(_) => Ok(()),
            Err(e)
                if matches!(
                    e.raw_os_error(),
                    Some(libc::ENETDOWN | libc::ENODEV | libc::ENXIO)
                ) =>
            {
                self.fail(i, &e);
                Err(BusError::Down(tf.iface))
            }
            // a full buffer (EAGAIN, ENOBUFS) or another error: this frame only
            Err(e) => Err(BusError::Io {
                iface: tf.iface,
                source: e,
            }),
        }
    }

    fn now(&self) -> Timestamp {
        system_now()
    }

    fn real_time(&self) -> bool {
        true
    }
}

#[cfg(test)]
#[allow(clippy::expect_used, clippy::unwrap_used)]
mod tests {
    use super::*;

    #[test]
    fn a_full_event_queue_counts_the_events_it_cannot_hold_and_keeps_the_order() {
        let mut bus = SocketCanBus::open(&[], 1 << 16).expect("no interfaces to open");
        let (a, b) = (
            IfaceName::new("can0").expect("name"),
            IfaceName::new("can1").expect("name"),
        );
        bus.push_event(BusEvent::Down(a));
        bus.push_event(BusEvent::Up(b));
        for _ in 0..PENDING {
            bus.push_event(BusEvent::Down(b));
        }
        assert_eq!(bus.events_dropped, 2);
        assert_eq!(bus.pop_event(), Some(BusEvent::Down(a)));
        assert_eq!(bus.pop_event(), Some(BusEvent::Up(b)));
        let rest = std::iter::from_fn(|| bus.pop_event()).count();
        assert_eq!(rest, PENDING - 2);
    }
}
