//! The SocketCAN [`Bus`]: one non-blocking `socketcan::CanFdSocket` per distinct interface (CAN
//! FD and classic frames) in a tokio `AsyncFd`, `SO_RCVBUF` raised, `SO_TIMESTAMPNS` kernel
//! receive timestamps (fallback: the receive time read from the clock when the kernel sent none),
//! error frames enabled.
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

use super::{Bus, BusError, BusEvent};
use hodo_can::frame::{CanId, FdFlags, Frame, FrameKind, IfaceName, TimedFrame, Timestamp};
use socketcan::{CanAnyFrame, EmbeddedFrame, Frame as _, Socket as _, SocketOptions};
use std::os::fd::{AsRawFd, FromRawFd, OwnedFd};
use std::time::{Duration, SystemTime};
use tokio::io::unix::AsyncFd;
use tokio::io::Interest;

/// Interface check period while an interface is down (reopen poll).
pub const REOPEN_BACKOFF: Duration = Duration::from_millis(20);
/// Interface check period while every interface is up (fallback to the socket errors).
pub const LINK_CHECK_UP: Duration = Duration::from_millis(100);

struct Port {
    name: IfaceName,
    /// The socket (non-blocking), `None` after the interface disappeared.
    sock: Option<AsyncFd<socketcan::CanFdSocket>>,
    /// Index the socket is bound to.
    ifindex: i32,
    /// Last reported state (false between a `Down` and the next `Up`).
    up: bool,
}

impl std::fmt::Debug for Port {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Port").field("name", &self.name).field("open", &self.sock.is_some()).field("ifindex", &self.ifindex).field("up", &self.up).finish()
    }
}

/// Events waiting to be delivered (at most one per port and kind).
const PENDING: usize = 8;

/// The SocketCAN bus.
#[derive(Debug)]
pub struct SocketCanBus {
    ports: Vec<Port>,
    rcvbuf_bytes: usize,
    /// An `AF_UNIX` datagram socket for the interface ioctls (`None` only without interfaces).
    ctl: Option<OwnedFd>,
    /// When the interfaces are checked next (see the module doc).
    next_check: tokio::time::Instant,
    pending: [Option<BusEvent>; PENDING],
    /// Frames received without a kernel timestamp (clock fallback used).
    pub untimestamped: u64,
    /// Received frames that could not be represented (never expected).
    pub unconvertible: u64,
    /// Interface checks done (link state polls).
    pub link_checks: u64,
}

/// Current time as a [`Timestamp`] (ns since the UNIX epoch).
pub fn system_now() -> Timestamp {
    to_ts(SystemTime::now())
}

/// A kernel receive timestamp (or any [`SystemTime`]) as a [`Timestamp`]; 0 before the epoch.
pub fn to_ts(t: SystemTime) -> Timestamp {
    Timestamp(t.duration_since(SystemTime::UNIX_EPOCH).map_or(0, |d| d.as_nanos() as u64))
}

/// A control socket for [`link_state`].
pub fn ctl_socket() -> std::io::Result<OwnedFd> {
    // SAFETY: plain syscall; on success we own the new descriptor.
    let fd = unsafe { libc::socket(libc::AF_UNIX, libc::SOCK_DGRAM | libc::SOCK_CLOEXEC, 0) };
    if fd < 0 {
        return Err(std::io::Error::last_os_error());
    }
    // SAFETY: a fresh descriptor owned by nobody else.
    Ok(unsafe { OwnedFd::from_raw_fd(fd) })
}

/// The interface's index and whether it is administratively up (`IFF_UP`), by name, with
/// `SIOCGIFINDEX` / `SIOCGIFFLAGS` on `ctl`; `None` if there is no such interface (or the
/// query fails). No allocation.
pub fn link_state(ctl: &OwnedFd, name: &IfaceName) -> Option<(i32, bool)> {
    // SAFETY: a zeroed ifreq is valid; the name (<= 15 bytes) is copied with its NUL kept;
    // the ioctls only write inside the struct; the union fields read are the ones just set.
    unsafe {
        let mut ifr: libc::ifreq = std::mem::zeroed();
        for (d, s) in ifr.ifr_name.iter_mut().zip(name.as_str().as_bytes().iter().take(libc::IFNAMSIZ - 1)) {
            *d = *s as libc::c_char;
        }
        if libc::ioctl(ctl.as_raw_fd(), libc::SIOCGIFINDEX, &mut ifr) != 0 {
            return None;
        }
        let index = ifr.ifr_ifru.ifru_ifindex;
        if libc::ioctl(ctl.as_raw_fd(), libc::SIOCGIFFLAGS, &mut ifr) != 0 {
            return None;
        }
        let flags = ifr.ifr_ifru.ifru_flags;
        Some((index, flags & libc::IFF_UP as libc::c_short != 0))
    }
}

