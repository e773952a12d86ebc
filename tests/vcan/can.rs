//! A minimal raw SocketCAN socket for the tests (classic, FD and error frames; kernel receive
//! timestamps), written directly on libc so that the tests see exactly what the kernel delivers.
//! Frames are converted to and from [`hodo_can::frame::Frame`].

use hodo_can::frame::{CanId, FdFlags, Frame, FrameKind};
use std::io;
use std::os::fd::{AsRawFd, FromRawFd, OwnedFd};
use std::time::Duration;

const AF_CAN: libc::c_int = 29;
const CAN_RAW: libc::c_int = 1;
const SOL_CAN_RAW: libc::c_int = 101;
const CAN_RAW_ERR_FILTER: libc::c_int = 2;
const CAN_RAW_FD_FRAMES: libc::c_int = 5;
const CAN_EFF_FLAG: u32 = 0x8000_0000;
const CAN_RTR_FLAG: u32 = 0x4000_0000;
const CAN_ERR_FLAG: u32 = 0x2000_0000;
const CAN_EFF_MASK: u32 = 0x1FFF_FFFF;
const CAN_SFF_MASK: u32 = 0x7FF;
const CAN_ERR_MASK: u32 = 0x1FFF_FFFF;
const CANFD_FDF: u8 = 0x04;
const SIOCGSTAMPNS: libc::c_ulong = 0x8907;
const CAN_MTU: usize = 16;
const CANFD_MTU: usize = 72;

#[repr(C)]
struct SockaddrCan {
    family: u16,
    ifindex: libc::c_int,
    addr: [u8; 16],
}

/// `struct canfd_frame` (its first 16 bytes are a `struct can_frame` with `len` as DLC).
#[repr(C)]
#[derive(Clone, Copy)]
struct RawFrame {
    can_id: u32,
    len: u8,
    flags: u8,
    res0: u8,
    len8_dlc: u8,
    data: [u8; 64],
}

/// One received frame with its kernel receive timestamp (ns since the epoch).
#[derive(Debug, Clone, Copy)]
pub struct Rx {
    /// Kernel receive time (SIOCGSTAMPNS), ns since the Unix epoch.
    pub ts_ns: u64,
    /// The frame.
    pub frame: Frame,
}

/// A raw CAN socket bound to one interface, FD frames on, all error classes received.
#[derive(Debug)]
pub struct CanSocket {
    fd: OwnedFd,
}

fn cvt(r: libc::c_int) -> io::Result<libc::c_int> {
    if r < 0 {
        Err(io::Error::last_os_error())
    } else {
        Ok(r)
    }
}

impl CanSocket {
    /// Open and bind; `rcvbuf` bytes of receive buffer (SO_RCVBUFFORCE, falls back to SO_RCVBUF).
    pub fn open(iface: &str, rcvbuf: usize) -> io::Result<Self> {
        let name = std::ffi::CString::new(iface).map_err(|_| io::Error::other("bad iface name"))?;
        // SAFETY: plain libc calls on a NUL-terminated name, a fresh fd and local structs.
        unsafe {
            let idx = libc::if_nametoindex(name.as_ptr());
            if idx == 0 {
                return Err(io::Error::new(
                    io::ErrorKind::NotFound,
                    format!("no interface {iface}"),
                ));
            }
            let raw = cvt(libc::socket(
                AF_CAN,
                libc::SOCK_RAW | libc::SOCK_CLOEXEC,
                CAN_RAW,
            ))?;
            let fd = OwnedFd::from_raw_fd(raw);
            let on: libc::c_int = 1;
            let setopt = |level, name, val: *const libc::c_void, len| {
                cvt(libc::setsockopt(
                    raw,
                    level,
                    name,
                    val,
                    len as libc::socklen_t,
                ))
            };
            setopt(
                SOL_CAN_RAW,
                CAN_RAW_FD_FRAMES,
                (&on as *const libc::c_int).cast(),
                4,
            )?;
            let errmask: u32 = CAN_ERR_MASK;
            setopt(
                SOL_CAN_RAW,
                CAN_RAW_ERR_FILTER,
                (&errmask as *const u32).cast(),
                4,
            )?;
            let rb = rcvbuf as libc::c_int;
            if setopt(
                libc::SOL_SOCKET,
                libc::SO_RCVBUFFORCE,
                (&rb as *const libc::c_int).cast(),
                4,
            )
            .is_err()
            {
                let _ = setopt(
                    libc::SOL_SOCKET,
                    libc::SO_RCVBUF,
                    (&rb as *const libc::c_int).cast(),
                    4,
                );
            }
            let addr = SockaddrCan {
                family: AF_CAN as u16,
                ifindex: idx as libc::c_int,
                addr: [0; 16],
            };
            cvt(libc::bind(
                raw,
                (&addr as *const SockaddrCan).cast(),
                std::mem::size_of::<SockaddrCan>() as libc::socklen_t,
            ))?;
            Ok(Self { fd })
        }
    }

