//! PEAK TRC logs (text), as PCAN-View, PCAN-Explorer and python-can's `TRCWriter` write them.
//!
//! ```text
//! ;$FILEVERSION=2.1
//! ;$STARTTIME=45244.92592734953
//! ;$COLUMNS=N,O,T,B,I,d,R,L,D
//! ;   comments…
//!       1         0.517 DT  2  1ABCDE0 Rx -  3    DE AD BE
//!       2         1.250 FB  1     0301 Rx -  9    01 02 03 04 05 06 07 08 09 0A 0B 0C
//! ```
//!
//! # Read
//! - `;$FILEVERSION=` 1.0 (also when absent), 1.1, 1.3, 2.0, 2.1; `;$STARTTIME=` (days since
//!   1899-12-30, read as UTC); `;$COLUMNS=` (required from 2.0 on). Other `;` lines are
//!   comments. Version 1.2 is refused (python-can does not read it either).
//! - Version 1.0: `N) <ms> <id> <dlc> <bytes…>|RTR|ERROR <bytes…>` (`ERROR`: an error frame),
//!   no start time (times from 0); 1.1:
//!   `N) <ms> Rx|Tx <id> <dlc> <bytes…>|RTR`; 1.3: `N) <ms> <bus> Rx|Tx <id> - <dlc> …`. Other
//!   types of 1.x lines (`Warng`, `Error`, bus information with id `FFFFFFFF`) are not
//!   frames and are passed over, as python-can does.
//! - Version 2.x: the columns `N` (number), `O` (offset, ms), `T` (type), `B` (bus, 1-based),
//!   `I` (id, hex), `d` (Rx/Tx), `R` (reserved), `L` (DLC) or `l` (length), `D` (data, the
//!   rest of the line) in the order `;$COLUMNS` gives. Types `DT` (classic), `FD`, `FB`
//!   (BRS), `FE` (ESI), `BI` (BRS and ESI), `RR` (remote) are frames, `ER` an error frame,
//!   others (`ST`, `EC`, `EV`…) are passed over. Two differences from python-can's reader:
//!   it passes over `ER` lines, and it reads `FE` as BRS and ESI and `BI` as ESI alone
//!   (PEAK's format description has them as here).
//! - An id of more than 4 hex digits is extended (PEAK writes 4 for standard, 8 for
//!   extended ones; python-can's rule).

use super::{
    can_id, decimal_ns, error_frame, excerpt, timed_frame, Channels, LineParser, TextLines,
};
use crate::candump::ReadError;
use crate::frame::{FdFlags, Frame, TimedFrame, FD_LENGTHS};
use std::io::BufRead;

/// Reads a PEAK TRC log line by line.
#[derive(Debug)]
pub struct TrcReader<R> {
    /// The lines, their numbers and the skipped ones.
    pub lines: TextLines<R>,
    state: State,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Version {
    V10,
    V11,
    V13,
    V2,
}

/// Positions of the 2.x columns.
#[derive(Debug, Default, Clone, Copy)]
struct Columns {
    o: Option<usize>,
    t: Option<usize>,
    b: Option<usize>,
    i: Option<usize>,
    dlc: Option<usize>,
    len: Option<usize>,
    d: Option<usize>,
    count: usize,
}

#[derive(Debug)]
struct State {
    version: Version,
    start: u128,
    columns: Option<Columns>,
    /// Past the header (the first line that is not a `;` line).
    in_body: bool,
    channels: Channels,
}

impl<R: BufRead> TrcReader<R> {
    /// A reader over `inner`; `skip_bad`: skip and count malformed lines.
    pub fn new(inner: R, skip_bad: bool) -> Self {
        Self {
            lines: TextLines::new(inner, skip_bad),
            state: State {
                version: Version::V10,
                start: 0,
                columns: None,
                in_body: false,
                channels: Channels::default(),
            },
        }
    }

