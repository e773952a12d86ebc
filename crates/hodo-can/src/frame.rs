//! The CAN frame as every layer of the gateway sees it: a plain, `Copy`, heap-free value.
//!
//! This is the vocabulary shared by the DBC codec, the candump log reader/writer, the sans-IO
//! core, the SocketCAN adapter and the simulator. It owns no socket and knows nothing of DBC.
//!
//! Standard and extended identifiers are distinct types of [`CanId`]: `0x301` standard and
//! `0x00000301` extended are different messages and never compare equal.

use core::fmt;

/// Largest payload of any frame (CAN FD).
pub const MAX_DATA_LEN: usize = 64;
/// Largest payload of a classic CAN frame.
pub const MAX_CLASSIC_LEN: usize = 8;
/// Largest 11-bit identifier.
pub const MAX_STANDARD_ID: u16 = 0x7FF;
/// Largest 29-bit identifier.
pub const MAX_EXTENDED_ID: u32 = 0x1FFF_FFFF;

/// The payload lengths a CAN FD frame may have (DLC 0..=15 maps onto these).
pub const FD_LENGTHS: [u8; 16] = [0, 1, 2, 3, 4, 5, 6, 7, 8, 12, 16, 20, 24, 32, 48, 64];

/// A CAN identifier. Standard (11-bit) and extended (29-bit) are kept apart.
#[derive(Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Debug)]
pub enum CanId {
    /// 11-bit identifier, `0..=0x7FF`.
    Standard(u16),
    /// 29-bit identifier, `0..=0x1FFF_FFFF`.
    Extended(u32),
}

impl CanId {
    /// A standard identifier, or `None` when `raw > 0x7FF`.
    pub const fn standard(raw: u16) -> Option<Self> {
        if raw <= MAX_STANDARD_ID {
            Some(Self::Standard(raw))
        } else {
            None
        }
    }

    /// An extended identifier, or `None` when `raw > 0x1FFF_FFFF`.
    pub const fn extended(raw: u32) -> Option<Self> {
        if raw <= MAX_EXTENDED_ID {
            Some(Self::Extended(raw))
        } else {
            None
        }
    }

    /// The numeric identifier without the extended flag.
    pub const fn raw(self) -> u32 {
        match self {
            Self::Standard(id) => id as u32,
            Self::Extended(id) => id,
        }
    }

    /// Whether this is a 29-bit identifier.
    pub const fn is_extended(self) -> bool {
        matches!(self, Self::Extended(_))
    }
}

impl fmt::Display for CanId {
    /// candump notation: 3 hex digits for standard, 8 for extended.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Standard(id) => write!(f, "{id:03X}"),
            Self::Extended(id) => write!(f, "{id:08X}"),
        }
    }
}

/// What kind of frame this is.
#[derive(Clone, Copy, PartialEq, Eq, Hash, Debug)]
pub enum FrameKind {
    /// A data frame (classic or FD).
    Data,
    /// A remote transmission request (classic only); `len` is the requested DLC.
    Remote,
    /// An error frame as reported by SocketCAN (`CAN_ERR_FLAG`); the id carries the error class
    /// bits and the payload the error details.
    Error,
}

/// CAN FD flags as in SocketCAN's `canfd_frame.flags` (and the candump `##F` nibble).
#[derive(Clone, Copy, PartialEq, Eq, Hash, Debug, Default)]
pub struct FdFlags(pub u8);

impl FdFlags {
    /// Bit rate switch: the data phase runs at the data bitrate.
    pub const BRS: u8 = 0x01;
    /// Error state indicator.
    pub const ESI: u8 = 0x02;
    /// Bit rate switch set?
    pub const fn brs(self) -> bool {
        self.0 & Self::BRS != 0
    }
    /// Error state indicator set?
    pub const fn esi(self) -> bool {
        self.0 & Self::ESI != 0
    }
}

