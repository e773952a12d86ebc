//! Vector ASC logs (text), as CANoe/CANalyzer and python-can's `ASCWriter` write them.
//!
//! ```text
//! date Tue Nov 14 22:13:20.123 2023
//! base hex  timestamps absolute
//! internal events logged
//! Begin Triggerblock Tue Nov 14 22:13:20.123 2023
//!  0.000000 Start of measurement
//!  0.000517 2  1ABCDE0x        Rx   d 3 DE AD BE
//!  0.001520 1  456             Rx   r 4
//!  0.003771 CANFD   2 Rx        301       1 0 9 12 10 11 … 1B   0    0     3000 …
//!  0.266371 1  ErrorFrame
//! End TriggerBlock
//! ```
//!
//! # Read
//! - Header lines: `date <weekday> <month> <day> <h:m:s[.frac]> [am|pm] <year>` (English
//!   month names, and the German `Mär`, `Mai`, `Okt`, `Dez` as python-can reads them),
//!   `base hex|dec [timestamps absolute|relative]`, `[no] internal events logged`, `//`
//!   comments, `Begin Triggerblock [<date>]`, `End TriggerBlock`.
//! - The start is the date of the last `Begin Triggerblock` line before a frame, else the
//!   `date` line (python-can's rule); frame times are seconds after it. With
//!   `timestamps relative` each time is the time since the previous event line (Vector's
//!   meaning; python-can reads such files as if they were absolute).
//! - Classic lines `<t> <ch> <id>[x] Rx|Tx d <dlc> <bytes…> [more fields]`, remote lines
//!   `… r [<dlc>]`, error lines `<t> <ch> ErrorFrame …`, and CAN FD lines
//!   `<t> CANFD <ch> Rx|Tx <id>[x] [<name>] <brs> <esi> <dlc> <len> <bytes…> <duration>
//!   <bit count> <flags> …` (`<flags>` hex: `0x1000` EDL, `0x10` remote; a line without them is
//!   an FD data frame). Ids, DLCs and bytes are in the file's base; `<len>` is decimal.
//! - Any other event line (a time then something else: statistics, chip states, `Start of
//!   measurement`, J1939, LIN…) is not a frame and is passed over, as python-can does; a
//!   frame line that does not parse, or a line that is none of these, is a malformed line.

use super::{
    can_id, civil_ns, decimal_ns, error_frame, excerpt, timed_frame, Channels, LineParser,
    TextLines,
};
use crate::candump::ReadError;
use crate::frame::{FdFlags, Frame, TimedFrame, FD_LENGTHS};
use std::io::BufRead;

/// Reads a Vector ASC log line by line.
#[derive(Debug)]
pub struct AscReader<R> {
    /// The lines, their numbers and the skipped ones.
    pub lines: TextLines<R>,
    state: State,
}

#[derive(Debug)]
struct State {
    decimal: bool,
    relative_times: bool,
    /// The start of the measurement (ns since the epoch), 0 when the file gives none.
    start: u128,
    /// The time of the previous event line (for `timestamps relative`).
    prev: u128,
    channels: Channels,
}

impl<R: BufRead> AscReader<R> {
    /// A reader over `inner`; `skip_bad`: skip and count malformed lines.
    pub fn new(inner: R, skip_bad: bool) -> Self {
        Self {
            lines: TextLines::new(inner, skip_bad),
            state: State {
                decimal: false,
                relative_times: false,
                start: 0,
                prev: 0,
                channels: Channels::default(),
            },
        }
    }

    /// The next frame; `Ok(None)` at the end of input.
    pub fn next_frame(&mut self) -> Result<Option<TimedFrame>, ReadError> {
        self.lines.next_frame(&mut self.state)
    }
}

fn words(l: &[u8]) -> impl Iterator<Item = &[u8]> {
    l.split(|c| *c == b' ' || *c == b'\t')
        .filter(|w| !w.is_empty())
}

fn is(w: Option<&[u8]>, s: &str) -> bool {
    w.is_some_and(|w| w.eq_ignore_ascii_case(s.as_bytes()))
}