    /// The next frame; `Ok(None)` at the end of input.
    pub fn next_frame(&mut self) -> Result<Option<TimedFrame>, ReadError> {
        self.lines.next_frame(&mut self.state)
    }
}

fn hex_u32(w: &[u8]) -> Option<u32> {
    if w.is_empty() || w.len() > 8 {
        return None;
    }
    u32::from_str_radix(core::str::from_utf8(w).ok()?, 16).ok()
}

fn dec_u32(w: &[u8]) -> Option<u32> {
    if w.is_empty() || w.len() > 9 || !w.iter().all(u8::is_ascii_digit) {
        return None;
    }
    core::str::from_utf8(w).ok()?.parse().ok()
}

impl LineParser for State {
    fn line(&mut self, l: &[u8]) -> Result<Option<TimedFrame>, String> {
        if l.first() == Some(&b';') {
            if !self.in_body {
                self.header(l)?;
            }
            return Ok(None);
        }
        if l.is_empty() {
            return Ok(None);
        }
        if !self.in_body {
            self.in_body = true;
            if self.version == Version::V2 && self.columns.is_none() {
                self.in_body = false;
                return Err(
                    "a version 2 file without `;$COLUMNS=` before its first message".into(),
                );
            }
        }
        let mut w = l
            .split(|c| *c == b' ' || *c == b'\t')
            .filter(|w| !w.is_empty());
        match (self.version, self.columns) {
            (Version::V2, Some(c)) => self.v2(l, c),
            _ => {
                // The message number, `N)`.
                let n = w.next().unwrap_or_default();
                if !n.ends_with(b")") {
                    return Err(format!("`{}` is not a message number `N)`", excerpt(n)));
                }
                let o = w.next().unwrap_or_default();
                let (bus, dir) = match self.version {
                    Version::V10 => (None, None),
                    Version::V11 => (None, w.next()),
                    _ => (w.next(), w.next()),
                };
                if let Some(d) = dir {
                    if d != b"Rx" && d != b"Tx" {
                        // Warnings, errors, events: not frames.
                        return Ok(None);
                    }
                }
                let id = w.next().unwrap_or_default();
                if self.version == Version::V10 && id == b"FFFFFFFF" {
                    return Ok(None);
                }
                if self.version == Version::V13 {
                    w.next();
                }
                let bus = match bus {
                    Some(b) => dec_u32(b).ok_or_else(|| format!("bad bus `{}`", excerpt(b)))?,
                    None => 1,
                };
                let dlc = w.next().unwrap_or_default();
                let offset = offset_ns(o)?;
                let id = parse_id(id)?;
                let dlc = dec_u32(dlc)
                    .filter(|&d| d <= 8)
                    .ok_or_else(|| format!("bad data length `{}` (0 to 8)", excerpt(dlc)))?;
                let mut rest = w.peekable();
                let frame = if rest.peek() == Some(&&b"ERROR"[..]) {
                    // Version 1.0's error frames: `N) <ms> <id> <dlc> ERROR <bytes…>`.
                    error_frame()?
                } else if rest.peek() == Some(&&b"RTR"[..]) {
                    Frame::remote(id, dlc as u8).map_err(|e| e.to_string())?
                } else {
                    let mut data = [0u8; 8];
                    read_bytes(&mut rest, dlc as usize, &mut data)?;
                    Frame::classic(id, &data[..dlc as usize]).map_err(|e| e.to_string())?
                };
                self.frame(bus, offset, frame).map(Some)
            }
        }
    }

