//! `hodo-gateway dump`: candump-style inspection, decoded with the DBC files.
//!
//! Sources: a live SocketCAN interface (`dump can0`, kernel receive timestamps) or a candump log
//! (`dump --log FILE`, `-` for stdin).
//!
//! Default output, one line per frame: the candump log line, then ` :: ` and what
//! `cantools decode --single-line` prints for the frame, byte for byte (checked against cantools
//! by `tests/cli_dump.rs` on fixtures from `scripts/gen_dump_fixtures.py`):
//! - a known frame: ` :: Message(signal: value unit, ...)` (value-table names without unit,
//!   Python `str()` numbers);
//! - an unknown id: ` :: Unknown frame id 291 (0x123)`;
//! - a length other than the DBC's: ` :: Wrong data size: 4 instead of 5 bytes` (a remote
//!   request of a known id counts as 0 data bytes, as in cantools);
//! - error frames and frames with a raw DLC (`_B`), which cantools' log reader does not parse:
//!   the log line alone.
//!
//! From a log with `-t a` (the default) the line is echoed as it was read (so 9-decimal
//! timestamps and ` R`/` T` suffixes stay); with `-t d`/`-t z` the timestamp is replaced by
//! candump's relative `(SSS.UUUUUU)`. A live interface prints the candump `-l` line.
//!
//! Deviation from cantools, on purpose: standard `101` and extended `00000101` are different
//! messages here (cantools looks both up as 0x101), and lower-case hex is decoded (cantools'
//! reader skips it).
//!
//! `--csv` writes one row per timestamp (frames with equal timestamps share a row), one column
//! per selected signal (`Message.signal`, cantools' signal order), the last value held, empty
//! until the first value; numbers as Python prints them, value tables as numbers.

use super::{ExitError, EXIT_BAD_INPUT, EXIT_IO, EXIT_OK};
use hodo_gateway::candump::{self, format_frame, format_line, push_decimal, LogReader, ReadError};
use hodo_gateway::dbc::{ByteOrder, Catalogue, Database, DbcError, Message, SignalFilter, SignalId, ValueKind};
use hodo_gateway::frame::{Frame, FrameKind, TimedFrame, Timestamp};
use std::fmt::Write as _;
use std::io::{self, BufRead, BufWriter, Write};
use std::path::PathBuf;