/// Error constructing a [`Frame`] from untrusted parts.
#[derive(Clone, Copy, PartialEq, Eq, Debug, thiserror::Error)]
pub enum FrameError {
    /// Payload longer than the frame type allows.
    #[error("payload of {len} bytes is too long for a {kind} frame (max {max})")]
    TooLong {
        /// Given length.
        len: usize,
        /// Maximum for this frame type.
        max: usize,
        /// "classic" or "CAN FD".
        kind: &'static str,
    },
    /// A CAN FD length that is not one of [`FD_LENGTHS`].
    #[error("{len} bytes is not a valid CAN FD length (0..=8, 12, 16, 20, 24, 32, 48, 64)")]
    BadFdLength {
        /// Given length.
        len: usize,
    },
    /// A raw DLC suffix outside 9..=15 or on a frame whose length is not 8.
    #[error("raw DLC {dlc} is only valid for an 8-byte classic frame with DLC 9..=15")]
    BadRawDlc {
        /// Given raw DLC.
        dlc: u8,
    },
}

/// One CAN or CAN FD frame. `Copy`, fixed size, no heap.
#[derive(Clone, Copy, PartialEq, Eq, Hash)]
pub struct Frame {
    id: CanId,
    kind: FrameKind,
    fd: bool,
    flags: FdFlags,
    len: u8,
    /// Classic frames only: the raw DLC 9..=15 of an 8-byte frame (candump's `_B` suffix).
    raw_dlc: Option<u8>,
    data: [u8; MAX_DATA_LEN],
}

impl Frame {
    /// A classic data frame (`data.len() <= 8`).
    pub fn classic(id: CanId, data: &[u8]) -> Result<Self, FrameError> {
        if data.len() > MAX_CLASSIC_LEN {
            return Err(FrameError::TooLong {
                len: data.len(),
                max: MAX_CLASSIC_LEN,
                kind: "classic",
            });
        }
        Ok(Self::from_parts(
            id,
            FrameKind::Data,
            false,
            FdFlags::default(),
            data,
        ))
    }

    /// A CAN FD data frame; `data.len()` must be one of [`FD_LENGTHS`].
    pub fn fd(id: CanId, data: &[u8], flags: FdFlags) -> Result<Self, FrameError> {
        if data.len() > MAX_DATA_LEN {
            return Err(FrameError::TooLong {
                len: data.len(),
                max: MAX_DATA_LEN,
                kind: "CAN FD",
            });
        }
        if !matches!(data.len(), 0..=8 | 12 | 16 | 20 | 24 | 32 | 48 | 64) {
            return Err(FrameError::BadFdLength { len: data.len() });
        }
        Ok(Self::from_parts(id, FrameKind::Data, true, flags, data))
    }

    /// A remote transmission request with requested length `dlc` (0..=8).
    pub fn remote(id: CanId, dlc: u8) -> Result<Self, FrameError> {
        if dlc as usize > MAX_CLASSIC_LEN {
            return Err(FrameError::TooLong {
                len: dlc as usize,
                max: MAX_CLASSIC_LEN,
                kind: "classic",
            });
        }
        let mut f = Self::from_parts(id, FrameKind::Remote, false, FdFlags::default(), &[]);
        f.len = dlc;
        Ok(f)
    }

    /// An error frame; `class` is the SocketCAN error class (the id without `CAN_ERR_FLAG`).
    pub fn error(class: u32, data: &[u8]) -> Result<Self, FrameError> {
        if data.len() > MAX_CLASSIC_LEN {
            return Err(FrameError::TooLong {
                len: data.len(),
                max: MAX_CLASSIC_LEN,
                kind: "classic",
            });
        }
        Ok(Self::from_parts(
            CanId::Extended(class & MAX_EXTENDED_ID),
            FrameKind::Error,
            false,
            FdFlags::default(),
            data,
        ))
    }