    /// A bad header stops the read even with `skip_bad`: nothing after it can be read.
    fn may_skip(&self) -> bool {
        self.in_body
    }
}

impl State {
    fn header(&mut self, l: &[u8]) -> Result<(), String> {
        let value = |key: &[u8]| l.strip_prefix(key).map(<[u8]>::trim_ascii);
        if let Some(v) = value(b";$FILEVERSION=") {
            self.version = match v {
                b"1.0" => Version::V10,
                b"1.1" => Version::V11,
                b"1.3" => Version::V13,
                b"2.0" | b"2.1" => Version::V2,
                _ => {
                    return Err(format!(
                        "file version `{}` is not read (1.0, 1.1, 1.3, 2.0 and 2.1 are)",
                        excerpt(v)
                    ))
                }
            };
        } else if let Some(v) = value(b";$STARTTIME=") {
            let (int, frac) = match v.iter().position(|c| *c == b'.') {
                Some(p) => (&v[..p], &v[p..]),
                None => (v, &b""[..]),
            };
            let days = dec_u32(int);
            let mut f = b"0".to_vec();
            f.extend_from_slice(frac);
            let frac_ns = decimal_ns(&f, 86_400_000_000_000);
            let (Some(days), Some(frac_ns)) = (days, frac_ns) else {
                return Err(format!(
                    "bad start time `{}` (days since 1899-12-30, e.g. 45244.9259273495)",
                    excerpt(v)
                ));
            };
            // 1970-01-01 is day 25569 of that count.
            let Some(d) = days.checked_sub(25_569) else {
                return Err(format!(
                    "start time `{}` is before 1970, the earliest time a log may carry",
                    excerpt(v)
                ));
            };
            self.start = u128::from(d) * 86_400_000_000_000 + frac_ns;
        } else if let Some(v) = value(b";$COLUMNS=") {
            let mut c = Columns::default();
            for (k, name) in v.split(|c| *c == b',').enumerate() {
                let slot = match name.trim_ascii() {
                    b"O" => &mut c.o,
                    b"T" => &mut c.t,
                    b"B" => &mut c.b,
                    b"I" => &mut c.i,
                    b"L" => &mut c.dlc,
                    b"l" => &mut c.len,
                    b"D" => &mut c.d,
                    _ => {
                        c.count = k + 1;
                        continue;
                    }
                };
                *slot = Some(k);
                c.count = k + 1;
            }
            if c.count > 16 {
                return Err(format!("{} columns: at most 16 are read", c.count));
            }
            let need = [("O", c.o), ("T", c.t), ("I", c.i), ("D", c.d)];
            if let Some((n, _)) = need.iter().find(|(_, p)| p.is_none()) {
                return Err(format!("the columns `{}` have no `{n}`", excerpt(v)));
            }
            if c.dlc.is_none() && c.len.is_none() {
                return Err(format!(
                    "the columns `{}` have neither `L` (DLC) nor `l` (length)",
                    excerpt(v)
                ));
            }
            if c.d != Some(c.count - 1) {
                return Err(format!(
                    "the columns `{}` do not end with `D` (the data)",
                    excerpt(v)
                ));
            }
            self.columns = Some(c);
        }
        Ok(())
    }

    fn frame(&mut self, bus: u32, offset: u128, frame: Frame) -> Result<TimedFrame, String> {
        timed_frame(&mut self.channels, self.start, offset, bus, frame)
    }

    fn v2(&mut self, l: &[u8], c: Columns) -> Result<Option<TimedFrame>, String> {
        // The first `count - 1` fields; the data column is the rest of the line.
        let mut fields: [&[u8]; 16] = [&[]; 16];
        let mut rest = l;
        let n = c.count - 1;
        for (k, f) in fields.iter_mut().enumerate().take(n) {
            rest = rest.trim_ascii_start();
            let end = rest
                .iter()
                .position(|c| *c == b' ' || *c == b'\t')
                .unwrap_or(rest.len());
            if end == 0 {
                return Err(format!("{} columns expected, the line has {k}", n));
            }
            *f = &rest[..end];
            rest = &rest[end..];
        }
        let get = |p: Option<usize>| p.and_then(|p| fields.get(p).copied()).unwrap_or_default();
        let t = get(c.t);
        let (fd, flags, remote) = match t {
            b"DT" => (false, 0, false),
            b"RR" => (false, 0, true),
            b"FD" => (true, 0, false),
            b"FB" => (true, FdFlags::BRS, false),
            b"FE" => (true, FdFlags::ESI, false),
            b"BI" => (true, FdFlags::BRS | FdFlags::ESI, false),
            b"ER" => {
                let bus = self.bus(get(c.b), c.b.is_some())?;
                let offset = offset_ns(get(c.o))?;
                let f = error_frame()?;
                return self.frame(bus, offset, f).map(Some);
            }
            _ if t.len() == 2 && t.iter().all(u8::is_ascii_uppercase) => return Ok(None),
            _ => return Err(format!("bad message type `{}`", excerpt(t))),
        };
        let bus = self.bus(get(c.b), c.b.is_some())?;
        let offset = offset_ns(get(c.o))?;
        let id = parse_id(get(c.i))?;
        let len = match (c.len, c.dlc) {
            (Some(p), _) => {
                let l = get(Some(p));
                let len = dec_u32(l)
                    .filter(|&v| v <= 64)
                    .ok_or_else(|| format!("bad length `{}` (0 to 64)", excerpt(l)))?
                    as usize;
                if remote {
                    len.min(8)
                } else {
                    len
                }
            }
            (None, p) => {
                let d = get(p);
                let dlc = dec_u32(d)
                    .filter(|&v| v <= 15)
                    .ok_or_else(|| format!("bad DLC `{}` (0 to 15)", excerpt(d)))?
                    as usize;
                if fd {
                    usize::from(FD_LENGTHS[dlc])
                } else {
                    dlc.min(8)
                }
            }
        };
        if remote {
            return Frame::remote(id, len as u8)
                .map_err(|e| e.to_string())
                .and_then(|f| self.frame(bus, offset, f))
                .map(Some);
        }
        let mut data = [0u8; 64];
        let mut bytes = rest
            .split(|c| *c == b' ' || *c == b'\t')
            .filter(|w| !w.is_empty());
        read_bytes(&mut bytes, len, &mut data)?;
        if let Some(extra) = bytes.next() {
            return Err(format!(
                "more data than the {len} bytes of its length: `{}`",
                excerpt(extra)
            ));
        }
        let f = if fd {
            Frame::fd(id, &data[..len], FdFlags(flags))
        } else {
            Frame::classic(id, &data[..len])
        }
        .map_err(|e| e.to_string())?;
        self.frame(bus, offset, f).map(Some)
    }

