//! Logs of other tools beside candump's: Vector ASC (text) and BLF (binary), PEAK TRC (text,
//! versions 1.0, 1.1, 1.3, 2.0 and 2.1), each read into the same [`TimedFrame`] stream, with
//! the same errors ([`ReadError`], [`LogError`] naming the line, or the object of a BLF file).
//!
//! - [`detect`] tells the format from the first bytes of a file (never from its name).
//! - [`LogInput`] opens any of them (or a candump log) over a `BufRead`: the one reader of
//!   `replay` and `report` (`dump` keeps its fast candump scanner and takes this one for the
//!   other formats).
//! - [`asc::AscReader`], [`blf::BlfReader`], [`trc::TrcReader`] are the readers themselves.
//!
//! # What a frame becomes
//! - Channel `n` of the file (Vector and PEAK count from 1) is the interface `can<n-1>`, as
//!   python-can numbers channels from 0 (channel 1 is `can0`). TRC 1.0 and 1.1 name no
//!   channel: every frame is on `can0`.
//! - Classic data, remote (with its requested length) and CAN FD frames (BRS, ESI) are kept as
//!   they are. An error frame, which these formats describe in their own terms (Vector's error
//!   code and position, PEAK's error counters), becomes a SocketCAN error frame of class 0
//!   with no payload (`20000000#` in candump notation): it says when and on which channel,
//!   not why.
//! - The direction (Rx/Tx) is dropped, as in candump logs without `-x`.
//!
//! # Time
//! Each format stores times since the start of the measurement, and the start as a wall-clock
//! time: ASC in its `date` / `Begin Triggerblock` line, BLF in its file header (to the
//! millisecond), TRC from version 1.1 on in `;$STARTTIME` (days since 1899-12-30). A frame's
//! time is the start plus its offset, in nanoseconds since the UNIX epoch, the wall-clock
//! time read as UTC (the files name no time zone; python-can reads them so too, in a
//! process run with `TZ=UTC`). A file without a start (TRC 1.0, a BLF header of zeros, an ASC
//! file without a date) keeps its offsets: times from 0.

pub mod asc;
pub mod blf;
pub mod trc;

use crate::candump::{note_skipped, read_line, LogError, LogReader, ReadError};
use crate::frame::{CanId, Frame, IfaceName, TimedFrame, Timestamp};
use std::io::BufRead;

/// The format of a log file.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LogFormat {
    /// candump `-l` / `-L` (`(1436509052.249713) can0 123#DEADBEEF`).
    Candump,
    /// Vector ASC (text).
    Asc,
    /// Vector BLF (binary, starts with `LOGG`).
    Blf,
    /// PEAK TRC (text).
    Trc,
}

impl LogFormat {
    /// As the docs name it.
    pub fn name(self) -> &'static str {
        match self {
            LogFormat::Candump => "candump",
            LogFormat::Asc => "Vector ASC",
            LogFormat::Blf => "Vector BLF",
            LogFormat::Trc => "PEAK TRC",
        }
    }
}

/// How many first bytes [`detect`] looks at (it decides on the first non-blank line).
pub const DETECT_LEN: usize = 512;

