//! Frame conversion between the kernel's `struct canfd_frame` (linux/can.h; a classic
//! `struct can_frame` is its first `CAN_MTU` bytes) and our [`Frame`], both ways, with no
//! intermediate representation: `recvmsg` fills a `canfd_frame` that [`from_kernel`] reads, and
//! [`to_kernel`] fills the one `write` sends. The one definition, used by the gateway's bus,
//! live `dump` and the simulator's live mode. The `socketcan` crate's own conversion is the
//! reference the tests compare with.
//!
//! Received (kernel → [`Frame`]):
//! - Identifier: 29 bits (`can_id & CAN_EFF_MASK`) when `CAN_EFF_FLAG` is set, else 11 bits
//!   (`can_id & CAN_SFF_MASK`).
//! - Data frame: its payload (classic 0..=8 bytes, FD one of the FD lengths).
//! - Remote frame: the requested length is the frame's `len` clamped to 8 (the kernel never
//!   delivers more). The raw DLC 9..=15 of `len8_dlc` is not
//!   carried (it is only set on controllers in `CAN_CTRLMODE_CC_LEN8_DLC` mode).
//! - Error frame (classic only): the error class is the id word without the flags,
//!   `can_id & CAN_ERR_MASK` (linux/can/error.h: `CAN_ERR_TX_TIMEOUT` .. `CAN_ERR_CNT` are bits
//!   of `can_id`; `CAN_ERR_FLAG` lies outside `CAN_ERR_MASK`); the details are the 8 data bytes
//!   whatever `len` says.
//! - An FD-sized read is an FD data frame: a `len` that is not an FD length is rounded up to
//!   the next one, the added bytes zero.
//! - FD flags: `CANFD_BRS` and `CANFD_ESI` only, the two flags of the frame on the bus.
//!   `CANFD_FDF` is dropped: it only marks the struct as carrying an FD frame, which
//!   [`Frame::is_fd`] already says (recent kernels set it on every FD frame they deliver). The
//!   other bits of `flags` are undefined.
//!
//! Sent ([`Frame`] → kernel): data frames only, `CAN_EFF_FLAG` for a 29-bit id; a classic
//! frame is `CAN_MTU` bytes, an FD frame `CANFD_MTU` bytes with `CANFD_FDF` and the frame's BRS
//! and ESI. Remote and error frames are never sent by the gateway or the simulator.
//!
//! Both directions are pure functions: no allocation, no panic.

use hodo_can::frame::{CanId, FdFlags, Frame, FrameKind, FD_LENGTHS};

/// `CAN_MTU` / `CANFD_MTU`: the bytes of a classic and of an FD frame on a raw CAN socket.
pub const CAN_MTU: usize = std::mem::size_of::<libc::can_frame>();
/// See [`CAN_MTU`].
pub const CANFD_MTU: usize = std::mem::size_of::<libc::canfd_frame>();

const CAN_EFF_FLAG: u32 = 0x8000_0000;
const CAN_RTR_FLAG: u32 = 0x4000_0000;
const CAN_ERR_FLAG: u32 = 0x2000_0000;
const CAN_SFF_MASK: u32 = 0x0000_07FF;
const CAN_EFF_MASK: u32 = 0x1FFF_FFFF;
const CAN_ERR_MASK: u32 = 0x1FFF_FFFF;
const CANFD_FDF: u8 = 0x04;

/// An all-zero `canfd_frame`.
pub fn zeroed_frame() -> libc::canfd_frame {
    // SAFETY: canfd_frame is a plain C struct of integers and byte arrays: all zero is valid.
    unsafe { std::mem::zeroed() }
}

/// Our frame from the `mtu` bytes (`CAN_MTU` or `CANFD_MTU`) the kernel wrote into `raw`
/// (module doc: the rules); `None` for another size or an id that cannot be represented
/// (never for a frame the kernel delivers).
pub fn from_kernel(raw: &libc::canfd_frame, mtu: usize) -> Option<Frame> {
    let w = raw.can_id;
    let id = if w & CAN_EFF_FLAG != 0 {
        CanId::extended(w & CAN_EFF_MASK)
    } else {
        u16::try_from(w & CAN_SFF_MASK)
            .ok()
            .and_then(CanId::standard)
    };
    match mtu {
        CAN_MTU if w & CAN_ERR_FLAG != 0 => Frame::error(w & CAN_ERR_MASK, &raw.data[..8]).ok(),
        CAN_MTU if w & CAN_RTR_FLAG != 0 => Frame::remote(id?, raw.len.min(8)).ok(),
        CAN_MTU => Frame::classic(id?, &raw.data[..usize::from(raw.len.min(8))]).ok(),
        CANFD_MTU => {
            let len = FD_LENGTHS
                .iter()
                .copied()
                .find(|&l| l >= raw.len)
                .unwrap_or(64);
            let mut data = raw.data;
            data[usize::from(raw.len.min(64))..].fill(0);
            Frame::fd(
                id?,
                &data[..usize::from(len)],
                FdFlags(raw.flags & (FdFlags::BRS | FdFlags::ESI)),
            )
            .ok()
        }
        _ => None,
    }
}

