//! One SocketCAN socket: open and set up ([`open`]), read a frame with its receive time
//! ([`read`]), wait for one ([`wait_readable`]), write one ([`write`]), the kernel-timestamp
//! time base ([`to_ts`], [`system_now`]) and the interface's link state by name
//! ([`link_state`], [`iface_is_up`]).

use super::convert::{from_socketcan, to_socketcan};
use hodo_can::frame::{Frame, IfaceName, Timestamp};
use socketcan::{CanFdSocket, Socket as _, SocketOptions};
use std::io;
use std::os::fd::{AsFd as _, AsRawFd as _};
use std::os::unix::net::UnixDatagram;
use std::time::{Duration, SystemTime};

/// How [`open`] sets up a socket beyond what every socket gets: CAN FD (classic frames too),
/// non-blocking, kernel receive timestamps (`SO_TIMESTAMPNS`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct SocketSetup {
    /// Receive buffer: `SO_RCVBUFFORCE` (needs `CAP_NET_ADMIN`), else `SO_RCVBUF` (capped by
    /// the kernel at `net.core.rmem_max`; a failure of this one fails the open). `None` keeps
    /// the default.
    pub rcvbuf_bytes: Option<usize>,
    /// Send buffer (`SO_SNDBUF`, best effort: a failure is ignored). `None` keeps the default.
    pub sndbuf_bytes: Option<usize>,
    /// Receive error frames, every error class (`CAN_RAW_ERR_FILTER` = `CAN_ERR_MASK`).
    pub error_frames: bool,
}

/// Open a CAN FD raw socket on the interface `name` and set it up (see [`SocketSetup`]).
pub fn open(name: &str, setup: &SocketSetup) -> io::Result<CanFdSocket> {
    let s = CanFdSocket::open(name)?;
    s.set_nonblocking(true)?;
    s.set_recv_timestamp(true)?;
    if setup.error_frames {
        s.set_error_filter_accept_all()?;
    }
    if let Some(bytes) = setup.rcvbuf_bytes {
        let v = libc::c_int::try_from(bytes).unwrap_or(libc::c_int::MAX);
        if s.set_socket_option_int(libc::SOL_SOCKET, libc::SO_RCVBUFFORCE, v)
            .is_err()
        {
            s.as_raw_socket().set_recv_buffer_size(bytes)?;
        }
    }
    if let Some(bytes) = setup.sndbuf_bytes {
        let _ = s.as_raw_socket().set_send_buffer_size(bytes);
    }
    Ok(s)
}

/// A frame read from a socket, with its receive time.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Received {
    /// The frame; `None` when it cannot be represented (see [`super::from_socketcan`]; never
    /// for a frame the kernel delivers).
    pub frame: Option<Frame>,
    /// The kernel's receive timestamp, or [`system_now`] right after the read when the kernel
    /// sent none (`kernel_time` false).
    pub time: Timestamp,
    /// Whether `time` is the kernel's receive timestamp.
    pub kernel_time: bool,
}

/// Read one frame (`WouldBlock` when none is queued on the non-blocking socket; a socket
/// error, e.g. `ENETDOWN` after the link went down, comes back once as the error).
pub fn read(sock: &CanFdSocket) -> io::Result<Received> {
    let (f, ts) = sock.read_frame_with_timestamps()?;
    let (time, kernel_time) = match ts.socket {
        Some(t) => (to_ts(t), true),
        None => (system_now(), false),
    };
    Ok(Received {
        frame: from_socketcan(&f),
        time,
        kernel_time,
    })
}

/// Write one data frame without blocking (a full buffer is `WouldBlock` / `ENOBUFS`);
/// `Ok(false)`, nothing written, for a frame [`super::to_socketcan`] does not send (remote,
/// error).
pub fn write(sock: &CanFdSocket, f: &Frame) -> io::Result<bool> {
    let Some(frame) = to_socketcan(f) else {
        return Ok(false);
    };
    sock.write_frame(&frame)?;
    Ok(true)
}

