//! candump log files (`candump -l` / `-L` format): `(1436509052.249713) can0 123#DEADBEEF`.
//!
//! API CONTRACT (keep these signatures):
//! - [`parse_line`] parses one line into a [`crate::frame::TimedFrame`] (or `None` for a blank line).
//! - [`LogReader`] iterates a `BufRead` line by line with line numbers, optionally skipping and
//!   counting malformed lines.
//! - [`LogScanner`] does the same over any `Read` in 1 MiB chunks, parsing each line where it
//!   lies (the fast reader of `dump --log`; same lines, numbers, errors and skip counts).
//! - [`write_line`] formats a frame as candump does (6 decimals), for `canplayer` and
//!   `cantools decode`.
//!
//! # Accepted line syntax (can-utils `lib.c` `parse_canframe`, plus the log prefix)
//! ```text
//! (SECONDS.FRACTION) IFACE FRAME [R|T]
//! FRAME := ID '#' DATA ['_' RAWDLC]      classic data (0..=8 bytes; raw DLC 9..=F only with 8 bytes)
//!        | ID '#' 'R' [LEN ['_' RAWDLC]] remote request, LEN 0..=8 (raw DLC only with LEN 8)
//!        | ID '##' FLAGS DATA            CAN FD, FLAGS one hex nibble (BRS=1, ESI=2, FDF=4)
//! ID     := 3 hex digits (standard, <= 7FF) | 8 hex digits (extended; with 0x20000000 set:
//!           an error frame whose class is the rest of the id)
//! DATA   := pairs of hex digits, optionally separated by '.' (as `cansend` accepts)
//! ```
//! The fraction has 1 to 9 digits (candump writes 6, some tools 9) and is stored in nanoseconds.
//! The optional ` R` / ` T` (received / transmitted) suffix of `candump -x` is accepted and
//! dropped. Blank lines (spaces, tabs, CR) are `Ok(None)`; a trailing `\r` (CRLF files) is
//! ignored. Hex digits may be upper or lower case.
//!
//! Parsing works on bytes and allocates nothing unless the line is malformed (the error message
//! is a `String`). [`LogReader`] reuses one line buffer for the whole file.
//!
//! # Written syntax
//! [`write_line`] writes what `candump -l` writes: `(%010u.%06u) iface frame\n`, upper-case hex,
//! `R`/`R<len>` for remote frames, `_<rawdlc>` for a raw DLC, `##<flags>` for FD frames, error
//! frames as 8 hex digits with `0x20000000` set. Nanoseconds are truncated to microseconds, as
//! the kernel's `timeval` would be.

use crate::frame::{CanId, FdFlags, Frame, FrameKind, IfaceName, TimedFrame, Timestamp, FD_LENGTHS, MAX_DATA_LEN};
use std::io::{BufRead, Write};

/// SocketCAN's error-frame flag in the 32-bit id word (`CAN_ERR_FLAG`).
pub const CAN_ERR_FLAG: u32 = 0x2000_0000;

/// Longest line [`LogReader`] accepts (an FD frame line is about 170 bytes; this leaves room).
pub const MAX_LINE_LEN: usize = 4096;

/// A malformed log line.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("line {line}: {what}")]
pub struct LogError {
    /// 1-based line number.
    pub line: u64,
    /// What was wrong, e.g. "bad timestamp `(12.3x)`".
    pub what: String,
}

