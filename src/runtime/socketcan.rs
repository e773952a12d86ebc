//! The SocketCAN [`Bus`]: one `socketcan::tokio::CanFdSocket` per distinct interface (CAN FD and
//! classic frames), `SO_RCVBUF` raised, `SO_TIMESTAMPNS` kernel receive timestamps (fallback: the
//! receive time read from the clock when the kernel sent none), error frames enabled.
//!
//! Interface down / removed: a read or write error other than "would block" drops that socket
//! and reports [`BusEvent::Down`]; every [`REOPEN_BACKOFF`] (≤ 50 ms) the driver checks
//! `/sys/class/net/IF/flags` for `IFF_UP` and reopens the socket by name (so a removed and
//! re-created interface, with a new ifindex, is picked up), then reports [`BusEvent::Up`]. So the
//! gateway resumes within one backoff period (+ open time) of the interface returning.

use super::{Bus, BusError, BusEvent};
use crate::frame::{CanId, FdFlags, Frame, IfaceName, TimedFrame, Timestamp};
use socketcan::{CanAnyFrame, EmbeddedFrame, Frame as _, SocketOptions};
use std::time::{Duration, SystemTime};

/// Reopen poll period while an interface is down.
pub const REOPEN_BACKOFF: Duration = Duration::from_millis(20);

struct Port {
    name: IfaceName,
    /// (async socket for waiting, a dup of its fd for non-blocking drains with timestamps).
    sock: Option<(socketcan::tokio::CanFdSocket, socketcan::CanFdSocket)>,
}

impl std::fmt::Debug for Port {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Port").field("name", &self.name).field("open", &self.sock.is_some()).finish()
    }
}

/// The SocketCAN bus.
#[derive(Debug)]
pub struct SocketCanBus {
    ports: Vec<Port>,
    rcvbuf_bytes: usize,
    /// Frames received without a kernel timestamp (clock fallback used).
    pub untimestamped: u64,
    /// Received frames that could not be represented (never expected).
    pub unconvertible: u64,
}

/// Current time as a [`Timestamp`] (ns since the UNIX epoch).
pub fn system_now() -> Timestamp {
    to_ts(SystemTime::now())
}

fn to_ts(t: SystemTime) -> Timestamp {
    Timestamp(t.duration_since(SystemTime::UNIX_EPOCH).map_or(0, |d| d.as_nanos() as u64))
}

/// Whether the interface exists and is administratively up (`/sys/class/net/IF/flags`).
pub fn iface_is_up(name: &IfaceName) -> bool {
    std::fs::read_to_string(format!("/sys/class/net/{name}/flags"))
        .ok()
        .and_then(|s| u32::from_str_radix(s.trim().trim_start_matches("0x"), 16).ok())
        .is_some_and(|f| f & 1 != 0)
}

/// The async socket and a synchronous handle on a dup of its (non-blocking) file descriptor.
fn open_pair(name: &IfaceName, rcvbuf: usize) -> std::io::Result<(socketcan::tokio::CanFdSocket, socketcan::CanFdSocket)> {
    use std::os::fd::{AsRawFd, FromRawFd, OwnedFd};
    let s = open_socket(name, rcvbuf)?;
    // SAFETY: `dup` of a valid open fd; on success we own the new descriptor exclusively.
    let fd = unsafe { libc::dup(s.as_raw_fd()) };
    if fd < 0 {
        return Err(std::io::Error::last_os_error());
    }
    // SAFETY: `fd` is a freshly duplicated descriptor owned by nobody else.
    let owned = unsafe { OwnedFd::from_raw_fd(fd) };
    Ok((s, socketcan::CanFdSocket::from(owned)))
}