/// Arguments.
#[derive(Debug, clap::Args)]
#[command(after_help = "Examples:\n  hodo-gateway dump can0\n  hodo-gateway dump --log tests/data/logs/robot_5ms.log --filter 'Joint2*'\n  hodo-gateway dump --log run.log --csv --filter '*_Estimates.Hodo*' > hodo.csv")]
pub struct Args {
    /// Live SocketCAN interface to read (e.g. `can0`); or give `--log`.
    #[arg(value_name = "IFACE", required_unless_present = "log", conflicts_with = "log")]
    pub iface: Option<String>,
    /// Read a candump log instead (`-` = standard input).
    #[arg(long, value_name = "FILE")]
    pub log: Option<PathBuf>,
    /// DBC file (repeatable; default: the project's builtin dbc/*.dbc).
    #[arg(long, value_name = "FILE")]
    pub dbc: Vec<PathBuf>,
    /// Show only messages (`Joint2*`) or signals (`*_Estimates.Hodo*`) matching this glob
    /// (`*`, `?`); repeatable.
    #[arg(long, value_name = "GLOB")]
    pub filter: Vec<String>,
    /// Timestamps as candump: a = absolute, d = delta to the previous frame, z = since the first.
    #[arg(short = 't', value_name = "a|d|z", default_value = "a", value_parser = ["a", "d", "z"])]
    pub timestamps: String,
    /// Raw integer values (no scaling, no value tables, no units).
    #[arg(long)]
    pub raw: bool,
    /// CSV: one row per timestamp, one column per selected signal, last value held.
    #[arg(long)]
    pub csv: bool,
    /// Skip malformed log lines (counted on stderr) instead of failing.
    #[arg(long)]
    pub skip_bad: bool,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum TimeMode {
    Absolute,
    Delta,
    Zero,
}

/// What to show of one message.
#[derive(Debug)]
enum Show {
    /// Every signal of a multiplexed message, not raw: the codec's cantools formatting of the
    /// whole frame (with cantools' multiplexer error texts).
    All,
    /// These signals (cantools' display order), formatted one by one.
    Some(Sel),
}

/// Selected signals of one message with their output pieces precomputed (fewer, larger copies
/// per frame).
#[derive(Debug)]
struct Sel {
    /// The signals, in cantools' display order.
    sigs: Vec<SignalId>,
    /// ` :: Message(`.
    head: String,
    /// Per signal `, Signal: ` (the first one is written without the `, `).
    labels: Vec<String>,
    /// Per signal ` unit`, or empty (no unit, or `--raw`).
    units: Vec<String>,
}

/// The decoding side: catalogue plus per-message display decisions, built once.
#[derive(Debug)]
struct Decoder {
    cat: Catalogue,
    /// `show[db][msg]`: `None` = filtered out.
    show: Vec<Vec<Option<Show>>>,
    /// Any filter given (unknown ids and error frames are then hidden).
    filtered: bool,
    raw: bool,
}

/// cantools' signal order within a message (`sort_signals_by_start_bit`: Intel start bit, or
/// for Motorola the start bit renumbered `8·(sb/8) + 7 − sb%8`; stable).
fn display_order(m: &Message) -> Vec<SignalId> {
    let mut v: Vec<(u32, usize)> = m
        .signals
        .iter()
        .enumerate()
        .map(|(i, s)| {
            let key = match s.byte_order {
                ByteOrder::LittleEndian => s.start_bit,
                _ => 8 * (s.start_bit / 8) + (7 - s.start_bit % 8),
            };
            (key, i)
        })
        .collect();
    v.sort_by_key(|&(k, _)| k);
    v.into_iter().map(|(_, i)| SignalId(i)).collect()
}

impl Decoder {
    fn new(cat: Catalogue, filter: &SignalFilter, raw: bool) -> Self {
        let show = cat
            .databases
            .iter()
            .map(|d| {
                d.messages
                    .iter()
                    .map(|m| {
                        if !filter.message_selected(m) {
                            return None;
                        }
                        let sel: Vec<SignalId> = display_order(m).into_iter().filter(|&s| filter.signal_selected(m, s)).collect();
                        if sel.is_empty() {
                            None
                        } else if sel.len() == m.signals.len() && !raw && m.signals.iter().any(|s| s.is_multiplexor) {
                            // cantools' multiplexer checks and texts: the codec's formatter.
                            Some(Show::All)
                        } else {
                            let labels = sel.iter().map(|s| format!(", {}: ", m.signals[s.0].name)).collect();
                            let units = sel
                                .iter()
                                .map(|s| {
                                    let u = &m.signals[s.0].unit;
                                    if u.is_empty() || raw {
                                        String::new()
                                    } else {
                                        format!(" {u}")
                                    }
                                })
                                .collect();
                            Some(Show::Some(Sel { sigs: sel, head: format!(" :: {}(", m.name), labels, units }))
                        }
                    })
                    .collect()
            })
            .collect();
        Self { cat, show, filtered: !filter.is_empty(), raw }
    }

    /// (database index, message index) of the frame's id, first database first.
    fn lookup(&self, frame: &Frame) -> Option<(usize, usize)> {
        self.cat.databases.iter().enumerate().find_map(|(di, d)| d.message_index_by_id(frame.id()).map(|mi| (di, mi)))
    }