/// Errors reading a log.
#[derive(Debug, thiserror::Error)]
pub enum ReadError {
    /// I/O error reading the underlying stream.
    #[error("reading log: {0}")]
    Io(#[from] std::io::Error),
    /// A malformed line (when not skipping).
    #[error(transparent)]
    Malformed(#[from] LogError),
}

/// Parse one candump log line. `Ok(None)` for a blank line. `line_no` is used in errors.
pub fn parse_line(line: &str, line_no: u64) -> Result<Option<TimedFrame>, LogError> {
    parse_bytes(line.as_bytes(), line_no)
}

/// Shown excerpt of an offending token: at most 40 bytes, lossily decoded.
fn excerpt(b: &[u8]) -> String {
    let cut = &b[..b.len().min(40)];
    let mut s = String::from_utf8_lossy(cut).into_owned();
    if b.len() > 40 {
        s.push('…');
    }
    s
}

fn err(line: u64, what: String) -> LogError {
    LogError { line, what }
}

/// Hex digit value by byte, 0xFF for a non-hex byte.
static HEX_VAL: [u8; 256] = {
    let mut t = [0xFFu8; 256];
    let mut i = 0;
    while i < 10 {
        t[b'0' as usize + i] = i as u8;
        i += 1;
    }
    let mut i = 0;
    while i < 6 {
        t[b'a' as usize + i] = 10 + i as u8;
        t[b'A' as usize + i] = 10 + i as u8;
        i += 1;
    }
    t
};

#[inline]
fn hex_val(c: u8) -> Option<u8> {
    let v = HEX_VAL[usize::from(c)];
    (v != 0xFF).then_some(v)
}

#[inline]
fn is_blank(c: u8) -> bool {
    c == b' ' || c == b'\t'
}

/// Parse one candump log line given as bytes (need not be UTF-8). Trailing `\n` / `\r\n` are
/// ignored. `Ok(None)` for a blank line.
#[inline]
pub fn parse_bytes(line: &[u8], line_no: u64) -> Result<Option<TimedFrame>, LogError> {
    match parse_canonical(line) {
        Some(f) => Ok(Some(f)),
        None => parse_general(line, line_no),
    }
}

/// The fast path of [`parse_bytes`]: only the canonical `candump -l` shape,
/// `(SECS.FRAC) IFACE ID#HEX` or `ID##FHEX`, single spaces, an optional ` R`/` T`, a standard
/// id <= 7FF or an extended id without flag bits, printable-ASCII interface name; `None` for
/// anything else (blank, malformed, remote, error frame, raw DLC, dots, tabs, ...), which
/// [`parse_general`] then handles. Whenever this returns a frame, [`parse_general`] returns
/// the same frame for the same line (`tests/candump.rs` checks both on every fixture line and
/// on random mutations); it just gets there in one pass with no field splitting.
#[inline]
fn parse_canonical(line: &[u8]) -> Option<TimedFrame> {
    let mut s = line;
    if let [rest @ .., b'\n'] = s {
        s = rest;
    }
    while let [rest @ .., b'\r'] = s {
        s = rest;
    }
    let (tf, i) = canonical_head(s, &mut IfaceCache::default())?;
    // The end of the line, or ` R` / ` T` and the end.
    match &s[i..] {
        [] | [b' ', b'R' | b'T'] => Some(tf),
        _ => None,
    }
}

/// The last two interface names seen, so that a log of one or two interfaces (`can0` in,
/// `can1` out, interleaved) does not validate the same name on every line.
#[derive(Debug, Default, Clone, Copy)]
struct IfaceCache {
    /// The name's bytes (at most 15) as a little-endian `u128`, its length, the validated
    /// name: the latest first.
    last: Option<(u128, usize, IfaceName)>,
    prev: Option<(u128, usize, IfaceName)>,
}

impl IfaceCache {
    /// The name `s[start..end]` (at most 15 bytes). With 16 bytes of `s` from `start` (a
    /// canonical line has them) it is compared as one masked `u128`.
    #[inline]
    fn get(&mut self, s: &[u8], start: usize, end: usize) -> Option<IfaceName> {
        let len = end.checked_sub(start)?;
        let Some(Ok(w)) = s.get(start..start + 16).map(<[u8; 16]>::try_from) else {
            return IfaceName::new(core::str::from_utf8(s.get(start..end)?).ok()?);
        };
        // len <= 15: the shift is at most 120.
        let key = u128::from_le_bytes(w) & ((1u128 << (8 * len.min(15))) - 1);
        match (self.last, self.prev) {
            (Some((k, l, name)), _) if k == key && l == len => return Some(name),
            (_, Some((k, l, name))) if k == key && l == len => {
                core::mem::swap(&mut self.last, &mut self.prev);
                return Some(name);
            }
            _ => {}
        }
        let name = IfaceName::new(core::str::from_utf8(s.get(start..end)?).ok()?)?;
        self.prev = self.last.replace((key, len, name));
        Some(name)
    }
}

/// The frame of a canonical line (see [`parse_canonical`]) up to the end of its data: the
/// frame and the index just after the last data digit, or `None` (not canonical, or `s` ends
/// inside the line). What follows the data is the caller's to check.
#[inline]
fn canonical_head(s: &[u8], ifaces: &mut IfaceCache) -> Option<(TimedFrame, usize)> {
    // `(SECS.FRAC) ` with 1..=20 second digits and 1..=9 fraction digits.
    if s.first() != Some(&b'(') {
        return None;
    }
    // The usual shape, `(SSSSSSSSSS.UUUUUU) `, with word-at-a-time digits; any other shape
    // digit by digit ([`general_time`], the same value for this one).
    let (time, mut i) = match ten_dot_six(s) {
        Some(t) => t,
        None => general_time(s)?,
    };
    let time = Timestamp(time);
    // IFACE: 1..=15 printable ASCII bytes other than `/`, then one space.
    let iface_start = i;
    while let Some(&c) = s.get(i) {
        if c == b' ' {
            break;
        }
        if !(0x21..0x7F).contains(&c) || c == b'/' {
            return None;
        }
        i += 1;
    }
    if i == iface_start || i - iface_start > 15 || s.get(i) != Some(&b' ') {
        return None;
    }
    let iface = ifaces.get(s, iface_start, i)?;
    i += 1;
    canonical_frame(s, i, time, iface)
}

/// Eight ASCII digits (the first in the low byte) → their value, or `None` if one is not a
/// digit. (A byte below `0`, or at or above `:`, sets its high bit in one of the two terms; a
/// borrow or carry between bytes needs such a byte: the check never accepts a non-digit.)
#[inline]
fn eight_digits(w: u64) -> Option<u64> {
    const ZEROS: u64 = 0x3030_3030_3030_3030;
    if (w.wrapping_sub(ZEROS) | w.wrapping_add(0x4646_4646_4646_4646)) & 0x8080_8080_8080_8080 != 0 {
        return None;
    }
    // Digit pairs, then quads, then all eight (Lemire's SWAR parse).
    let d = w - ZEROS;
    let d = d.wrapping_mul(10).wrapping_add(d >> 8);
    let d = ((d & 0x0000_00FF_0000_00FF).wrapping_mul(100 + (1_000_000 << 32)).wrapping_add(((d >> 16) & 0x0000_00FF_0000_00FF).wrapping_mul(1 + (10_000 << 32)))) >> 32;
    Some(d)
}

/// `(SSSSSSSSSS.UUUUUU) ` (10 second digits, 6 fraction digits: candump's own format) →
/// nanoseconds and the index after the `) `.
#[inline]
fn ten_dot_six(s: &[u8]) -> Option<(u64, usize)> {
    let h = s.get(..20)?;
    if h[11] != b'.' || h[18] != b')' || h[19] != b' ' {
        return None;
    }
    let word = |a: usize| h.get(a..a + 8).and_then(|b| <[u8; 8]>::try_from(b).ok()).map(u64::from_le_bytes);
    let hi = eight_digits(word(1)?)?;
    let (s9, s10) = (h[9].wrapping_sub(b'0'), h[10].wrapping_sub(b'0'));
    if s9 > 9 || s10 > 9 {
        return None;
    }
    let secs = hi * 100 + u64::from(s9) * 10 + u64::from(s10);
    // Bytes 10..18 are `S.UUUUUU`: the first two replaced by `00`.
    let frac = eight_digits((word(10)? & !0xFFFF) | 0x3030)?;
    Some((secs * 1_000_000_000 + frac * 1_000, 20))
}

/// `(SECS.FRAC) ` with 1..=20 second digits and 1..=9 fraction digits → nanoseconds and the
/// index after the `) `.
#[inline]
fn general_time(s: &[u8]) -> Option<(u64, usize)> {
    let mut i = 1;
    let mut secs: u64 = 0;
    while let Some(&c) = s.get(i) {
        let d = c.wrapping_sub(b'0');
        if d > 9 {
            break;
        }
        secs = secs.checked_mul(10)?.checked_add(u64::from(d))?;
        i += 1;
    }
    if i == 1 || i > 21 || s.get(i) != Some(&b'.') {
        return None;
    }
    i += 1;
    let frac_start = i;
    let mut ns: u64 = 0;
    while let Some(&c) = s.get(i) {
        let d = c.wrapping_sub(b'0');
        if d > 9 {
            break;
        }
        ns = ns * 10 + u64::from(d);
        i += 1;
        if i - frac_start > 9 {
            return None;
        }
    }
    let frac_len = i - frac_start;
    if frac_len == 0 || s.get(i..i + 2) != Some(b") ") {
        return None;
    }
    ns *= POW10[9 - frac_len];
    Some((secs.checked_mul(1_000_000_000)?.checked_add(ns)?, i + 2))
}

/// The rest of [`canonical_head`] from the id at `s[i..]`.
#[inline]
fn canonical_frame(s: &[u8], mut i: usize, time: Timestamp, iface: IfaceName) -> Option<(TimedFrame, usize)> {
    // ID: 3 or 8 hex digits, then `#`.
    let id_start = i;
    let mut raw: u32 = 0;
    while let Some(&c) = s.get(i) {
        let v = HEX_VAL[usize::from(c)];
        if v > 0xF || i - id_start >= 8 {
            break;
        }
        raw = (raw << 4) | u32::from(v);
        i += 1;
    }
    let id = match i - id_start {
        3 if raw <= 0x7FF => CanId::Standard(raw as u16),
        8 if raw & 0xE000_0000 == 0 => CanId::Extended(raw),
        _ => return None,
    };
    if s.get(i) != Some(&b'#') {
        return None;
    }
    i += 1;
    let mut fd_flags = None;
    if s.get(i) == Some(&b'#') {
        let f = HEX_VAL[usize::from(*s.get(i + 1)?)];
        if f > 0xF {
            return None;
        }
        fd_flags = Some(FdFlags(f));
        i += 2;
    }
    // Hex pairs up to the end of the field: four bytes (eight digits) at a time while they
    // are all hex digits, then pair by pair.
    let mut buf = [0u8; MAX_DATA_LEN];
    let mut n = 0;
    while n + 4 <= MAX_DATA_LEN {
        let Some(Ok(c)) = s.get(i..i + 8).map(<[u8; 8]>::try_from) else { break };
        let h = |k: usize| HEX_VAL[usize::from(c[k])];
        let (h0, h1, h2, h3, h4, h5, h6, h7) = (h(0), h(1), h(2), h(3), h(4), h(5), h(6), h(7));
        if (h0 | h1 | h2 | h3 | h4 | h5 | h6 | h7) > 0xF {
            break;
        }
        buf[n..n + 4].copy_from_slice(&[(h0 << 4) | h1, (h2 << 4) | h3, (h4 << 4) | h5, (h6 << 4) | h7]);
        n += 4;
        i += 8;
    }
    while let Some(pair) = s.get(i..i + 2) {
        let (hi, lo) = (HEX_VAL[usize::from(pair[0])], HEX_VAL[usize::from(pair[1])]);
        if (hi | lo) > 0xF || n == MAX_DATA_LEN {
            break;
        }
        buf[n] = (hi << 4) | lo;
        n += 1;
        i += 2;
    }
    // `buf` is zero after the `n` decoded bytes: the frame takes it as it is.
    let frame = match fd_flags {
        None if n <= 8 => Frame::data_from_padded(id, false, FdFlags::default(), buf, n),
        Some(flags) if matches!(n, 0..=8 | 12 | 16 | 20 | 24 | 32 | 48 | 64) => Frame::data_from_padded(id, true, flags, buf, n),
        _ => return None,
    };
    Some((TimedFrame { time, iface, frame }, i.min(s.len())))
}

/// Powers of ten for padding a 1..=9 digit fraction to nanoseconds.
const POW10: [u64; 10] = [1, 10, 100, 1_000, 10_000, 100_000, 1_000_000, 10_000_000, 100_000_000, 1_000_000_000];

/// [`parse_bytes`] for every accepted syntax, and the typed errors naming the line.
fn parse_general(line: &[u8], line_no: u64) -> Result<Option<TimedFrame>, LogError> {
    let mut end = line.len();
    while end > 0 && matches!(line[end - 1], b'\n' | b'\r' | b' ' | b'\t') {
        end -= 1;
    }
    let mut start = 0;
    while start < end && is_blank(line[start]) {
        start += 1;
    }
    let s = &line[start..end];
    if s.is_empty() {
        return Ok(None);
    }

    // Split into whitespace-separated fields without allocating.
    let mut fields = Fields { s, pos: 0 };
    let ts_field = fields.next().unwrap_or(&[]);
    let iface_field = fields.next().ok_or_else(|| err(line_no, "missing interface and frame".into()))?;
    let frame_field = fields.next().ok_or_else(|| err(line_no, "missing frame after the interface".into()))?;
    if let Some(extra) = fields.next() {
        if extra != b"R" && extra != b"T" {
            return Err(err(line_no, format!("unexpected trailing text `{}` (only ` R` or ` T` may follow the frame)", excerpt(extra))));
        }
        if let Some(more) = fields.next() {
            return Err(err(line_no, format!("unexpected trailing text `{}`", excerpt(more))));
        }
    }

    let time = parse_timestamp(ts_field).ok_or_else(|| err(line_no, format!("bad timestamp `{}` (expected `(SECONDS.FRACTION)`)", excerpt(ts_field))))?;
    let iface = core::str::from_utf8(iface_field)
        .ok()
        .and_then(IfaceName::new)
        .ok_or_else(|| err(line_no, format!("bad interface `{}` (1 to 15 bytes, no `/`)", excerpt(iface_field))))?;
    let frame = parse_frame(frame_field).map_err(|what| err(line_no, what))?;
    Ok(Some(TimedFrame { time, iface, frame }))
}

/// Blank-separated fields of a line.
struct Fields<'a> {
    s: &'a [u8],
    pos: usize,
}

impl<'a> Iterator for Fields<'a> {
    type Item = &'a [u8];
    #[inline]
    fn next(&mut self) -> Option<&'a [u8]> {
        let s = self.s;
        let mut i = self.pos;
        while i < s.len() && is_blank(s[i]) {
            i += 1;
        }
        if i >= s.len() {
            self.pos = i;
            return None;
        }
        let start = i;
        while i < s.len() && !is_blank(s[i]) {
            i += 1;
        }
        self.pos = i;
        Some(&s[start..i])
    }
}

