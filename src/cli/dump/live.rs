//! `dump IFACE`: frames from a live SocketCAN interface, printed as they arrive.

use super::*;
use socketcan::{CanAnyFrame, CanFdSocket, EmbeddedFrame, Frame as _, Socket, SocketOptions};
use std::os::fd::AsRawFd;

const CAN_EFF_FLAG: u32 = 0x8000_0000;
const CAN_ERR_MASK: u32 = 0x1FFF_FFFF;

/// Our frame from a socketcan frame; `None` for one we cannot represent.
fn convert(f: &CanAnyFrame) -> Option<Frame> {
    use hodo_can::frame::{CanId, FdFlags};
    let id_of = |word: u32| if word & CAN_EFF_FLAG != 0 { CanId::extended(word & CAN_ERR_MASK) } else { CanId::standard((word & 0x7FF) as u16) };
    match f {
        CanAnyFrame::Normal(d) => Frame::classic(id_of(d.id_word())?, d.data()).ok(),
        CanAnyFrame::Remote(r) => Frame::remote(id_of(r.id_word())?, r.dlc().min(8) as u8).ok(),
        CanAnyFrame::Error(e) => Frame::error(e.id_word() & CAN_ERR_MASK & !candump::CAN_ERR_FLAG, e.data()).ok(),
        CanAnyFrame::Fd(d) => Frame::fd(id_of(d.id_word())?, d.data(), FdFlags(d.flags().bits() & 0x0F)).ok(),
    }
}

pub(super) fn dump_live<W: Write>(p: &mut Printer<W>, iface: &str) -> anyhow::Result<u8> {
    let name = hodo_can::frame::IfaceName::new(iface).ok_or_else(|| ExitError::new(crate::cli::EXIT_USAGE, format!("bad interface name `{iface}`")))?;
    let sock = CanFdSocket::open(iface).map_err(|e| ExitError::new(EXIT_IO, format!("{iface}: {e}")))?;
    let kernel_ts = sock.set_recv_timestamp(true).is_ok();
    sock.set_nonblocking(true).map_err(|e| ExitError::new(EXIT_IO, format!("{iface}: {e}")))?;
    p.header().map_err(out_err)?;
    loop {
        let got = if kernel_ts { sock.read_frame_with_timestamp() } else { sock.read_frame().map(|f| (f, std::time::SystemTime::now())) };
        match got {
            Ok((f, when)) => {
                let Some(frame) = convert(&f) else { continue };
                let ns = when.duration_since(std::time::UNIX_EPOCH).map_or(0, |d| d.as_nanos() as u64);
                let tf = TimedFrame { time: Timestamp(ns), iface: name, frame };
                p.frame(&tf, None).map_err(out_err)?;
            }
            Err(e) if e.kind() == io::ErrorKind::WouldBlock => {
                // Nothing pending: show what we have, then wait.
                p.flush().map_err(out_err)?;
                let mut pfd = libc::pollfd { fd: sock.as_raw_fd(), events: libc::POLLIN, revents: 0 };
                // SAFETY: one valid pollfd, count 1, infinite timeout.
                let r = unsafe { libc::poll(&mut pfd, 1, -1) };
                if r < 0 {
                    let e = io::Error::last_os_error();
                    if e.kind() != io::ErrorKind::Interrupted {
                        return Err(ExitError::new(EXIT_IO, format!("{iface}: {e}")).into());
                    }
                }
            }
            Err(e) if e.kind() == io::ErrorKind::Interrupted => {}
            Err(e) => {
                p.finish().map_err(out_err)?;
                return Err(ExitError::new(EXIT_IO, format!("{iface}: {e}")).into());
            }
        }
    }
}