/// The format of a log from its first bytes (at least the first line, or all of a shorter
/// file), by content alone:
///
/// - `LOGG` at the start: BLF;
/// - first non-blank line starting with `;` (a TRC header or comment), or with a number
///   followed by `)` (a TRC 1.x message line): TRC;
/// - first non-blank line starting with `date `, `base `, `//`, `Begin Triggerblock`,
///   `internal events logged`, `no internal events logged` (any case), or with a number with
///   a fraction followed by a blank (an ASC event line): ASC;
/// - anything else (a candump line starts with `(`): candump, whose reader then says what is
///   wrong with the first line if it is not one.
pub fn detect(head: &[u8]) -> LogFormat {
    if head.starts_with(b"LOGG") {
        return LogFormat::Blf;
    }
    let mut s = head.strip_prefix(b"\xEF\xBB\xBF").unwrap_or(head);
    while let [c, rest @ ..] = s {
        if c.is_ascii_whitespace() {
            s = rest;
        } else {
            break;
        }
    }
    if s.first() == Some(&b';') {
        return LogFormat::Trc;
    }
    let lower = |p: &[u8]| s.len() >= p.len() && s[..p.len()].eq_ignore_ascii_case(p);
    if [
        &b"date "[..],
        b"base ",
        b"//",
        b"begin triggerblock",
        b"internal events logged",
        b"no internal events logged",
    ]
    .iter()
    .any(|p| lower(p))
    {
        return LogFormat::Asc;
    }
    let digits = s.iter().take_while(|c| c.is_ascii_digit()).count();
    if digits > 0 {
        match s.get(digits) {
            Some(b')') => return LogFormat::Trc,
            Some(b'.') => {
                let frac = s[digits + 1..]
                    .iter()
                    .take_while(|c| c.is_ascii_digit())
                    .count();
                if frac > 0 && matches!(s.get(digits + 1 + frac), Some(b' ' | b'\t')) {
                    return LogFormat::Asc;
                }
            }
            _ => {}
        }
    }
    LogFormat::Candump
}

/// A log of any format over a `BufRead`, chosen by [`detect`] on the first bytes the source
/// has buffered (a `BufReader` over a file holds its first 8 KiB).
#[derive(Debug)]
pub struct LogInput<R> {
    inner: Inner<R>,
}

#[derive(Debug)]
enum Inner<R> {
    Candump(LogReader<R>),
    Asc(asc::AscReader<R>),
    Blf(blf::BlfReader<R>),
    Trc(trc::TrcReader<R>),
}

impl<R: BufRead> LogInput<R> {
    /// Open `inner`, telling its format from its first bytes. `skip_bad`: skip and count
    /// malformed lines (text formats; a malformed BLF object always ends the read).
    pub fn open(mut inner: R, skip_bad: bool) -> std::io::Result<Self> {
        let head = inner.fill_buf()?;
        let inner = match detect(&head[..head.len().min(DETECT_LEN)]) {
            LogFormat::Candump => Inner::Candump(LogReader::new(inner, skip_bad)),
            LogFormat::Asc => Inner::Asc(asc::AscReader::new(inner, skip_bad)),
            LogFormat::Blf => Inner::Blf(blf::BlfReader::new(inner)),
            LogFormat::Trc => Inner::Trc(trc::TrcReader::new(inner, skip_bad)),
        };
        Ok(Self { inner })
    }

    /// The format read.
    pub fn format(&self) -> LogFormat {
        match &self.inner {
            Inner::Candump(_) => LogFormat::Candump,
            Inner::Asc(_) => LogFormat::Asc,
            Inner::Blf(_) => LogFormat::Blf,
            Inner::Trc(_) => LogFormat::Trc,
        }
    }

    /// The next frame; `Ok(None)` at the end of the log.
    pub fn next_frame(&mut self) -> Result<Option<TimedFrame>, ReadError> {
        match &mut self.inner {
            Inner::Candump(r) => r.next_frame(),
            Inner::Asc(r) => r.next_frame(),
            Inner::Blf(r) => r.next_frame(),
            Inner::Trc(r) => r.next_frame(),
        }
    }

    /// Lines read so far (objects of a BLF file).
    pub fn line_no(&self) -> u64 {
        match &self.inner {
            Inner::Candump(r) => r.line_no,
            Inner::Asc(r) => r.lines.line_no,
            Inner::Blf(r) => r.object_no,
            Inner::Trc(r) => r.lines.line_no,
        }
    }

    /// Malformed lines skipped so far.
    pub fn skipped(&self) -> u64 {
        match &self.inner {
            Inner::Candump(r) => r.skipped,
            Inner::Asc(r) => r.lines.skipped,
            Inner::Blf(_) => 0,
            Inner::Trc(r) => r.lines.skipped,
        }
    }