/// Wait until the socket has a frame or an error to read (`poll`, `POLLIN`; an error is always
/// reported), at most `timeout` (`None`: no limit). `Ok(false)` on timeout or when a signal
/// interrupted the wait.
pub fn wait_readable(sock: &CanFdSocket, timeout: Option<Duration>) -> io::Result<bool> {
    use nix::poll::{poll, PollFd, PollFlags, PollTimeout};
    let timeout = timeout.map_or(PollTimeout::NONE, |d| {
        PollTimeout::try_from(d).unwrap_or(PollTimeout::MAX)
    });
    match poll(&mut [PollFd::new(sock.as_fd(), PollFlags::POLLIN)], timeout) {
        Ok(n) => Ok(n > 0),
        Err(nix::errno::Errno::EINTR) => Ok(false),
        Err(e) => Err(e.into()),
    }
}

/// Current time as a [`Timestamp`] (ns since the UNIX epoch): the clock of the kernel's
/// receive timestamps (`CLOCK_REALTIME`).
pub fn system_now() -> Timestamp {
    to_ts(SystemTime::now())
}

/// A kernel receive timestamp (or any [`SystemTime`]) as a [`Timestamp`]; 0 before the epoch.
pub fn to_ts(t: SystemTime) -> Timestamp {
    Timestamp(
        t.duration_since(SystemTime::UNIX_EPOCH)
            .map_or(0, |d| d.as_nanos() as u64),
    )
}

/// A socket for the interface queries of [`link_state`] (an unbound `AF_UNIX` datagram socket:
/// the interface ioctls work on any socket).
pub fn ctl_socket() -> io::Result<UnixDatagram> {
    UnixDatagram::unbound()
}

/// The interface's index and whether it is administratively up (`IFF_UP`), by name, with
/// `SIOCGIFINDEX` / `SIOCGIFFLAGS` on `ctl`; `None` if there is no such interface (or the
/// query fails). No allocation.
pub fn link_state(ctl: &UnixDatagram, name: &IfaceName) -> Option<(i32, bool)> {
    // No safe wrapper exists for SIOCGIFFLAGS (neither std, nix nor socketcan has one; nix's
    // getifaddrs allocates a list of every interface).
    // SAFETY: a zeroed ifreq is valid; the name (<= 15 bytes) is copied with its NUL kept; the
    // ioctls only write inside the struct, which outlives them; the union fields read are the
    // ones the ioctl just set.
    unsafe {
        let mut ifr: libc::ifreq = std::mem::zeroed();
        for (d, s) in ifr
            .ifr_name
            .iter_mut()
            .zip(name.as_str().as_bytes().iter().take(libc::IFNAMSIZ - 1))
        {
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
    ctl_socket()
        .ok()
        .and_then(|c| link_state(&c, name))
        .is_some_and(|(_, up)| up)
}

#[cfg(test)]
#[allow(clippy::expect_used, clippy::unwrap_used)]
mod tests {
    use super::*;

    #[test]
    fn link_state_reads_index_and_up_flag_of_loopback_and_none_for_a_missing_interface() {
        let ctl = ctl_socket().expect("AF_UNIX socket");
        let lo = IfaceName::new("lo").expect("name");
        let sys_index: i32 = std::fs::read_to_string("/sys/class/net/lo/ifindex")
            .expect("sysfs")
            .trim()
            .parse()
            .expect("index");
        assert_eq!(link_state(&ctl, &lo), Some((sys_index, true)));
        assert!(iface_is_up(&lo));
        let missing = IfaceName::new("nosuchif0").expect("name");
        assert_eq!(link_state(&ctl, &missing), None);
        assert!(!iface_is_up(&missing));
        // the longest legal name (15 bytes) keeps its NUL terminator
        assert_eq!(
            link_state(&ctl, &IfaceName::new("abcdefghijklmno").expect("name")),
            None
        );
    }

    #[test]
    fn opening_a_missing_interface_fails_with_its_error() {
        let e = open("nosuchif0", &SocketSetup::default()).expect_err("no such interface");
        assert!(
            e.kind() == io::ErrorKind::NotFound || e.raw_os_error() == Some(libc::ENODEV),
            "{e}"
        );
    }

    #[test]
    fn receive_times_are_ns_since_the_epoch() {
        let t = SystemTime::UNIX_EPOCH + Duration::new(1_700_000_000, 123_456_789);
        assert_eq!(to_ts(t), Timestamp(1_700_000_000_123_456_789));
        assert_eq!(
            to_ts(SystemTime::UNIX_EPOCH - Duration::from_secs(1)),
            Timestamp(0)
        );
    }
}
