//! candump log files (`candump -l` / `-L` format): `(1436509052.249713) can0 123#DEADBEEF`.
//!
//! API CONTRACT (stubs; the foundation issue fills the bodies — keep these signatures):
//! - [`parse_line`] parses one line into a [`crate::frame::TimedFrame`] (or `None` for a blank line).
//! - [`LogReader`] iterates a `BufRead` line by line with line numbers, optionally skipping and
//!   counting malformed lines.
//! - [`write_line`] formats a frame as candump does (6 decimals), for `canplayer` and
//!   `cantools decode`.

use crate::frame::TimedFrame;
use std::io::{BufRead, Write};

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
pub fn parse_line(_line: &str, _line_no: u64) -> Result<Option<TimedFrame>, LogError> {
    todo!("foundation issue")
}

/// Write one frame as a candump log line (with trailing newline).
pub fn write_line<W: Write>(_out: &mut W, _frame: &TimedFrame) -> std::io::Result<()> {
    todo!("foundation issue")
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
}

impl<R: BufRead> LogReader<R> {
    /// A reader over `inner`.
    pub fn new(inner: R, skip_bad: bool) -> Self {
        Self { inner, skip_bad, skipped: 0, line_no: 0 }
    }
}

impl<R: BufRead> Iterator for LogReader<R> {
    type Item = Result<TimedFrame, ReadError>;
    fn next(&mut self) -> Option<Self::Item> {
        todo!("foundation issue")
    }
}