fn open_socket(name: &IfaceName, rcvbuf: usize) -> std::io::Result<socketcan::tokio::CanFdSocket> {
    let s = socketcan::tokio::CanFdSocket::open(name.as_str())?;
    s.set_recv_timestamp(true)?;
    s.set_error_filter_accept_all()?;
    let v = libc::c_int::try_from(rcvbuf).unwrap_or(libc::c_int::MAX);
    // SO_RCVBUFFORCE (needs CAP_NET_ADMIN) first, then the capped SO_RCVBUF.
    if s.set_socket_option_int(libc::SOL_SOCKET, libc::SO_RCVBUFFORCE, v).is_err() {
        s.set_socket_option_int(libc::SOL_SOCKET, libc::SO_RCVBUF, v)?;
    }
    Ok(s)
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

fn sc_id(id: CanId) -> Option<socketcan::Id> {
    Some(match id {
        CanId::Standard(r) => socketcan::Id::Standard(socketcan::StandardId::new(r)?),
        CanId::Extended(r) => socketcan::Id::Extended(socketcan::ExtendedId::new(r)?),
    })
}

impl SocketCanBus {
    /// Open the interfaces (duplicates shared). Fails when one cannot be opened at start.
    pub fn open(ifaces: &[IfaceName], rcvbuf_bytes: usize) -> Result<Self, BusError> {
        let mut ports: Vec<Port> = Vec::new();
        for name in ifaces {
            if ports.iter().any(|p| p.name == *name) {
                continue;
            }
            let sock = open_pair(name, rcvbuf_bytes).map_err(|source| BusError::Io { iface: *name, source })?;
            ports.push(Port { name: *name, sock: Some(sock) });
        }
        Ok(Self { ports, rcvbuf_bytes, untimestamped: 0, unconvertible: 0 })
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

    fn fail(&mut self, i: usize, e: &std::io::Error) -> BusEvent {
        let p = &mut self.ports[i];
        tracing::warn!("{}: {e}", p.name);
        p.sock = None;
        BusEvent::Down(p.name)
    }

    fn try_reopen(&mut self) -> Option<BusEvent> {
        for p in self.ports.iter_mut().filter(|p| p.sock.is_none()) {
            if iface_is_up(&p.name) {
                if let Ok(s) = open_pair(&p.name, self.rcvbuf_bytes) {
                    p.sock = Some(s);
                    return Some(BusEvent::Up(p.name));
                }
            }
        }
        None
    }
}

async fn read_port(p: Option<&Port>) -> std::io::Result<(CanAnyFrame, socketcan::CanTimestamps)> {
    match p.and_then(|p| p.sock.as_ref()) {
        Some((s, _)) => s.read_frame_with_timestamps().await,
        None => std::future::pending().await,
    }
}

impl Bus for SocketCanBus {
    async fn recv(&mut self) -> BusEvent {
        loop {
            let any_down = self.ports.iter().any(|p| p.sock.is_none());
            let (i, r) = tokio::select! {
                r = read_port(self.ports.first()) => (0, r),
                r = read_port(self.ports.get(1)) => (1, r),
                _ = tokio::time::sleep(REOPEN_BACKOFF), if any_down => {
                    match self.try_reopen() {
                        Some(ev) => return ev,
                        None => continue,
                    }
                }
            };
            match r {
                Ok((f, ts)) => {
                    if let Some(ev) = self.convert(i, f, ts.socket) {
                        return ev;
                    }
                }
                Err(e) if e.kind() == std::io::ErrorKind::WouldBlock || e.kind() == std::io::ErrorKind::Interrupted => {}
                Err(e) => return self.fail(i, &e),
            }
        }
    }

    fn try_recv(&mut self) -> Option<BusEvent> {
        for i in 0..self.ports.len() {
            let Some((_, raw)) = self.ports[i].sock.as_ref() else { continue };
            // The non-blocking fd: a direct recvmsg, no readiness wait.
            match socketcan::Socket::read_frame_with_timestamps(raw) {
                Ok((f, ts)) => {
                    if let Some(ev) = self.convert(i, f, ts.socket) {
                        return Some(ev);
                    }
                }
                Err(e) if e.kind() == std::io::ErrorKind::WouldBlock || e.kind() == std::io::ErrorKind::Interrupted => {}
                Err(e) => return Some(self.fail(i, &e)),
            }
        }
        None
    }

    fn send(&mut self, tf: &TimedFrame) -> Result<(), BusError> {
        let Some(i) = self.ports.iter().position(|p| p.name == tf.iface) else {
            return Err(BusError::NoSuchInterface(tf.iface));
        };
        let Some((s, _)) = self.ports[i].sock.as_ref() else {
            return Err(BusError::Down(tf.iface));
        };
        let f = &tf.frame;
        let id = sc_id(f.id()).ok_or(BusError::NoSuchInterface(tf.iface))?;
        let res = if f.is_fd() {
            let mut flags = socketcan::id::FdFlags::empty();
            if f.flags().brs() {
                flags |= socketcan::id::FdFlags::BRS;
            }
            match socketcan::CanFdFrame::with_flags(id, f.data(), flags) {
                Some(fd) => s.try_write_frame(&fd),
                None => return Ok(()),
            }
        } else {
            match socketcan::CanDataFrame::new(id, f.data()) {
                Some(d) => s.try_write_frame(&d),
                None => return Ok(()),
            }
        };
        match res {
            Ok(()) => Ok(()),
            Err(e) if e.kind() == std::io::ErrorKind::WouldBlock => Err(BusError::Io { iface: tf.iface, source: e }),
            Err(e) => {
                let ev = self.fail(i, &e);
                let _ = ev;
                Err(BusError::Down(tf.iface))
            }
        }
    }

    fn now(&self) -> Timestamp {
        system_now()
    }

    fn real_time(&self) -> bool {
        true
    }
}