/// Whether the interface exists and is administratively up.
pub fn iface_is_up(name: &IfaceName) -> bool {
    ctl_socket().ok().and_then(|c| link_state(&c, name)).is_some_and(|(_, up)| up)
}

fn open_socket(name: &IfaceName, rcvbuf: usize) -> std::io::Result<AsyncFd<socketcan::CanFdSocket>> {
    let s = socketcan::CanFdSocket::open(name.as_str())?;
    s.set_nonblocking(true)?;
    s.set_recv_timestamp(true)?;
    s.set_error_filter_accept_all()?;
    let v = libc::c_int::try_from(rcvbuf).unwrap_or(libc::c_int::MAX);
    // SO_RCVBUFFORCE (needs CAP_NET_ADMIN) first, then the capped SO_RCVBUF.
    if s.set_socket_option_int(libc::SOL_SOCKET, libc::SO_RCVBUFFORCE, v).is_err() {
        s.set_socket_option_int(libc::SOL_SOCKET, libc::SO_RCVBUF, v)?;
    }
    // SAFETY: `s` owns its descriptor, which stays open and the same until the AsyncFd (which
    // owns `s`) is dropped; `as_raw_fd` always returns it.
    Ok(unsafe { AsyncFd::register_with_interest(s, Interest::READABLE | Interest::ERROR) }?)
}

/// How a socket error is handled.
fn is_transient(e: &std::io::Error) -> bool {
    matches!(e.kind(), std::io::ErrorKind::WouldBlock | std::io::ErrorKind::Interrupted)
}

/// Our frame from a socketcan frame (`None` if it cannot be represented).
pub fn from_socketcan(f: &CanAnyFrame) -> Option<Frame> {
    let id = |ext: bool, raw: u32| if ext { CanId::extended(raw) } else { u16::try_from(raw).ok().and_then(CanId::standard) };
    match f {
        CanAnyFrame::Normal(d) => Frame::classic(id(d.is_extended(), d.raw_id())?, d.data()).ok(),
        CanAnyFrame::Remote(r) => Frame::remote(id(r.is_extended(), r.raw_id())?, r.dlc() as u8).ok(),
        CanAnyFrame::Error(e) => Frame::error(e.error_bits(), e.data()).ok(),
        CanAnyFrame::Fd(d) => Frame::fd(id(d.is_extended(), d.raw_id())?, d.data(), FdFlags(d.flags().bits() & 0x3)).ok(),
    }
}