/// `(SECONDS.FRACTION)` with 1..=9 fraction digits → nanoseconds.
fn parse_timestamp(f: &[u8]) -> Option<Timestamp> {
    let inner = f.strip_prefix(b"(")?.strip_suffix(b")")?;
    let dot = inner.iter().position(|&c| c == b'.')?;
    let (secs, frac) = (&inner[..dot], &inner[dot + 1..]);
    if secs.is_empty() || secs.len() > 20 || frac.is_empty() || frac.len() > 9 {
        return None;
    }
    let mut s: u64 = 0;
    for &c in secs {
        if !c.is_ascii_digit() {
            return None;
        }
        s = s.checked_mul(10)?.checked_add(u64::from(c - b'0'))?;
    }
    let mut ns: u64 = 0;
    for &c in frac {
        if !c.is_ascii_digit() {
            return None;
        }
        ns = ns * 10 + u64::from(c - b'0');
    }
    for _ in frac.len()..9 {
        ns *= 10;
    }
    Some(Timestamp(s.checked_mul(1_000_000_000)?.checked_add(ns)?))
}

/// Hex digits → number; `None` on a non-hex digit.
fn parse_hex_u32(d: &[u8]) -> Option<u32> {
    let mut v: u32 = 0;
    for &c in d {
        v = (v << 4) | u32::from(hex_val(c)?);
    }
    Some(v)
}