    /// Append ` :: …` for this frame to `out`. Returns false when the frame is filtered out.
    fn describe(&self, frame: &Frame, out: &mut String) -> bool {
        let found = self.lookup(frame);
        if frame.kind() == FrameKind::Error || frame.raw_dlc().is_some() {
            // cantools' log reader does not parse these lines: it prints them alone.
            let selected = frame.kind() == FrameKind::Data && found.and_then(|(d, m)| self.show[d][m].as_ref()).is_some();
            return !self.filtered || selected;
        }
        let Some((di, mi)) = found else {
            if self.filtered {
                return false;
            }
            let id = frame.id().raw();
            let _ = write!(out, " :: Unknown frame id {id} (0x{id:x})");
            return true;
        };
        let Some(show) = &self.show[di][mi] else { return false };
        let db: &Database = &self.cat.databases[di];
        let m = &db.messages[mi];
        let data_len = if frame.kind() == FrameKind::Remote { 0 } else { frame.len() };
        if data_len != m.len {
            let _ = write!(out, " :: Wrong data size: {data_len} instead of {} bytes", m.len);
            return true;
        }
        match show {
            Show::All => {
                out.push_str(" ::");
                let _ = db.fmt_cantools(frame, false, out);
            }
            Show::Some(sel) => {
                out.push_str(&sel.head);
                let mut first = true;
                for ((&s, label), unit) in sel.sigs.iter().zip(&sel.labels).zip(&sel.units) {
                    let start = out.len();
                    out.push_str(if first { &label[2..] } else { label });
                    match write_value(m, frame, s, self.raw, true, unit, out) {
                        Ok(true) => first = false,
                        // Absent multiplexed signal (or undecodable): leave it out.
                        _ => out.truncate(start),
                    }
                }
                out.push(')');
            }
        }
        true
    }
}

/// Whether cantools decodes this signal to a Python `int` (integer signal with integral factor
/// and offset, `conversion.py`); otherwise a `float`.
fn is_py_int(m: &Message, s: SignalId) -> bool {
    let sig = &m.signals[s.0];
    sig.kind == ValueKind::Integer && sig.factor.fract() == 0.0 && sig.offset.fract() == 0.0
}

/// Append one signal's value. `with_names`: value-table names and units as cantools prints
/// them (line mode); otherwise plain numbers (CSV). `raw`: the raw integer (IEEE float signals:
/// the stored float). `Ok(false)` when the signal is absent (multiplexing).
/// `unit`: what to append after a number (` V`, or empty).
fn write_value(m: &Message, frame: &Frame, s: SignalId, raw: bool, with_names: bool, unit: &str, out: &mut String) -> Result<bool, hodo_gateway::dbc::DecodeError> {
    let sig = &m.signals[s.0];
    let Some(r) = m.decode_raw(frame, s)? else { return Ok(false) };
    if raw {
        match sig.kind {
            ValueKind::Integer => push_i64(out, r),
            ValueKind::Float32 => {
                let _ = write_py_float(out, f64::from(f32::from_bits(r as u32)));
            }
            ValueKind::Float64 => {
                let _ = write_py_float(out, f64::from_bits(r as u64));
            }
        }
        return Ok(true);
    }
    if with_names && sig.kind == ValueKind::Integer {
        if let Some(name) = sig.choice_name(r) {
            out.push_str(name);
            return Ok(true);
        }
    }
    if is_py_int(m, s) {
        if sig.factor == 1.0 && sig.offset == 0.0 {
            push_i64(out, r);
        } else {
            let v = i128::from(r).saturating_mul(sig.factor as i128).saturating_add(sig.offset as i128);
            let _ = write!(out, "{v}");
        }
    } else {
        let stored = match sig.kind {
            ValueKind::Integer => r as f64,
            ValueKind::Float32 => f64::from(f32::from_bits(r as u32)),
            ValueKind::Float64 => f64::from_bits(r as u64),
        };
        // As the codec's decode_signal: the stored value itself when factor 1 and offset 0.
        let v = if sig.factor == 1.0 && sig.offset == 0.0 { stored } else { stored * sig.factor + sig.offset };
        if with_names && sig.kind != ValueKind::Integer && !sig.choices.is_empty() && v.is_finite() && v.abs() < 9.2e18 {
            if let Some(name) = sig.choice_name(v.trunc() as i64) {
                out.push_str(name);
                return Ok(true);
            }
        }
        let _ = write_py_float(out, v);
    }
    out.push_str(unit);
    Ok(true)
}

/// Append `v` in decimal (faster than `write!` on the hot path).
fn push_i64(out: &mut String, v: i64) {
    let mut tmp = [0u8; 20];
    let mut i = tmp.len();
    let mut u = v.unsigned_abs();
    loop {
        i -= 1;
        tmp[i] = b'0' + (u % 10) as u8;
        u /= 10;
        if u == 0 {
            break;
        }
    }
    if v < 0 {
        out.push('-');
    }
    // ASCII digits.
    out.push_str(core::str::from_utf8(&tmp[i..]).unwrap_or("?"));
}

/// Write `x` as Python's `repr(float)`: the shortest digit string that round-trips, and of the
/// candidates of that length the one nearest to `x`, ties to even (David Gay's `dtoa` mode 0);
/// fixed notation for decimal exponents `-4 <= e < 16` (`1.0`, `0.0001`), else scientific
/// (`1e-05`, `1.5e+16`); `nan`, `inf`, `-inf`, `-0.0`.
///
/// The digits come from `zmij` (Schubfach: shortest, nearest, ties to even), only the layout is
/// Python's. Not Rust's `{:e}`: on an exact tie it picks the upper candidate
/// (`3.52060699462890625` → `…063`, Python `…062`; such ties are common for widened f32
/// values). That is why this is local to `dump` rather than
/// `hodo_gateway::dbc::pyfmt::write_py_float` (codec), which has the tie bug at the time of
/// writing. Checked against 9022 Python reprs (`tests/data/logs/py_float_repr.txt`). No allocation.
pub(crate) fn write_py_float(w: &mut String, x: f64) -> std::fmt::Result {
    if x.is_nan() {
        w.push_str("nan");
        return Ok(());
    }
    if x.is_infinite() {
        w.push_str(if x < 0.0 { "-inf" } else { "inf" });
        return Ok(());
    }
    if x.is_sign_negative() {
        w.push('-');
    }
    let a = x.abs();
    if a == 0.0 {
        w.push_str("0.0");
        return Ok(());
    }
    let mut buf = zmij::Buffer::new();
    let s = buf.format_finite(a);
    if (1e-4..1e16).contains(&a) {
        // zmij's layout is Python's in this range (fixed, at least one decimal).
        w.push_str(s);
        return Ok(());
    }
    let (digits, exp) = split_decimal(s.as_bytes()).ok_or(std::fmt::Error)?;
    let d = &digits.buf[..digits.len];
    // ASCII digits only.
    let ds = core::str::from_utf8(d).map_err(|_| std::fmt::Error)?;
    let n = d.len() as i32;
    if !(-4..16).contains(&exp) {
        w.push_str(&ds[..1]);
        if n > 1 {
            w.push('.');
            w.push_str(&ds[1..]);
        }
        let _ = write!(w, "e{}{:02}", if exp < 0 { '-' } else { '+' }, exp.unsigned_abs());
    } else if exp < 0 {
        w.push_str("0.");
        for _ in 0..(-exp - 1) {
            w.push('0');
        }
        w.push_str(ds);
    } else if exp + 1 >= n {
        w.push_str(ds);
        for _ in 0..(exp + 1 - n) {
            w.push('0');
        }
        w.push_str(".0");
    } else {
        let k = (exp + 1) as usize;
        w.push_str(&ds[..k]);
        w.push('.');
        w.push_str(&ds[k..]);
    }
    Ok(())
}

/// Up to 24 significant digits.
#[derive(Clone, Copy)]
struct Digits {
    buf: [u8; 24],
    len: usize,
}

/// A positive decimal in fixed (`123.45`, `0.001`, `100`) or scientific (`1.5e-7`, `1e16`,
/// `1E+16`) notation → (significant digits without leading/trailing zeros, decimal exponent of
/// the first digit).
fn split_decimal(s: &[u8]) -> Option<(Digits, i32)> {
    let (mant, sci_exp) = match s.iter().position(|&c| c == b'e' || c == b'E') {
        Some(p) => (&s[..p], core::str::from_utf8(&s[p + 1..]).ok()?.parse::<i32>().ok()?),
        None => (s, 0),
    };
    let dot = mant.iter().position(|&c| c == b'.').unwrap_or(mant.len());
    let mut d = Digits { buf: [0; 24], len: 0 };
    let mut exp = None;
    for (i, &c) in mant.iter().enumerate() {
        if c == b'.' {
            continue;
        }
        if !c.is_ascii_digit() {
            return None;
        }
        if d.len == 0 && c == b'0' {
            continue;
        }
        if d.len == 0 {
            // Position of this digit relative to the point.
            exp = Some(if i < dot { (dot - i - 1) as i32 } else { -((i - dot) as i32) });
        }
        if d.len == d.buf.len() {
            return None;
        }
        d.buf[d.len] = c;
        d.len += 1;
    }
    while d.len > 1 && d.buf[d.len - 1] == b'0' {
        d.len -= 1;
    }
    Some((d, exp? + sci_exp))
}

/// Relative time as candump prints it: `(SSS.UUUUUU)`.
fn push_relative(out: &mut Vec<u8>, ns: u64) {
    out.push(b'(');
    push_decimal(out, ns / 1_000_000_000, 3);
    out.push(b'.');
    push_decimal(out, (ns % 1_000_000_000) / 1_000, 6);
    out.push(b')');
}

/// Seconds for the CSV time column: 6 decimals, or 9 when the time has sub-microsecond digits.
fn push_seconds(out: &mut Vec<u8>, ns: u64) {
    push_decimal(out, ns / 1_000_000_000, 1);
    out.push(b'.');
    let frac = ns % 1_000_000_000;
    if frac % 1_000 == 0 {
        push_decimal(out, frac / 1_000, 6);
    } else {
        push_decimal(out, frac, 9);
    }
}

/// Where output goes, and the per-mode state.
struct Printer<W: Write> {
    out: W,
    dec: Decoder,
    mode: TimeMode,
    first: Option<Timestamp>,
    prev: Option<Timestamp>,
    line: Vec<u8>,
    text: String,
    csv: Option<Csv>,
}

/// CSV state: the columns, the held values, the pending row's timestamp.
struct Csv {
    /// `col[db][msg]` → (signal, column) pairs.
    cols: Vec<Vec<Vec<(SignalId, usize)>>>,
    values: Vec<String>,
    row_time: Option<Timestamp>,
    last_row_time: Option<Timestamp>,
    dirty: bool,
}

impl<W: Write> Printer<W> {
    fn new(out: W, dec: Decoder, mode: TimeMode, csv: bool) -> Self {
        let csv = csv.then(|| {
            // Columns: every selected signal, database by database, message by message, in
            // cantools' signal order.
            let mut n = 0;
            let mut cols: Vec<Vec<Vec<(SignalId, usize)>>> = Vec::with_capacity(dec.show.len());
            for (di, msgs) in dec.show.iter().enumerate() {
                let mut per_msg = Vec::with_capacity(msgs.len());
                for (mi, show) in msgs.iter().enumerate() {
                    let sigs = match show {
                        None => Vec::new(),
                        Some(Show::All) => display_order(&dec.cat.databases[di].messages[mi]),
                        Some(Show::Some(s)) => s.sigs.clone(),
                    };
                    per_msg.push(
                        sigs.into_iter()
                            .map(|s| {
                                n += 1;
                                (s, n - 1)
                            })
                            .collect(),
                    );
                }
                cols.push(per_msg);
            }
            Csv { cols, values: vec![String::new(); n], row_time: None, last_row_time: None, dirty: false }
        });
        Self { out, dec, mode, first: None, prev: None, line: Vec::with_capacity(512), text: String::with_capacity(1024), csv }
    }

