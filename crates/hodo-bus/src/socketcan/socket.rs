//! One SocketCAN socket: open and set up ([`open`]), read a frame with its receive time and the
//! kernel's count of frames dropped from the socket's receive queue ([`read`]), wait for one ([`wait_readable`]), write one ([`write`]), the kernel-timestamp
//! time base ([`to_ts`], [`system_now`]) and the interface's link state by name
//! ([`link_state`], [`iface_is_up`]).

use super::convert::{from_kernel, to_kernel, zeroed_frame, CANFD_MTU, CAN_MTU};
use hodo_can::frame::{Frame, IfaceName, Timestamp};
use socketcan::{CanFdSocket, Socket as _, SocketOptions};
use std::io;
use std::os::fd::{AsFd as _, AsRawFd as _};
use std::os::unix::net::UnixDatagram;
use std::time::{Duration, SystemTime};

/// How [`open`] sets up a socket beyond what every socket gets: CAN FD (classic frames too),
/// non-blocking, kernel receive timestamps (`SO_TIMESTAMPNS`), the receive-queue drop counter
/// (`SO_RXQ_OVFL`: every received frame carries the number of frames the kernel dropped for
/// this socket so far, because its receive buffer was full).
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
    s.set_socket_option_int(libc::SOL_SOCKET, libc::SO_RXQ_OVFL, 1)?;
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
    /// The frame; `None` when it cannot be represented (see [`super::from_kernel`]; never
    /// for a frame the kernel delivers).
    pub frame: Option<Frame>,
    /// The kernel's receive timestamp, or [`system_now`] right after the read when the kernel
    /// sent none (`kernel_time` false).
    pub time: Timestamp,
    /// Whether `time` is the kernel's receive timestamp.
    pub kernel_time: bool,
    /// Frames the kernel dropped for this socket so far (`SO_RXQ_OVFL`, a running total modulo
    /// 2^32 kept by the kernel), `None` when the message carried no count.
    pub rx_dropped: Option<u32>,
}

/// The control-message buffer of [`read`]: room for `SO_TIMESTAMPNS` (a `timespec`) and
/// `SO_RXQ_OVFL` (a `u32`), with headroom, aligned for `cmsghdr`.
#[repr(C, align(8))]
struct Ctrl([u8; 128]);

/// One `recvmsg` on `fd` into `raw`, with its control messages parsed: the length read, the
/// `SO_TIMESTAMPNS` time and the `SO_RXQ_OVFL` count. No allocation.
fn recv_raw(
    fd: std::os::fd::RawFd,
    raw: &mut libc::canfd_frame,
) -> io::Result<(usize, Option<libc::timespec>, Option<u32>)> {
    // socketcan's `read_frame_with_timestamps` drops every control message but the timestamps,
    // and no safe wrapper (std, nix without allocation, socketcan) returns SO_RXQ_OVFL.
    // SAFETY: the iovec points at `raw` (a plain C struct, any bytes valid) with its size; the
    // control buffer is `ctrl`, aligned for cmsghdr, with its size; both outlive the call. The
    // CMSG_* macros only walk inside `msg.msg_control` up to `msg_controllen` as set by the
    // kernel, and each payload is read unaligned after checking its length.
    unsafe {
        let mut ctrl = Ctrl([0u8; 128]);
        let mut iov = libc::iovec {
            iov_base: (raw as *mut libc::canfd_frame).cast::<libc::c_void>(),
            iov_len: CANFD_MTU,
        };
        let mut msg: libc::msghdr = std::mem::zeroed();
        msg.msg_iov = &mut iov;
        msg.msg_iovlen = 1;
        msg.msg_control = ctrl.0.as_mut_ptr().cast::<libc::c_void>();
        msg.msg_controllen = ctrl.0.len() as _;
        let n = libc::recvmsg(fd, &mut msg, 0);
        if n < 0 {
            return Err(io::Error::last_os_error());
        }
        let ts_len = libc::CMSG_LEN(std::mem::size_of::<libc::timespec>() as u32) as usize;
        let u32_len = libc::CMSG_LEN(std::mem::size_of::<u32>() as u32) as usize;
        let (mut ts, mut dropped) = (None, None);
        let mut c = libc::CMSG_FIRSTHDR(&msg);
        while !c.is_null() {
            let (level, kind, len) = ((*c).cmsg_level, (*c).cmsg_type, (*c).cmsg_len as usize);
            let data = libc::CMSG_DATA(c);
            match (level, kind) {
                (libc::SOL_SOCKET, libc::SO_TIMESTAMPNS) if len >= ts_len => {
                    ts = Some(std::ptr::read_unaligned(data.cast::<libc::timespec>()));
                }
                (libc::SOL_SOCKET, libc::SO_RXQ_OVFL) if len >= u32_len => {
                    dropped = Some(std::ptr::read_unaligned(data.cast::<u32>()));
                }
                _ => {}
            }
            c = libc::CMSG_NXTHDR(&msg, c);
        }
        Ok((n as usize, ts, dropped))
    }
}

/// Read one frame (`WouldBlock` when none is queued on the non-blocking socket; a socket
/// error, e.g. `ENETDOWN` after the link went down, comes back once as the error).
pub fn read(sock: &CanFdSocket) -> io::Result<Received> {
    let mut raw = zeroed_frame();
    let (n, ts, rx_dropped) = recv_raw(sock.as_raw_fd(), &mut raw)?;
    let frame = match from_kernel(&raw, n) {
        Some(f) => Some(f),
        None if n == CAN_MTU || n == CANFD_MTU => None,
        None => return Err(io::Error::from(io::ErrorKind::InvalidData)),
    };
    let (time, kernel_time) = match ts {
        Some(t) => (
            Timestamp(
                u64::try_from(t.tv_sec)
                    .unwrap_or(0)
                    .saturating_mul(1_000_000_000)
                    .saturating_add(u64::try_from(t.tv_nsec).unwrap_or(0)),
            ),
            true,
        ),
        None => (system_now(), false),
    };
    Ok(Received {
        frame,
        time,
        kernel_time,
        rx_dropped,
    })
}

/// Write one data frame without blocking (a full buffer is `WouldBlock` / `ENOBUFS`);
/// `Ok(false)`, nothing written, for a frame [`super::to_kernel`] does not send (remote,
/// error).
pub fn write(sock: &CanFdSocket, f: &Frame) -> io::Result<bool> {
    let Some((raw, mtu)) = to_kernel(f) else {
        return Ok(false);
    };
    // SAFETY: `raw` is a plain C struct of at least `mtu` bytes that outlives the call.
    let n = unsafe {
        libc::write(
            sock.as_raw_fd(),
            (&raw as *const libc::canfd_frame).cast::<libc::c_void>(),
            mtu,
        )
    };
    match usize::try_from(n) {
        Ok(n) if n == mtu => Ok(true),
        Ok(_) => Err(io::Error::new(
            io::ErrorKind::WriteZero,
            "short write of a CAN frame",
        )),
        Err(_) => Err(io::Error::last_os_error()),
    }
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