/// Data bytes: hex pairs with optional `.` separators between bytes.
fn parse_data(d: &[u8], buf: &mut [u8; MAX_DATA_LEN], max: usize, kind: &str) -> Result<usize, String> {
    // Fast path: plain hex pairs (what candump writes).
    if d.len() % 2 == 0 && d.len() / 2 <= max {
        let mut bad = 0u8;
        for (o, pair) in buf.iter_mut().zip(d.chunks_exact(2)) {
            let (hi, lo) = (HEX_VAL[usize::from(pair[0])], HEX_VAL[usize::from(pair[1])]);
            bad |= (hi | lo) & 0xF0;
            *o = (hi << 4) | (lo & 0x0F);
        }
        if bad == 0 {
            return Ok(d.len() / 2);
        }
    }
    let mut n = 0;
    let mut i = 0;
    while i < d.len() {
        if d[i] == b'.' {
            i += 1;
            continue;
        }
        let hi = hex_val(d[i]).ok_or_else(|| format!("bad hex digit `{}` in data `{}`", d[i].escape_ascii(), excerpt(d)))?;
        let Some(&lo_c) = d.get(i + 1) else {
            return Err(format!("odd number of hex digits in data `{}`", excerpt(d)));
        };
        if lo_c == b'.' {
            return Err(format!("odd number of hex digits in data `{}`", excerpt(d)));
        }
        let lo = hex_val(lo_c).ok_or_else(|| format!("bad hex digit `{}` in data `{}`", lo_c.escape_ascii(), excerpt(d)))?;
        if n >= max {
            return Err(format!("data too long: more than {max} bytes for a {kind} frame"));
        }
        buf[n] = (hi << 4) | lo;
        n += 1;
        i += 2;
    }
    Ok(n)
}

