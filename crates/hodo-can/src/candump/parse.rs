//! Parsing candump log lines: the general parser for every accepted syntax, with typed errors
//! naming the line (the canonical shape goes through [`super::canonical`] first).

use super::canonical::parse_canonical;
use super::{LogError, CAN_ERR_FLAG, HEX_VAL};
use crate::frame::{
    CanId, FdFlags, Frame, FrameKind, IfaceName, TimedFrame, Timestamp, FD_LENGTHS, MAX_DATA_LEN,
};

/// Parse one candump log line. `Ok(None)` for a blank line. `line_no` is used in errors.
pub fn parse_line(line: &str, line_no: u64) -> Result<Option<TimedFrame>, LogError> {
    parse_bytes(line.as_bytes(), line_no)
}

/// Shown excerpt of an offending token: at most 40 bytes, lossily decoded (the vendor log
/// readers' errors show it too).
pub(crate) fn excerpt(b: &[u8]) -> String {
    let cut = &b[..b.len().min(40)];
    let mut s = String::from_utf8_lossy(cut).into_owned();
    if b.len() > 40 {
        s.push('…');
    }
    s
}

pub(super) fn err(line: u64, what: String) -> LogError {
    LogError::at_line(line, what)
}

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

/// [`parse_bytes`] for every accepted syntax, and the typed errors naming the line.
pub(super) fn parse_general(line: &[u8], line_no: u64) -> Result<Option<TimedFrame>, LogError> {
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
    let iface_field = fields
        .next()
        .ok_or_else(|| err(line_no, "missing interface and frame".into()))?;
    let frame_field = fields
        .next()
        .ok_or_else(|| err(line_no, "missing frame after the interface".into()))?;
    if let Some(extra) = fields.next() {
        if extra != b"R" && extra != b"T" {
            return Err(err(
                line_no,
                format!(
                    "unexpected trailing text `{}` (only ` R` or ` T` may follow the frame)",
                    excerpt(extra)
                ),
            ));
        }
        if let Some(more) = fields.next() {
            return Err(err(
                line_no,
                format!("unexpected trailing text `{}`", excerpt(more)),
            ));
        }
    }

    let time = parse_timestamp(ts_field).map_err(|why| {
        err(
            line_no,
            format!("bad timestamp `{}` ({why})", excerpt(ts_field)),
        )
    })?;
    let iface = core::str::from_utf8(iface_field)
        .ok()
        .and_then(IfaceName::new)
        .ok_or_else(|| {
            err(
                line_no,
                format!(
                    "bad interface `{}` (1 to 15 bytes, no `/`)",
                    excerpt(iface_field)
                ),
            )
        })?;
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

/// `(SECONDS.FRACTION)` with 1..=9 fraction digits → nanoseconds, at most [`Timestamp::LATEST`];
/// otherwise what is wrong.
fn parse_timestamp(f: &[u8]) -> Result<Timestamp, &'static str> {
    const SHAPE: &str = "expected `(SECONDS.FRACTION)`";
    const RANGE: &str = "out of range: at most 9223372036.854775807 s";
    let inner = f
        .strip_prefix(b"(")
        .and_then(|i| i.strip_suffix(b")"))
        .ok_or(SHAPE)?;
    let dot = inner.iter().position(|&c| c == b'.').ok_or(SHAPE)?;
    let (secs, frac) = (&inner[..dot], &inner[dot + 1..]);
    if secs.is_empty()
        || secs.len() > 20
        || frac.is_empty()
        || !secs.iter().chain(frac).all(u8::is_ascii_digit)
    {
        return Err(SHAPE);
    }
    if frac.len() > 9 {
        return Err("more than 9 decimals: nanoseconds are the finest resolution");
    }
    let mut s: u64 = 0;
    for &c in secs {
        s = s
            .checked_mul(10)
            .and_then(|s| s.checked_add(u64::from(c - b'0')))
            .ok_or(RANGE)?;
    }
    let mut ns: u64 = 0;
    for &c in frac {
        ns = ns * 10 + u64::from(c - b'0');
    }
    for _ in frac.len()..9 {
        ns *= 10;
    }
    let t = s
        .checked_mul(1_000_000_000)
        .and_then(|s| s.checked_add(ns))
        .ok_or(RANGE)?;
    if t > Timestamp::LATEST.0 {
        return Err(RANGE);
    }
    Ok(Timestamp(t))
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
fn parse_data(
    d: &[u8],
    buf: &mut [u8; MAX_DATA_LEN],
    max: usize,
    kind: &str,
) -> Result<usize, String> {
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
        let hi = hex_val(d[i]).ok_or_else(|| {
            format!(
                "bad hex digit `{}` in data `{}`",
                d[i].escape_ascii(),
                excerpt(d)
            )
        })?;
        let Some(&lo_c) = d.get(i + 1) else {
            return Err(format!("odd number of hex digits in data `{}`", excerpt(d)));
        };
        if lo_c == b'.' {
            return Err(format!("odd number of hex digits in data `{}`", excerpt(d)));
        }
        let lo = hex_val(lo_c).ok_or_else(|| {
            format!(
                "bad hex digit `{}` in data `{}`",
                lo_c.escape_ascii(),
                excerpt(d)
            )
        })?;
        if n >= max {
            return Err(format!(
                "data too long: more than {max} bytes for a {kind} frame"
            ));
        }
        buf[n] = (hi << 4) | lo;
        n += 1;
        i += 2;
    }
    Ok(n)
}