impl LineParser for State {
    /// One trimmed line: a frame, nothing (header, comment, other event) or what is wrong.
    fn line(&mut self, l: &[u8]) -> Result<Option<TimedFrame>, String> {
        let mut w = words(l);
        let Some(first) = w.next() else {
            return Ok(None);
        };
        if first.starts_with(b"//") {
            return Ok(None);
        }
        if first.first().is_some_and(u8::is_ascii_digit) {
            return self.event(first, w);
        }
        let low = |s: &str| first.eq_ignore_ascii_case(s.as_bytes());
        if low("date") {
            // The weekday, then the date.
            w.next();
            self.start = parse_date(w)?;
        } else if low("base") {
            let b = w.next();
            if is(b, "hex") {
                self.decimal = false;
            } else if is(b, "dec") {
                self.decimal = true;
            } else {
                return Err(format!(
                    "`base` is followed by `{}`: give `base hex` or `base dec`",
                    excerpt(b.unwrap_or_default())
                ));
            }
            if is(w.next(), "timestamps") {
                let t = w.next();
                if is(t, "absolute") {
                    self.relative_times = false;
                } else if is(t, "relative") {
                    self.relative_times = true;
                } else {
                    return Err(format!(
                        "`timestamps` is followed by `{}`, not `absolute` or `relative`",
                        excerpt(t.unwrap_or_default())
                    ));
                }
            }
        } else if low("begin") && is(w.next(), "triggerblock") {
            let mut rest = w.peekable();
            if rest.peek().is_some() {
                rest.next();
                self.start = parse_date(rest)?;
            }
        } else if !((low("end") && is(w.next(), "triggerblock"))
            || (low("internal") && is(w.next(), "events"))
            || (low("no") && is(w.next(), "internal")))
        {
            return Err(format!(
                "`{}` is not an ASC line (a header, a comment, or a time and an event)",
                excerpt(l)
            ));
        }
        Ok(None)
    }
}

impl State {
    fn num(&self, w: &[u8]) -> Option<u32> {
        let radix = if self.decimal { 10 } else { 16 };
        if w.is_empty() || w.len() > 10 {
            return None;
        }
        u32::from_str_radix(core::str::from_utf8(w).ok()?, radix).ok()
    }

    fn id(&self, w: &[u8]) -> Result<crate::frame::CanId, String> {
        let (digits, ext) = match w {
            [d @ .., b'x' | b'X'] => (d, true),
            d => (d, false),
        };
        let raw = self
            .num(digits)
            .ok_or_else(|| format!("bad id `{}`", excerpt(w)))?;
        can_id(raw, ext)
    }