    /// The first [`SHOWN_BAD_LINES`](crate::candump::SHOWN_BAD_LINES) lines skipped, with their numbers and reasons.
    pub fn first_bad(&self) -> &[LogError] {
        match &self.inner {
            Inner::Candump(r) => &r.first_bad,
            Inner::Asc(r) => &r.lines.first_bad,
            Inner::Blf(_) => &[],
            Inner::Trc(r) => &r.lines.first_bad,
        }
    }
}

impl<R: BufRead> Iterator for LogInput<R> {
    type Item = Result<TimedFrame, ReadError>;
    fn next(&mut self) -> Option<Self::Item> {
        self.next_frame().transpose()
    }
}

/// Lines of a text log, with the line numbers, over-long-line and `--skip-bad` rules of the
/// candump reader. One reused buffer.
#[derive(Debug)]
pub struct TextLines<R> {
    inner: R,
    /// Skip and count malformed lines instead of failing.
    pub skip_bad: bool,
    /// Malformed lines skipped so far.
    pub skipped: u64,
    /// The first [`SHOWN_BAD_LINES`](crate::candump::SHOWN_BAD_LINES) lines skipped.
    pub first_bad: Vec<LogError>,
    /// Lines read so far.
    pub line_no: u64,
    buf: Vec<u8>,
}

impl<R: BufRead> TextLines<R> {
    pub(crate) fn new(inner: R, skip_bad: bool) -> Self {
        Self {
            inner,
            skip_bad,
            skipped: 0,
            first_bad: Vec::new(),
            line_no: 0,
            buf: Vec::with_capacity(512),
        }
    }

    /// The next line, trimmed of blanks and its line ending, or the error of an over-long
    /// line; `None` at the end of input.
    pub(crate) fn next_line(&mut self) -> std::io::Result<Option<Result<&[u8], LogError>>> {
        let line = read_line(&mut self.inner, &mut self.buf, &mut self.line_no)?;
        Ok(line.map(|r| r.map(|()| self.buf.trim_ascii())))
    }

    /// Count a skipped line (with `skip_bad`), or hand the error back.
    pub(crate) fn bad(&mut self, e: LogError) -> Result<(), ReadError> {
        if !self.skip_bad {
            return Err(e.into());
        }
        note_skipped(&mut self.skipped, &mut self.first_bad, e);
        Ok(())
    }

    /// The next frame, each line read by `parser`; a malformed line is skipped and counted
    /// with `skip_bad` unless [`LineParser::may_skip`] says otherwise. `Ok(None)` at the end
    /// of input.
    pub(crate) fn next_frame(
        &mut self,
        parser: &mut impl LineParser,
    ) -> Result<Option<TimedFrame>, ReadError> {
        loop {
            let no = self.line_no + 1;
            let r = match self.next_line()? {
                None => return Ok(None),
                Some(Err(e)) => Err(e),
                Some(Ok(line)) => parser
                    .line(line)
                    .map_err(|what| LogError::at_line(no, what)),
            };
            match r {
                Ok(Some(f)) => return Ok(Some(f)),
                Ok(None) => {}
                Err(e) if !parser.may_skip() => return Err(e.into()),
                Err(e) => self.bad(e)?,
            }
        }
    }
}

/// The reading of one line of a text log (ASC, TRC), for [`TextLines::next_frame`].
pub(crate) trait LineParser {
    /// One trimmed line: a frame, nothing (a header, a comment, another event) or what is
    /// wrong.
    fn line(&mut self, l: &[u8]) -> Result<Option<TimedFrame>, String>;

    /// Whether a malformed line may be skipped now (with `skip_bad`); when not, it ends the
    /// read.
    fn may_skip(&self) -> bool {
        true
    }
}

/// Shown excerpt of an offending token, as candump's errors show it.
pub(crate) use crate::candump::excerpt;