/// The id of a frame line: a standard or extended id, or an error frame's class.
enum IdKind {
    Id(CanId),
    Error(u32),
}

/// `ID#...` → frame: the id, then the rest as CAN FD (`##`), remote (`R`) or classic data.
fn parse_frame(f: &[u8]) -> Result<Frame, String> {
    let hash = f
        .iter()
        .position(|&c| c == b'#')
        .ok_or_else(|| format!("bad frame `{}`: no `#` after the id", excerpt(f)))?;
    let (id_digits, rest) = (&f[..hash], &f[hash + 1..]);
    let id = parse_id(id_digits)?;
    if let Some(fd) = rest.strip_prefix(b"#") {
        let IdKind::Id(id) = id else {
            return Err("bad frame: an error frame cannot be CAN FD".into());
        };
        return parse_fd(id, fd);
    }
    if let Some(r) = rest.strip_prefix(b"R").or_else(|| rest.strip_prefix(b"r")) {
        let IdKind::Id(id) = id else {
            return Err("bad frame: an error frame cannot be a remote request".into());
        };
        return parse_remote(id, r);
    }
    parse_classic(id, rest)
}

/// The hex digits before `#`: 3 for a standard id, 8 for an extended one or (with
/// [`CAN_ERR_FLAG`] set) an error frame's class.
#[inline]
fn parse_id(id_digits: &[u8]) -> Result<IdKind, String> {
    let raw = parse_hex_u32(id_digits)
        .filter(|_| !id_digits.is_empty())
        .ok_or_else(|| format!("bad id `{}`: not hex", excerpt(id_digits)))?;
    Ok(match id_digits.len() {
        3 => IdKind::Id(
            CanId::standard(raw as u16)
                .filter(|_| raw <= 0x7FF)
                .ok_or_else(|| format!("bad id `{}`: standard id above 7FF", excerpt(id_digits)))?,
        ),
        8 if raw & CAN_ERR_FLAG != 0 => {
            if raw & 0xC000_0000 != 0 {
                return Err(format!(
                    "bad id `{}`: EFF/RTR flag bits set on an error frame",
                    excerpt(id_digits)
                ));
            }
            IdKind::Error(raw & !CAN_ERR_FLAG)
        }
        8 => IdKind::Id(CanId::extended(raw).ok_or_else(|| {
            format!(
                "bad id `{}`: extended id above 1FFFFFFF",
                excerpt(id_digits)
            )
        })?),
        n => {
            return Err(format!(
                "bad id `{}`: {n} hex digits (3 for standard, 8 for extended)",
                excerpt(id_digits)
            ))
        }
    })
}