/// `ID#...` → frame.
fn parse_frame(f: &[u8]) -> Result<Frame, String> {
    let hash = f.iter().position(|&c| c == b'#').ok_or_else(|| format!("bad frame `{}`: no `#` after the id", excerpt(f)))?;
    let (id_digits, rest) = (&f[..hash], &f[hash + 1..]);
    let raw = parse_hex_u32(id_digits).filter(|_| !id_digits.is_empty()).ok_or_else(|| format!("bad id `{}`: not hex", excerpt(id_digits)))?;
    enum IdKind {
        Id(CanId),
        Error(u32),
    }
    let id = match id_digits.len() {
        3 => IdKind::Id(
            CanId::standard(raw as u16)
                .filter(|_| raw <= 0x7FF)
                .ok_or_else(|| format!("bad id `{}`: standard id above 7FF", excerpt(id_digits)))?,
        ),
        8 if raw & CAN_ERR_FLAG != 0 => {
            if raw & 0xC000_0000 != 0 {
                return Err(format!("bad id `{}`: EFF/RTR flag bits set on an error frame", excerpt(id_digits)));
            }
            IdKind::Error(raw & !CAN_ERR_FLAG)
        }
        8 => IdKind::Id(CanId::extended(raw).ok_or_else(|| format!("bad id `{}`: extended id above 1FFFFFFF", excerpt(id_digits)))?),
        n => return Err(format!("bad id `{}`: {n} hex digits (3 for standard, 8 for extended)", excerpt(id_digits))),
    };
    let mut buf = [0u8; MAX_DATA_LEN];

    // CAN FD: `##<flags><data>`.
    if let Some(fd) = rest.strip_prefix(b"#") {
        let IdKind::Id(id) = id else {
            return Err("bad frame: an error frame cannot be CAN FD".into());
        };
        let Some((&fl, data)) = fd.split_first() else {
            return Err("bad CAN FD frame: missing flags nibble after `##`".into());
        };
        let flags = hex_val(fl).ok_or_else(|| format!("bad CAN FD flags `{}` (one hex digit 0-F)", fl.escape_ascii()))?;
        let n = parse_data(data, &mut buf, MAX_DATA_LEN, "CAN FD")?;
        if !FD_LENGTHS.contains(&(n as u8)) {
            return Err(format!("bad CAN FD length {n} (0..=8, 12, 16, 20, 24, 32, 48, 64)"));
        }
        return Frame::fd(id, &buf[..n], FdFlags(flags)).map_err(|e| e.to_string());
    }

    // Remote request: `R`, `R<len>`, `R8_<rawdlc>`.
    if let Some(r) = rest.strip_prefix(b"R").or_else(|| rest.strip_prefix(b"r")) {
        let IdKind::Id(id) = id else {
            return Err("bad frame: an error frame cannot be a remote request".into());
        };
        let (len, raw_dlc) = match r {
            [] => (0, None),
            [l] => (*l, None),
            [l, b'_', d] => (*l, Some(*d)),
            _ => return Err(format!("bad remote frame `R{}` (expected `R`, `R0`..`R8` or `R8_9`..`R8_F`)", excerpt(r))),
        };
        let len = if r.is_empty() { 0 } else { hex_val(len).filter(|l| *l <= 8).ok_or_else(|| format!("bad remote frame length `{}` (0-8)", len.escape_ascii()))? };
        let frame = Frame::remote(id, len).map_err(|e| e.to_string())?;
        return match raw_dlc {
            None => Ok(frame),
            Some(d) => {
                let dlc = hex_val(d).ok_or_else(|| format!("bad raw DLC `{}`", d.escape_ascii()))?;
                frame.with_raw_dlc(dlc).map_err(|e| format!("bad raw DLC: {e}"))
            }
        };
    }

    // Classic data (or error frame), optional `_<rawdlc>`.
    let (data, raw_dlc) = match rest.iter().position(|&c| c == b'_') {
        Some(u) => {
            let d = &rest[u + 1..];
            let dlc = match d {
                [c] => hex_val(*c),
                _ => None,
            }
            .ok_or_else(|| format!("bad raw DLC suffix `_{}` (one hex digit 9-F)", excerpt(d)))?;
            (&rest[..u], Some(dlc))
        }
        None => (rest, None),
    };
    let n = parse_data(data, &mut buf, 8, "classic")?;
    let frame = match id {
        IdKind::Id(id) => Frame::classic(id, &buf[..n]),
        IdKind::Error(class) => Frame::error(class, &buf[..n]),
    }
    .map_err(|e| e.to_string())?;
    match raw_dlc {
        None => Ok(frame),
        Some(_) if frame.kind() == FrameKind::Error => Err("bad raw DLC: not allowed on an error frame".into()),
        Some(dlc) => frame.with_raw_dlc(dlc).map_err(|e| format!("bad raw DLC: {e}")),
    }
}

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
        let mut l = StackLine::default();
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

/// Where the formatters append bytes: a `Vec<u8>` or a fixed stack buffer.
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

/// A fixed 256-byte line buffer on the stack (a candump line is at most ~170 bytes; excess is
/// dropped, never a panic).
#[derive(Debug)]
pub struct StackLine {
    len: usize,
    buf: [u8; 256],
}

impl Default for StackLine {
    fn default() -> Self {
        Self { len: 0, buf: [0; 256] }
    }
}

impl StackLine {
    /// The bytes so far.
    pub fn as_slice(&self) -> &[u8] {
        &self.buf[..self.len]
    }
}

impl ByteSink for StackLine {
    #[inline]
    fn push(&mut self, b: u8) {
        if self.len < self.buf.len() {
            self.buf[self.len] = b;
            self.len += 1;
        }
    }
    #[inline]
    fn extend_from_slice(&mut self, b: &[u8]) {
        let n = b.len().min(self.buf.len() - self.len);
        self.buf[self.len..self.len + n].copy_from_slice(&b[..n]);
        self.len += n;
    }
}