    fn bytes<'a>(
        &self,
        w: &mut impl Iterator<Item = &'a [u8]>,
        n: usize,
        out: &mut [u8; 64],
    ) -> Result<(), String> {
        for (k, b) in out.iter_mut().enumerate().take(n) {
            let t = w
                .next()
                .ok_or_else(|| format!("{n} data bytes expected, the line has {k}"))?;
            *b = self
                .num(t)
                .and_then(|v| u8::try_from(v).ok())
                .ok_or_else(|| format!("bad data byte `{}`", excerpt(t)))?;
        }
        Ok(())
    }

    fn event<'a>(
        &mut self,
        t: &[u8],
        mut w: impl Iterator<Item = &'a [u8]>,
    ) -> Result<Option<TimedFrame>, String> {
        let offset = decimal_ns(t, 1_000_000_000)
            .ok_or_else(|| format!("bad time `{}` (seconds, e.g. 1.234567)", excerpt(t)))?;
        let Some(ch) = w.next() else {
            return Ok(None);
        };
        let offset = if self.relative_times {
            self.prev.saturating_add(offset)
        } else {
            offset
        };
        self.prev = offset;
        let frame = if ch.eq_ignore_ascii_case(b"CANFD") {
            let ch = w.next().unwrap_or_default();
            let Some(n) = decimal_u32(ch) else {
                return Err(format!("bad CANFD channel `{}`", excerpt(ch)));
            };
            match self.fd_frame(w)? {
                Some(f) => (n, f),
                None => return Ok(None),
            }
        } else if let Some(n) = decimal_u32(ch) {
            match self.classic_frame(w)? {
                Some(f) => (n, f),
                None => return Ok(None),
            }
        } else {
            return Ok(None);
        };
        timed_frame(&mut self.channels, self.start, offset, frame.0, frame.1).map(Some)
    }

    fn classic_frame<'a>(
        &self,
        mut w: impl Iterator<Item = &'a [u8]>,
    ) -> Result<Option<Frame>, String> {
        let Some(id) = w.next() else { return Ok(None) };
        if id.eq_ignore_ascii_case(b"ErrorFrame") {
            return error_frame().map(Some);
        }
        let dir = w.next();
        if !(is(dir, "rx") || is(dir, "tx")) {
            // Another event of the channel (statistics, chip state…).
            return Ok(None);
        }
        let id = self.id(id)?;
        let kind = w.next().unwrap_or_default();
        if kind.eq_ignore_ascii_case(b"r") {
            let dlc = w.next().and_then(|d| self.num(d)).unwrap_or(0);
            let dlc = u8::try_from(dlc).unwrap_or(u8::MAX);
            return Frame::remote(id, dlc)
                .map(Some)
                .map_err(|_| format!("remote frame of DLC {dlc}: at most 8"));
        }
        if !kind.eq_ignore_ascii_case(b"d") {
            return Err(format!(
                "frame type `{}`: `d` (data) or `r` (remote) expected",
                excerpt(kind)
            ));
        }
        let d = w.next().unwrap_or_default();
        let dlc = self
            .num(d)
            .filter(|&v| v <= 15)
            .ok_or_else(|| format!("bad DLC `{}` (0 to F)", excerpt(d)))?;
        let n = usize::from(FD_LENGTHS[dlc as usize]).min(8);
        let mut data = [0u8; 64];
        self.bytes(&mut w, n, &mut data)?;
        let f = Frame::classic(id, &data[..n]).map_err(|e| e.to_string())?;
        if dlc > 8 {
            return f
                .with_raw_dlc(dlc as u8)
                .map(Some)
                .map_err(|e| e.to_string());
        }
        Ok(Some(f))
    }

    fn fd_frame<'a>(&self, mut w: impl Iterator<Item = &'a [u8]>) -> Result<Option<Frame>, String> {
        let dir = w.next();
        if !(is(dir, "rx") || is(dir, "tx")) {
            return Ok(None);
        }
        let Some(id) = w.next() else { return Ok(None) };
        if id.eq_ignore_ascii_case(b"ErrorFrame") {
            return error_frame().map(Some);
        }
        let id = self.id(id)?;
        let mut brs = w.next().unwrap_or_default();
        if !brs.iter().all(u8::is_ascii_digit) || brs.is_empty() {
            // A symbolic name comes first.
            brs = w.next().unwrap_or_default();
        }
        let esi = w.next().unwrap_or_default();
        let flag = |f: &[u8], what: &str| match f {
            b"0" => Ok(false),
            b"1" => Ok(true),
            _ => Err(format!("bad {what} flag `{}` (0 or 1)", excerpt(f))),
        };
        let (brs, esi) = (flag(brs, "BRS")?, flag(esi, "ESI")?);
        let d = w.next().unwrap_or_default();
        let dlc = self
            .num(d)
            .filter(|&v| v <= 15)
            .ok_or_else(|| format!("bad DLC `{}` (0 to F)", excerpt(d)))?;
        let l = w.next().unwrap_or_default();
        let len = decimal_u32(l)
            .filter(|&v| v <= 64)
            .ok_or_else(|| format!("bad data length `{}` (0 to 64)", excerpt(l)))?
            as usize;
        let mut data = [0u8; 64];
        self.bytes(&mut w, len, &mut data)?;
        // Message duration and bit count, then the flags.
        let flags = w
            .nth(2)
            .and_then(|f| core::str::from_utf8(f).ok())
            .and_then(|f| u32::from_str_radix(f, 16).ok());
        let (fd, remote) = match flags {
            Some(f) => (f & 0x1000 != 0, f & 0x10 != 0),
            None => (true, false),
        };
        if remote && !fd {
            let dlc = dlc as u8;
            return Frame::remote(id, dlc)
                .map(Some)
                .map_err(|_| format!("remote frame of DLC {dlc}: at most 8"));
        }
        if !fd {
            return Frame::classic(id, &data[..len])
                .map(Some)
                .map_err(|e| e.to_string());
        }
        let want = usize::from(FD_LENGTHS[dlc as usize]);
        if want != len {
            return Err(format!(
                "DLC {dlc:X} is {want} bytes, the data length is {len}"
            ));
        }
        let mut fl = 0;
        if brs {
            fl |= FdFlags::BRS;
        }
        if esi {
            fl |= FdFlags::ESI;
        }
        Frame::fd(id, &data[..len], FdFlags(fl))
            .map(Some)
            .map_err(|e| e.to_string())
    }
}

fn decimal_u32(w: &[u8]) -> Option<u32> {
    if w.is_empty() || w.len() > 9 || !w.iter().all(u8::is_ascii_digit) {
        return None;
    }
    core::str::from_utf8(w).ok()?.parse().ok()
}