/// Our data frame as a socketcan frame (the FD flags BRS and ESI carried over); `None` for
/// remote and error frames, which the gateway and the simulator never send.
pub fn to_socketcan(f: &Frame) -> Option<CanAnyFrame> {
    if f.kind() != FrameKind::Data {
        return None;
    }
    let id = match f.id() {
        CanId::Standard(r) => socketcan::Id::Standard(socketcan::StandardId::new(r)?),
        CanId::Extended(r) => socketcan::Id::Extended(socketcan::ExtendedId::new(r)?),
    };
    if f.is_fd() {
        let flags = socketcan::id::FdFlags::from_bits_truncate(f.flags().0 & (FdFlags::BRS | FdFlags::ESI));
        socketcan::CanFdFrame::with_flags(id, f.data(), flags).map(CanAnyFrame::Fd)
    } else {
        socketcan::CanDataFrame::new(id, f.data()).map(CanAnyFrame::Normal)
    }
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
                None => ctl_socket().map_err(|source| BusError::Io { iface: *name, source })?,
            };
            let sock = open_socket(name, rcvbuf_bytes).map_err(|source| BusError::Io { iface: *name, source })?;
            let ifindex = link_state(&c, name).map_or(0, |(i, _)| i);
            ctl = Some(c);
            ports.push(Port { name: *name, sock: Some(sock), ifindex, up: true });
        }
        if ports.len() > 2 {
            return Err(BusError::Io { iface: ports[2].name, source: std::io::Error::other("at most two distinct interfaces") });
        }
        let next_check = tokio::time::Instant::now() + LINK_CHECK_UP;
        Ok(Self { ports, rcvbuf_bytes, ctl, next_check, pending: [None; PENDING], untimestamped: 0, unconvertible: 0, link_checks: 0 })
    }

    fn push_event(&mut self, ev: BusEvent) {
        if let Some(slot) = self.pending.iter_mut().find(|p| p.is_none()) {
            *slot = Some(ev);
        }
    }

    fn pop_event(&mut self) -> Option<BusEvent> {
        let ev = self.pending[0].take()?;
        self.pending.rotate_left(1);
        Some(ev)
    }

    fn convert(&mut self, i: usize, f: CanAnyFrame, ts: Option<SystemTime>) -> Option<BusEvent> {
        let time = match ts {
            Some(t) => to_ts(t),
            None => {
                self.untimestamped += 1;
                system_now()
            }
        };
        match from_socketcan(&f) {
            Some(frame) => Some(BusEvent::Frame(TimedFrame { time, iface: self.ports[i].name, frame })),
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
                        tracing::warn!("{name}: {}", if state.is_none() { "interface gone" } else if !same { "interface re-created" } else { "interface down" });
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
        let period = if self.ports.iter().all(|p| p.up) { LINK_CHECK_UP } else { REOPEN_BACKOFF };
        self.next_check = tokio::time::Instant::now() + period;
    }

    /// One non-blocking read on port `i`.
    fn read_now(&mut self, i: usize) -> Option<BusEvent> {
        let r = {
            let sock = self.ports[i].sock.as_ref()?;
            sock.get_ref().read_frame_with_timestamps()
        };
        match r {
            Ok((f, ts)) => self.convert(i, f, ts.socket),
            Err(e) if is_transient(&e) => None,
            Err(e) => {
                self.fail(i, &e);
                self.pop_event()
            }
        }
    }
}

/// Wait until port `p`'s socket is readable or has an error; then read (non-blocking).
async fn read_port(p: Option<&Port>) -> std::io::Result<(CanAnyFrame, socketcan::CanTimestamps)> {
    let Some(s) = p.and_then(|p| p.sock.as_ref()) else {
        return std::future::pending().await;
    };
    loop {
        let mut g = s.ready(Interest::READABLE | Interest::ERROR).await?;
        match g.try_io(|inner| inner.get_ref().read_frame_with_timestamps()) {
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
                Ok((f, ts)) => {
                    if let Some(ev) = self.convert(i, f, ts.socket) {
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

    fn send(&mut self, tf: &TimedFrame) -> Result<(), BusError> {
        let Some(i) = self.ports.iter().position(|p| p.name == tf.iface) else {
            return Err(BusError::NoSuchInterface(tf.iface));
        };
        let port = &self.ports[i];
        let Some(s) = port.sock.as_ref().filter(|_| port.up) else {
            return Err(BusError::Down(tf.iface));
        };
        let s = s.get_ref();
        // Not representable (never for the gateway's own frames): nothing to send.
        let Some(frame) = to_socketcan(&tf.frame) else { return Ok(()) };
        let res = s.write_frame(&frame);
        match res {
            Ok(()) => Ok(()),
            Err(e) if matches!(e.raw_os_error(), Some(libc::ENETDOWN | libc::ENODEV | libc::ENXIO)) => {
                self.fail(i, &e);
                Err(BusError::Down(tf.iface))
            }
            // a full buffer (EAGAIN, ENOBUFS) or another error: this frame only
            Err(e) => Err(BusError::Io { iface: tf.iface, source: e }),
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
mod tests {
    use super::*;

    #[test]
    fn link_state_reads_index_and_up_flag_of_loopback_and_none_for_a_missing_interface() {
        let ctl = ctl_socket().expect("AF_UNIX socket");
        let lo = IfaceName::new("lo").expect("name");
        let sys_index: i32 = std::fs::read_to_string("/sys/class/net/lo/ifindex").expect("sysfs").trim().parse().expect("index");
        assert_eq!(link_state(&ctl, &lo), Some((sys_index, true)));
        assert!(iface_is_up(&lo));
        let missing = IfaceName::new("nosuchif0").expect("name");
        assert_eq!(link_state(&ctl, &missing), None);
        assert!(!iface_is_up(&missing));
        // the longest legal name (15 bytes) keeps its NUL terminator
        assert_eq!(link_state(&ctl, &IfaceName::new("abcdefghijklmno").expect("name")), None);
    }
}
