//! The output of `hodo-gateway dump`: candump lines decoded with the DBC files, or a CSV table.
//!
//! Default output, one line per frame: the candump log line, then ` :: ` and what
//! `cantools decode --single-line` prints for the frame, byte for byte (checked against cantools
//! by `tests/integration/cli_dump.rs` on fixtures from `scripts/gen_dump_fixtures.py`):
//! - a known frame: ` :: Message(signal: value unit, ...)` (value-table names without unit,
//!   Python `str()` numbers);
//! - an unknown id: ` :: Unknown frame id 291 (0x123)`;
//! - a length other than the DBC's: ` :: Wrong data size: 4 instead of 5 bytes` (a remote
//!   request of a known id counts as 0 data bytes, as in cantools);
//! - error frames and frames with a raw DLC (`_B`), which cantools' log reader does not parse:
//!   the log line alone.
//!
//! From a log with [`TimeMode::Absolute`] the line is echoed as it was read (so 9-decimal
//! timestamps and ` R`/` T` suffixes stay); with [`TimeMode::Delta`] / [`TimeMode::Zero`] the
//! timestamp is replaced by candump's relative `(SSS.UUUUUU)`. A frame without its log line (a
//! live interface) prints the candump `-l` line. A time before the previous frame (`-t d`) or the
//! first one (`-t z`) is shown as a negative span, `(-000.000100)` (candump itself prints
//! `(000.000000)`, which hides that the log went back in time); the CSV time column likewise
//! (`-0.000100`).
//!
//! Deviation from cantools, on purpose: standard `101` and extended `00000101` are different
//! messages here (cantools looks both up as 0x101), and lower-case hex is decoded (cantools'
//! reader skips it).
//!
//! CSV ([`Printer::new`] with `csv`): one row per timestamp (frames with equal timestamps share
//! a row), one column per selected signal (`Message.signal`, cantools' signal order), the last
//! value held, empty until the first value; numbers as Python prints them, value tables as
//! numbers. With [`Printer::with_period`] (`--period`): one row per period, forward-filled,
//! starting when every column has a value; a jump of the time by more than the silence ends
//! the grid, which resumes at the next frame ([`Printer::silences`] counts them), so the rows
//! are bounded by the frames, not by the span of their timestamps (the rule is in `csv.rs`).
//!
//! # Speed (`scripts/bench_dump.sh`: at least 50× the CPU time of `cantools decode -s`)
//! The log is parsed where it lies (`hodo_can::candump::LogScanner`); the id goes through a
//! dense table for standard ids; per message the constant text (` :: Name(`, `, Signal: `,
//! ` unit`) is built once, so a line is a few copies plus the numbers ([`crate::pyfmt`]);
//! fields of at most 8 bits (flags, counters, value tables) are looked up in texts rendered at
//! start-up by the same code; the frame is checked once for all its signals
//! ([`hodo_can::dbc::FrameReader`]); output goes into one buffer written to the sink in chunks
//! of about 1 MiB (no `fmt`, no per-line locking or flushing; a live source calls
//! [`Printer::flush`] whenever no frame is pending). Always-present signals are read through a
//! precomputed [`hodo_can::dbc::Field`]; scaled-integer signals with decimal scales print
//! through `pyfmt`'s decimal fast path; constant texts go out as one 32-byte copy and a
//! truncation. Callgrind on the first 100,000 lines of the benchmark log, after the 21 M
//! instructions of start-up (DBC parsing): about 2,100 instructions per line.

mod csv;
pub mod grid;
mod line;

pub use csv::Silences;
pub use grid::{GridStep, PeriodGrid};
pub use line::LineRenderer;

use csv::Csv;
use hodo_can::candump::{format_frame, format_line, push_decimal};
use hodo_can::frame::{TimedFrame, Timestamp};
use std::io::{self, Write};

/// How timestamps are printed (candump's `-t`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TimeMode {
    /// As read (`-t a`): the log line echoed, or the frame's absolute time.
    Absolute,
    /// Since the previous frame (`-t d`; CSV: since the previous row).
    Delta,
    /// Since the first frame of the source (`-t z`), shown or not.
    Zero,
}

/// A span of time with its sign: `t − reference` in nanoseconds, which is negative when `t` is
/// earlier (a log whose time goes backward).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
struct Span {
    negative: bool,
    ns: u64,
}

impl Span {
    /// The absolute time `t` (never negative).
    fn absolute(t: Timestamp) -> Self {
        Self {
            negative: false,
            ns: t.as_nanos(),
        }
    }

    /// `t − reference`.
    fn between(t: Timestamp, reference: Timestamp) -> Self {
        if t >= reference {
            Self {
                negative: false,
                ns: t.saturating_sub(reference),
            }
        } else {
            Self {
                negative: true,
                ns: reference.saturating_sub(t),
            }
        }
    }
}

/// Relative time as candump prints it: `(SSS.UUUUUU)`, with a `-` before a negative span.
fn push_relative(out: &mut Vec<u8>, span: Span) {
    let ns = span.ns;
    out.push(b'(');
    if span.negative {
        out.push(b'-');
    }
    push_decimal(out, ns / 1_000_000_000, 3);
    out.push(b'.');
    push_decimal(out, (ns % 1_000_000_000) / 1_000, 6);
    out.push(b')');
}

