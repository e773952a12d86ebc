//! Decoded frames as `cantools decode --single-line` prints them, byte for byte (checked
//! against cantools 45 by `tests/integration/dbc_cantools.rs` and `tests/integration/cli_dump.rs`).
//!
//! cantools' `Message.decode` returns, per signal, a Python `int` (integer signal with
//! integral scale and offset), a `float`, or a value-table name ([`PyValue`]); the command
//! line prints `str()` of each ([`crate::pyfmt`]). Which of these a signal gives is decided
//! once per signal from the codec's public attributes ([`SignalFormat`]); [`Renderer`] holds
//! them for every message of a catalogue or database.
//!
//! ```
//! use hodo_can::dbc::Database;
//! use hodo_inspect::cantools::Renderer;
//! let dbs = Database::builtin().unwrap();
//! let est = dbs[1].message_by_name("Joint1_Estimates").unwrap();
//! let mut e = est.encoder();
//! e.set(est.signal("HodoAccel").unwrap(), -1.5).unwrap();
//! let mut line = String::new();
//! Renderer::for_database(&dbs[1]).fmt_cantools(&e.frame(), false, &mut line).unwrap();
//! assert!(line.starts_with(" Joint1_Estimates(HodoAccelRaw: 0.0 rad/s^2, HodoAccel: -1.5 rad/s^2,"));
//! ```

use crate::pyfmt::{self, DecimalScale, PyFloatBuf};
use core::fmt::{self, Write};
use hodo_can::dbc::{
    Catalogue, Database, DecodeError, FrameReader, Message, Signal, SignalId, ValueKind,
};
use hodo_can::frame::{Frame, FrameKind};

/// A decoded signal value as cantools' `Message.decode` returns it; Python's `str()` of it is
/// what `cantools decode` prints ([`pyfmt`] formats the numbers).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum PyValue<'a> {
    /// A value-table entry's name (printed without unit).
    Choice(&'a str),
    /// A Python `int`: integer signal with integral factor and offset.
    Int(i128),
    /// A Python `float`.
    Float(f64),
    /// A Python `float`, `value`, of an integer signal with a decimal scale: also the raw
    /// value, so that [`PyFloatBuf::format_scaled`] can print it without the shortest-digits
    /// search (same text as [`PyValue::Float`] of `value`).
    Scaled {
        /// The physical value (`raw · factor + offset` in `f64`).
        value: f64,
        /// The raw field value.
        raw: i64,
        /// The signal's scale and offset as decimals.
        scale: &'a DecimalScale,
    },
}

impl PyValue<'_> {
    /// Write `str()` of the value.
    pub fn write(&self, w: &mut impl Write) -> fmt::Result {
        match *self {
            PyValue::Choice(name) => w.write_str(name),
            PyValue::Int(v) => pyfmt::write_py_int(w, v),
            PyValue::Float(x) => pyfmt::write_py_float(w, x),
            PyValue::Scaled { value, raw, scale } => {
                w.write_str(PyFloatBuf::new().format_scaled(value, raw, scale))
            }
        }
    }
}

/// How cantools' `decode` types the values of one signal, decided once from the codec's
/// [`Signal`]: a Python `int` when the signal is an integer with integral factor and offset
/// (`raw · factor + offset` exactly), else a `float` (with the decimal fast path of
/// [`pyfmt`] when factor and offset are short decimals and raw values fit `i64`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct SignalFormat {
    /// Decoded to a Python `int`.
    py_int: bool,
    /// factor == 1 and offset == 0: the value is the raw value.
    identity: bool,
    /// Integer signals decoded to a `float` whose scale and offset are short decimals.
    decimal: Option<DecimalScale>,
}

impl SignalFormat {
    /// The format of signal `s`.
    pub fn new(s: &Signal) -> Self {
        let integer = s.kind == ValueKind::Integer;
        let py_int = integer
            && s.factor.fract() == 0.0
            && s.offset.fract() == 0.0
            && s.factor.abs() < 9e18
            && s.offset.abs() < 9e18;
        // Raw values of the field fit `i64` (signed, or at most 63 bits unsigned).
        let decimal = if integer && !py_int && (s.signed || s.size <= 63) {
            DecimalScale::new(s.factor, s.offset)
        } else {
            None
        };
        Self {
            py_int,
            identity: s.factor == 1.0 && s.offset == 0.0,
            decimal,
        }
    }