/// Reads a candump log line by line.
#[derive(Debug)]
pub struct LogReader<R> {
    /// Source.
    pub inner: R,
    /// Skip and count malformed lines instead of failing (`--skip-bad`).
    pub skip_bad: bool,
    /// Malformed lines skipped so far.
    pub skipped: u64,
    /// Lines read so far.
    pub line_no: u64,
    /// Reused line buffer (no per-line allocation).
    buf: Vec<u8>,
}

impl<R: BufRead> LogReader<R> {
    /// A reader over `inner`.
    pub fn new(inner: R, skip_bad: bool) -> Self {
        Self { inner, skip_bad, skipped: 0, line_no: 0, buf: Vec::with_capacity(256) }
    }

    /// The raw bytes of the line last returned (or skipped), without its line ending.
    pub fn last_line(&self) -> &[u8] {
        let mut end = self.buf.len();
        while end > 0 && matches!(self.buf[end - 1], b'\n' | b'\r') {
            end -= 1;
        }
        &self.buf[..end]
    }

    /// Read the next frame; `Ok(None)` at end of input. Like [`Iterator::next`] without the
    /// `Option<Result>` wrapping.
    pub fn next_frame(&mut self) -> Result<Option<TimedFrame>, ReadError> {
        loop {
            self.buf.clear();
            let n = <&mut R as std::io::Read>::take(&mut self.inner, MAX_LINE_LEN as u64 + 1).read_until(b'\n', &mut self.buf)?;
            if n == 0 {
                return Ok(None);
            }
            self.line_no += 1;
            let result = if self.buf.len() > MAX_LINE_LEN && self.buf.last() != Some(&b'\n') {
                // Discard the rest of the over-long line.
                loop {
                    let avail = self.inner.fill_buf()?;
                    if avail.is_empty() {
                        break;
                    }
                    match avail.iter().position(|&c| c == b'\n') {
                        Some(p) => {
                            self.inner.consume(p + 1);
                            break;
                        }
                        None => {
                            let l = avail.len();
                            self.inner.consume(l);
                        }
                    }
                }
                Err(err(self.line_no, format!("line too long (more than {MAX_LINE_LEN} bytes)")))
            } else {
                parse_bytes(&self.buf, self.line_no)
            };
            match result {
                Ok(Some(f)) => return Ok(Some(f)),
                Ok(None) => continue,
                Err(_) if self.skip_bad => {
                    self.skipped += 1;
                    continue;
                }
                Err(e) => return Err(e.into()),
            }
        }
    }
}

/// Position of the first `\n` in `s`: eight bytes at a time (the lines are short, the file long).
#[inline]
fn find_newline(s: &[u8]) -> Option<usize> {
    const LO: u64 = 0x0101_0101_0101_0101;
    const HI: u64 = 0x8080_8080_8080_8080;
    const NL: u64 = 0x0A0A_0A0A_0A0A_0A0A;
    let mut chunks = s.chunks_exact(8);
    let mut base = 0;
    for c in &mut chunks {
        let mut w = [0u8; 8];
        w.copy_from_slice(c);
        let x = u64::from_le_bytes(w) ^ NL;
        // A zero byte of x (a `\n`) sets its high bit here; the lowest flagged byte is exact.
        let z = x.wrapping_sub(LO) & !x & HI;
        if z != 0 {
            return Some(base + (z.trailing_zeros() / 8) as usize);
        }
        base += 8;
    }
    chunks.remainder().iter().position(|&c| c == b'\n').map(|p| base + p)
}

/// Size of one [`LogScanner`] read.
const SCAN_CHUNK: usize = 1 << 20;

/// Reads a candump log in large chunks and parses each line where it lies in the chunk (no
/// per-line copy, no per-line `BufRead` call): the fast reader behind `dump --log`. Lines,
/// line numbers, errors (including "line too long") and `--skip-bad` counting are those of
/// [`LogReader`]; one buffer of about 1 MiB is allocated up front, nothing per line.
#[derive(Debug)]
pub struct LogScanner<R> {
    inner: R,
    /// Skip and count malformed lines instead of failing (`--skip-bad`).
    pub skip_bad: bool,
    /// Malformed lines skipped so far.
    pub skipped: u64,
    /// Lines read so far.
    pub line_no: u64,
    buf: Vec<u8>,
    /// Unread bytes are `buf[pos..end]`.
    pos: usize,
    end: usize,
    eof: bool,
    /// Inside an over-long line already reported: drop bytes up to the next `\n`.
    discarding: bool,
    ifaces: IfaceCache,
}

/// One line of the scanner: where it is in the buffer, or that it was too long.
enum ScanLine {
    At(usize, usize),
    TooLong,
}

impl<R: std::io::Read> LogScanner<R> {
    /// A scanner over `inner` (read directly in large chunks: no `BufReader` needed).
    pub fn new(inner: R, skip_bad: bool) -> Self {
        Self { inner, skip_bad, skipped: 0, line_no: 0, buf: vec![0; SCAN_CHUNK + MAX_LINE_LEN + 1], pos: 0, end: 0, eof: false, discarding: false, ifaces: IfaceCache::default() }
    }

    /// Move the unread bytes to the front and read more; sets `eof` when the source is done.
    fn refill(&mut self) -> std::io::Result<()> {
        self.buf.copy_within(self.pos..self.end, 0);
        self.end -= self.pos;
        self.pos = 0;
        loop {
            match self.inner.read(&mut self.buf[self.end..]) {
                Ok(0) => {
                    self.eof = true;
                    return Ok(());
                }
                Ok(n) => {
                    self.end += n;
                    return Ok(());
                }
                Err(e) if e.kind() == std::io::ErrorKind::Interrupted => {}
                Err(e) => return Err(e),
            }
        }
    }

