//! Writing candump log lines: `(SSSSSSSSSS.UUUUUU) iface frame`, formatted on the stack with
//! table-driven hex and decimal digits.

use super::CAN_ERR_FLAG;
use crate::frame::{CanId, Frame, FrameKind, TimedFrame, Timestamp, MAX_DATA_LEN};
use std::io::Write;

const HEX_UPPER: &[u8; 16] = b"0123456789ABCDEF";

/// Append the candump text of `frame` (`123#DEADBEEF`, `123##1…`, `123#R4`, …) to `out`.
/// At most 3 + 8 + 2 + 1 + 128 bytes; `out` is not cleared first.
pub fn format_frame<S: ByteSink + ?Sized>(out: &mut S, frame: &Frame) {
    let mut buf = [0u8; LINE_CAP];
    let n = frame_bytes(&mut buf, 0, frame);
    out.extend_from_slice(&buf[..n]);
}

/// Append `(SSSSSSSSSS.UUUUUU)` (candump `-l`: 10-digit zero-padded seconds, microseconds).
pub fn format_timestamp<S: ByteSink + ?Sized>(out: &mut S, time: Timestamp) {
    let ns = time.as_nanos();
    let secs = ns / 1_000_000_000;
    let us = (ns % 1_000_000_000) / 1_000;
    out.push(b'(');
    push_decimal(out, secs, 10);
    out.push(b'.');
    push_decimal(out, us, 6);
    out.push(b')');
}

/// Append `v` in decimal, zero-padded to at least `width` digits.
pub fn push_decimal<S: ByteSink + ?Sized>(out: &mut S, mut v: u64, width: usize) {
    let mut tmp = [0u8; 20];
    let mut i = tmp.len();
    loop {
        i -= 1;
        tmp[i] = b'0' + (v % 10) as u8;
        v /= 10;
        if v == 0 {
            break;
        }
    }
    for _ in (tmp.len() - i)..width {
        out.push(b'0');
    }
    out.extend_from_slice(&tmp[i..]);
}

/// Append a whole candump log line without the newline.
pub fn format_line<S: ByteSink + ?Sized>(out: &mut S, frame: &TimedFrame) {
    let mut buf = [0u8; LINE_CAP];
    let n = line_bytes(&mut buf, frame);
    out.extend_from_slice(&buf[..n.saturating_sub(1)]);
}

/// Write one frame as a candump log line (with trailing newline). Formats on the stack, with
/// table-driven hex and decimal digits, and issues one `write_all`. [`format_line`] and
/// [`format_frame`] are the same text (all three go through `line_bytes` / `frame_bytes`).
#[inline]
pub fn write_line<W: Write>(out: &mut W, frame: &TimedFrame) -> std::io::Result<()> {
    let mut line = [0u8; LINE_CAP];
    let n = line_bytes(&mut line, frame);
    out.write_all(&line[..n])
}

/// Room for the longest line [`line_bytes`] writes: `(` + 11 + `.` + 6 + `) ` + 15 + ` ` +
/// 8 (id) + `##F` + 128 (64 data bytes) + `\n` = 177 bytes, rounded up.
const LINE_CAP: usize = 192;

/// Two upper-case hex digits of every byte value.
static HEX_PAIRS: [[u8; 2]; 256] = {
    let mut t = [[0u8; 2]; 256];
    let mut i = 0;
    while i < 256 {
        t[i] = [HEX_UPPER[i >> 4], HEX_UPPER[i & 0xF]];
        i += 1;
    }
    t
};

/// Two decimal digits of 0..100.
static DEC_PAIRS: [[u8; 2]; 100] = {
    let mut t = [[0u8; 2]; 100];
    let mut i = 0;
    while i < 100 {
        t[i] = [b'0' + (i / 10) as u8, b'0' + (i % 10) as u8];
        i += 1;
    }
    t
};

/// `v < 100^N` as exactly `2·N` zero-padded decimal digits into `dst`.
#[inline]
fn dec_pairs<const N: usize>(dst: &mut [u8], mut v: u64) {
    for k in (0..N).rev() {
        if let Some(d) = dst.get_mut(2 * k..2 * k + 2) {
            d.copy_from_slice(&DEC_PAIRS[(v % 100) as usize]);
        }
        v /= 100;
    }
}