    /// What cantools' `decode` returns for signal `s` (the signal this format was made for)
    /// holding field bits `bits` ([`FrameReader::bits`], [`FrameReader::field_bits`]): with
    /// `choices`, the value-table name of `int(raw)` (the raw value before scaling; Python's
    /// `int()` truncates a float) when there is one; else an `int` or a `float` (see
    /// [`SignalFormat`]).
    #[inline(always)]
    pub fn value<'s>(&'s self, s: &'s Signal, bits: u64, choices: bool) -> PyValue<'s> {
        if choices && !s.choices.is_empty() {
            let key = match s.kind {
                ValueKind::Integer => Some(s.raw_from_bits(bits)),
                kind => {
                    let x = if kind == ValueKind::Float32 {
                        f64::from(f32::from_bits(bits as u32))
                    } else {
                        f64::from_bits(bits)
                    };
                    (x.is_finite() && x.abs() < 9.2e18).then(|| x.trunc() as i64)
                }
            };
            if let Some(name) = key.and_then(|k| s.choice_name(k)) {
                return PyValue::Choice(name);
            }
        }
        if self.py_int {
            let raw = s.raw_from_bits(bits);
            // Unsigned fields: the bits as stored (a 64-bit field may not fit `i64`).
            let r = if s.signed {
                i128::from(raw)
            } else {
                i128::from(raw as u64)
            };
            PyValue::Int(if self.identity {
                r
            } else {
                r.saturating_mul(s.factor as i128)
                    .saturating_add(s.offset as i128)
            })
        } else if let Some(scale) = &self.decimal {
            PyValue::Scaled {
                value: s.physical_from_bits(bits),
                raw: s.raw_from_bits(bits),
                scale,
            }
        } else {
            PyValue::Float(s.physical_from_bits(bits))
        }
    }
}

/// Error formatting a decoded frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum FormatError {
    /// The frame could not be decoded.
    #[error(transparent)]
    Decode(#[from] DecodeError),
    /// The writer failed.
    #[error("formatter error")]
    Fmt(#[from] fmt::Error),
}

/// One message with the formats of its signals.
#[derive(Debug, Clone)]
pub struct MessageFormat<'a> {
    message: &'a Message,
    /// By signal index.
    signals: Vec<SignalFormat>,
}

impl<'a> MessageFormat<'a> {
    /// The formats of `m`'s signals.
    pub fn new(m: &'a Message) -> Self {
        Self {
            message: m,
            signals: m.signals.iter().map(SignalFormat::new).collect(),
        }
    }

    /// The message.
    pub fn message(&self) -> &'a Message {
        self.message
    }

    /// The format of one signal; `None` for a signal id not of this message.
    #[inline]
    pub fn signal(&self, sig: SignalId) -> Option<&SignalFormat> {
        self.signals.get(sig.index())
    }

    /// What cantools' `decode` gives signal `sig` of a frame read by `r` (a reader of this
    /// message); `None` when the signal is absent (multiplexing) or not of this message.
    #[inline]
    pub fn value(&self, r: &FrameReader<'_>, sig: SignalId, choices: bool) -> Option<PyValue<'_>> {
        let bits = r.bits(sig)?;
        self.value_of_bits(sig, bits, choices)
    }

    /// What cantools' `decode` gives signal `sig` holding field bits `bits` (only the
    /// signal's `size` low bits are used), for callers that tabulate the text of small
    /// fields once. `None` for a signal id not of this message.
    #[inline]
    pub fn value_of_bits(&self, sig: SignalId, bits: u64, choices: bool) -> Option<PyValue<'_>> {
        let s = self.message.signal_by_id(sig)?;
        Some(self.signals.get(sig.index())?.value(s, bits, choices))
    }

    /// [`Renderer::fmt_cantools`] for a frame of this message (its id is not compared).
    pub fn fmt_cantools(&self, frame: &Frame, raw: bool, w: &mut impl Write) -> fmt::Result {
        if frame.kind() == FrameKind::Error || frame.raw_dlc().is_some() {
            return Ok(());
        }
        let m = self.message;
        let data_len = if frame.kind() == FrameKind::Remote {
            0
        } else {
            frame.len()
        };
        if data_len != m.len {
            return write!(w, " Wrong data size: {data_len} instead of {} bytes", m.len);
        }
        if frame.kind() == FrameKind::Remote {
            // A zero-length message: cantools decodes the empty payload.
            return write!(w, " {}()", m.name);
        }
        if let Some((expected, got)) = m.invalid_multiplexer_with(frame, !raw) {
            // cantools: "expected multiplexer id 0, 1 or 2, but got 5" (sorted page values).
            w.write_str(" expected multiplexer id ")?;
            let count = m.multiplexer_values(expected).count();
            for (i, v) in m.multiplexer_values(expected).enumerate() {
                if i > 0 {
                    w.write_str(if i + 1 == count { " or " } else { ", " })?;
                }
                write!(w, "{v}")?;
            }
            return write!(w, ", but got {got}");
        }
        w.write_char(' ')?;
        self.fmt_decoded(frame, raw, w).map_err(|_| fmt::Error)
    }

    /// Write `Name(sig: value unit, ...)` as cantools' single-line format prints the decoded
    /// message: signals in cantools' order ([`Message::display_order`]), absent multiplexed
    /// signals left out, numbers as Python's `str()`, value-table names instead of numbers
    /// (and without unit) unless `raw`. A frame longer than the message is decoded from its
    /// declared bytes.
    pub fn fmt_decoded(
        &self,
        frame: &Frame,
        raw: bool,
        w: &mut impl Write,
    ) -> Result<(), FormatError> {
        let m = self.message;
        let r = m.reader(frame)?;
        w.write_str(&m.name)?;
        w.write_char('(')?;
        let mut first = true;
        for &sig in m.display_order() {
            let (Some(s), Some(f), Some(bits)) = (
                m.signal_by_id(sig),
                self.signal(sig),
                r.bits_with(sig, !raw),
            ) else {
                continue;
            };
            if !first {
                w.write_str(", ")?;
            }
            first = false;
            w.write_str(&s.name)?;
            w.write_str(": ")?;
            let v = f.value(s, bits, !raw);
            v.write(w)?;
            if !matches!(v, PyValue::Choice(_)) && !s.unit.is_empty() {
                w.write_char(' ')?;
                w.write_str(&s.unit)?;
            }
        }
        w.write_char(')')?;
        Ok(())
    }
}