    /// Set the receive timeout (None = block).
    pub fn set_read_timeout(&self, t: Option<Duration>) -> io::Result<()> {
        let tv = match t {
            Some(d) => libc::timeval {
                tv_sec: d.as_secs() as _,
                tv_usec: d.subsec_micros() as _,
            },
            None => libc::timeval {
                tv_sec: 0,
                tv_usec: 0,
            },
        };
        // SAFETY: valid fd and a local timeval.
        cvt(unsafe {
            libc::setsockopt(
                self.fd.as_raw_fd(),
                libc::SOL_SOCKET,
                libc::SO_RCVTIMEO,
                (&tv as *const libc::timeval).cast(),
                std::mem::size_of::<libc::timeval>() as libc::socklen_t,
            )
        })
        .map(|_| ())
    }

    /// Receive one frame; `Ok(None)` on timeout.
    pub fn recv(&self) -> io::Result<Option<Rx>> {
        let mut f = RawFrame {
            can_id: 0,
            len: 0,
            flags: 0,
            res0: 0,
            len8_dlc: 0,
            data: [0; 64],
        };
        // SAFETY: reading at most sizeof(RawFrame) bytes into a local repr(C) struct.
        let n = unsafe {
            libc::read(
                self.fd.as_raw_fd(),
                (&mut f as *mut RawFrame).cast(),
                std::mem::size_of::<RawFrame>(),
            )
        };
        if n < 0 {
            let e = io::Error::last_os_error();
            return match e.kind() {
                io::ErrorKind::WouldBlock | io::ErrorKind::TimedOut => Ok(None),
                _ if e.raw_os_error() == Some(libc::EAGAIN) => Ok(None),
                _ => Err(e),
            };
        }
        let mut ts = libc::timespec {
            tv_sec: 0,
            tv_nsec: 0,
        };
        // SAFETY: SIOCGSTAMPNS writes one timespec.
        unsafe {
            libc::ioctl(
                self.fd.as_raw_fd(),
                SIOCGSTAMPNS as _,
                &mut ts as *mut libc::timespec,
            )
        };
        let ts_ns = ts.tv_sec as u64 * 1_000_000_000 + ts.tv_nsec as u64;
        let frame =
            from_raw(&f, n as usize).map_err(|e| io::Error::new(io::ErrorKind::InvalidData, e))?;
        Ok(Some(Rx { ts_ns, frame }))
    }

    /// Send one frame (classic, FD or error).
    pub fn send(&self, frame: &Frame) -> io::Result<()> {
        let mut f = RawFrame {
            can_id: 0,
            len: 0,
            flags: 0,
            res0: 0,
            len8_dlc: 0,
            data: [0; 64],
        };
        let id = frame.id();
        f.can_id = match id {
            CanId::Standard(r) => u32::from(r),
            CanId::Extended(r) => r | CAN_EFF_FLAG,
        };
        match frame.kind() {
            FrameKind::Error => f.can_id = (id.raw() & CAN_ERR_MASK) | CAN_ERR_FLAG,
            FrameKind::Remote => f.can_id |= CAN_RTR_FLAG,
            FrameKind::Data => {}
        }
        f.len = frame.len() as u8;
        f.data[..frame.data().len()].copy_from_slice(frame.data());
        let size = if frame.is_fd() {
            f.flags = frame.flags().0 | CANFD_FDF;
            CANFD_MTU
        } else {
            CAN_MTU
        };
        // SAFETY: writing `size` bytes of a local repr(C) struct of at least that size.
        let n = unsafe { libc::write(self.fd.as_raw_fd(), (&f as *const RawFrame).cast(), size) };
        if n < 0 {
            Err(io::Error::last_os_error())
        } else {
            Ok(())
        }
    }
}