/// The candump line of `tf` with its `\n` into `buf`; returns the length. Never panics: every
/// piece is bounded (see [`LINE_CAP`]) and written through checked sub-slices.
fn line_bytes(buf: &mut [u8; LINE_CAP], tf: &TimedFrame) -> usize {
    let ns = tf.time.as_nanos();
    let (secs, us) = (ns / 1_000_000_000, (ns % 1_000_000_000) / 1_000);
    let mut pos;
    if secs < 10_000_000_000 {
        // `(SSSSSSSSSS.UUUUUU)` for every time before the year 2286.
        buf[0] = b'(';
        dec_pairs::<5>(&mut buf[1..11], secs);
        buf[11] = b'.';
        dec_pairs::<3>(&mut buf[12..18], us);
        buf[18] = b')';
        pos = 19;
    } else {
        // At most `(` + 20 + `.` + 6 + `)`.
        let mut l = heapless::Vec::<u8, 32>::new();
        format_timestamp(&mut l, tf.time);
        let t = l.as_slice();
        buf[..t.len()].copy_from_slice(t);
        pos = t.len();
    }
    buf[pos] = b' ';
    pos += 1;
    let name = tf.iface.as_str().as_bytes();
    let name = &name[..name.len().min(15)];
    buf[pos..pos + name.len()].copy_from_slice(name);
    pos += name.len();
    buf[pos] = b' ';
    pos += 1;
    pos = frame_bytes(buf, pos, &tf.frame);
    buf[pos] = b'\n';
    pos + 1
}

/// The frame's text (`ID#DATA`, `ID##FDATA`, `ID#R4`, …, see [`format_frame`]) into `buf` from
/// `pos`; returns the position after it. At most 3 + 8 + 2 + 1 + 128 bytes.
fn frame_bytes(buf: &mut [u8; LINE_CAP], mut pos: usize, frame: &Frame) -> usize {
    let hex_id = |buf: &mut [u8; LINE_CAP], pos: usize, v: u32, digits: usize| {
        for (k, d) in buf[pos..pos + digits].iter_mut().enumerate() {
            *d = HEX_UPPER[((v >> (4 * (digits - 1 - k))) & 0xF) as usize];
        }
        pos + digits
    };
    pos = match frame.kind() {
        FrameKind::Error => hex_id(buf, pos, frame.id().raw() | CAN_ERR_FLAG, 8),
        _ => match frame.id() {
            CanId::Standard(raw) => hex_id(buf, pos, u32::from(raw), 3),
            CanId::Extended(raw) => hex_id(buf, pos, raw, 8),
        },
    };
    buf[pos] = b'#';
    pos += 1;
    if frame.kind() == FrameKind::Remote {
        buf[pos] = b'R';
        pos += 1;
        if !frame.is_empty() {
            buf[pos] = HEX_UPPER[frame.len() & 0xF];
            pos += 1;
            if let Some(d) = frame.raw_dlc() {
                buf[pos] = b'_';
                buf[pos + 1] = HEX_UPPER[usize::from(d & 0xF)];
                pos += 2;
            }
        }
    } else {
        if frame.is_fd() {
            buf[pos] = b'#';
            buf[pos + 1] = HEX_UPPER[usize::from(frame.flags().0 & 0xF)];
            pos += 2;
        }
        let data = frame.data();
        let data = &data[..data.len().min(MAX_DATA_LEN)];
        for (d, &b) in buf[pos..pos + 2 * data.len()].chunks_exact_mut(2).zip(data) {
            d.copy_from_slice(&HEX_PAIRS[usize::from(b)]);
        }
        pos += 2 * data.len();
        if let Some(d) = frame.raw_dlc() {
            buf[pos] = b'_';
            buf[pos + 1] = HEX_UPPER[usize::from(d & 0xF)];
            pos += 2;
        }
    }
    pos
}

/// Where the formatters append bytes: a `Vec<u8>` or a fixed-capacity `heapless::Vec`.
pub trait ByteSink {
    /// Append one byte.
    fn push(&mut self, b: u8);
    /// Append bytes.
    fn extend_from_slice(&mut self, b: &[u8]);
}