/// The cantools text of frames of one or several databases, with every signal's format
/// precomputed ([`Renderer::new`], [`Renderer::for_database`]).
#[derive(Debug, Clone)]
pub struct Renderer<'a> {
    /// Per database, its messages' formats (by message index).
    databases: Vec<(&'a Database, Vec<MessageFormat<'a>>)>,
}

impl<'a> Renderer<'a> {
    /// For the databases of a catalogue (a frame's id is looked up first database first, as
    /// [`Catalogue::message_by_id`]).
    pub fn new(cat: &'a Catalogue) -> Self {
        Self::of(&cat.databases)
    }

    /// For one database.
    pub fn for_database(db: &'a Database) -> Self {
        Self::of(core::slice::from_ref(db))
    }

    fn of(dbs: &'a [Database]) -> Self {
        Self {
            databases: dbs
                .iter()
                .map(|d| (d, d.messages.iter().map(MessageFormat::new).collect()))
                .collect(),
        }
    }

    /// Message `msg` of database `db` (indices into [`Catalogue::databases`] and
    /// [`Database::messages`]).
    #[inline]
    pub fn message(&self, db: usize, msg: usize) -> Option<&MessageFormat<'a>> {
        self.databases.get(db)?.1.get(msg)
    }

    /// Write what `cantools decode --single-line` prints after `::` for this frame, including
    /// the leading space: ` Name(sig: value unit, ...)`, ` Unknown frame id 513 (0x201)`,
    /// ` Wrong data size: 4 instead of 5 bytes` or ` expected multiplexer id 0, 1 or 2, but got 5`.
    ///
    /// Like the cantools command line (strict mode) a frame longer than the DBC length is a
    /// `Wrong data size` here, although [`Message::decode_signal`] accepts it. `raw = true`
    /// prints value-table entries as numbers (`cantools decode -c`).
    ///
    /// Remote and error frames as the cantools command line treats their candump lines
    /// (checked with cantools 45.1, `tests/data/logs/odd.log`): a remote request counts as 0
    /// data bytes (` Wrong data size: 0 instead of 5 bytes`; ` Unknown frame id …` for an
    /// unknown id). An error frame, or a frame with a raw DLC (`_B`), is a line cantools' log
    /// reader does not parse: it prints the log line alone, and this writes nothing.
    pub fn fmt_cantools(&self, frame: &Frame, raw: bool, w: &mut impl Write) -> fmt::Result {
        if frame.kind() == FrameKind::Error || frame.raw_dlc().is_some() {
            return Ok(());
        }
        let found = self
            .databases
            .iter()
            .find_map(|(d, msgs)| d.message_index_by_id(frame.id()).and_then(|i| msgs.get(i)));
        let Some(mf) = found else {
            let id = frame.id().raw();
            return write!(w, " Unknown frame id {id} (0x{id:x})");
        };
        mf.fmt_cantools(frame, raw, w)
    }
}
