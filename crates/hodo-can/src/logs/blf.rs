//! Vector BLF logs (binary), as CANoe/CANalyzer and python-can's `BLFWriter` write them.
//!
//! # Layout (all little-endian)
//! - File header: `LOGG`, its size (u32, 144 in practice), application and format versions,
//!   sizes and object count, then the start and stop of the measurement as two Windows
//!   `SYSTEMTIME`s (eight u16: year, month, weekday, day, hour, minute, second, millisecond)
//!   at bytes 40 and 56.
//! - Objects, each `LOBJ`, header size (u16), header version (u16), object size (u32, header
//!   included), object type (u32), then for header version 1: flags (u32), client index
//!   (u16), object version (u16), timestamp (u64); for version 2: flags (u32), timestamp
//!   status (u8), a pad byte, object version (u16), timestamp (u64), original timestamp
//!   (u64). Flags 1: the timestamp counts 10 µs; otherwise nanoseconds. Timestamps are since
//!   the start in the file header.
//! - At the top level, `LOG_CONTAINER` objects (type 10): compression method (u16; 0 none,
//!   2 zlib), 6 pad bytes, uncompressed size (u32), 4 pad bytes, then the data, followed by
//!   `size % 4` pad bytes. The inflated data of consecutive containers is one stream of
//!   objects (an object may continue in the next container), each padded so that the next
//!   `LOBJ` starts within 4 bytes.
//!
//! # Frames read (python-can's `BLFReader` reads the same objects)
//! - `CAN_MESSAGE` (1) and `CAN_MESSAGE2` (86): channel (u16), flags (u8: 0x01 Tx, 0x80
//!   remote), DLC (u8), id (u32, 0x80000000 extended), 8 data bytes.
//! - `CAN_FD_MESSAGE` (100): channel (u16), flags (u8), DLC (u8), id (u32), frame length
//!   (u32), bit count (u8), FD flags (u8: 0x01 EDL, 0x02 BRS, 0x04 ESI), valid data bytes
//!   (u8), 5 reserved bytes, 64 data bytes.
//! - `CAN_FD_MESSAGE_64` (101): channel (u8), DLC (u8), valid data bytes (u8), tx count (u8),
//!   id (u32), frame length (u32), flags (u32: 0x0010 remote, 0x1000 EDL, 0x2000 BRS, 0x4000
//!   ESI), six more u32/u16 fields, direction (u8), extended data offset (u8), CRC (u32),
//!   then the data (zero-padded to the valid bytes when the object is shorter).
//! - `CAN_ERROR_EXT` (73): an error frame on its channel (u16).
//!
//! Any other object (markers, statistics, LIN, Ethernet…) is not a frame and is passed over,
//! also at the top level outside a container. A malformed object (a missing `LOBJ`, a size
//! that does not fit, a payload that is no frame, data that does not inflate) ends the read
//! with an error naming the object (1-based, in file order, counting the objects inside
//! containers and not the containers) and where it is.

use super::{can_id, error_frame, timed_frame, Channels};
use crate::candump::{LogError, LogUnit, ReadError};
use crate::frame::{FdFlags, Frame, FrameError, TimedFrame};
use std::io::Read;

/// Size of the fixed part of the file header.
const FILE_HEADER_LEN: usize = 72;
/// Largest top-level object read (a container holds about 128 KiB).
const MAX_OBJECT: u32 = 64 << 20;
/// Largest inflated container.
const MAX_INFLATED: usize = 64 << 20;
const LOG_CONTAINER: u32 = 10;

/// Reads a Vector BLF log object by object.
#[derive(Debug)]
pub struct BlfReader<R> {
    inner: R,
    /// Objects read so far (inside containers and at the top level, not the containers).
    pub object_no: u64,
    header_read: bool,
    /// Start of the measurement, ns since the epoch (0 when the header has none).
    start: u128,
    /// Inflated data not parsed yet: `buf[pos..]`.
    buf: Vec<u8>,
    pos: usize,
    /// Byte offset of the next top-level read, and of the container `buf` came from.
    offset: u64,
    container_at: u64,
    body: Vec<u8>,
    channels: Channels,
}

/// Little-endian fields.
fn u16_at(b: &[u8], at: usize) -> u16 {
    b.get(at..at + 2)
        .map_or(0, |s| u16::from_le_bytes([s[0], s[1]]))
}
fn u32_at(b: &[u8], at: usize) -> u32 {
    b.get(at..at + 4)
        .map_or(0, |s| u32::from_le_bytes([s[0], s[1], s[2], s[3]]))
}
fn u64_at(b: &[u8], at: usize) -> u64 {
    b.get(at..at + 8).map_or(0, |s| {
        let mut a = [0u8; 8];
        a.copy_from_slice(s);
        u64::from_le_bytes(a)
    })
}

