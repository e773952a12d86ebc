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
//!
//! # Speed (`scripts/bench_dump.sh`: at least 50× the CPU time of `cantools decode -s`)
//! The log is read in 1 MiB chunks and parsed where it lies ([`LogScanner`]); the id
//! goes through a dense table for standard ids; per message the constant text (` :: Name(`,
//! `, Signal: `, ` unit`) is built once, so a line is a few copies plus the numbers
//! (`dbc::pyfmt`, the crate's one Python number formatter); fields of at most 8 bits (flags,
//! counters, value tables) are looked up in texts rendered at start-up by the same code; the
//! frame is checked and padded once ([`Message::payload`]) for all its signals; output goes
//! into one buffer written to the standard output file descriptor in chunks of about 1 MiB
//! (no `fmt`, no per-line locking or flushing; a live interface flushes whenever no frame is
//! pending). Always-present signals are read through a precomputed [`Field`]; scaled-integer
//! signals with decimal scales print through `pyfmt`'s decimal fast path; constant texts go
//! out as one 32-byte copy and a truncation. Callgrind on the first 100,000 lines of the
//! benchmark log, after the 21 M instructions of start-up (DBC parsing): about 2,130
//! instructions per line (2,780 before the fixed-size copies, fields, decimal path and
//! word-at-a-time timestamps; 5,700 before this design).

use super::{ExitError, EXIT_BAD_INPUT, EXIT_IO, EXIT_OK};
use hodo_can::candump::{format_frame, format_line, push_decimal, LogScanner, ReadError};
use hodo_can::dbc::pyfmt::{PyFloatBuf, PyIntBuf};
use hodo_can::dbc::{ByteOrder, Catalogue, Database, DbcError, Field, FrameReader, Message, PyValue, SignalFilter, SignalId, ValueKind};
use hodo_can::frame::{CanId, Frame, FrameKind, TimedFrame, Timestamp};
use std::io::{self, Write};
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

/// One selected signal with its constant text.
#[derive(Debug)]
struct SelSig {
    id: SignalId,
    /// The signal's field when it is not multiplexed.
    field: Option<Field>,
    /// `, Signal: ` (the first shown signal is written without the `, `).
    label: Box<[u8]>,
    /// ` unit`, or empty (no unit, or `--raw`).
    unit: Box<[u8]>,
    /// What follows a number: ` unit` and the next label (`, Next: `), or ` unit)` at the end.
    after_number: Piece,
    /// What follows a value-table name: the next label, or `)`.
    after_name: Piece,
    /// Fields of at most [`TABLE_BITS`] bits (flags, counters, value tables), not `--raw`: the
    /// whole text (value, unit, what follows) for every possible field value, rendered once at
    /// start-up with the same code as the per-frame path.
    table: Option<Table>,
}

/// Largest field width whose texts are tabulated (2^8 entries).
const TABLE_BITS: u32 = 8;

/// Pre-rendered texts by field value, padded to 16-byte blocks (see [`Piece`]).
#[derive(Debug)]
struct Table {
    blocks: Vec<[u8; 16]>,
    /// Per field value: first block, text length.
    entries: Vec<(u32, u32)>,
}

impl Table {
    fn new(m: &Message, s: SignalId, after_number: &str, after_name: &str) -> Self {
        let mut t = Table { blocks: Vec::new(), entries: Vec::new() };
        let mut text = Vec::new();
        for bits in 0..(1u64 << m.signals[s.0].size) {
            text.clear();
            let after = match m.py_value_of_bits(s, bits, true) {
                Some(v) if push_py_value(&mut text, v) == Wrote::Name => after_name,
                _ => after_number,
            };
            text.extend_from_slice(after.as_bytes());
            let first = t.blocks.len() as u32;
            for c in text.chunks(16) {
                let mut a = [0u8; 16];
                a[..c.len()].copy_from_slice(c);
                t.blocks.push(a);
            }
            t.entries.push((first, text.len() as u32));
        }
        // One zero block after the last text: every text starts at least 32 bytes before the end.
        t.blocks.push([0; 16]);
        t
    }

    #[inline]
    fn push_to(&self, bits: u64, out: &mut Vec<u8>) {
        let Some(&(first, len)) = self.entries.get(bits as usize) else { return };
        let flat = self.blocks.as_flattened();
        push_padded(out, flat.get(16 * first as usize..).unwrap_or_default(), len as usize);
    }
}