/// `<month> <day> <h:m:s[.frac]> [am|pm] <year>` (after the weekday) as ns since the epoch.
fn parse_date<'a>(mut w: impl Iterator<Item = &'a [u8]>) -> Result<u128, String> {
    const MONTHS: [(&str, u32); 16] = [
        ("jan", 1),
        ("feb", 2),
        ("mar", 3),
        ("apr", 4),
        ("may", 5),
        ("jun", 6),
        ("jul", 7),
        ("aug", 8),
        ("sep", 9),
        ("oct", 10),
        ("nov", 11),
        ("dec", 12),
        ("mär", 3),
        ("mai", 5),
        ("okt", 10),
        ("dez", 12),
    ];
    let bad = |what: &str, w: &[u8]| {
        format!(
            "bad {what} `{}` in the start date (e.g. `Tue Nov 14 22:13:20.123 2023`)",
            excerpt(w)
        )
    };
    let m = w.next().unwrap_or_default();
    let ms = String::from_utf8_lossy(m).to_lowercase();
    let month = MONTHS
        .iter()
        .find(|(n, _)| ms == *n)
        .map(|(_, k)| *k)
        .ok_or_else(|| bad("month", m))?;
    let d = w.next().unwrap_or_default();
    let day = decimal_u32(d).ok_or_else(|| bad("day", d))?;
    let t = w.next().unwrap_or_default();
    let mut hms = t.splitn(3, |c| *c == b':');
    let (h, mi, sf) = (
        hms.next().unwrap_or_default(),
        hms.next().unwrap_or_default(),
        hms.next().unwrap_or_default(),
    );
    let (s, frac) = match sf.iter().position(|c| *c == b'.') {
        Some(p) => (&sf[..p], &sf[p..]),
        None => (sf, &b""[..]),
    };
    let (Some(mut h), Some(mi), Some(s)) = (decimal_u32(h), decimal_u32(mi), decimal_u32(s)) else {
        return Err(bad("time", t));
    };
    let mut frac_s = b"0".to_vec();
    frac_s.extend_from_slice(frac);
    let frac_ns = decimal_ns(&frac_s, 1_000_000_000).ok_or_else(|| bad("time", t))? as u64;
    let mut y = w.next().unwrap_or_default();
    if y.eq_ignore_ascii_case(b"am") || y.eq_ignore_ascii_case(b"pm") {
        if !(1..=12).contains(&h) {
            return Err(bad("12-hour time", t));
        }
        h = h % 12 + if y.eq_ignore_ascii_case(b"pm") { 12 } else { 0 };
        y = w.next().unwrap_or_default();
    }
    let year = decimal_u32(y).ok_or_else(|| bad("year", y))?;
    civil_ns((i64::from(year), month, day), (h, mi, s), frac_ns)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn read(text: &str) -> Vec<Result<TimedFrame, String>> {
        let mut r = AscReader::new(text.as_bytes(), false);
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
    fn dates_and_times() {
        let f = read("date Sat Sep 30 03:06:13.191 pm 2017\n 1.5 1 7FF Rx d 1 0A\n");
        let f = f[0].as_ref().map(|f| f.time.as_nanos());
        // 2017-09-30 15:06:13.191 UTC + 1.5 s.
        assert_eq!(f, Ok(1_506_783_974_691_000_000));
        let r = read("base dec timestamps relative\n 0.5 2 100 Rx d 2 1 255\n 0.25 2 100x Rx r\n");
        let t: Vec<_> = r
            .iter()
            .map(|f| f.as_ref().map(|f| f.time.as_nanos()))
            .collect();
        assert_eq!(t, vec![Ok(500_000_000), Ok(750_000_000)]);
        assert_eq!(
            r[0].as_ref().map(|f| f.frame.data().to_vec()),
            Ok(vec![1, 255])
        );
        assert_eq!(
            r[0].as_ref().map(|f| f.iface.to_string()),
            Ok("can1".into())
        );
    }

    #[test]
    fn errors_name_the_line() {
        let r = read("date Tue Nov 14 22:13:20.123 2023\n 0.1 1 123 Rx d 8 00 01\n");
        assert_eq!(
            r,
            vec![Err(
                "line 2: 8 data bytes expected, the line has 2".to_string()
            )]
        );
        let r = read("// c\n 0.1 1 800 Rx d 0\n");
        assert!(matches!(&r[0], Err(e) if e.starts_with("line 2: standard id 800")));
        let r = read("hello\n");
        assert!(matches!(&r[0], Err(e) if e.starts_with("line 1: `hello` is not an ASC line")));
        let r = read("date Tue Foo 14 22:13:20.123 2023\n");
        assert!(matches!(&r[0], Err(e) if e.starts_with("line 1: bad month `Foo`")));
    }

    #[test]
    fn other_events_are_not_frames() {
        let r = read(" 0.0 Start of measurement\n 0.1 1 Statistic: D 1 R 0\n 0.2 CAN 1 Status:chip status error active\n");
        assert!(r.is_empty());
    }
}