/// CAN FD after `##`: `<flags><data>`.
fn parse_fd(id: CanId, fd: &[u8]) -> Result<Frame, String> {
    let Some((&fl, data)) = fd.split_first() else {
        return Err("bad CAN FD frame: missing flags nibble after `##`".into());
    };
    let flags = hex_val(fl).ok_or_else(|| {
        format!(
            "bad CAN FD flags `{}` (one hex digit 0-F)",
            fl.escape_ascii()
        )
    })?;
    let mut buf = [0u8; MAX_DATA_LEN];
    let n = parse_data(data, &mut buf, MAX_DATA_LEN, "CAN FD")?;
    if !FD_LENGTHS.contains(&(n as u8)) {
        return Err(format!(
            "bad CAN FD length {n} (0..=8, 12, 16, 20, 24, 32, 48, 64)"
        ));
    }
    Frame::fd(id, &buf[..n], FdFlags(flags)).map_err(|e| e.to_string())
}

/// A remote request after `#R`: nothing, `<len>` or `8_<rawdlc>`.
fn parse_remote(id: CanId, r: &[u8]) -> Result<Frame, String> {
    let (len, raw_dlc) = match r {
        [] => (0, None),
        [l] => (*l, None),
        [l, b'_', d] => (*l, Some(*d)),
        _ => {
            return Err(format!(
                "bad remote frame `R{}` (expected `R`, `R0`..`R8` or `R8_9`..`R8_F`)",
                excerpt(r)
            ))
        }
    };
    let len = if r.is_empty() {
        0
    } else {
        hex_val(len)
            .filter(|l| *l <= 8)
            .ok_or_else(|| format!("bad remote frame length `{}` (0-8)", len.escape_ascii()))?
    };
    let frame = Frame::remote(id, len).map_err(|e| e.to_string())?;
    match raw_dlc {
        None => Ok(frame),
        Some(d) => {
            let dlc = hex_val(d).ok_or_else(|| format!("bad raw DLC `{}`", d.escape_ascii()))?;
            frame
                .with_raw_dlc(dlc)
                .map_err(|e| format!("bad raw DLC: {e}"))
        }
    }
}

/// Classic data (or an error frame's payload) after `#`, with an optional `_<rawdlc>`.
#[inline]
fn parse_classic(id: IdKind, rest: &[u8]) -> Result<Frame, String> {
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
    let mut buf = [0u8; MAX_DATA_LEN];
    let n = parse_data(data, &mut buf, 8, "classic")?;
    let frame = match id {
        IdKind::Id(id) => Frame::classic(id, &buf[..n]),
        IdKind::Error(class) => Frame::error(class, &buf[..n]),
    }
    .map_err(|e| e.to_string())?;
    match raw_dlc {
        None => Ok(frame),
        Some(_) if frame.kind() == FrameKind::Error => {
            Err("bad raw DLC: not allowed on an error frame".into())
        }
        Some(dlc) => frame
            .with_raw_dlc(dlc)
            .map_err(|e| format!("bad raw DLC: {e}")),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_the_doc_example() {
        let f = parse_line("(1436509052.249713) can0 123#DEADBEEF", 1)
            .ok()
            .flatten();
        let f = f.map(|f| {
            (
                f.time.as_nanos(),
                f.iface.to_string(),
                f.frame.id(),
                f.frame.data().to_vec(),
            )
        });
        assert_eq!(
            f,
            Some((
                1_436_509_052_249_713_000,
                "can0".into(),
                CanId::Standard(0x123),
                vec![0xDE, 0xAD, 0xBE, 0xEF]
            ))
        );
    }
}