    /// A data frame from a payload buffer that is already zero from `len` on (the invariant
    /// of [`Frame::padded_data`]), without copying it again: for parsers that decode into a
    /// zeroed buffer. The caller has checked `len` (classic: `<= 8`; FD: one of
    /// [`FD_LENGTHS`]); a `len` over 64 is clamped.
    #[inline]
    pub(crate) fn data_from_padded(
        id: CanId,
        fd: bool,
        flags: FdFlags,
        data: [u8; MAX_DATA_LEN],
        len: usize,
    ) -> Self {
        Self {
            id,
            kind: FrameKind::Data,
            fd,
            flags,
            len: len.min(MAX_DATA_LEN) as u8,
            raw_dlc: None,
            data,
        }
    }

    fn from_parts(id: CanId, kind: FrameKind, fd: bool, flags: FdFlags, data: &[u8]) -> Self {
        let mut buf = [0u8; MAX_DATA_LEN];
        buf[..data.len()].copy_from_slice(data);
        Self {
            id,
            kind,
            fd,
            flags,
            len: data.len() as u8,
            raw_dlc: None,
            data: buf,
        }
    }

    /// Set the raw DLC (9..=15) of an 8-byte classic data frame, as candump's `_B` suffix.
    pub fn with_raw_dlc(mut self, dlc: u8) -> Result<Self, FrameError> {
        if self.fd || self.len != 8 || !(9..=15).contains(&dlc) {
            return Err(FrameError::BadRawDlc { dlc });
        }
        self.raw_dlc = Some(dlc);
        Ok(self)
    }

    /// The identifier.
    pub const fn id(&self) -> CanId {
        self.id
    }
    /// Data, remote or error.
    pub const fn kind(&self) -> FrameKind {
        self.kind
    }
    /// Whether this is a CAN FD frame.
    pub const fn is_fd(&self) -> bool {
        self.fd
    }
    /// CAN FD flags (zero for classic frames).
    pub const fn flags(&self) -> FdFlags {
        self.flags
    }
    /// Payload length in bytes (for a remote frame: the requested DLC).
    pub const fn len(&self) -> usize {
        self.len as usize
    }
    /// True when the payload is empty.
    pub const fn is_empty(&self) -> bool {
        self.len == 0
    }
    /// Raw DLC 9..=15 of an 8-byte classic frame, if one was given.
    pub const fn raw_dlc(&self) -> Option<u8> {
        self.raw_dlc
    }
    /// The whole payload buffer: [`Frame::data`] followed by zeros (every constructor zeroes
    /// the bytes from `len` on, and nothing writes them later). Lets decoders read fixed-size
    /// windows in place, as from a zero-padded copy, without the copy.
    pub(crate) const fn padded_data(&self) -> &[u8; MAX_DATA_LEN] {
        &self.data
    }
    /// The payload (empty for remote frames).
    pub fn data(&self) -> &[u8] {
        match self.kind {
            FrameKind::Remote => &[],
            _ => &self.data[..self.len as usize],
        }
    }
}

impl fmt::Debug for Frame {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("Frame")
            .field("id", &self.id)
            .field("kind", &self.kind)
            .field("fd", &self.fd)
            .field("flags", &self.flags)
            .field("len", &self.len)
            .field("raw_dlc", &self.raw_dlc)
            .field("data", &self.data())
            .finish()
    }
}

/// A point in time, in nanoseconds since the UNIX epoch (or since any fixed origin the caller
/// chooses: the core only ever looks at differences). Passed into the core; never read from a
/// clock inside it.
#[derive(Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Debug, Default)]
pub struct Timestamp(pub u64);

impl Timestamp {
    /// The latest time a log may carry: 2^63 − 1 ns, 9223372036.854775807 s (in the year 2262
    /// since the UNIX epoch). Later times are refused when parsed, so that the deadlines the
    /// core adds to a time (at most hours) never overflow.
    pub const LATEST: Timestamp = Timestamp(i64::MAX as u64);