fn from_raw(f: &RawFrame, n: usize) -> Result<Frame, String> {
    let len = usize::from(f.len).min(64);
    let data = &f.data[..len];
    let r = if f.can_id & CAN_ERR_FLAG != 0 {
        Frame::error(f.can_id & CAN_ERR_MASK, &data[..len.min(8)])
    } else {
        let id = if f.can_id & CAN_EFF_FLAG != 0 {
            CanId::extended(f.can_id & CAN_EFF_MASK)
        } else {
            CanId::standard((f.can_id & CAN_SFF_MASK) as u16)
        }
        .ok_or("bad id")?;
        if n == CANFD_MTU {
            Frame::fd(id, data, FdFlags(f.flags & (FdFlags::BRS | FdFlags::ESI)))
        } else if f.can_id & CAN_RTR_FLAG != 0 {
            Frame::remote(id, f.len)
        } else {
            Frame::classic(id, &data[..len.min(8)])
        }
    };
    r.map_err(|e| e.to_string())
}

/// The frame in `cansend` syntax (`123#11223344`, `123##1112233`, `20000004#...` for errors).
pub fn cansend_spec(frame: &Frame) -> String {
    let hex: String = frame.data().iter().map(|b| format!("{b:02X}")).collect();
    let id = match (frame.kind(), frame.id()) {
        (FrameKind::Error, id) => format!("{:08X}", id.raw() | CAN_ERR_FLAG),
        (_, CanId::Standard(r)) => format!("{r:03X}"),
        (_, CanId::Extended(r)) => format!("{r:08X}"),
    };
    if frame.is_fd() {
        format!("{id}##{:X}{hex}", frame.flags().0 & 0x3)
    } else if frame.kind() == FrameKind::Remote {
        format!("{id}#R")
    } else {
        format!("{id}#{hex}")
    }
}

/// Parse one `candump -L` line: `(ts) iface id#data` / `id##Fdata` / `id#R`.
pub fn parse_candump_line(line: &str) -> Option<(f64, String, Frame)> {
    let mut it = line.split_whitespace();
    let ts: f64 = it
        .next()?
        .trim_start_matches('(')
        .trim_end_matches(')')
        .parse()
        .ok()?;
    let iface = it.next()?.to_string();
    let body = it.next()?;
    let (id_s, rest) = body.split_once('#')?;
    let raw = u32::from_str_radix(id_s, 16).ok()?;
    let hexdec = |s: &str| -> Option<Vec<u8>> {
        (0..s.len() / 2)
            .map(|i| u8::from_str_radix(s.get(2 * i..2 * i + 2)?, 16).ok())
            .collect()
    };
    let frame = if id_s.len() == 8 && raw & CAN_ERR_FLAG != 0 {
        Frame::error(raw & CAN_ERR_MASK, &hexdec(rest)?).ok()?
    } else {
        let id = if id_s.len() == 8 {
            CanId::extended(raw)?
        } else {
            CanId::standard(raw as u16)?
        };
        if let Some(fd) = rest.strip_prefix('#') {
            let flags = u8::from_str_radix(fd.get(..1)?, 16).ok()?;
            Frame::fd(id, &hexdec(&fd[1..])?, FdFlags(flags & 0x3)).ok()?
        } else if rest.starts_with('R') {
            Frame::remote(id, 0).ok()?
        } else {
            Frame::classic(id, &hexdec(rest)?).ok()?
        }
    };
    Some((ts, iface, frame))
}
