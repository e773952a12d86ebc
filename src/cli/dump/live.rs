//! `dump IFACE`: frames from a live SocketCAN interface, printed as they arrive. The socket, the
//! frame conversion and the receive times (kernel timestamps) are the gateway's SocketCAN
//! adapter, `hodo_bus::socketcan`.

use super::*;
use hodo_bus::socketcan::{self, SocketSetup};
use hodo_can::frame::IfaceName;

/// The socket `dump` reads: default buffers, no error frames (as `candump` without `-e`).
const SETUP: SocketSetup = SocketSetup {
    rcvbuf_bytes: None,
    sndbuf_bytes: None,
    error_frames: false,
};

pub(super) fn dump_live<W: Write>(p: &mut Printer<W>, iface: &str) -> anyhow::Result<u8> {
    let name = IfaceName::new(iface).ok_or_else(|| {
        ExitError::new(
            crate::cli::EXIT_USAGE,
            format!("bad interface name `{iface}`"),
        )
    })?;
    let io_err = |e: io::Error| ExitError::new(EXIT_IO, format!("{iface}: {e}"));
    let sock = socketcan::open(iface, &SETUP).map_err(io_err)?;
    p.header().map_err(out_err)?;
    loop {
        match socketcan::read(&sock) {
            Ok(r) => {
                let Some(frame) = r.frame else { continue };
                p.frame(
                    &TimedFrame {
                        time: r.time,
                        iface: name,
                        frame,
                    },
                    None,
                )
                .map_err(out_err)?;
            }
            Err(e) if e.kind() == io::ErrorKind::WouldBlock => {
                // Nothing pending: show what we have, then wait.
                p.flush().map_err(out_err)?;
                socketcan::wait_readable(&sock, None).map_err(io_err)?;
            }
            Err(e) if e.kind() == io::ErrorKind::Interrupted => {}
            Err(e) => {
                p.finish().map_err(out_err)?;
                return Err(io_err(e).into());
            }
        }
    }
}