/// A non-negative decimal number (`12`, `12.`, `12.345`, `.5`) times `unit` (nanoseconds per
/// unit), rounded to the nearest nanosecond; `None` when it is not one or overflows.
pub(crate) fn decimal_ns(s: &[u8], unit: u128) -> Option<u128> {
    let (int, frac) = match s.iter().position(|&c| c == b'.') {
        Some(p) => (&s[..p], &s[p + 1..]),
        None => (s, &[][..]),
    };
    if (int.is_empty() && frac.is_empty())
        || !int.iter().chain(frac).all(u8::is_ascii_digit)
        || int.len() > 20
    {
        return None;
    }
    let mut v: u128 = 0;
    for &c in int {
        v = v * 10 + u128::from(c - b'0');
    }
    let mut total = v.checked_mul(unit)?;
    // 18 fraction digits are more than any unit here resolves.
    let frac = &frac[..frac.len().min(18)];
    if !frac.is_empty() {
        let mut f: u128 = 0;
        for &c in frac {
            f = f * 10 + u128::from(c - b'0');
        }
        let den = 10u128.pow(frac.len() as u32);
        total = total.checked_add((f * unit + den / 2) / den)?;
    }
    Some(total)
}

/// `start + offset` nanoseconds as a [`Timestamp`], or why not.
pub(crate) fn timestamp(start: u128, offset: u128) -> Result<Timestamp, String> {
    match start.checked_add(offset) {
        Some(t) if t <= u128::from(Timestamp::LATEST.as_nanos()) => {
            Ok(Timestamp::from_nanos(t as u64))
        }
        _ => Err(format!(
            "time {}.{:09} s is later than the latest a log may carry ({} s)",
            start.saturating_add(offset) / 1_000_000_000,
            start.saturating_add(offset) % 1_000_000_000,
            Timestamp::LATEST.as_nanos() / 1_000_000_000
        )),
    }
}

/// The frame `frame` at `offset` ns after the measurement's `start`, on the interface of
/// channel `channel` of the file, or why not.
pub(crate) fn timed_frame(
    channels: &mut Channels,
    start: u128,
    offset: u128,
    channel: u32,
    frame: Frame,
) -> Result<TimedFrame, String> {
    let iface = channels.iface(channel)?;
    Ok(TimedFrame {
        time: timestamp(start, offset)?,
        iface,
        frame,
    })
}

/// Days since 1970-01-01 of a civil (proleptic Gregorian) date, or `None` for a date that
/// does not exist (month 1..=12, day within the month).
pub(crate) fn days_from_civil(y: i64, m: u32, d: u32) -> Option<i64> {
    let leap = (y % 4 == 0 && y % 100 != 0) || y % 400 == 0;
    let len = [
        31,
        if leap { 29 } else { 28 },
        31,
        30,
        31,
        30,
        31,
        31,
        30,
        31,
        30,
        31,
    ];
    if !(1..=12).contains(&m) || d == 0 || d > len[m as usize - 1] {
        return None;
    }
    let y = if m <= 2 { y - 1 } else { y };
    let era = y.div_euclid(400);
    let yoe = y - era * 400;
    let mp = (i64::from(m) + 9) % 12;
    let doy = (153 * mp + 2) / 5 + i64::from(d) - 1;
    let doe = yoe * 365 + yoe / 4 - yoe / 100 + doy;
    Some(era * 146_097 + doe - 719_468)
}

/// Nanoseconds since the UNIX epoch of a UTC wall-clock time, or why not.
pub(crate) fn civil_ns(
    (y, mo, d): (i64, u32, u32),
    (h, mi, s): (u32, u32, u32),
    frac_ns: u64,
) -> Result<u128, String> {
    let days = days_from_civil(y, mo, d).ok_or_else(|| format!("{y}-{mo:02}-{d:02} is no date"))?;
    if h > 23 || mi > 59 || s > 60 || frac_ns >= 1_000_000_000 {
        return Err(format!("{h:02}:{mi:02}:{s:02} is no time of day"));
    }
    let secs = days * 86_400 + i64::from(h * 3600 + mi * 60 + s);
    if secs < 0 {
        return Err(format!(
            "{y}-{mo:02}-{d:02} is before 1970, the earliest time a log may carry"
        ));
    }
    Ok(secs as u128 * 1_000_000_000 + u128::from(frac_ns))
}