    /// The next line without its `\n`, `None` at end of input.
    fn next_line(&mut self) -> std::io::Result<Option<ScanLine>> {
        loop {
            if let Some(i) = find_newline(&self.buf[self.pos..self.end]) {
                let (a, b) = (self.pos, self.pos + i);
                self.pos = b + 1;
                if std::mem::take(&mut self.discarding) {
                    continue;
                }
                return Ok(Some(if b - a > MAX_LINE_LEN { ScanLine::TooLong } else { ScanLine::At(a, b) }));
            }
            if self.discarding {
                self.pos = self.end;
            } else if self.end - self.pos > MAX_LINE_LEN {
                // No newline within the limit: report the line now, drop the rest of it.
                self.pos = self.end;
                self.discarding = true;
                return Ok(Some(ScanLine::TooLong));
            }
            if self.eof {
                if self.pos == self.end {
                    return Ok(None);
                }
                // Last line without a newline.
                let (a, b) = (self.pos, self.end);
                self.pos = self.end;
                if std::mem::take(&mut self.discarding) {
                    return Ok(None);
                }
                return Ok(Some(ScanLine::At(a, b)));
            }
            self.refill()?;
        }
    }

    /// The next frame and its line as read (without the line ending, as
    /// [`LogReader::last_line`]); `Ok(None)` at end of input.
    pub fn next_frame(&mut self) -> Result<Option<(TimedFrame, &[u8])>, ReadError> {
        // The common case in one pass: a canonical line parsed where it starts, its end found
        // by the parser (no separate newline search). Anything else takes the general path.
        if !self.discarding {
            let rest = &self.buf[self.pos..self.end];
            if let Some((f, i)) = canonical_head(rest, &mut self.ifaces) {
                let mut j = i;
                if let [b' ', b'R' | b'T', ..] = rest[j..] {
                    j += 2;
                }
                let content_end = j;
                while rest.get(j) == Some(&b'\r') {
                    j += 1;
                }
                if rest.get(j) == Some(&b'\n') {
                    let start = self.pos;
                    self.pos += j + 1;
                    self.line_no += 1;
                    return Ok(Some((f, &self.buf[start..start + content_end])));
                }
            }
        }
        loop {
            let Some(line) = self.next_line()? else { return Ok(None) };
            self.line_no += 1;
            let (result, range) = match line {
                ScanLine::TooLong => (Err(err(self.line_no, format!("line too long (more than {MAX_LINE_LEN} bytes)"))), (0, 0)),
                ScanLine::At(a, b) => (parse_bytes(&self.buf[a..b], self.line_no), (a, b)),
            };
            match result {
                Ok(Some(f)) => {
                    let mut line = &self.buf[range.0..range.1];
                    while let [rest @ .., b'\r'] = line {
                        line = rest;
                    }
                    return Ok(Some((f, line)));
                }
                Ok(None) => continue,
                Err(_) if self.skip_bad => {
                    self.skipped += 1;
                    continue;
                }
                Err(e) => return Err(e.into()),
            }
        }
    }
}