/// The kernel's frame for our data frame, and how many of its bytes to write (`CAN_MTU` or
/// `CANFD_MTU`); `None` for remote and error frames, which the gateway and the simulator never
/// send.
pub fn to_kernel(f: &Frame) -> Option<(libc::canfd_frame, usize)> {
    if f.kind() != FrameKind::Data {
        return None;
    }
    let mut raw = zeroed_frame();
    raw.can_id = match f.id() {
        CanId::Standard(r) => u32::from(r),
        CanId::Extended(r) => r | CAN_EFF_FLAG,
    };
    let data = f.data();
    raw.len = u8::try_from(data.len()).ok()?;
    raw.data[..data.len()].copy_from_slice(data);
    if f.is_fd() {
        raw.flags = CANFD_FDF | (f.flags().0 & (FdFlags::BRS | FdFlags::ESI));
        Some((raw, CANFD_MTU))
    } else {
        Some((raw, CAN_MTU))
    }
}

#[cfg(test)]
#[allow(clippy::expect_used, clippy::unwrap_used)]
mod tests {
    use super::*;
    use rand::{RngExt, SeedableRng};
    use socketcan::{CanAnyFrame, EmbeddedFrame, Frame as _};

    fn std_id(r: u16) -> CanId {
        CanId::standard(r).expect("id")
    }

    /// The `socketcan` crate's reading of the same bytes, mapped onto our frame by its own
    /// accessors: the reference [`from_kernel`] must agree with.
    fn reference(raw: &libc::canfd_frame, mtu: usize) -> Option<Frame> {
        let any: CanAnyFrame = if mtu == CANFD_MTU {
            (*raw).into()
        } else {
            // SAFETY: a classic frame is the first CAN_MTU bytes of a canfd_frame.
            let c: libc::can_frame = unsafe {
                let mut c: libc::can_frame = std::mem::zeroed();
                std::ptr::copy_nonoverlapping(
                    (raw as *const libc::canfd_frame).cast::<u8>(),
                    (&mut c as *mut libc::can_frame).cast::<u8>(),
                    CAN_MTU,
                );
                c
            };
            c.into()
        };
        let id = |ext: bool, raw: u32| {
            if ext {
                CanId::extended(raw)
            } else {
                u16::try_from(raw).ok().and_then(CanId::standard)
            }
        };
        match &any {
            CanAnyFrame::Normal(d) => {
                Frame::classic(id(d.is_extended(), d.raw_id())?, d.data()).ok()
            }
            CanAnyFrame::Remote(r) => Frame::remote(
                id(r.is_extended(), r.raw_id())?,
                u8::try_from(r.dlc()).ok()?,
            )
            .ok(),
            CanAnyFrame::Error(e) => Frame::error(e.error_bits(), e.data()).ok(),
            CanAnyFrame::Fd(d) => Frame::fd(
                id(d.is_extended(), d.raw_id())?,
                d.data(),
                FdFlags(d.flags().bits() & (FdFlags::BRS | FdFlags::ESI)),
            )
            .ok(),
        }
    }