    fn header(&mut self) -> io::Result<()> {
        let Some(csv) = &self.csv else { return Ok(()) };
        let mut h = String::from("time");
        for (di, msgs) in csv.cols.iter().enumerate() {
            for (mi, c) in msgs.iter().enumerate() {
                let m = &self.dec.cat.databases[di].messages[mi];
                for &(s, _) in c {
                    h.push(',');
                    h.push_str(&m.name);
                    h.push('.');
                    h.push_str(&m.signals[s.0].name);
                }
            }
        }
        h.push('\n');
        self.out.write_all(h.as_bytes())
    }

    /// Relative time of `t` in this mode (nanoseconds), updating first/prev.
    fn relative(&mut self, t: Timestamp) -> u64 {
        let first = *self.first.get_or_insert(t);
        let prev = self.prev.replace(t).unwrap_or(t);
        match self.mode {
            TimeMode::Absolute => t.as_nanos(),
            TimeMode::Delta => t.saturating_sub(prev),
            TimeMode::Zero => t.saturating_sub(first),
        }
    }

    /// One frame. `original`: the log line as read (echoed in absolute mode).
    fn frame(&mut self, tf: &TimedFrame, original: Option<&[u8]>) -> io::Result<()> {
        // `-t z` counts from the first frame of the source, shown or not (as candump).
        self.first.get_or_insert(tf.time);
        if self.csv.is_some() {
            return self.csv_frame(tf);
        }
        self.text.clear();
        if !self.dec.describe(&tf.frame, &mut self.text) {
            return Ok(());
        }
        let rel = self.relative(tf.time);
        self.line.clear();
        match (self.mode, original) {
            (TimeMode::Absolute, Some(orig)) => {
                self.out.write_all(orig)?;
                self.out.write_all(self.text.as_bytes())?;
                return self.out.write_all(b"\n");
            }
            (TimeMode::Absolute, None) => format_line(&mut self.line, tf),
            (_, Some(orig)) => {
                push_relative(&mut self.line, rel);
                let after = orig.iter().position(|&c| c == b')').map_or(&orig[..0], |p| &orig[p + 1..]);
                self.line.extend_from_slice(after);
            }
            (_, None) => {
                push_relative(&mut self.line, rel);
                self.line.push(b' ');
                self.line.extend_from_slice(tf.iface.as_str().as_bytes());
                self.line.push(b' ');
                format_frame(&mut self.line, &tf.frame);
            }
        }
        // Three writes into the BufWriter rather than one more copy into `line`.
        self.out.write_all(&self.line)?;
        self.out.write_all(self.text.as_bytes())?;
        self.out.write_all(b"\n")
    }