/// Seconds for the CSV time column: 6 decimals, or 9 when the time has sub-microsecond digits;
/// `-` before a negative span.
fn push_seconds(out: &mut Vec<u8>, span: Span) {
    let ns = span.ns;
    if span.negative {
        out.push(b'-');
    }
    push_decimal(out, ns / 1_000_000_000, 1);
    out.push(b'.');
    let frac = ns % 1_000_000_000;
    if frac % 1_000 == 0 {
        push_decimal(out, frac / 1_000, 6);
    } else {
        push_decimal(out, frac, 9);
    }
}

/// Output is written to the sink in chunks of about this size.
const OUT_CHUNK: usize = 1 << 20;

/// Where output goes, and the per-mode state: [`Printer::header`] once, [`Printer::frame`] per
/// frame, [`Printer::finish`] at the end.
#[derive(Debug)]
pub struct Printer<'a, W: Write> {
    out: W,
    /// Pending output (written when it reaches [`OUT_CHUNK`], and at the end).
    buf: Vec<u8>,
    lines: LineRenderer<'a>,
    mode: TimeMode,
    first: Option<Timestamp>,
    prev: Option<Timestamp>,
    /// Scratch for the decoded text in the relative-time modes.
    text: Vec<u8>,
    csv: Option<Csv<'a>>,
    /// The silences that ended the `--period` grid.
    silences: Silences,
}

impl<'a, W: Write> Printer<'a, W> {
    /// A printer of decoded lines, or of CSV rows when `csv`, into `out` (buffered here:
    /// give an unbuffered sink).
    pub fn new(out: W, lines: LineRenderer<'a>, mode: TimeMode, csv: bool) -> Self {
        let csv = csv.then(|| Csv::new(&lines));
        Self {
            out,
            buf: Vec::with_capacity(OUT_CHUNK + 64 * 1024),
            lines,
            mode,
            first: None,
            prev: None,
            text: Vec::with_capacity(1024),
            csv,
            silences: Silences::default(),
        }
    }

    /// CSV with one row per period of `period_ns` (> 0) instead of one per timestamp; a jump
    /// of the time by more than `silence_ns` (taken as at least the period) ends the grid,
    /// which resumes at the next frame (see `csv.rs`).
    pub fn with_period(mut self, period_ns: u64, silence_ns: u64) -> Self {
        if let Some(c) = self.csv.as_mut() {
            c.period = Some(PeriodGrid::new(period_ns, silence_ns));
        }
        self
    }

    /// The silences that ended the `--period` grid so far.
    pub fn silences(&self) -> Silences {
        self.silences
    }

    /// CSV columns that never had a value (`Message.signal`): with a period, rows start only
    /// once every column has one.
    pub fn unfilled_columns(&self) -> Vec<String> {
        self.csv
            .as_ref()
            .map(|c| c.unfilled_names(&self.lines))
            .unwrap_or_default()
    }

    /// The CSV header line (nothing in line mode).
    pub fn header(&mut self) -> io::Result<()> {
        if let Some(csv) = &self.csv {
            csv.header(&self.lines, &mut self.buf);
        }
        Ok(())
    }

    /// Write out the pending output once it has grown to a chunk.
    #[inline]
    fn maybe_write(&mut self) -> io::Result<()> {
        if self.buf.len() >= OUT_CHUNK {
            self.write_pending()?;
        }
        Ok(())
    }

    /// Write out all pending output.
    fn write_pending(&mut self) -> io::Result<()> {
        let r = self.out.write_all(&self.buf);
        self.buf.clear();
        r
    }

    /// Time of `t` in this mode, updating first/prev.
    #[inline]
    fn relative(&mut self, t: Timestamp) -> Span {
        let first = *self.first.get_or_insert(t);
        let prev = self.prev.replace(t).unwrap_or(t);
        match self.mode {
            TimeMode::Absolute => Span::absolute(t),
            TimeMode::Delta => Span::between(t, prev),
            TimeMode::Zero => Span::between(t, first),
        }
    }

    /// One frame. `original`: the log line as read (echoed in absolute mode), `None` for a
    /// frame from a live interface.
    #[inline]
    pub fn frame(&mut self, tf: &TimedFrame, original: Option<&[u8]>) -> io::Result<()> {
        // `-t z` counts from the first frame of the source, shown or not (as candump).
        self.first.get_or_insert(tf.time);
        if self.csv.is_some() {
            return self.csv_frame(tf);
        }
        if let (TimeMode::Absolute, Some(orig)) = (self.mode, original) {
            // The common case: the line as read, then the text, straight into the output.
            let start = self.buf.len();
            self.buf.extend_from_slice(orig);
            if !self.lines.describe(&tf.frame, &mut self.buf) {
                self.buf.truncate(start);
                return Ok(());
            }
            self.prev = Some(tf.time);
            self.buf.push(b'\n');
            return self.maybe_write();
        }
        self.text.clear();
        if !self.lines.describe(&tf.frame, &mut self.text) {
            return Ok(());
        }
        let rel = self.relative(tf.time);
        let line = &mut self.buf;
        match (self.mode, original) {
            (TimeMode::Absolute, _) => format_line(line, tf),
            (_, Some(orig)) => {
                push_relative(line, rel);
                let after = orig
                    .iter()
                    .position(|&c| c == b')')
                    .map_or(&orig[..0], |p| &orig[p + 1..]);
                line.extend_from_slice(after);
            }
            (_, None) => {
                push_relative(line, rel);
                line.push(b' ');
                line.extend_from_slice(tf.iface.as_str().as_bytes());
                line.push(b' ');
                format_frame(line, &tf.frame);
            }
        }
        line.extend_from_slice(&self.text);
        line.push(b'\n');
        self.maybe_write()
    }