    #[test]
    fn reading_agrees_with_the_socketcan_crate_on_random_kernel_frames() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
        for _ in 0..20_000 {
            let mut raw = zeroed_frame();
            let flags = [0, CAN_EFF_FLAG, CAN_RTR_FLAG, CAN_ERR_FLAG][rng.random_range(0..4)];
            raw.can_id = flags | rng.random_range(0..=CAN_EFF_MASK);
            raw.len = rng.random_range(0..=70);
            raw.flags = rng.random();
            for b in raw.data.iter_mut() {
                *b = rng.random();
            }
            let mtu = if rng.random_bool(0.5) {
                CAN_MTU
            } else {
                CANFD_MTU
            };
            if mtu == CAN_MTU {
                raw.len %= 9;
                raw.data[8..].fill(0);
                raw.flags = 0;
            }
            assert_eq!(
                from_kernel(&raw, mtu),
                reference(&raw, mtu),
                "{:08x} {} {mtu}",
                raw.can_id,
                raw.len
            );
        }
    }

    /// The bytes [`to_kernel`] writes are the socketcan crate's for the same frame.
    fn socketcan_bytes(f: &Frame) -> Vec<u8> {
        let id = match f.id() {
            CanId::Standard(r) => {
                socketcan::Id::Standard(socketcan::StandardId::new(r).expect("id"))
            }
            CanId::Extended(r) => {
                socketcan::Id::Extended(socketcan::ExtendedId::new(r).expect("id"))
            }
        };
        let any = if f.is_fd() {
            let fl = socketcan::id::FdFlags::from_bits_truncate(f.flags().0);
            CanAnyFrame::Fd(socketcan::CanFdFrame::with_flags(id, f.data(), fl).expect("frame"))
        } else {
            CanAnyFrame::Normal(socketcan::CanDataFrame::new(id, f.data()).expect("frame"))
        };
        // SAFETY: the crate's frames are fully initialised C structs.
        unsafe { socketcan::frame::AsPtr::as_bytes(&any).to_vec() }
    }

    fn bytes(raw: &libc::canfd_frame, mtu: usize) -> Vec<u8> {
        // SAFETY: reading mtu <= size_of bytes of a plain C struct.
        unsafe {
            std::slice::from_raw_parts((raw as *const libc::canfd_frame).cast::<u8>(), mtu).to_vec()
        }
    }

    #[test]
    fn data_frames_round_trip_and_are_written_as_the_socketcan_crate_writes_them() {
        for f in [
            Frame::classic(std_id(0x123), &[0xDE, 0xAD, 0xBE, 0xEF]).expect("frame"),
            Frame::classic(CanId::extended(0x1ABC_DEF0).expect("id"), &[]).expect("frame"),
            // 0x00000123 extended is not 0x123 standard
            Frame::classic(CanId::extended(0x123).expect("id"), &[1; 8]).expect("frame"),
            Frame::fd(std_id(0x201), &[7; 64], FdFlags(FdFlags::BRS)).expect("frame"),
            Frame::fd(
                CanId::extended(0x10).expect("id"),
                &[1; 12],
                FdFlags(FdFlags::BRS | FdFlags::ESI),
            )
            .expect("frame"),
        ] {
            let (raw, mtu) = to_kernel(&f).expect("representable");
            assert_eq!(mtu, if f.is_fd() { CANFD_MTU } else { CAN_MTU });
            assert_eq!(from_kernel(&raw, mtu), Some(f));
            assert_eq!(bytes(&raw, mtu), socketcan_bytes(&f));
        }
    }

    #[test]
    fn fd_flags_keep_brs_and_esi_and_drop_fdf_and_undefined_bits() {
        let mut raw = zeroed_frame();
        raw.can_id = 0x300;
        raw.len = 2;
        raw.flags = 0x0F;
        let f = from_kernel(&raw, CANFD_MTU).expect("frame");
        assert!(f.is_fd());
        assert_eq!(f.flags(), FdFlags(FdFlags::BRS | FdFlags::ESI));
        raw.flags = CANFD_FDF;
        assert_eq!(
            from_kernel(&raw, CANFD_MTU).expect("frame").flags(),
            FdFlags(0)
        );
        // Not an FD length: rounded up, the added bytes zero.
        raw.len = 10;
        raw.data[..16].copy_from_slice(&[9; 16]);
        let f = from_kernel(&raw, CANFD_MTU).expect("frame");
        assert_eq!(f.data(), &[9, 9, 9, 9, 9, 9, 9, 9, 9, 9, 0, 0]);
    }

    #[test]
    fn remote_frames_keep_the_requested_length_and_are_not_sent() {
        let mut raw = zeroed_frame();
        raw.can_id = CAN_EFF_FLAG | CAN_RTR_FLAG | 0x1234;
        raw.len = 6;
        let f = from_kernel(&raw, CAN_MTU).expect("frame");
        assert_eq!(f.kind(), FrameKind::Remote);
        assert_eq!(f.id(), CanId::extended(0x1234).expect("id"));
        assert_eq!(f.len(), 6);
        assert!(to_kernel(&f).is_none());
    }

    #[test]
    fn error_frames_take_the_class_from_the_id_word_without_the_error_flag() {
        // CAN_ERR_CRTL | CAN_ERR_BUSOFF, controller detail in data[1]
        let mut raw = zeroed_frame();
        raw.can_id = CAN_ERR_FLAG | 0x44;
        raw.len = 3;
        raw.data[1] = 0x10;
        let f = from_kernel(&raw, CAN_MTU).expect("frame");
        assert_eq!(f.kind(), FrameKind::Error);
        assert_eq!(f.id().raw(), 0x44);
        assert_eq!(f.data(), &[0, 0x10, 0, 0, 0, 0, 0, 0]);
        assert!(to_kernel(&f).is_none());
    }

    #[test]
    fn other_sizes_are_not_frames() {
        assert_eq!(from_kernel(&zeroed_frame(), 8), None);
    }
}