/// Append the first `len` bytes of `padded` (`len` rounded up to 16, and at least 32, bytes
/// are there): one 32-byte copy, 16-byte copies for longer texts, then a truncation. Cheaper
/// for the short texts of a line than a `memcpy` call of a variable length.
#[inline(always)]
fn push_padded(out: &mut Vec<u8>, padded: &[u8], len: usize) {
    let end = out.len() + len;
    let Some(Ok(head)) = padded.get(..32).map(<&[u8; 32]>::try_from) else {
        out.extend_from_slice(padded.get(..len).unwrap_or(padded));
        return;
    };
    out.extend_from_slice(head);
    if len > 32 {
        for b in padded.get(32..len.next_multiple_of(16)).unwrap_or_default().chunks_exact(16) {
            if let Ok(b) = <&[u8; 16]>::try_from(b) {
                out.extend_from_slice(b);
            }
        }
    }
    out.truncate(end);
}

/// A constant piece of output text stored in 16-byte blocks (zero-padded), appended with
/// fixed-size copies and a truncation: for the short pieces of a line cheaper than a `memcpy`
/// call of a variable length.
#[derive(Debug)]
struct Piece {
    blocks: Box<[[u8; 16]]>,
    len: usize,
}

impl Piece {
    fn new(text: &str) -> Self {
        let b = text.as_bytes();
        let mut blocks: Vec<[u8; 16]> = b
            .chunks(16)
            .map(|c| {
                let mut a = [0u8; 16];
                a[..c.len()].copy_from_slice(c);
                a
            })
            .collect();
        // At least 32 bytes for `push_padded`.
        while blocks.len() < 2 {
            blocks.push([0; 16]);
        }
        Self { blocks: blocks.into(), len: b.len() }
    }

    #[inline]
    fn push_to(&self, out: &mut Vec<u8>) {
        push_padded(out, self.blocks.as_flattened(), self.len);
    }
}

/// Selected signals of one message with their output pieces precomputed (fewer, larger copies
/// per frame).
#[derive(Debug)]
struct Sel {
    /// The signals, in cantools' display order.
    sigs: Vec<SelSig>,
    /// ` :: Message(`.
    head: Box<[u8]>,
    /// ` :: Message(First: `: the head and the first label.
    open: Piece,
    /// No selected signal is multiplexed: all are always present, so the text between two
    /// values is constant (`open`, `after_number` / `after_name`).
    fixed: bool,
}

/// What [`write_value`] wrote.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Wrote {
    /// Nothing: the signal is absent (multiplexing).
    Absent,
    /// A number (a unit may follow).
    Number,
    /// A value-table name (no unit).
    Name,
}

/// Id → (database, message), first database first: a dense table for the 2048 standard ids,
/// a sorted list for extended ones.
#[derive(Debug)]
struct IdTable {
    standard: Vec<Option<(u32, u32)>>,
    extended: Vec<(u32, (u32, u32))>,
}

impl IdTable {
    fn new(cat: &Catalogue) -> Self {
        let mut standard = vec![None; 0x800];
        let mut extended: Vec<(u32, (u32, u32))> = Vec::new();
        for (di, d) in cat.databases.iter().enumerate() {
            for (mi, m) in d.messages.iter().enumerate() {
                let at = (di as u32, mi as u32);
                match m.id {
                    CanId::Standard(raw) => {
                        if let Some(slot) = standard.get_mut(usize::from(raw)) {
                            slot.get_or_insert(at);
                        }
                    }
                    CanId::Extended(raw) => {
                        if !extended.iter().any(|&(id, _)| id == raw) {
                            extended.push((raw, at));
                        }
                    }
                }
            }
        }
        extended.sort_by_key(|&(id, _)| id);
        Self { standard, extended }
    }

    #[inline]
    fn get(&self, id: CanId) -> Option<(usize, usize)> {
        let at = match id {
            CanId::Standard(raw) => *self.standard.get(usize::from(raw))?,
            CanId::Extended(raw) => self.extended.binary_search_by_key(&raw, |&(k, _)| k).ok().map(|i| self.extended[i].1),
        };
        at.map(|(d, m)| (d as usize, m as usize))
    }
}

/// The decoding side: catalogue plus per-message display decisions, built once.
#[derive(Debug)]
struct Decoder {
    cat: Catalogue,
    ids: IdTable,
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

/// `fmt::Write` into a byte buffer (for the codec's `fmt_cantools`, multiplexed messages only).
struct VecWriter<'a>(&'a mut Vec<u8>);

impl std::fmt::Write for VecWriter<'_> {
    fn write_str(&mut self, s: &str) -> std::fmt::Result {
        self.0.extend_from_slice(s.as_bytes());
        Ok(())
    }
}