/// A `SYSTEMTIME` (eight u16) as ns since the epoch; `None` for no valid time after 1970.
fn systemtime_ns(b: &[u8]) -> Option<u128> {
    let f = |k: usize| u32::from(u16_at(b, 2 * k));
    super::civil_ns(
        (i64::from(f(0)), f(1), f(3)),
        (f(4), f(5), f(6)),
        u64::from(f(7))
            .checked_mul(1_000_000)
            .filter(|&v| v < 1_000_000_000)?,
    )
    .ok()
}

/// The fields of an object header the frame objects need.
struct ObjectHeader {
    /// Header size as the header gives it.
    size: usize,
    /// Object type.
    kind: u32,
    /// Bytes of the version-specific part after the 16 common ones.
    len: usize,
    /// Time since the start of the measurement (ns).
    offset_ns: u128,
}

/// Bytes a frame object of type `kind` has at least after its header; `None` for an object
/// that is not a frame.
fn payload_len(kind: u32) -> Option<usize> {
    match kind {
        1 | 86 => Some(16),
        73 => Some(2),
        100 => Some(84),
        101 => Some(40),
        _ => None,
    }
}

/// The FD flags of a BLF frame's BRS and ESI bits.
fn fd_flags(brs: bool, esi: bool) -> FdFlags {
    let mut x = 0;
    if brs {
        x |= FdFlags::BRS;
    }
    if esi {
        x |= FdFlags::ESI;
    }
    FdFlags(x)
}

/// Where an object inside a container is, for its errors.
fn in_container(at: u64) -> String {
    format!("(in the container at byte {at})")
}

impl<R: Read> BlfReader<R> {
    /// A reader over `inner`.
    pub fn new(inner: R) -> Self {
        Self {
            inner,
            object_no: 0,
            header_read: false,
            start: 0,
            buf: Vec::new(),
            pos: 0,
            offset: 0,
            container_at: 0,
            body: Vec::new(),
            channels: Channels::default(),
        }
    }

    fn err(&self, object: u64, what: String) -> ReadError {
        ReadError::Malformed(LogError {
            line: object,
            what,
            unit: LogUnit::Object,
        })
    }

    /// Fill `out` from the source; the bytes read (fewer only at the end of input).
    fn read_full(&mut self, out: &mut [u8]) -> std::io::Result<usize> {
        let mut n = 0;
        while n < out.len() {
            match self.inner.read(&mut out[n..]) {
                Ok(0) => break,
                Ok(k) => n += k,
                Err(e) if e.kind() == std::io::ErrorKind::Interrupted => {}
                Err(e) => return Err(e),
            }
        }
        self.offset += n as u64;
        Ok(n)
    }

    fn read_header(&mut self) -> Result<(), ReadError> {
        let mut h = [0u8; FILE_HEADER_LEN];
        let n = self.read_full(&mut h)?;
        if n < FILE_HEADER_LEN || &h[..4] != b"LOGG" {
            return Err(self.err(
                0,
                format!(
                    "not a BLF file header ({n} bytes, `LOGG` and {FILE_HEADER_LEN} bytes expected)"
                ),
            ));
        }
        let size = u32_at(&h, 4);
        if !(FILE_HEADER_LEN as u32..=65_536).contains(&size) {
            return Err(self.err(
                0,
                format!("file header size {size} (72 to 65536 bytes expected)"),
            ));
        }
        let mut rest = vec![0u8; size as usize - FILE_HEADER_LEN];
        if self.read_full(&mut rest)? < rest.len() {
            return Err(self.err(0, format!("the file ends inside its {size}-byte header")));
        }
        self.start = systemtime_ns(&h[40..56]).unwrap_or(0);
        self.header_read = true;
        Ok(())
    }