    fn csv_frame(&mut self, tf: &TimedFrame) -> io::Result<()> {
        let Some((di, mi)) = self.dec.lookup(&tf.frame) else { return Ok(()) };
        let Some(csv) = self.csv.as_mut() else { return Ok(()) };
        let cols = &csv.cols[di][mi];
        if cols.is_empty() || tf.frame.kind() != FrameKind::Data {
            return Ok(());
        }
        {
            let m = &self.dec.cat.databases[di].messages[mi];
            if m.check_frame(&tf.frame).is_err() || tf.frame.len() != m.len {
                return Ok(());
            }
        }
        if csv.row_time.is_some_and(|t| t != tf.time) && csv.dirty {
            self.flush_row()?;
        }
        let m = &self.dec.cat.databases[di].messages[mi];
        let Some(csv) = self.csv.as_mut() else { return Ok(()) };
        csv.row_time = Some(tf.time);
        for &(s, c) in &csv.cols[di][mi] {
            let v = &mut csv.values[c];
            v.clear();
            let _ = write_value(m, &tf.frame, s, self.dec.raw, false, "", v);
        }
        csv.dirty = true;
        Ok(())
    }

    fn flush_row(&mut self) -> io::Result<()> {
        let Some(csv) = self.csv.as_mut() else { return Ok(()) };
        let Some(t) = csv.row_time else { return Ok(()) };
        let first = *self.first.get_or_insert(t);
        let ns = match self.mode {
            TimeMode::Absolute => t.as_nanos(),
            TimeMode::Zero => t.saturating_sub(first),
            TimeMode::Delta => t.saturating_sub(csv.last_row_time.unwrap_or(t)),
        };
        csv.last_row_time = Some(t);
        self.line.clear();
        push_seconds(&mut self.line, ns);
        for v in &csv.values {
            self.line.push(b',');
            self.line.extend_from_slice(v.as_bytes());
        }
        self.line.push(b'\n');
        csv.dirty = false;
        self.out.write_all(&self.line)
    }

