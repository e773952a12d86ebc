//! Reading candump logs: [`LogReader`] line by line over a `BufRead`, [`LogScanner`] in large
//! chunks over any `Read` (the fast reader of `dump --log`).

use super::canonical::{canonical_head, IfaceCache};
use super::parse::{err, parse_bytes};
use super::{LogError, ReadError, MAX_LINE_LEN, SHOWN_BAD_LINES};
use crate::frame::TimedFrame;
use std::io::BufRead;

/// Reads a candump log line by line.
#[derive(Debug)]
pub struct LogReader<R> {
    /// Source.
    pub inner: R,
    /// Skip and count malformed lines instead of failing (`--skip-bad`).
    pub skip_bad: bool,
    /// Malformed lines skipped so far.
    pub skipped: u64,
    /// The first [`SHOWN_BAD_LINES`] lines skipped, with their numbers and reasons.
    pub first_bad: Vec<LogError>,
    /// Lines read so far.
    pub line_no: u64,
    /// Reused line buffer (no per-line allocation).
    buf: Vec<u8>,
}

impl<R: BufRead> LogReader<R> {
    /// A reader over `inner`.
    pub fn new(inner: R, skip_bad: bool) -> Self {
        Self {
            inner,
            skip_bad,
            skipped: 0,
            first_bad: Vec::new(),
            line_no: 0,
            buf: Vec::with_capacity(256),
        }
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
            let result = match read_line(&mut self.inner, &mut self.buf, &mut self.line_no)? {
                None => return Ok(None),
                Some(Err(e)) => Err(e),
                Some(Ok(())) => parse_bytes(&self.buf, self.line_no),
            };
            match result {
                Ok(Some(f)) => return Ok(Some(f)),
                Ok(None) => continue,
                Err(e) if self.skip_bad => {
                    note_skipped(&mut self.skipped, &mut self.first_bad, e);
                    continue;
                }
                Err(e) => return Err(e.into()),
            }
        }
    }
}