impl ByteSink for Vec<u8> {
    #[inline]
    fn push(&mut self, b: u8) {
        Vec::push(self, b);
    }
    #[inline]
    fn extend_from_slice(&mut self, b: &[u8]) {
        Vec::extend_from_slice(self, b);
    }
}

/// A fixed-capacity stack buffer: excess bytes are dropped, never a panic.
impl<const N: usize> ByteSink for heapless::Vec<u8, N> {
    #[inline]
    fn push(&mut self, b: u8) {
        let _ = heapless::Vec::push(self, b);
    }
    #[inline]
    fn extend_from_slice(&mut self, b: &[u8]) {
        let n = b.len().min(N - self.len());
        let _ = heapless::Vec::extend_from_slice(self, &b[..n]);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::frame::{FdFlags, IfaceName, FD_LENGTHS};

    /// `write_line`'s table-driven timestamp against [`format_timestamp`] (the general
    /// `push_decimal` form, also its fallback after the year 2286), around every frame kind and
    /// interface-name length. The frame text itself has one formatter (`frame_bytes`); its
    /// literal expectations for each variant are in `crates/hodo-can/tests/candump.rs`.
    #[test]
    fn fast_timestamp_matches_format_timestamp() {
        let iface = |n: &str| IfaceName::new(n).unwrap_or_else(|| unreachable!());
        let data: Vec<u8> = (0..64u8).map(|i| i.wrapping_mul(37) ^ 0xA5).collect();
        let mut frames = Vec::new();
        for id in [
            CanId::Standard(0),
            CanId::Standard(0x7FF),
            CanId::Standard(0x12A),
            CanId::Extended(0),
            CanId::Extended(0x1FFF_FFFF),
            CanId::Extended(0xABCDEF),
        ] {
            for n in 0..=8 {
                frames.push(Frame::classic(id, &data[..n]));
                frames.push(Frame::remote(id, n as u8));
            }
            frames.push(Frame::classic(id, &data[..8]).and_then(|f| f.with_raw_dlc(0xC)));
            frames.push(Frame::remote(id, 8).and_then(|f| f.with_raw_dlc(0xF)));
            for n in FD_LENGTHS {
                for flags in [0, 1, 5, 0xF] {
                    frames.push(Frame::fd(id, &data[..usize::from(n)], FdFlags(flags)));
                }
            }
        }
        for n in [0, 3, 8] {
            frames.push(Frame::error(0x0000_0004, &data[..n]));
            frames.push(Frame::error(0x1FFF_FFFF, &data[..n]));
        }
        let times = [
            0,
            999,
            1_000,
            1_436_509_052_249_713_999,
            9_999_999_999_999_999_999,
            10_000_000_000_000_000_000,
            u64::MAX,
        ];
        let mut checked = 0;
        for (k, f) in frames.into_iter().enumerate() {
            let Ok(frame) = f else { continue };
            for (i, &t) in times.iter().enumerate() {
                let name = ["can0", "vcan15", "a", "fifteen_bytes_x"][(k + i) % 4];
                let tf = TimedFrame {
                    time: Timestamp(t),
                    iface: iface(name),
                    frame,
                };
                let mut reference = Vec::new();
                format_timestamp(&mut reference, tf.time);
                reference.push(b' ');
                reference.extend_from_slice(tf.iface.as_str().as_bytes());
                reference.push(b' ');
                format_frame(&mut reference, &tf.frame);
                reference.push(b'\n');
                let mut fast = Vec::new();
                write_line(&mut fast, &tf).unwrap_or_else(|_| unreachable!());
                assert_eq!(
                    String::from_utf8_lossy(&fast),
                    String::from_utf8_lossy(&reference)
                );
                checked += 1;
            }
        }
        assert!(checked > 900, "{checked}");
    }

    #[test]
    fn writes_candump_format() {
        let tf = TimedFrame {
            time: Timestamp(1_436_509_052_249_713_999),
            iface: IfaceName::new("can0").unwrap_or_else(|| unreachable!()),
            frame: Frame::classic(CanId::Standard(0x1), &[0xab]).unwrap_or_else(|_| unreachable!()),
        };
        let mut out = Vec::new();
        write_line(&mut out, &tf).unwrap_or_else(|_| unreachable!());
        assert_eq!(out, b"(1436509052.249713) can0 001#AB\n");
    }
}