    fn finish(&mut self) -> io::Result<()> {
        if self.csv.as_ref().is_some_and(|c| c.dirty) {
            self.flush_row()?;
        }
        self.out.flush()
    }
}

fn load_catalogue(paths: &[PathBuf]) -> anyhow::Result<Catalogue> {
    let r = if paths.is_empty() { Catalogue::builtin() } else { Catalogue::load(paths) };
    r.map_err(|e| match e {
        DbcError::Io { .. } => anyhow::Error::new(ExitError::new(EXIT_IO, e.to_string())),
        other => anyhow::Error::new(other),
    })
}

/// True for the error a closed pipe gives (`dump … | head`).
fn is_broken_pipe(e: &io::Error) -> bool {
    e.kind() == io::ErrorKind::BrokenPipe
}

/// Run the subcommand; returns the exit code.
pub fn run(args: Args) -> anyhow::Result<u8> {
    let cat = load_catalogue(&args.dbc)?;
    let filter = SignalFilter::new(&args.filter);
    for pat in &args.filter {
        let one = SignalFilter::new([pat]);
        let hits = cat.databases.iter().flat_map(|d| &d.messages).any(|m| (0..m.signals.len()).any(|i| one.signal_selected(m, SignalId(i))));
        if !hits {
            eprintln!("hodo-gateway: warning: --filter `{pat}` matches no message or signal");
        }
    }
    let dec = Decoder::new(cat, &filter, args.raw);
    let mode = match args.timestamps.as_str() {
        "d" => TimeMode::Delta,
        "z" => TimeMode::Zero,
        _ => TimeMode::Absolute,
    };
    let stdout = io::stdout();
    let out = BufWriter::with_capacity(1 << 16, stdout.lock());
    let mut p = Printer::new(out, dec, mode, args.csv);
    let result = match (&args.log, &args.iface) {
        (Some(path), _) => dump_log(&mut p, path, args.skip_bad),
        (None, Some(iface)) => live::dump_live(&mut p, iface),
        (None, None) => Err(anyhow::Error::new(ExitError::new(super::EXIT_USAGE, "give an interface or --log FILE"))),
    };
    match result {
        Ok(code) => Ok(code),
        Err(e) if e.downcast_ref::<io::Error>().is_some_and(is_broken_pipe) => Ok(EXIT_OK),
        Err(e) => Err(e),
    }
}

/// Errors of the output side are kept apart from input errors so a closed pipe ends quietly.
fn out_err(e: io::Error) -> anyhow::Error {
    anyhow::Error::new(e)
}

fn dump_log<W: Write>(p: &mut Printer<W>, path: &PathBuf, skip_bad: bool) -> anyhow::Result<u8> {
    let is_stdin = path.as_os_str() == "-";
    let name = if is_stdin { "<stdin>".to_string() } else { path.display().to_string() };
    let input: Box<dyn BufRead> = if is_stdin {
        Box::new(io::BufReader::with_capacity(1 << 16, io::stdin().lock()))
    } else {
        let f = std::fs::File::open(path).map_err(|e| ExitError::new(EXIT_IO, format!("{name}: {e}")))?;
        Box::new(io::BufReader::with_capacity(1 << 16, f))
    };
    let mut reader = LogReader::new(input, skip_bad);
    p.header().map_err(out_err)?;
    loop {
        match reader.next_frame() {
            Ok(Some(tf)) => {
                // Borrow the reader's line buffer only for this call.
                let orig = reader.last_line();
                p.frame(&tf, Some(orig)).map_err(out_err)?;
            }
            Ok(None) => break,
            Err(ReadError::Io(e)) => return Err(anyhow::Error::new(ExitError::new(EXIT_IO, format!("{name}: {e}")))),
            Err(ReadError::Malformed(e)) => {
                p.finish().map_err(out_err)?;
                return Err(anyhow::Error::new(ExitError::new(EXIT_BAD_INPUT, format!("{name}: {e}"))));
            }
        }
    }
    p.finish().map_err(out_err)?;
    if reader.skipped > 0 {
        eprintln!("hodo-gateway: {name}: skipped {} malformed line(s) of {}", reader.skipped, reader.line_no);
    }
    Ok(EXIT_OK)
}

/// The live source: SocketCAN (Linux).
mod live {
    use super::*;
    use socketcan::{CanAnyFrame, CanFdSocket, EmbeddedFrame, Frame as _, Socket, SocketOptions};
    use std::os::fd::AsRawFd;