/// Read the next line of `inner` into `buf` (cleared first; with its line ending) and count
/// it in `line_no`: `None` at the end of input, the error of a line longer than
/// [`MAX_LINE_LEN`] bytes (the rest of that line is read and dropped). The line readers of
/// candump logs and of the other text logs share it.
#[inline]
pub(crate) fn read_line<R: BufRead>(
    inner: &mut R,
    buf: &mut Vec<u8>,
    line_no: &mut u64,
) -> std::io::Result<Option<Result<(), LogError>>> {
    buf.clear();
    let n = std::io::Read::take(&mut *inner, MAX_LINE_LEN as u64 + 1).read_until(b'\n', buf)?;
    if n == 0 {
        return Ok(None);
    }
    *line_no += 1;
    if buf.len() <= MAX_LINE_LEN || buf.last() == Some(&b'\n') {
        return Ok(Some(Ok(())));
    }
    // Discard the rest of the over-long line.
    loop {
        let avail = inner.fill_buf()?;
        if avail.is_empty() {
            break;
        }
        if let Some(p) = avail.iter().position(|&c| c == b'\n') {
            inner.consume(p + 1);
            break;
        }
        let l = avail.len();
        inner.consume(l);
    }
    Ok(Some(Err(err(
        *line_no,
        format!("line too long (more than {MAX_LINE_LEN} bytes)"),
    ))))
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
    chunks
        .remainder()
        .iter()
        .position(|&c| c == b'\n')
        .map(|p| base + p)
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
    /// The first [`SHOWN_BAD_LINES`] lines skipped, with their numbers and reasons.
    pub first_bad: Vec<LogError>,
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
        Self::with_chunk_size(inner, skip_bad, SCAN_CHUNK)
    }

    /// As [`Self::new`], with reads of at most `chunk` bytes (at least 1) instead of about
    /// 1 MiB. The lines, frames, line numbers, errors and skip counts are the same for every
    /// `chunk`: the buffer is `chunk + MAX_LINE_LEN + 1` bytes, so a line of up to
    /// [`MAX_LINE_LEN`] bytes and its `\n` always fit. For a caller that makes many scanners
    /// over small inputs (the fuzz target), where allocating 1 MiB for each one costs more than
    /// the scanning.
    pub fn with_chunk_size(inner: R, skip_bad: bool, chunk: usize) -> Self {
        Self {
            inner,
            skip_bad,
            skipped: 0,
            first_bad: Vec::new(),
            line_no: 0,
            buf: vec![0; chunk.clamp(1, SCAN_CHUNK) + MAX_LINE_LEN + 1],
            pos: 0,
            end: 0,
            eof: false,
            discarding: false,
            ifaces: IfaceCache::default(),
        }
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
                return Ok(Some(if b - a > MAX_LINE_LEN {
                    ScanLine::TooLong
                } else {
                    ScanLine::At(a, b)
                }));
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
            let Some(line) = self.next_line()? else {
                return Ok(None);
            };
            self.line_no += 1;
            let (result, range) = match line {
                ScanLine::TooLong => (
                    Err(err(
                        self.line_no,
                        format!("line too long (more than {MAX_LINE_LEN} bytes)"),
                    )),
                    (0, 0),
                ),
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
                Err(e) if self.skip_bad => {
                    note_skipped(&mut self.skipped, &mut self.first_bad, e);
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

/// Count a skipped line, keeping the first [`SHOWN_BAD_LINES`] for the report (every line
/// reader).
pub(crate) fn note_skipped(skipped: &mut u64, first_bad: &mut Vec<LogError>, e: LogError) {
    *skipped += 1;
    if first_bad.len() < SHOWN_BAD_LINES {
        first_bad.push(e);
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    /// Everything a scanner reports: per frame its line number, frame and line; then the
    /// error that stopped it, the skip count and the first bad lines.
    fn scan(mut s: LogScanner<&[u8]>) -> (Vec<String>, u64, Vec<String>) {
        let mut out = Vec::new();
        loop {
            match s.next_frame() {
                Ok(Some((f, line))) => {
                    let line = String::from_utf8_lossy(line).into_owned();
                    out.push(format!("{} {f:?} {line:?}", s.line_no));
                }
                Ok(None) => break,
                Err(e) => {
                    out.push(e.to_string());
                    break;
                }
            }
        }
        let bad = s.first_bad.iter().map(ToString::to_string).collect();
        (out, s.skipped, bad)
    }

    /// A scanner with short reads reports what the 1 MiB one does: frames, CRLF and blank
    /// lines, a malformed line, lines of exactly `MAX_LINE_LEN` bytes and one byte more, a line
    /// far beyond it, and a last line without newline.
    #[test]
    fn chunk_size_does_not_change_what_is_read() {
        let frame = "(1.000000) can0 123#DEADBEEF";
        let padded = |len: usize| format!("{frame}{}\n", " ".repeat(len - frame.len()));
        let mut text = String::new();
        for i in 0..6 {
            text.push_str(&format!("({i}.5) vcan1 18FF0001#11223344\r\n\n"));
            text.push_str("not a frame\n");
            text.push_str(&padded(MAX_LINE_LEN));
            text.push_str(&padded(MAX_LINE_LEN + 1));
            text.push_str(&padded(3 * MAX_LINE_LEN + i));
            text.push_str("(2.0) can0 101#R\n");
        }
        text.push_str(frame);
        let data = text.as_bytes();
        for skip_bad in [true, false] {
            let want = scan(LogScanner::new(data, skip_bad));
            assert!(want.0.len() > 10 || !skip_bad, "{want:?}");
            for chunk in [
                0,
                1,
                2,
                3,
                7,
                64,
                MAX_LINE_LEN - 1,
                MAX_LINE_LEN + 1,
                3 * MAX_LINE_LEN,
            ] {
                let got = scan(LogScanner::with_chunk_size(data, skip_bad, chunk));
                assert_eq!(got, want, "chunk {chunk}, skip_bad {skip_bad}");
            }
        }
    }
}