impl<R: BufRead> Iterator for LogReader<R> {
    type Item = Result<TimedFrame, ReadError>;
    fn next(&mut self) -> Option<Self::Item> {
        self.next_frame().transpose()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_the_doc_example() {
        let f = parse_line("(1436509052.249713) can0 123#DEADBEEF", 1).ok().flatten();
        let f = f.map(|f| (f.time.as_nanos(), f.iface.to_string(), f.frame.id(), f.frame.data().to_vec()));
        assert_eq!(f, Some((1_436_509_052_249_713_000, "can0".into(), CanId::Standard(0x123), vec![0xDE, 0xAD, 0xBE, 0xEF])));
    }

    /// Whenever the one-pass fast path accepts a line, the general parser gives the same
    /// frame: every line of the fixture logs, hand-picked edge cases and 200 random one-byte
    /// mutations of each (replace, insert, delete with bytes that matter to the syntax).
    #[test]
    fn word_at_a_time_timestamp_agrees_with_the_digit_loop() {
        // Every byte value at every position of candump's own shape (and one byte further):
        // whenever the word-at-a-time parse accepts, the digit loop gives the same time.
        let mut accepted = 0;
        for base in [&b"(1765686000.000300) can0"[..], b"(0000000000.000000) x", b"(9999999999.999999) y"] {
            assert_eq!(ten_dot_six(base), general_time(base), "{}", String::from_utf8_lossy(base));
            for at in 0..21 {
                for b in 0..=255u8 {
                    let mut l = base.to_vec();
                    l[at] = b;
                    if let Some(t) = ten_dot_six(&l) {
                        assert_eq!(Some(t), general_time(&l), "{}", String::from_utf8_lossy(&l));
                        accepted += 1;
                    }
                }
            }
        }
        // Per base: any byte at 0 (the caller checks the `(`) and at 20 (after the shape), the
        // original `.`, `)`, ` `, and each of the 10 digits at each of the 16 digit positions.
        assert_eq!(accepted, 3 * (256 + 256 + 3 + 16 * 10), "{accepted}");
        // Eight digits against the plain loop, and a non-digit anywhere is refused.
        let mut x = 0x9E37_79B9_7F4A_7C15u64;
        for _ in 0..100_000 {
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            let digits: [u8; 8] = core::array::from_fn(|k| b'0' + ((x >> (5 * k)) % 10) as u8);
            let want = digits.iter().fold(0u64, |v, &d| v * 10 + u64::from(d - b'0'));
            assert_eq!(eight_digits(u64::from_le_bytes(digits)), Some(want));
            let mut bad = digits;
            bad[(x >> 50) as usize % 8] = (x >> 56) as u8;
            let ok = bad.iter().all(u8::is_ascii_digit);
            assert_eq!(eight_digits(u64::from_le_bytes(bad)).is_some(), ok, "{bad:?}");
        }
    }

    #[test]
    fn canonical_fast_path_agrees_with_the_general_parser() {
        use rand::{RngExt, SeedableRng};
        let dir = concat!(env!("CARGO_MANIFEST_DIR"), "/../../tests/data/logs/");
        let robot = std::fs::read(format!("{dir}robot_5ms.log")).unwrap_or_default();
        let odd = std::fs::read(format!("{dir}odd.log")).unwrap_or_default();
        let mut lines: Vec<Vec<u8>> = robot.split(|&c| c == b'\n').chain(odd.split(|&c| c == b'\n')).map(<[u8]>::to_vec).collect();
        let robot_lines = robot.split(|&c| c == b'\n').filter(|l| !l.is_empty()).count();
        assert!(robot_lines > 90, "fixture read");
        for extra in [
            "(1.5) can0 123#",
            "(0.123456789) vcan1 7ff#0a0B",
            "(18446744073.709551615) can0 123#00",
            "(18446744073.709551616) can0 123#00",
            "(99999999999999999999.0) can0 123#00",
            "(1436509052.249713) can0 800#00",
            "(1436509052.249713) can0 1FFFFFFF#00",
            "(1436509052.249713) can0 3FFFFFFF#00",
            "(1436509052.249713) can0 123#001122334455667788",
            "(1436509052.249713) can0 123##F00112233445566778899AABB",
            "(1436509052.249713) can0 123##100112233445566778899AA",
            "(1436509052.249713) can0 123#0011 R\r\n",
            "(1436509052.249713) can0 123#0011 T ",
            "(1436509052.249713) can0 123#0011 X",
            "(1436509052.249713) abcdefghijklmnop 123#00",
            "(1436509052.249713) abcdefghijklmno 123#00",
            "(1436509052.249713) c\u{e9} 123#00",
            "(1436509052.249713) can0 123#11.22",
            "(1436509052.249713)\tcan0 123#00",
        ] {
            lines.push(extra.as_bytes().to_vec());
        }
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(0xFA57);
        let alphabet = b"0123456789abcdefABCDEF#(). RT_\t\r\n/x\x00\xff";
        let (mut fast, mut checked) = (0, 0);
        let mut check = |l: &[u8]| {
            checked += 1;
            if let Some(f) = parse_canonical(l) {
                fast += 1;
                assert_eq!(parse_general(l, 7), Ok(Some(f)), "{}", String::from_utf8_lossy(l));
            }
        };
        for base in &lines {
            check(base);
            for _ in 0..200 {
                let mut l = base.clone();
                let c = alphabet[rng.random_range(0..alphabet.len())];
                let at = rng.random_range(0..=l.len());
                match rng.random_range(0..3u8) {
                    0 if at < l.len() => l[at] = c,
                    1 => l.insert(at, c),
                    _ if at < l.len() => {
                        l.remove(at);
                    }
                    _ => l.push(c),
                }
                check(&l);
            }
        }
        // The fast path must really be the common path: every robot_5ms.log line takes it.
        let robot_fast = robot.split(|&c| c == b'\n').filter(|l| !l.is_empty() && parse_canonical(l).is_some()).count();
        assert_eq!(robot_fast, robot_lines);
        assert!(fast > 5_000 && checked > 20_000, "fast {fast} of {checked}");
    }

    #[test]
    /// `write_line`'s table-driven timestamp against [`format_timestamp`] (the general
    /// `push_decimal` form, also its fallback after the year 2286), around every frame kind and
    /// interface-name length. The frame text itself has one formatter (`frame_bytes`); its
    /// literal expectations for each variant are in `tests/candump.rs`.
    fn fast_timestamp_matches_format_timestamp() {
        let iface = |n: &str| IfaceName::new(n).unwrap_or_else(|| unreachable!());
        let data: Vec<u8> = (0..64u8).map(|i| i.wrapping_mul(37) ^ 0xA5).collect();
        let mut frames = Vec::new();
        for id in [CanId::Standard(0), CanId::Standard(0x7FF), CanId::Standard(0x12A), CanId::Extended(0), CanId::Extended(0x1FFF_FFFF), CanId::Extended(0xABCDEF)] {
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
        let times = [0, 999, 1_000, 1_436_509_052_249_713_999, 9_999_999_999_999_999_999, 10_000_000_000_000_000_000, u64::MAX];
        let mut checked = 0;
        for (k, f) in frames.into_iter().enumerate() {
            let Ok(frame) = f else { continue };
            for (i, &t) in times.iter().enumerate() {
                let name = ["can0", "vcan15", "a", "fifteen_bytes_x"][(k + i) % 4];
                let tf = TimedFrame { time: Timestamp(t), iface: iface(name), frame };
                let mut reference = Vec::new();
                format_timestamp(&mut reference, tf.time);
                reference.push(b' ');
                reference.extend_from_slice(tf.iface.as_str().as_bytes());
                reference.push(b' ');
                format_frame(&mut reference, &tf.frame);
                reference.push(b'\n');
                let mut fast = Vec::new();
                write_line(&mut fast, &tf).unwrap_or_else(|_| unreachable!());
                assert_eq!(String::from_utf8_lossy(&fast), String::from_utf8_lossy(&reference));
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