/// Append `v` in decimal.
#[inline]
fn push_int(out: &mut Vec<u8>, v: i128) {
    out.extend_from_slice(PyIntBuf::new().format_bytes(v));
}

/// Append `v` as Python's `repr(float)`.
#[inline]
fn push_float(out: &mut Vec<u8>, v: f64) {
    out.extend_from_slice(PyFloatBuf::new().format(v).as_bytes());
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
                            let label = |s: SignalId| format!(", {}: ", m.signals[s.0].name);
                            let sigs = sel
                                .iter()
                                .enumerate()
                                .map(|(k, &s)| {
                                    let sig = &m.signals[s.0];
                                    let unit = if sig.unit.is_empty() || raw { String::new() } else { format!(" {}", sig.unit) };
                                    let next = sel.get(k + 1).map_or_else(|| ")".to_string(), |&n| label(n));
                                    let after_number = format!("{unit}{next}");
                                    let small = sig.size <= TABLE_BITS && !raw && sig.multiplexed_by.is_none();
                                    SelSig {
                                        id: s,
                                        field: m.field(s),
                                        label: label(s).into_bytes().into(),
                                        table: small.then(|| Table::new(m, s, &after_number, &next)),
                                        after_number: Piece::new(&after_number),
                                        after_name: Piece::new(&next),
                                        unit: unit.into_bytes().into(),
                                    }
                                })
                                .collect();
                            let fixed = sel.iter().all(|s| m.signals[s.0].multiplexed_by.is_none());
                            let open = format!(" :: {}({}: ", m.name, m.signals[sel[0].0].name);
                            Some(Show::Some(Sel { sigs, head: format!(" :: {}(", m.name).into_bytes().into(), open: Piece::new(&open), fixed }))
                        }
                    })
                    .collect()
            })
            .collect();
        let ids = IdTable::new(&cat);
        Self { cat, ids, show, filtered: !filter.is_empty(), raw }
    }

    /// (database index, message index) of the frame's id, first database first.
    #[inline]
    fn lookup(&self, frame: &Frame) -> Option<(usize, usize)> {
        self.ids.get(frame.id())
    }

    /// Append ` :: …` for this frame to `out`. Returns false when the frame is filtered out
    /// (`out` may then hold a partial text: the caller truncates).
    #[inline]
    fn describe(&self, frame: &Frame, out: &mut Vec<u8>) -> bool {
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
            let _ = std::fmt::Write::write_fmt(&mut VecWriter(out), format_args!(" :: Unknown frame id {id} (0x{id:x})"));
            return true;
        };
        let Some(show) = &self.show[di][mi] else { return false };
        let db: &Database = &self.cat.databases[di];
        let m = &db.messages[mi];
        let data_len = if frame.kind() == FrameKind::Remote { 0 } else { frame.len() };
        if data_len != m.len {
            let _ = std::fmt::Write::write_fmt(&mut VecWriter(out), format_args!(" :: Wrong data size: {data_len} instead of {} bytes", m.len));
            return true;
        }
        match show {
            Show::All => {
                out.extend_from_slice(b" ::");
                let _ = db.fmt_cantools(frame, false, &mut VecWriter(out));
            }
            Show::Some(sel) => {
                // A remote request of a zero-length message has no signals to show.
                let Ok(p) = m.reader(frame) else {
                    out.extend_from_slice(&sel.head);
                    out.push(b')');
                    return true;
                };
                if sel.fixed {
                    // Every signal present: value, constant text, value, constant text, ...
                    sel.open.push_to(out);
                    for s in &sel.sigs {
                        let wrote = match (&s.field, self.raw) {
                            // Not multiplexed (so far all of them here): the field read directly.
                            (Some(f), false) => {
                                let bits = p.field_bits(f);
                                if let Some(t) = &s.table {
                                    t.push_to(bits, out);
                                    continue;
                                }
                                match m.py_value_of_bits(s.id, bits, true) {
                                    Some(v) => push_py_value(out, v),
                                    None => Wrote::Absent,
                                }
                            }
                            _ => write_value(m, &p, s.id, self.raw, true, b"", out),
                        };
                        let after = if wrote == Wrote::Name { &s.after_name } else { &s.after_number };
                        after.push_to(out);
                    }
                    return true;
                }
                out.extend_from_slice(&sel.head);
                let mut first = true;
                for s in &sel.sigs {
                    let start = out.len();
                    out.extend_from_slice(if first { &s.label[2..] } else { &s.label });
                    if write_value(m, &p, s.id, self.raw, true, &s.unit, out) == Wrote::Absent {
                        // Absent multiplexed signal: leave it out.
                        out.truncate(start);
                    } else {
                        first = false;
                    }
                }
                out.push(b')');
            }
        }
        true
    }
}