    /// From whole nanoseconds.
    pub const fn from_nanos(ns: u64) -> Self {
        Self(ns)
    }
    /// From whole microseconds.
    pub const fn from_micros(us: u64) -> Self {
        Self(us * 1_000)
    }
    /// Nanoseconds.
    pub const fn as_nanos(self) -> u64 {
        self.0
    }
    /// Seconds as f64 (for estimators; lossy beyond ~100 days at ns resolution).
    pub fn as_secs_f64(self) -> f64 {
        self.0 as f64 * 1e-9
    }
    /// `self - earlier`, saturating at zero.
    pub const fn saturating_sub(self, earlier: Self) -> u64 {
        self.0.saturating_sub(earlier.0)
    }
}

/// Name of a network interface (`can0`, `vcan1`): at most 15 bytes, as Linux's `IFNAMSIZ`.
/// Fixed size so that a [`TimedFrame`] stays `Copy` and heap-free.
#[derive(Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct IfaceName {
    len: u8,
    bytes: [u8; 15],
}

impl IfaceName {
    /// `None` when the name is empty, longer than 15 bytes, or has whitespace or `/`.
    pub fn new(name: &str) -> Option<Self> {
        let b = name.as_bytes();
        if b.is_empty()
            || b.len() > 15
            || b.iter()
                .any(|c| c.is_ascii_whitespace() || *c == b'/' || *c == 0)
        {
            return None;
        }
        let mut bytes = [0u8; 15];
        bytes[..b.len()].copy_from_slice(b);
        Some(Self {
            len: b.len() as u8,
            bytes,
        })
    }
    /// The name as a string.
    pub fn as_str(&self) -> &str {
        // Constructed from a &str, so always valid UTF-8.
        core::str::from_utf8(&self.bytes[..self.len as usize]).unwrap_or("?")
    }
}

impl fmt::Display for IfaceName {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

impl fmt::Debug for IfaceName {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{:?}", self.as_str())
    }
}

/// A frame with its receive (or transmit) time and interface, as in one candump log line.
#[derive(Clone, Copy, PartialEq, Eq, Debug)]
pub struct TimedFrame {
    /// When the frame was received (kernel timestamp live, log timestamp in replay).
    pub time: Timestamp,
    /// The interface it was seen on.
    pub iface: IfaceName,
    /// The frame.
    pub frame: Frame,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn standard_and_extended_differ() {
        assert_ne!(CanId::standard(0x301), CanId::extended(0x301));
        assert_eq!(CanId::standard(0x800), None);
        assert_eq!(CanId::extended(0x2000_0000), None);
        assert_eq!(CanId::Extended(0x301).to_string(), "00000301");
        assert_eq!(CanId::Standard(0x301).to_string(), "301");
    }

    #[test]
    fn lengths_are_checked() {
        let id = CanId::Standard(1);
        assert!(Frame::classic(id, &[0; 9]).is_err());
        assert!(Frame::fd(id, &[0; 9], FdFlags::default()).is_err());
        assert!(Frame::fd(id, &[0; 12], FdFlags::default()).is_ok());
        assert!(Frame::fd(id, &[0; 65], FdFlags::default()).is_err());
        let f = Frame::classic(id, &[1; 8]).and_then(|f| f.with_raw_dlc(12));
        assert_eq!(f.map(|f| f.raw_dlc()), Ok(Some(12)));
        assert!(Frame::classic(id, &[1; 7])
            .and_then(|f| f.with_raw_dlc(12))
            .is_err());
        let r = Frame::remote(id, 4).map(|f| (f.len(), f.data().len()));
        assert_eq!(r, Ok((4, 0)));
    }

    #[test]
    fn iface_names() {
        assert_eq!(
            IfaceName::new("vcan0").map(|n| n.to_string()),
            Some("vcan0".to_string())
        );
        assert!(IfaceName::new("").is_none());
        assert!(IfaceName::new("a_very_long_interface").is_none());
        assert!(IfaceName::new("can 0").is_none());
    }
}