    fn bus(&self, b: &[u8], present: bool) -> Result<u32, String> {
        if !present {
            return Ok(1);
        }
        dec_u32(b).ok_or_else(|| format!("bad bus `{}`", excerpt(b)))
    }
}

/// A time offset in milliseconds as nanoseconds.
fn offset_ns(o: &[u8]) -> Result<u128, String> {
    decimal_ns(o, 1_000_000).ok_or_else(|| {
        format!(
            "bad time offset `{}` (milliseconds, e.g. 1841.5)",
            excerpt(o)
        )
    })
}

fn parse_id(w: &[u8]) -> Result<crate::frame::CanId, String> {
    let raw = hex_u32(w).ok_or_else(|| format!("bad id `{}` (hex)", excerpt(w)))?;
    can_id(raw, w.len() > 4)
}

fn read_bytes<'a>(
    w: &mut impl Iterator<Item = &'a [u8]>,
    n: usize,
    out: &mut [u8],
) -> Result<(), String> {
    for (k, b) in out.iter_mut().enumerate().take(n) {
        let t = w
            .next()
            .ok_or_else(|| format!("{n} data bytes expected, the line has {k}"))?;
        *b = match t {
            [a, b] => hex_u32(&[*a, *b]).map(|v| v as u8),
            _ => None,
        }
        .ok_or_else(|| format!("bad data byte `{}` (two hex digits)", excerpt(t)))?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::frame::FrameKind;

    fn read(text: &str) -> Vec<Result<TimedFrame, String>> {
        let mut r = TrcReader::new(text.as_bytes(), false);
        let mut out = Vec::new();
        loop {
            match r.next_frame() {
                Ok(Some(f)) => out.push(Ok(f)),
                Ok(None) => break,
                Err(e) => {
                    out.push(Err(e.to_string()));
                    break;
                }
            }
        }
        out
    }

    #[test]
    fn start_time_is_days_since_1899() {
        // 25569.5 days: 1970-01-01 12:00 UTC.
        let r = read(";$FILEVERSION=1.1\n;$STARTTIME=25569.5\n 1) 1.5 Rx 0123 1 FF\n");
        assert_eq!(
            r[0].as_ref().map(|f| f.time.as_nanos()),
            Ok(43_200_001_500_000)
        );
    }

    #[test]
    fn errors_name_the_line() {
        let r =
            read(";$FILEVERSION=2.1\n;$COLUMNS=N,O,T,B,I,d,R,L,D\n 1 0.1 DT 1 0123 Rx - 2 00\n");
        assert_eq!(
            r,
            vec![Err(
                "line 3: 2 data bytes expected, the line has 1".to_string()
            )]
        );
        let r = read(";$FILEVERSION=1.2\n");
        assert!(matches!(&r[0], Err(e) if e.starts_with("line 1: file version `1.2` is not read")));
        let r = read(";$FILEVERSION=2.0\n 1 0.1 DT 1 0123 Rx - 0\n");
        assert!(matches!(&r[0], Err(e) if e.contains("without `;$COLUMNS=`")));
        let r =
            read(" 1) 1841 0001 8 00 00 00 00 00 00 00 00\n 2) 1842 0008 4 ERROR 00 19 08 08\n");
        let kinds: Vec<_> = r
            .iter()
            .map(|f| f.as_ref().map(|f| f.frame.kind()))
            .collect();
        assert_eq!(kinds, vec![Ok(FrameKind::Data), Ok(FrameKind::Error)]);
        let r = read(" 1) 12 0800 0\n");
        assert!(matches!(&r[0], Err(e) if e.starts_with("line 1: standard id 800")));
    }
}
