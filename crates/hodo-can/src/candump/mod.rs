//! candump log files (`candump -l` / `-L` format): `(1436509052.249713) can0 123#DEADBEEF`.
//!
//! - [`parse_line`] / [`parse_bytes`] parse one line into a [`crate::frame::TimedFrame`] (or
//!   `None` for a blank line).
//! - [`LogReader`] iterates a `BufRead` line by line with line numbers, optionally skipping and
//!   counting malformed lines.
//! - [`LogScanner`] does the same over any `Read` in 1 MiB chunks, parsing each line where it
//!   lies (the fast reader of `dump --log`; same lines, numbers, errors and skip counts).
//! - [`write_line`] formats a frame as candump does (6 decimals), for `canplayer` and
//!   `cantools decode`; [`format_line`], [`format_frame`], [`format_timestamp`] append the
//!   same texts to a [`ByteSink`].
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

mod canonical;
mod parse;
mod scanner;
mod write;

pub(crate) use parse::excerpt;
pub use parse::{parse_bytes, parse_line};
pub(crate) use scanner::{note_skipped, read_line};
pub use scanner::{LogReader, LogScanner};
pub use write::{format_frame, format_line, format_timestamp, push_decimal, write_line, ByteSink};

/// SocketCAN's error-frame flag in the 32-bit id word (`CAN_ERR_FLAG`).
pub const CAN_ERR_FLAG: u32 = 0x2000_0000;

/// Longest line [`LogReader`] accepts (an FD frame line is about 170 bytes; this leaves room).
pub const MAX_LINE_LEN: usize = 4096;

/// How many skipped lines `--skip-bad` shows (with their numbers and reasons).
pub const SHOWN_BAD_LINES: usize = 5;

/// `--skip-bad`'s limit: a log of which more than half the lines were malformed, or in which
/// no line held a frame while some were skipped, is not the log it claims to be (exit 3).
pub fn too_many_bad(skipped: u64, lines: u64, frames: u64) -> bool {
    skipped > 0 && (frames == 0 || skipped.saturating_mul(2) > lines)
}

/// The `--skip-bad` report for stderr: the count, then the first skipped lines, each as
/// `origin:line: reason`, one per line (`prefix` starts each of them).
pub fn skipped_report(
    prefix: &str,
    origin: &str,
    skipped: u64,
    lines: u64,
    first: &[LogError],
) -> String {
    use core::fmt::Write;
    let mut s = format!("{prefix}{origin}: skipped {skipped} malformed line(s) of {lines}");
    if skipped > first.len() as u64 {
        let _ = write!(s, ", the first {}:", first.len());
    } else {
        s.push(':');
    }
    for e in first {
        let _ = write!(s, "\n{prefix}  {origin}:{}: {}", e.line, e.what);
    }
    s
}

/// A malformed log line (or, in a binary log, a malformed record).
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{unit} {line}: {what}")]
pub struct LogError {
    /// 1-based line number (record number when `unit` is [`LogUnit::Object`]).
    pub line: u64,
    /// What was wrong, e.g. "bad timestamp `(12.3x)`".
    pub what: String,
    /// What `line` counts.
    pub unit: LogUnit,
}

impl LogError {
    /// An error at line `line`.
    pub fn at_line(line: u64, what: impl Into<String>) -> Self {
        Self {
            line,
            what: what.into(),
            unit: LogUnit::Line,
        }
    }
}

/// What the number of a [`LogError`] counts.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum LogUnit {
    /// Lines of a text log (candump, ASC, TRC).
    #[default]
    Line,
    /// Objects of a binary log (BLF), 1-based in file order, inside containers or not.
    Object,
}

impl core::fmt::Display for LogUnit {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.write_str(match self {
            LogUnit::Line => "line",
            LogUnit::Object => "object",
        })
    }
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

/// Hex digit value by byte, 0xFF for a non-hex byte.
pub(crate) static HEX_VAL: [u8; 256] = {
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
