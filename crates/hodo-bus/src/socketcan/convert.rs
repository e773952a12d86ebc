//! Frame conversion between the `socketcan` crate's frames (the kernel's `struct can_frame` /
//! `struct canfd_frame`, linux/can.h) and our [`Frame`], both ways. The one definition, used by
//! the gateway's bus, live `dump` and the simulator's live mode.
//!
//! Received (kernel → [`Frame`]):
//! - Identifier: 29 bits (`can_id & CAN_EFF_MASK`) when `CAN_EFF_FLAG` is set, else 11 bits
//!   (`can_id & CAN_SFF_MASK`).
//! - Data frame: its payload (classic 0..=8 bytes, FD one of the FD lengths).
//! - Remote frame: the requested length is the frame's `len` (0..=8; the socketcan crate clamps
//!   it to 8, and the kernel never delivers more). The raw DLC 9..=15 of `len8_dlc` is not
//!   carried (it is only set on controllers in `CAN_CTRLMODE_CC_LEN8_DLC` mode).
//! - Error frame: the error class is the id word without the flags, `can_id & CAN_ERR_MASK`
//!   (linux/can/error.h: `CAN_ERR_TX_TIMEOUT` .. `CAN_ERR_CNT` are bits of `can_id`;
//!   `CAN_ERR_FLAG` lies outside `CAN_ERR_MASK`); the details are the 8 data bytes.
//! - FD flags: `CANFD_BRS` and `CANFD_ESI` only, the two flags of the frame on the bus.
//!   `CANFD_FDF` is dropped: it only marks the struct as carrying an FD frame, which
//!   [`Frame::is_fd`] already says (the socketcan crate sets it on every FD frame it reads or
//!   builds, and recent kernels on every FD frame they deliver). The other bits of `flags` are
//!   undefined.
//!
//! Sent ([`Frame`] → kernel): data frames only, FD flags BRS and ESI carried over. Remote and
//! error frames are never sent by the gateway or the simulator.
//!
//! Both directions are pure functions: no allocation, no panic.

use hodo_can::frame::{CanId, FdFlags, Frame, FrameKind};
use socketcan::{CanAnyFrame, EmbeddedFrame, Frame as _};

/// Our frame from a socketcan frame (module doc: the rules); `None` if it cannot be
/// represented (never for a frame the kernel delivers).
pub fn from_socketcan(f: &CanAnyFrame) -> Option<Frame> {
    let id = |ext: bool, raw: u32| {
        if ext {
            CanId::extended(raw)
        } else {
            u16::try_from(raw).ok().and_then(CanId::standard)
        }
    };
    match f {
        CanAnyFrame::Normal(d) => Frame::classic(id(d.is_extended(), d.raw_id())?, d.data()).ok(),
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
        let flags =
            socketcan::id::FdFlags::from_bits_truncate(f.flags().0 & (FdFlags::BRS | FdFlags::ESI));
        socketcan::CanFdFrame::with_flags(id, f.data(), flags).map(CanAnyFrame::Fd)
    } else {
        socketcan::CanDataFrame::new(id, f.data()).map(CanAnyFrame::Normal)
    }
}

#[cfg(test)]
#[allow(clippy::expect_used, clippy::unwrap_used)]
mod tests {
    use super::*;
    use socketcan::{CanErrorFrame, CanFdFrame, CanRemoteFrame, ExtendedId, StandardId};

    fn std_id(r: u16) -> CanId {
        CanId::standard(r).expect("id")
    }

    #[test]
    fn data_frames_round_trip_with_standard_and_extended_ids() {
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
            let sc = to_socketcan(&f).expect("representable");
            assert_eq!(from_socketcan(&sc), Some(f));
        }
    }

    #[test]
    fn fd_flags_keep_brs_and_esi_and_drop_fdf_and_undefined_bits() {
        let id = StandardId::new(0x300).expect("id");
        let raw = socketcan::id::FdFlags::from_bits_retain(0x0F);
        let sc = CanAnyFrame::Fd(CanFdFrame::with_flags(id, &[1, 2], raw).expect("frame"));
        let f = from_socketcan(&sc).expect("frame");
        assert!(f.is_fd());
        assert_eq!(f.flags(), FdFlags(FdFlags::BRS | FdFlags::ESI));
        let fdf_only = socketcan::id::FdFlags::from_bits_retain(0x04);
        let sc = CanAnyFrame::Fd(CanFdFrame::with_flags(id, &[1, 2], fdf_only).expect("frame"));
        assert_eq!(from_socketcan(&sc).expect("frame").flags(), FdFlags(0));
    }

    #[test]
    fn remote_frames_keep_the_requested_length_and_are_not_sent() {
        let r = CanRemoteFrame::new_remote(ExtendedId::new(0x1234).expect("id"), 6).expect("frame");
        let f = from_socketcan(&CanAnyFrame::Remote(r)).expect("frame");
        assert_eq!(f.kind(), FrameKind::Remote);
        assert_eq!(f.id(), CanId::extended(0x1234).expect("id"));
        assert_eq!(f.len(), 6);
        assert!(to_socketcan(&f).is_none());
    }

    #[test]
    fn error_frames_take_the_class_from_the_id_word_without_the_error_flag() {
        // CAN_ERR_CRTL | CAN_ERR_BUSOFF, controller detail in data[1]
        let e = CanErrorFrame::new_error(0x0000_0044, &[0, 0x10, 0, 0, 0, 0, 0, 0]).expect("frame");
        let f = from_socketcan(&CanAnyFrame::Error(e)).expect("frame");
        assert_eq!(f.kind(), FrameKind::Error);
        assert_eq!(f.id().raw(), 0x44);
        assert_eq!(f.data(), &[0, 0x10, 0, 0, 0, 0, 0, 0]);
        assert!(to_socketcan(&f).is_none());
    }
}