/// The interface of channel `n` (1-based in the file): `can<n-1>` (`can0` for channel 0,
/// which no tool writes).
pub(crate) fn channel_iface(n: u32) -> Result<IfaceName, String> {
    let name = format!("can{}", n.saturating_sub(1));
    IfaceName::new(&name).ok_or_else(|| format!("channel {n} has no interface name"))
}

/// The interfaces of the channels seen so far (no allocation per frame).
#[derive(Debug, Default)]
pub(crate) struct Channels(Vec<(u32, IfaceName)>);

impl Channels {
    pub(crate) fn iface(&mut self, n: u32) -> Result<IfaceName, String> {
        if let Some((_, i)) = self.0.iter().find(|(k, _)| *k == n) {
            return Ok(*i);
        }
        let i = channel_iface(n)?;
        if self.0.len() < 64 {
            self.0.push((n, i));
        }
        Ok(i)
    }
}

/// A vendor error frame: SocketCAN error class 0, no payload (module doc).
pub(crate) fn error_frame() -> Result<Frame, String> {
    Frame::error(0, &[]).map_err(|e| e.to_string())
}

/// A standard or extended identifier, or why not.
pub(crate) fn can_id(raw: u32, extended: bool) -> Result<CanId, String> {
    if extended {
        CanId::extended(raw).ok_or_else(|| format!("extended id {raw:X} is more than 29 bits"))
    } else {
        u16::try_from(raw)
            .ok()
            .and_then(CanId::standard)
            .ok_or_else(|| format!("standard id {raw:X} is more than 11 bits (0x7FF)"))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn detects_by_content() {
        assert_eq!(detect(b"LOGG\x90\0\0\0"), LogFormat::Blf);
        assert_eq!(detect(b";$FILEVERSION=2.1\r\n"), LogFormat::Trc);
        assert_eq!(detect(b"     1)      1841  0001  8  00\n"), LogFormat::Trc);
        assert_eq!(
            detect(b"date Tue Nov 14 22:13:20.123 2023\n"),
            LogFormat::Asc
        );
        assert_eq!(
            detect(b"\xEF\xBB\xBF\r\nBase hex timestamps absolute\n"),
            LogFormat::Asc
        );
        assert_eq!(detect(b"   0.010000 1  123  Rx   d 1 00\n"), LogFormat::Asc);
        assert_eq!(detect(b"(1.000000) can0 123#00\n"), LogFormat::Candump);
        assert_eq!(detect(b""), LogFormat::Candump);
        assert_eq!(detect(b"garbage"), LogFormat::Candump);
    }

    #[test]
    fn decimals_and_dates() {
        assert_eq!(decimal_ns(b"1.5", 1_000_000_000), Some(1_500_000_000));
        assert_eq!(decimal_ns(b"0.0000005", 1_000_000_000), Some(500));
        assert_eq!(decimal_ns(b"12.3456789", 1_000_000), Some(12_345_679));
        assert_eq!(decimal_ns(b"-1", 1), None);
        assert_eq!(decimal_ns(b".", 1), None);
        assert_eq!(days_from_civil(1970, 1, 1), Some(0));
        assert_eq!(days_from_civil(2024, 2, 29), Some(19_782));
        assert_eq!(days_from_civil(2023, 2, 29), None);
        assert_eq!(days_from_civil(1899, 12, 30), Some(-25_569));
        let name = |n| channel_iface(n).map(|i| i.to_string());
        assert_eq!(name(1).as_deref(), Ok("can0"));
        assert_eq!(name(12).as_deref(), Ok("can11"));
        assert_eq!(name(0).as_deref(), Ok("can0"));
        assert_eq!(name(u32::MAX).as_deref(), Ok("can4294967294"));
    }
}