    /// Read the next top-level object into `buf` (a container) or pass over it; `false` at
    /// the end of input.
    fn read_top(&mut self) -> Result<bool, ReadError> {
        let at = self.offset;
        let mut h = [0u8; 16];
        let n = self.read_full(&mut h)?;
        if n == 0 {
            return Ok(false);
        }
        let next = self.object_no + 1;
        if n < 16 {
            return Err(self.err(
                next,
                format!("the file ends inside the object at byte {at}"),
            ));
        }
        if &h[..4] != b"LOBJ" {
            return Err(self.err(
                next,
                format!("no object at byte {at} (`LOBJ` expected): a damaged BLF file?"),
            ));
        }
        let size = u32_at(&h, 8);
        let kind = u32_at(&h, 12);
        if !(16..=MAX_OBJECT).contains(&size) {
            return Err(self.err(
                next,
                format!("object at byte {at} of {size} bytes (16 to {MAX_OBJECT} expected)"),
            ));
        }
        let mut body = std::mem::take(&mut self.body);
        body.clear();
        body.resize(size as usize - 16 + (size % 4) as usize, 0);
        let got = self.read_full(&mut body)?;
        let want = size as usize - 16;
        if got < want {
            return Err(self.err(
                next,
                format!("the file ends inside the {size}-byte object at byte {at}"),
            ));
        }
        if kind != LOG_CONTAINER {
            // A top-level object outside a container: only its header is read.
            self.body = body;
            return self.top_object(&h, at);
        }
        let method = u16_at(&body, 0);
        let data = body.get(16..want).unwrap_or_default();
        self.buf.drain(..self.pos);
        self.pos = 0;
        match method {
            0 => self.buf.extend_from_slice(data),
            2 => {
                let room = MAX_INFLATED.saturating_sub(self.buf.len());
                match miniz_oxide::inflate::decompress_to_vec_zlib_with_limit(data, room) {
                    Ok(v) => self.buf.extend_from_slice(&v),
                    Err(e) => {
                        return Err(self.err(
                            next,
                            format!(
                                "the zlib data of the container at byte {at} does not inflate ({:?})",
                                e.status
                            ),
                        ))
                    }
                }
            }
            m => {
                return Err(self.err(
                    next,
                    format!("the container at byte {at} has compression method {m} (0 none or 2 zlib are read)"),
                ))
            }
        }
        self.container_at = at;
        self.body = body;
        Ok(true)
    }

    /// A top-level object that is not a container: counted, not read as a frame (python-can
    /// skips them); parsed all the same when it is a frame object.
    fn top_object(&mut self, h: &[u8; 16], at: u64) -> Result<bool, ReadError> {
        let mut obj = h.to_vec();
        let size = u32_at(h, 8) as usize;
        obj.extend_from_slice(&self.body[..size - 16]);
        self.object_no += 1;
        // Checked for the same faults as any object, then dropped.
        self.object(&obj, at).map(|_| true)
    }

    /// The object at the start of `o` (its whole size): a frame, or `None` for another type.
    fn object(&mut self, o: &[u8], at: u64) -> Result<Option<TimedFrame>, ReadError> {
        let no = self.object_no;
        let Some(h) = self.object_header(o, no, at)? else {
            return Ok(None);
        };
        let Some(need) = payload_len(h.kind) else {
            return Ok(None);
        };
        let b = &o[16 + h.len..];
        if b.len() < need {
            return Err(self.err(
                no,
                format!(
                    "object of type {} with {} bytes after its header, {need} expected {}",
                    h.kind,
                    b.len(),
                    in_container(at)
                ),
            ));
        }
        let (channel, frame) = match h.kind {
            1 | 86 => (u32::from(u16_at(b, 0)), self.can_message(no, b)?),
            73 => (
                u32::from(u16_at(b, 0)),
                Ok(error_frame().map_err(|e| self.err(no, e))?),
            ),
            100 => (u32::from(u16_at(b, 0)), self.can_fd_message(no, b)?),
            101 => (
                u32::from(b[0]),
                self.can_fd_message_64(no, b, o.len(), h.size)?,
            ),
            _ => return Ok(None),
        };
        let frame = frame.map_err(|e| self.err(no, format!("{e} {}", in_container(at))))?;
        timed_frame(&mut self.channels, self.start, h.offset_ns, channel, frame)
            .map(Some)
            .map_err(|e| self.err(no, e))
    }

    /// The header of object `no` at the start of `o`: `None` for a header version other than
    /// 1 and 2, an error when `o` is shorter than its header.
    fn object_header(&self, o: &[u8], no: u64, at: u64) -> Result<Option<ObjectHeader>, ReadError> {
        let len = match u16_at(o, 6) {
            1 => 16,
            2 => 24,
            _ => return Ok(None),
        };
        if o.len() < 16 + len {
            return Err(self.err(
                no,
                format!(
                    "object of {} bytes, shorter than its header {}",
                    o.len(),
                    in_container(at)
                ),
            ));
        }
        // Both header versions have the timestamp at byte 24.
        let ts = u128::from(u64_at(o, 24));
        Ok(Some(ObjectHeader {
            size: usize::from(u16_at(o, 4)),
            kind: u32_at(o, 12),
            len,
            offset_ns: if u32_at(o, 16) == 1 { ts * 10_000 } else { ts },
        }))
    }

    /// `CAN_MESSAGE` / `CAN_MESSAGE2` after the header (`b`, at least 16 bytes).
    fn can_message(&self, no: u64, b: &[u8]) -> Result<Result<Frame, FrameError>, ReadError> {
        let (fl, dlc, id) = (b[2], b[3], self.id(no, u32_at(b, 4))?);
        Ok(if fl & 0x80 != 0 {
            Frame::remote(id, dlc)
        } else {
            let n = usize::from(dlc).min(8);
            Frame::classic(id, &b[8..8 + n]).and_then(|f| {
                if (9..=15).contains(&dlc) {
                    f.with_raw_dlc(dlc)
                } else {
                    Ok(f)
                }
            })
        })
    }