    fn csv_frame(&mut self, tf: &TimedFrame) -> io::Result<()> {
        let Some(csv) = &self.csv else { return Ok(()) };
        if let Some(p) = csv.period {
            return self.period_frame(tf, p);
        }
        let Some((di, mi)) = csv.columns_of(&self.lines, tf) else {
            return Ok(());
        };
        if csv.row_time.is_some_and(|t| t != tf.time) && csv.dirty {
            self.flush_row()?;
        }
        if let Some(csv) = self.csv.as_mut() {
            csv.update(&self.lines, tf, di, mi);
        }
        Ok(())
    }

    fn flush_row(&mut self) -> io::Result<()> {
        let Some(csv) = self.csv.as_mut() else {
            return Ok(());
        };
        let Some(t) = csv.row_time else { return Ok(()) };
        let first = *self.first.get_or_insert(t);
        let span = match self.mode {
            TimeMode::Absolute => Span::absolute(t),
            TimeMode::Zero => Span::between(t, first),
            TimeMode::Delta => Span::between(t, csv.last_row_time.unwrap_or(t)),
        };
        csv.last_row_time = Some(t);
        push_seconds(&mut self.buf, span);
        csv.push_values(&mut self.buf);
        self.buf.push(b'\n');
        csv.dirty = false;
        self.maybe_write()
    }

    /// `--period`: end the grid at a silence; close the periods that end at or before this
    /// frame ([`PeriodGrid::advance`]), then take its values.
    fn period_frame(&mut self, tf: &TimedFrame, mut grid: PeriodGrid) -> io::Result<()> {
        let ns = grid.period_ns();
        let early = grid.advance(tf.time.as_nanos(), |step| match step {
            GridStep::Row(start) => self.period_row(start, ns),
            GridStep::Silence { latest } => {
                self.silences.count += 1;
                self.silences
                    .first
                    .get_or_insert((Timestamp(latest), tf.time));
                if let Some(csv) = self.csv.as_mut() {
                    csv.unfill();
                }
                Ok(())
            }
        })?;
        if let Some(by) = early {
            self.silences.backward += 1;
            self.silences.backward_max_ns = self.silences.backward_max_ns.max(by);
        }
        let Some(csv) = self.csv.as_mut() else {
            return Ok(());
        };
        csv.period = Some(grid);
        if let Some((di, mi)) = csv.columns_of(&self.lines, tf) {
            if let Some(csv) = self.csv.as_mut() {
                csv.update(&self.lines, tf, di, mi);
            }
        }
        Ok(())
    }

    /// The row of the period starting at `start` (ns) of a grid of `period_ns`, when every
    /// column has a value.
    fn period_row(&mut self, start: u64, period_ns: u64) -> io::Result<()> {
        let Some(csv) = self.csv.as_mut() else {
            return Ok(());
        };
        if csv.unfilled > 0 {
            return Ok(());
        }
        let t = Timestamp(start);
        let first = *self.first.get_or_insert(t);
        let span = match self.mode {
            TimeMode::Absolute => Span::absolute(t),
            // From the period of the first frame (negative for a grid after a jump back).
            TimeMode::Zero => Span::between(
                t,
                Timestamp(first.as_nanos() - first.as_nanos() % period_ns),
            ),
            TimeMode::Delta => Span::between(t, csv.last_row_time.unwrap_or(t)),
        };
        csv.last_row_time = Some(t);
        push_seconds(&mut self.buf, span);
        csv.push_values(&mut self.buf);
        self.buf.push(b'\n');
        csv.dirty = false;
        self.maybe_write()
    }

    /// Write out everything pending (a live source calls this whenever it would wait).
    pub fn flush(&mut self) -> io::Result<()> {
        self.write_pending()?;
        self.out.flush()
    }

    /// The last CSV row, if one is pending, then [`Printer::flush`].
    pub fn finish(&mut self) -> io::Result<()> {
        if let Some((start, ns)) = self
            .csv
            .as_ref()
            .and_then(|c| c.period)
            .and_then(|p| Some((p.current()?, p.period_ns())))
        {
            self.period_row(start, ns)?;
            if let Some(c) = self.csv.as_mut() {
                c.period = None;
                c.dirty = false;
            }
            return self.flush();
        }
        if self.csv.as_ref().is_some_and(|c| c.dirty) {
            self.flush_row()?;
        }
        self.flush()
    }
}