/// Append one signal's value. `with_names`: value-table names and units as cantools prints
/// them (line mode); otherwise plain numbers (CSV). `raw`: the raw integer (IEEE float signals:
/// the stored float). `unit`: what to append after a number (` V`, or empty).
#[inline]
fn write_value(m: &Message, p: &FrameReader<'_>, s: SignalId, raw: bool, with_names: bool, unit: &[u8], out: &mut Vec<u8>) -> Wrote {
    if raw {
        let Some(r) = p.raw(s) else { return Wrote::Absent };
        match m.signals[s.0].kind {
            ValueKind::Integer => push_int(out, i128::from(r)),
            ValueKind::Float32 => push_float(out, f64::from(f32::from_bits(r as u32))),
            ValueKind::Float64 => push_float(out, f64::from_bits(r as u64)),
        }
        return Wrote::Number;
    }
    // The value cantools' decode returns (the codec decides int, float or value-table name).
    let Some(v) = p.py_value(s, with_names) else { return Wrote::Absent };
    let wrote = push_py_value(out, v);
    if wrote == Wrote::Number && !unit.is_empty() {
        out.extend_from_slice(unit);
    }
    wrote
}

/// Append a decoded value as Python's `str()` prints it.
#[inline(always)]
fn push_py_value(out: &mut Vec<u8>, v: PyValue<'_>) -> Wrote {
    match v {
        PyValue::Choice(name) => {
            out.extend_from_slice(name.as_bytes());
            return Wrote::Name;
        }
        PyValue::Int(v) => push_int(out, v),
        PyValue::Float(v) => push_float(out, v),
        PyValue::Scaled { value, raw, scale } => out.extend_from_slice(PyFloatBuf::new().format_scaled_bytes(value, raw, scale)),
    }
    Wrote::Number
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

/// Output is written to the sink in chunks of about this size.
const OUT_CHUNK: usize = 1 << 20;

/// Where output goes, and the per-mode state.
struct Printer<W: Write> {
    out: W,
    /// Pending output (written when it reaches [`OUT_CHUNK`], and at the end).
    buf: Vec<u8>,
    dec: Decoder,
    mode: TimeMode,
    first: Option<Timestamp>,
    prev: Option<Timestamp>,
    /// Scratch for the decoded text in the relative-time modes.
    text: Vec<u8>,
    csv: Option<Csv>,
}

/// CSV state: the columns, the held values, the pending row's timestamp.
struct Csv {
    /// `col[db][msg]` → (signal, column) pairs.
    cols: Vec<Vec<Vec<(SignalId, usize)>>>,
    values: Vec<Vec<u8>>,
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
                        Some(Show::Some(s)) => s.sigs.iter().map(|s| s.id).collect(),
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
            Csv { cols, values: vec![Vec::new(); n], row_time: None, last_row_time: None, dirty: false }
        });
        Self { out, buf: Vec::with_capacity(OUT_CHUNK + 64 * 1024), dec, mode, first: None, prev: None, text: Vec::with_capacity(1024), csv }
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
        self.buf.extend_from_slice(h.as_bytes());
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

    /// Relative time of `t` in this mode (nanoseconds), updating first/prev.
    #[inline]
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
    #[inline]
    fn frame(&mut self, tf: &TimedFrame, original: Option<&[u8]>) -> io::Result<()> {
        // `-t z` counts from the first frame of the source, shown or not (as candump).
        self.first.get_or_insert(tf.time);
        if self.csv.is_some() {
            return self.csv_frame(tf);
        }
        if let (TimeMode::Absolute, Some(orig)) = (self.mode, original) {
            // The common case: the line as read, then the text, straight into the output.
            let start = self.buf.len();
            self.buf.extend_from_slice(orig);
            if !self.dec.describe(&tf.frame, &mut self.buf) {
                self.buf.truncate(start);
                return Ok(());
            }
            self.prev = Some(tf.time);
            self.buf.push(b'\n');
            return self.maybe_write();
        }
        self.text.clear();
        if !self.dec.describe(&tf.frame, &mut self.text) {
            return Ok(());
        }
        let rel = self.relative(tf.time);
        let line = &mut self.buf;
        match (self.mode, original) {
            (TimeMode::Absolute, _) => format_line(line, tf),
            (_, Some(orig)) => {
                push_relative(line, rel);
                let after = orig.iter().position(|&c| c == b')').map_or(&orig[..0], |p| &orig[p + 1..]);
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
        let Some((di, mi)) = self.dec.lookup(&tf.frame) else { return Ok(()) };
        let Some(csv) = self.csv.as_mut() else { return Ok(()) };
        let cols = &csv.cols[di][mi];
        if cols.is_empty() || tf.frame.kind() != FrameKind::Data {
            return Ok(());
        }
        let m = &self.dec.cat.databases[di].messages[mi];
        // A data frame (checked above) of exactly the message's length: `reader` accepts it.
        if tf.frame.len() != m.len {
            return Ok(());
        }
        if csv.row_time.is_some_and(|t| t != tf.time) && csv.dirty {
            self.flush_row()?;
        }
        let m = &self.dec.cat.databases[di].messages[mi];
        let Ok(p) = m.reader(&tf.frame) else { return Ok(()) };
        let Some(csv) = self.csv.as_mut() else { return Ok(()) };
        csv.row_time = Some(tf.time);
        for &(s, c) in &csv.cols[di][mi] {
            let v = &mut csv.values[c];
            v.clear();
            let _ = write_value(m, &p, s, self.dec.raw, false, b"", v);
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
        let line = &mut self.buf;
        push_seconds(line, ns);
        for v in &csv.values {
            line.push(b',');
            line.extend_from_slice(v);
        }
        line.push(b'\n');
        csv.dirty = false;
        self.maybe_write()
    }

    /// Write out everything pending (a live interface calls this whenever it would wait).
    fn flush(&mut self) -> io::Result<()> {
        self.write_pending()?;
        self.out.flush()
    }

    fn finish(&mut self) -> io::Result<()> {
        if self.csv.as_ref().is_some_and(|c| c.dirty) {
            self.flush_row()?;
        }
        self.flush()
    }
}

fn load_catalogue(paths: &[PathBuf]) -> anyhow::Result<Catalogue> {
    let r = if paths.is_empty() { Catalogue::builtin() } else { Catalogue::load(paths) };
    r.map_err(|e| match e {
        DbcError::Io { .. } => anyhow::Error::new(ExitError::new(EXIT_IO, e.to_string())),
        other => anyhow::Error::new(other),
    })
}

/// The standard output as an unbuffered file (a duplicate of descriptor 1): the printer
/// buffers itself, so `Stdout`'s line buffering and locking would only add copies. Falls back
/// to `Stdout` if the descriptor cannot be duplicated.
fn stdout_sink() -> Box<dyn Write> {
    use std::os::fd::AsFd;
    match io::stdout().as_fd().try_clone_to_owned() {
        Ok(fd) => Box::new(std::fs::File::from(fd)),
        Err(_) => Box::new(io::stdout()),
    }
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
    let mut p = Printer::new(stdout_sink(), dec, mode, args.csv);
    // A closed output pipe (`dump … | head`) comes back as an `io::Error` of kind BrokenPipe;
    // `main` ends quietly with 0 on it, as for every subcommand.
    match (&args.log, &args.iface) {
        (Some(path), _) => dump_log(&mut p, path, args.skip_bad),
        (None, Some(iface)) => live::dump_live(&mut p, iface),
        (None, None) => Err(anyhow::Error::new(ExitError::new(super::EXIT_USAGE, "give an interface or --log FILE"))),
    }
}

/// Errors of the output side are kept apart from input errors so a closed pipe ends quietly.
fn out_err(e: io::Error) -> anyhow::Error {
    anyhow::Error::new(e)
}

fn dump_log<W: Write>(p: &mut Printer<W>, path: &PathBuf, skip_bad: bool) -> anyhow::Result<u8> {
    let is_stdin = path.as_os_str() == "-";
    let name = if is_stdin { "<stdin>".to_string() } else { path.display().to_string() };
    let input: Box<dyn io::Read> = if is_stdin {
        Box::new(io::stdin().lock())
    } else {
        Box::new(std::fs::File::open(path).map_err(|e| ExitError::new(EXIT_IO, format!("{name}: {e}")))?)
    };
    let mut reader = LogScanner::new(input, skip_bad);
    p.header().map_err(out_err)?;
    loop {
        match reader.next_frame() {
            Ok(Some((tf, orig))) => p.frame(&tf, Some(orig)).map_err(out_err)?,
            Ok(None) => break,
            Err(ReadError::Io(e)) => {
                p.finish().map_err(out_err)?;
                return Err(anyhow::Error::new(ExitError::new(EXIT_IO, format!("{name}: {e}"))));
            }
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
mod live;