    /// `CAN_FD_MESSAGE` after the header (`b`, at least 84 bytes).
    fn can_fd_message(&self, no: u64, b: &[u8]) -> Result<Result<Frame, FrameError>, ReadError> {
        let (fl, dlc, id) = (b[2], b[3], self.id(no, u32_at(b, 4))?);
        let (fdf, valid) = (b[13], usize::from(b[14]).min(64));
        let data = &b[20..20 + valid];
        Ok(if fdf & 0x01 != 0 {
            Frame::fd(id, data, fd_flags(fdf & 0x02 != 0, fdf & 0x04 != 0))
        } else if fl & 0x80 != 0 {
            Frame::remote(id, dlc)
        } else {
            Frame::classic(id, data)
        })
    }

    /// `CAN_FD_MESSAGE_64` after the header (`b`, at least 40 bytes) of an object of `len`
    /// bytes whose header says it is `header_size` bytes.
    fn can_fd_message_64(
        &self,
        no: u64,
        b: &[u8],
        len: usize,
        header_size: usize,
    ) -> Result<Result<Frame, FrameError>, ReadError> {
        let (dlc, valid, fl) = (b[1], usize::from(b[2]), u32_at(b, 12));
        let ext_off = usize::from(b[35]);
        let id = self.id(no, u32_at(b, 4))?;
        let end = if ext_off != 0 { ext_off } else { len };
        let field = valid.min(end.saturating_sub(header_size).saturating_sub(40));
        let mut data = [0u8; 64];
        let valid = valid.min(64);
        let field = field.min(valid).min(b.len() - 40);
        data[..field].copy_from_slice(&b[40..40 + field]);
        Ok(if fl & 0x1000 != 0 {
            Frame::fd(
                id,
                &data[..valid],
                fd_flags(fl & 0x2000 != 0, fl & 0x4000 != 0),
            )
        } else if fl & 0x0010 != 0 {
            Frame::remote(id, dlc)
        } else {
            Frame::classic(id, &data[..valid])
        })
    }

    fn id(&self, no: u64, raw: u32) -> Result<crate::frame::CanId, ReadError> {
        can_id(raw & 0x1FFF_FFFF, raw & 0x8000_0000 != 0).map_err(|e| self.err(no, e))
    }

    /// The next object of the inflated stream: `Some(frame or None)`, or `None` when the
    /// stream needs the next container.
    fn next_inner(&mut self) -> Result<Option<Option<TimedFrame>>, ReadError> {
        let rest = &self.buf[self.pos..];
        let window = &rest[..rest.len().min(8)];
        let Some(skip) = window.windows(4).position(|w| w == b"LOBJ") else {
            if rest.len() < 8 {
                return Ok(None);
            }
            return Err(self.err(
                self.object_no + 1,
                format!(
                    "no object where the next one should start (byte {} of the inflated container at byte {})",
                    self.pos, self.container_at
                ),
            ));
        };
        let p = self.pos + skip;
        if self.buf.len() < p + 16 {
            return Ok(None);
        }
        let size = u32_at(&self.buf, p + 8) as usize;
        if size < 16 {
            return Err(self.err(
                self.object_no + 1,
                format!(
                    "object of size {size} (at least 16) in the container at byte {}",
                    self.container_at
                ),
            ));
        }
        if self.buf.len() < p + size {
            return Ok(None);
        }
        self.object_no += 1;
        let obj = std::mem::take(&mut self.buf);
        let r = self.object(&obj[p..p + size], self.container_at);
        self.buf = obj;
        self.pos = p + size;
        r.map(Some)
    }

    /// The next frame; `Ok(None)` at the end of the file.
    pub fn next_frame(&mut self) -> Result<Option<TimedFrame>, ReadError> {
        if !self.header_read {
            self.read_header()?;
        }
        loop {
            match self.next_inner()? {
                Some(Some(f)) => return Ok(Some(f)),
                Some(None) => continue,
                None => {}
            }
            if !self.read_top()? {
                let rest = &self.buf[self.pos..];
                if rest.windows(4).any(|w| w == b"LOBJ") {
                    return Err(self.err(
                        self.object_no + 1,
                        format!(
                            "the file ends inside an object (the last container, at byte {}, holds only its first {} bytes)",
                            self.container_at,
                            rest.len()
                        ),
                    ));
                }
                self.buf.clear();
                self.pos = 0;
                return Ok(None);
            }
        }
    }
}