    const CAN_EFF_FLAG: u32 = 0x8000_0000;
    const CAN_ERR_MASK: u32 = 0x1FFF_FFFF;

    /// Our frame from a socketcan frame; `None` for one we cannot represent.
    fn convert(f: &CanAnyFrame) -> Option<Frame> {
        use hodo_gateway::frame::{CanId, FdFlags};
        let id_of = |word: u32| if word & CAN_EFF_FLAG != 0 { CanId::extended(word & CAN_ERR_MASK) } else { CanId::standard((word & 0x7FF) as u16) };
        match f {
            CanAnyFrame::Normal(d) => Frame::classic(id_of(d.id_word())?, d.data()).ok(),
            CanAnyFrame::Remote(r) => Frame::remote(id_of(r.id_word())?, r.dlc().min(8) as u8).ok(),
            CanAnyFrame::Error(e) => Frame::error(e.id_word() & CAN_ERR_MASK & !candump::CAN_ERR_FLAG, e.data()).ok(),
            CanAnyFrame::Fd(d) => Frame::fd(id_of(d.id_word())?, d.data(), FdFlags(d.flags().bits() & 0x0F)).ok(),
        }
    }

    pub(super) fn dump_live<W: Write>(p: &mut Printer<W>, iface: &str) -> anyhow::Result<u8> {
        let name = hodo_gateway::frame::IfaceName::new(iface).ok_or_else(|| ExitError::new(super::super::EXIT_USAGE, format!("bad interface name `{iface}`")))?;
        let sock = CanFdSocket::open(iface).map_err(|e| ExitError::new(EXIT_IO, format!("{iface}: {e}")))?;
        let kernel_ts = sock.set_recv_timestamp(true).is_ok();
        sock.set_nonblocking(true).map_err(|e| ExitError::new(EXIT_IO, format!("{iface}: {e}")))?;
        p.header().map_err(out_err)?;
        loop {
            let got = if kernel_ts { sock.read_frame_with_timestamp() } else { sock.read_frame().map(|f| (f, std::time::SystemTime::now())) };
            match got {
                Ok((f, when)) => {
                    let Some(frame) = convert(&f) else { continue };
                    let ns = when.duration_since(std::time::UNIX_EPOCH).map_or(0, |d| d.as_nanos() as u64);
                    let tf = TimedFrame { time: Timestamp(ns), iface: name, frame };
                    p.frame(&tf, None).map_err(out_err)?;
                }
                Err(e) if e.kind() == io::ErrorKind::WouldBlock => {
                    // Nothing pending: show what we have, then wait.
                    p.out.flush().map_err(out_err)?;
                    let mut pfd = libc::pollfd { fd: sock.as_raw_fd(), events: libc::POLLIN, revents: 0 };
                    // SAFETY: one valid pollfd, count 1, infinite timeout.
                    let r = unsafe { libc::poll(&mut pfd, 1, -1) };
                    if r < 0 {
                        let e = io::Error::last_os_error();
                        if e.kind() != io::ErrorKind::Interrupted {
                            return Err(ExitError::new(EXIT_IO, format!("{iface}: {e}")).into());
                        }
                    }
                }
                Err(e) if e.kind() == io::ErrorKind::Interrupted => {}
                Err(e) => {
                    p.finish().map_err(out_err)?;
                    return Err(ExitError::new(EXIT_IO, format!("{iface}: {e}")).into());
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::write_py_float;

    /// Against Python's `repr()` (tests/data/logs/py_float_repr.txt, scripts/gen_dump_fixtures.py).
    #[test]
    fn floats_print_as_python_repr() {
        let path = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/data/logs/py_float_repr.txt");
        let text = std::fs::read_to_string(path).unwrap_or_default();
        let mut n = 0;
        let mut s = String::new();
        for line in text.lines() {
            let (bits, want) = line.split_once(' ').unwrap_or_default();
            let x = f64::from_bits(u64::from_str_radix(bits, 16).unwrap_or_default());
            s.clear();
            assert!(write_py_float(&mut s, x).is_ok());
            assert_eq!(s, want, "bits {bits}");
            n += 1;
        }
        assert!(n > 9000, "fixture read ({n} values)");
    }
}
