//! The one DBC codec: parse DBC text once (with `can-dbc`) into precomputed per-signal layouts,
//! then decode and encode frames with no heap allocation.
//!
//! # API
//! - [`Database::parse`] / [`Database::load`] / [`Database::builtin`] build a database once;
//!   [`Catalogue`] searches several (one per bus) together.
//! - [`Database::message_by_id`] (binary search over a sorted id table) /
//!   [`Database::message_index_by_id`] / [`Database::message_by_name`] find a [`Message`].
//! - [`Message::signal`] resolves a signal name to a [`SignalId`] once at start-up; the hot path
//!   then calls [`Message::decode_signal`] / [`Message::decode_all`] / [`MessageEncoder::set`]
//!   by id; [`Message::reader`] checks a frame once for decoding several of its signals
//!   ([`FrameReader`]). [`Message::fmt_decoded`] and [`Database::fmt_cantools`] print a frame exactly as
//!   `cantools decode --single-line` does (for `dump`); [`SignalFilter`] does the
//!   `Message` / `Message.signal` glob filters.
//!
//! ```
//! use hodo_can::dbc::Database;
//! let dbs = Database::builtin().unwrap();
//! let est = dbs[1].message_by_name("Joint1_Estimates").unwrap();
//! let hodo = est.signal("HodoAccel").unwrap();
//! let mut e = est.encoder();
//! e.set(hodo, -1.5).unwrap();
//! let frame = e.frame();
//! assert_eq!(est.decode_signal(&frame, hodo), Ok(Some(-1.5)));
//! let mut line = String::new();
//! dbs[1].fmt_cantools(&frame, false, &mut line).unwrap();
//! assert!(line.starts_with(" Joint1_Estimates(HodoAccelRaw: 0.0 rad/s^2, HodoAccel: -1.5 rad/s^2,"));
//! ```
//!
//! # Semantics (checked against cantools 45, `tests/dbc_cantools.rs`)
//! - Layouts: Intel and Motorola byte order (DBC start-bit conventions, see `layout`), 1..=64
//!   bits at any bit position, signed (two's complement) or unsigned, IEEE float32/float64 via
//!   `SIG_VALTYPE_`, scale/offset, value tables, simple (`M`/`mN`) and extended
//!   (`SG_MUL_VAL_`, nested `mNM`) multiplexing. A multiplexed signal whose page is not selected
//!   decodes as `Ok(None)`.
//! - Ids: DBC id bit 31 set = 29-bit extended id; `0x301` standard and `0x00000301` extended are
//!   different messages. Frame format from `VFrameFormat` (`StandardCAN_FD`/`ExtendedCAN_FD` =
//!   CAN FD), bit rate switch from `CANFD_BRS` (default on), period from `GenMsgCycleTime`,
//!   bus facts from `DBName`, `BusType`, `Baudrate`, `BaudrateCANFD`.
//! - Decoding: physical = raw · factor + offset in f64 (the raw value itself when factor = 1 and
//!   offset = 0), bit-identical to cantools. Remote and error frames and frames shorter than the
//!   DBC length are typed errors; longer frames decode from the declared bytes.
//! - Encoding rounds like cantools, i.e. Python's `round`: **to nearest, ties to even**
//!   (`2.5 → 2`, `3.5 → 4`) — not ties away from zero. Out of the raw field or of the DBC range
//!   (when min < max, with cantools' tolerance of |factor|·1e-6; value-table entries exempt) is
//!   [`EncodeError::OutOfRange`], never wrapped. Float32 signals round the f64 to the nearest
//!   f32. See [`MessageEncoder::set`].
//! - Load-time checks: syntax errors name the file, line and column; signals beyond the
//!   message, overlapping signals, duplicate ids or names, classic frames over 8 bytes, FD
//!   lengths that are no DLC length, ids that do not fit 11/29 bits are [`DbcError::Invalid`]
//!   naming the message and signal.

#[cfg(feature = "parse")]
mod build;
pub mod catalogue;
pub mod crc;
mod layout;
pub mod pyfmt;

pub use catalogue::{glob_match, Catalogue, SignalFilter};
pub use layout::ByteOrder;

use crate::frame::{CanId, FdFlags, Frame, FrameKind};
use core::fmt;
use layout::{sign_extend, BitLayout};
use std::path::Path;

/// The project's DBC files, embedded at build time so the binary needs no files at run time.
pub const BUILTIN_DBC: &[(&str, &str)] = &[
    ("dbc/sensors.dbc", include_str!("../../../../dbc/sensors.dbc")),
    ("dbc/gateway.dbc", include_str!("../../../../dbc/gateway.dbc")),
    ("dbc/truth.dbc", include_str!("../../../../dbc/truth.dbc")),
];

/// Errors loading a DBC file.
#[derive(Debug, thiserror::Error)]
pub enum DbcError {
    /// Could not read the file.
    #[error("{origin}: {source}")]
    Io {
        /// File path.
        origin: String,
        /// Underlying error.
        #[source]
        source: std::io::Error,
    },
    /// The text is not valid DBC.
    #[error("{origin}: DBC syntax error: {detail}")]
    Syntax {
        /// File path or name.
        origin: String,
        /// What the parser said (with line/column when known).
        detail: String,
    },
    /// The DBC parses but describes something inconsistent (overlapping id, signal past the end …).
    #[error("{origin}: {detail}")]
    Invalid {
        /// File path or name.
        origin: String,
        /// What is wrong, naming the message and signal.
        detail: String,
    },
}

/// Errors decoding a frame. Never a panic.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum DecodeError {
    /// No message in the database has this id.
    #[error("unknown id {0}")]
    UnknownId(CanId),
    /// The frame is shorter than the message's layout needs.
    #[error("wrong length: {got} bytes, message needs {expected}")]
    WrongLength {
        /// Bytes received.
        got: usize,
        /// Bytes the DBC message declares.
        expected: usize,
    },
    /// A remote transmission request carries no data to decode.
    #[error("remote frame")]
    Remote,
    /// An error frame.
    #[error("error frame")]
    ErrorFrame,
}

/// Errors encoding a frame.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum EncodeError {
    /// The physical value is outside what the signal can carry (never wrapped silently).
    #[error("value {value} out of range [{min}, {max}]")]
    OutOfRange {
        /// Given physical value.
        value: f64,
        /// Smallest encodable physical value.
        min: f64,
        /// Largest encodable physical value.
        max: f64,
    },
    /// NaN or infinity for an integer signal.
    #[error("non-finite value for an integer signal")]
    NotFinite,
    /// Signal id does not belong to this message.
    #[error("no such signal")]
    NoSuchSignal,
}

/// Index of a signal within its message, resolved once at start-up.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct SignalId(pub usize);

/// Bus-level facts from the DBC's network attributes.
#[derive(Debug, Clone, PartialEq)]
pub struct BusInfo {
    /// `DBName` attribute.
    pub name: String,
    /// Nominal (arbitration) bitrate in bit/s (`Baudrate`).
    pub bitrate: u32,
    /// CAN FD data-phase bitrate in bit/s (`BaudrateCANFD`), if the bus is FD.
    pub data_bitrate: Option<u32>,
    /// `BusType` attribute (`"CAN"`, `"CAN FD"`; empty when absent).
    pub bus_type: String,
    /// Whether `Baudrate` came from the DBC; when `false`, [`DEFAULT_BITRATE`] was assumed.
    pub bitrate_from_dbc: bool,
}

/// Nominal bitrate assumed when a DBC has no `Baudrate` attribute (bit/s).
pub const DEFAULT_BITRATE: u32 = 500_000;

/// How a signal's raw bits are interpreted (`SIG_VALTYPE_`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ValueKind {
    /// Signed or unsigned integer (the default).
    Integer,
    /// IEEE 754 binary32 (`SIG_VALTYPE_ … : 1`), 32 bits.
    Float32,
    /// IEEE 754 binary64 (`SIG_VALTYPE_ … : 2`), 64 bits.
    Float64,
}

/// When a multiplexed signal is present: its switch's raw value lies in one of `ranges`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct MuxCondition {
    /// The multiplexor (switch) signal.
    pub switch: SignalId,
    /// Inclusive raw-value ranges of the switch for which the signal is present.
    pub ranges: Vec<(u64, u64)>,
}

impl MuxCondition {
    fn contains(&self, v: u64) -> bool {
        self.ranges.iter().any(|&(lo, hi)| lo <= v && v <= hi)
    }
}

/// One signal's precomputed layout.
#[derive(Debug, Clone)]
pub struct Signal {
    /// Signal name.
    pub name: String,
    /// Unit string (may be empty).
    pub unit: String,
    /// Scale.
    pub factor: f64,
    /// Offset.
    pub offset: f64,
    /// DBC minimum (physical).
    pub min: f64,
    /// DBC maximum (physical).
    pub max: f64,
    /// Value table, raw value → name.
    pub choices: Vec<(i64, String)>,
    /// `CM_ SG_` comment, if any.
    pub comment: Option<String>,
    /// Receiving nodes.
    pub receivers: Vec<String>,
    /// DBC start bit (as written in the file).
    pub start_bit: u32,
    /// Width in bits.
    pub size: u32,
    /// Intel or Motorola.
    pub byte_order: ByteOrder,
    /// Signed (`-`) or unsigned (`+`); for float signals as written.
    pub signed: bool,
    /// Integer or IEEE float.
    pub kind: ValueKind,
    /// Whether this signal is a multiplexor (switch), `M` or `mNM`.
    pub is_multiplexor: bool,
    /// When this signal is multiplexed: the switch and its values (`mN` or `SG_MUL_VAL_`).
    pub multiplexed_by: Option<MuxCondition>,
    // Layout fields are private to the codec implementation.
    layout: BitLayout,
    /// factor == 1 and offset == 0: the physical value is the raw value (no arithmetic).
    identity: bool,
    /// cantools decodes this signal to a Python `int` (integer signal, integral scale/offset).
    py_int: bool,
    /// Integer signals decoded to a `float` whose scale and offset are short decimals (raw
    /// values fit `i64`): the formatter's decimal fast path ([`pyfmt::DecimalScale`]).
    decimal: Option<pyfmt::DecimalScale>,
    /// Encodable physical range (DBC range ∩ raw field range), for error reports.
    enc_min: f64,
    enc_max: f64,
    /// Integer signals: smallest raw value and 2^bits (unsigned) / 2^(bits−1) (signed), exact.
    raw_lo: f64,
    raw_hi_excl: f64,
    /// cantools' range check precomputed: `min − |factor|·1e-6` and `max + |factor|·1e-6`
    /// (−∞ / +∞ when the DBC gives no range), see [`Signal::in_dbc_range`].
    range_lo: f64,
    range_hi: f64,
    /// Raw values [`MessageEncoder::set_raw`] accepts (the field's range clamped to `i64`).
    set_raw_min: i64,
    set_raw_max: i64,
}

impl Signal {
    /// Name of the value-table entry for this raw value, if any.
    pub fn choice_name(&self, raw: i64) -> Option<&str> {
        self.choices.iter().find(|(v, _)| *v == raw).map(|(_, n)| n.as_str())
    }

    /// Raw value of a value-table entry by name.
    pub fn choice_value(&self, name: &str) -> Option<i64> {
        self.choices.iter().find(|(_, n)| n == name).map(|(v, _)| *v)
    }

    /// Smallest and largest physical value [`MessageEncoder::set`] accepts.
    pub fn encodable_range(&self) -> (f64, f64) {
        (self.enc_min, self.enc_max)
    }

    /// Physical value of raw bits (as [`BitLayout::extract`] returns them).
    #[inline]
    fn physical(&self, bits: u64) -> f64 {
        let raw = match self.kind {
            ValueKind::Integer => {
                if self.signed {
                    sign_extend(bits, self.layout.size) as f64
                } else {
                    bits as f64
                }
            }
            ValueKind::Float32 => f64::from(f32::from_bits(bits as u32)),
            ValueKind::Float64 => f64::from_bits(bits),
        };
        if self.identity {
            raw
        } else {
            raw * self.factor + self.offset
        }
    }

    #[inline]
    fn raw_i64(&self, bits: u64) -> i64 {
        match self.kind {
            ValueKind::Integer if self.signed => sign_extend(bits, self.layout.size),
            _ => bits as i64,
        }
    }

    /// Raw bits → bits to store, checking the raw field range.
    #[inline]
    fn check_raw(&self, raw: i64) -> Result<u64, EncodeError> {
        if raw < self.set_raw_min || raw > self.set_raw_max {
            return Err(self.raw_out_of_range(raw));
        }
        // `mask` has `size` low bits set (all 64 for a 64-bit field).
        Ok((raw as u64) & self.layout.mask)
    }

    /// The error of a raw value outside the field (cold path of [`Signal::check_raw`]).
    #[cold]
    #[inline(never)]
    fn raw_out_of_range(&self, raw: i64) -> EncodeError {
        let size = u32::from(self.layout.size);
        let (lo, hi): (i128, i128) = match self.kind {
            ValueKind::Integer if self.signed => (-(1i128 << (size - 1)), (1i128 << (size - 1)) - 1),
            ValueKind::Integer => (0, (1i128 << size) - 1),
            ValueKind::Float32 => (0, u32::MAX as i128),
            ValueKind::Float64 => (i64::MIN as i128, i64::MAX as i128),
        };
        EncodeError::OutOfRange { value: raw as f64, min: lo as f64, max: hi as f64 }
    }

    /// The error of a physical value that cannot be encoded (cold path).
    #[cold]
    #[inline(never)]
    fn out_of_range(&self, value: f64) -> EncodeError {
        EncodeError::OutOfRange { value, min: self.enc_min, max: self.enc_max }
    }

    /// Physical value → bits to store (cantools' rounding and range rules; see [`MessageEncoder::set`]).
    #[inline]
    fn encode_value(&self, value: f64) -> Result<u64, EncodeError> {
        match self.kind {
            // The gateway's output signals: keep this path short.
            ValueKind::Float32 => {
                if !self.in_dbc_range(value) {
                    return Err(self.out_of_range(value));
                }
                let raw = if self.identity { value } else { (value - self.offset) / self.factor };
                let f = raw as f32;
                if f.is_infinite() && raw.is_finite() {
                    return Err(self.out_of_range(value));
                }
                Ok(u64::from(f.to_bits()))
            }
            ValueKind::Float64 => {
                if !self.in_dbc_range(value) {
                    return Err(self.out_of_range(value));
                }
                Ok(if self.identity { value } else { (value - self.offset) / self.factor }.to_bits())
            }
            ValueKind::Integer => self.encode_integer(value),
        }
    }

    fn encode_integer(&self, value: f64) -> Result<u64, EncodeError> {
        if !value.is_finite() {
            return Err(EncodeError::NotFinite);
        }
        let raw = if self.identity { value } else { (value - self.offset) / self.factor };
        if !raw.is_finite() {
            return Err(self.out_of_range(value));
        }
        let raw = raw.round_ties_even();
        let in_table = !self.choices.is_empty() && raw.abs() < 9.2e18 && self.choice_name(raw as i64).is_some();
        if !in_table && !self.in_dbc_range(value) {
            return Err(self.out_of_range(value));
        }
        if raw < self.raw_lo || raw >= self.raw_hi_excl {
            return Err(self.out_of_range(value));
        }
        Ok(if self.signed { (raw as i64 as u64) & self.layout.mask } else { raw as u64 })
    }

    /// cantools' range check: `value < min − |factor|·1e-6` or `value > max + |factor|·1e-6`
    /// is out of range (NaN passes, as in cantools). The bounds are precomputed at load time
    /// with the same f64 operations (±∞ when the DBC has no range, min ≥ max).
    #[inline]
    fn in_dbc_range(&self, value: f64) -> bool {
        !(value < self.range_lo || value > self.range_hi)
    }

    /// What cantools' `decode` returns for these raw bits: with `choices`, the value-table name
    /// of `int(raw)` (the raw value before scaling; Python's `int()` truncates a float) when
    /// there is one; else an `int` for integer signals with integral factor and offset
    /// (`raw · factor + offset` exactly), else a `float` (see [`Message::decode_signal`]).
    #[inline(always)]
    fn py_value(&self, bits: u64, choices: bool) -> PyValue<'_> {
        if choices && !self.choices.is_empty() {
            let key = match self.kind {
                ValueKind::Integer => Some(self.raw_i64(bits)),
                _ => {
                    let x = self.physical_raw_float(bits);
                    if x.is_finite() && x.abs() < 9.2e18 {
                        Some(x.trunc() as i64)
                    } else {
                        None
                    }
                }
            };
            if let Some(name) = key.and_then(|k| self.choice_name(k)) {
                return PyValue::Choice(name);
            }
        }
        if self.py_int {
            let r: i128 = if self.signed { sign_extend(bits, self.layout.size) as i128 } else { bits as i128 };
            PyValue::Int(if self.identity { r } else { r.saturating_mul(self.factor as i128).saturating_add(self.offset as i128) })
        } else if let Some(scale) = &self.decimal {
            PyValue::Scaled { value: self.physical(bits), raw: self.raw_i64(bits), scale }
        } else {
            PyValue::Float(self.physical(bits))
        }
    }

    /// Write the decoded value as `str()` of cantools' decoded value, plus ` unit` for numbers.
    fn fmt_value(&self, bits: u64, raw: bool, w: &mut impl fmt::Write) -> fmt::Result {
        match self.py_value(bits, !raw) {
            PyValue::Choice(name) => return w.write_str(name),
            PyValue::Int(v) => pyfmt::write_py_int(w, v)?,
            PyValue::Float(x) => pyfmt::write_py_float(w, x)?,
            PyValue::Scaled { value, raw, scale } => w.write_str(pyfmt::PyFloatBuf::new().format_scaled(value, raw, scale))?,
        }
        if !self.unit.is_empty() {
            w.write_char(' ')?;
            w.write_str(&self.unit)?;
        }
        Ok(())
    }

    fn physical_raw_float(&self, bits: u64) -> f64 {
        match self.kind {
            ValueKind::Float32 => f64::from(f32::from_bits(bits as u32)),
            ValueKind::Float64 => f64::from_bits(bits),
            ValueKind::Integer => self.raw_i64(bits) as f64,
        }
    }
}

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
    /// value, so that [`pyfmt::PyFloatBuf::format_scaled`] can print it without the
    /// shortest-digits search (same text as [`PyValue::Float`] of `value`).
    Scaled {
        /// The physical value (`raw · factor + offset` in `f64`).
        value: f64,
        /// The raw field value.
        raw: i64,
        /// The signal's scale and offset as decimals.
        scale: &'a pyfmt::DecimalScale,
    },
}

/// One message: its id, length, signals and their layouts.
#[derive(Debug, Clone)]
pub struct Message {
    /// Message name.
    pub name: String,
    /// Identifier (standard and extended kept apart).
    pub id: CanId,
    /// Declared payload length in bytes.
    pub len: usize,
    /// Whether the DBC declares it a CAN FD frame (`VFrameFormat`).
    pub fd: bool,
    /// `GenMsgCycleTime` in ms, if set.
    pub period_ms: Option<u32>,
    /// Transmitting node.
    pub sender: String,
    /// Signals in DBC order.
    pub signals: Vec<Signal>,
    /// CAN FD bit-rate switch (`CANFD_BRS`, default on); always `false` for classic frames.
    pub brs: bool,
    /// `CM_ BO_` comment, if any.
    pub comment: Option<String>,
    /// Signal indices in the order cantools prints them (sorted by start bit, stable).
    display_order: Vec<usize>,
    /// A valid frame of this message (zero payload), the never-taken fallback of `frame()`.
    template: Frame,
}

/// A parsed DBC file.
#[derive(Debug, Clone)]
pub struct Database {
    /// Where it came from (path or builtin name), for error messages.
    pub origin: String,
    /// Bus facts.
    pub bus: BusInfo,
    /// Messages in DBC order.
    pub messages: Vec<Message>,
    /// (id, index into `messages`), sorted by id: the id → message lookup.
    by_id: Vec<(CanId, usize)>,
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

impl Database {
    /// Parse DBC text; `origin` names it in errors.
    #[cfg(feature = "parse")]
    pub fn parse(text: &str, origin: &str) -> Result<Self, DbcError> {
        build::build(text, origin)
    }
    /// Read and parse a DBC file.
    #[cfg(feature = "parse")]
    pub fn load(path: &Path) -> Result<Self, DbcError> {
        let origin = path.display().to_string();
        let bytes = std::fs::read(path).map_err(|source| DbcError::Io { origin: origin.clone(), source })?;
        // DBC files are often cp1252; map non-UTF-8 bytes one-to-one (Latin-1) rather than fail.
        let text = match String::from_utf8(bytes) {
            Ok(s) => s,
            Err(e) => e.into_bytes().iter().map(|&b| b as char).collect(),
        };
        Self::parse(&text, &origin)
    }
    /// The project's embedded DBC files, in [`BUILTIN_DBC`] order.
    #[cfg(feature = "parse")]
    pub fn builtin() -> Result<Vec<Self>, DbcError> {
        BUILTIN_DBC.iter().map(|(name, text)| Self::parse(text, name)).collect()
    }
    /// The message with this id.
    pub fn message_by_id(&self, id: CanId) -> Option<&Message> {
        self.message_index_by_id(id).and_then(|i| self.messages.get(i))
    }
    /// Index into [`Database::messages`] of the message with this id (binary search, no allocation).
    pub fn message_index_by_id(&self, id: CanId) -> Option<usize> {
        self.by_id.binary_search_by(|(k, _)| k.cmp(&id)).ok().and_then(|p| self.by_id.get(p)).map(|(_, i)| *i)
    }
    /// The message with this name.
    pub fn message_by_name(&self, name: &str) -> Option<&Message> {
        self.messages.iter().find(|m| m.name == name)
    }
    /// Index into [`Database::messages`] of the message with this name.
    pub fn message_index_by_name(&self, name: &str) -> Option<usize> {
        self.messages.iter().position(|m| m.name == name)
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
    pub fn fmt_cantools(&self, frame: &Frame, raw: bool, w: &mut impl fmt::Write) -> fmt::Result {
        if frame.kind() == FrameKind::Error || frame.raw_dlc().is_some() {
            return Ok(());
        }
        let Some(m) = self.message_by_id(frame.id()) else {
            let id = frame.id().raw();
            return write!(w, " Unknown frame id {id} (0x{id:x})");
        };
        let data_len = if frame.kind() == FrameKind::Remote { 0 } else { frame.len() };
        if data_len != m.len {
            return write!(w, " Wrong data size: {data_len} instead of {} bytes", m.len);
        }
        if frame.kind() == FrameKind::Remote {
            // A zero-length message: cantools decodes the empty payload.
            return write!(w, " {}()", m.name);
        }
        if let Some((expected, got)) = m.bad_multiplexer(frame.data()) {
            // cantools: "expected multiplexer id 0, 1 or 2, but got 5" (sorted page values).
            w.write_str(" expected multiplexer id ")?;
            let count = m.mux_values(expected).count();
            for (i, v) in m.mux_values(expected).enumerate() {
                if i > 0 {
                    w.write_str(if i + 1 == count { " or " } else { ", " })?;
                }
                write!(w, "{v}")?;
            }
            return write!(w, ", but got {got}");
        }
        w.write_char(' ')?;
        match m.fmt_decoded(frame, raw, w) {
            Ok(()) => Ok(()),
            Err(_) => Err(fmt::Error),
        }
    }
}

impl Message {
    /// Resolve a signal by name (once, at start-up).
    pub fn signal(&self, name: &str) -> Option<SignalId> {
        self.signals.iter().position(|s| s.name == name).map(SignalId)
    }

    /// The signal with this id.
    pub fn signal_by_id(&self, sig: SignalId) -> Option<&Signal> {
        self.signals.get(sig.0)
    }

    /// Kind and length checks shared by every decode path. Frames longer than the DBC
    /// length decode from the declared bytes.
    #[inline]
    pub fn check_frame(&self, frame: &Frame) -> Result<(), DecodeError> {
        match frame.kind() {
            FrameKind::Remote => Err(DecodeError::Remote),
            FrameKind::Error => Err(DecodeError::ErrorFrame),
            FrameKind::Data if frame.len() < self.len => Err(DecodeError::WrongLength { got: frame.len(), expected: self.len }),
            FrameKind::Data => Ok(()),
        }
    }

    /// The distinct switch values (ascending) that select some page of multiplexor `switch`.
    /// No allocation: each step finds the next larger value over all ranges.
    fn mux_values(&self, switch: SignalId) -> impl Iterator<Item = u64> + '_ {
        let mut next: Option<u64> = Some(0);
        core::iter::from_fn(move || {
            let from = next?;
            let v = self
                .signals
                .iter()
                .filter_map(|s| s.multiplexed_by.as_ref())
                .filter(|c| c.switch == switch)
                .flat_map(|c| c.ranges.iter())
                .filter(|&&(_, hi)| hi >= from)
                .map(|&(lo, _)| lo.max(from))
                .min();
            next = v.and_then(|x| x.checked_add(1));
            v
        })
    }

    /// Whether signal `sig` is present in this payload (its multiplexor chain selects it).
    fn present(&self, data: &[u8], sig: usize) -> bool {
        let mut cur = sig;
        // Chains are acyclic (checked at load); the bound is belt and braces.
        for _ in 0..=self.signals.len() {
            let Some(s) = self.signals.get(cur) else { return false };
            match &s.multiplexed_by {
                None => return true,
                Some(c) => {
                    let Some(sw) = self.signals.get(c.switch.0) else { return false };
                    if !c.contains(sw.layout.extract(data)) {
                        return false;
                    }
                    cur = c.switch.0;
                }
            }
        }
        false
    }

    /// The first multiplexor (in signal order) that is present but whose value selects no
    /// page: (switch, its raw value). cantools refuses to decode such a frame.
    fn bad_multiplexer(&self, data: &[u8]) -> Option<(SignalId, u64)> {
        for (i, s) in self.signals.iter().enumerate() {
            if !s.is_multiplexor || !self.present(data, i) {
                continue;
            }
            let v = s.layout.extract(data);
            let mut any = false;
            let mut ok = false;
            for t in &self.signals {
                if let Some(c) = &t.multiplexed_by {
                    if c.switch.0 == i {
                        any = true;
                        ok |= c.contains(v);
                    }
                }
            }
            if any && !ok {
                return Some((SignalId(i), v));
            }
        }
        None
    }

    /// Decode one signal to its physical value. `Ok(None)` when a multiplexed signal is not
    /// present in this frame. Checks kind (data, not RTR/error) and length first.
    ///
    /// Integer signals: `raw · factor + offset` in f64 (the raw value itself when factor is 1
    /// and offset 0). Float signals: the stored f32/f64 (widened), then the same scaling.
    /// The frame's id is not compared with the message's.
    #[inline]
    pub fn decode_signal(&self, frame: &Frame, sig: SignalId) -> Result<Option<f64>, DecodeError> {
        Ok(self.extract_present(frame, sig)?.map(|(s, bits)| s.physical(bits)))
    }

    /// Decode one signal to its raw integer value (float signals: the bits as stored).
    /// Unsigned 64-bit values above `i64::MAX` come back as their two's-complement bit pattern.
    pub fn decode_raw(&self, frame: &Frame, sig: SignalId) -> Result<Option<i64>, DecodeError> {
        Ok(self.extract_present(frame, sig)?.map(|(s, bits)| s.raw_i64(bits)))
    }

    /// Check the frame, then extract the signal's stored bits; `None` when the signal id is not
    /// this message's or a multiplexed signal is absent from this frame.
    #[inline]
    fn extract_present<'a>(&'a self, frame: &'a Frame, sig: SignalId) -> Result<Option<(&'a Signal, u64)>, DecodeError> {
        Ok(self.reader(frame)?.extract(sig))
    }

    /// What [`FrameReader::py_value`] gives for a field holding `bits` (only the signal's
    /// `size` low bits are used). `None` for a signal id not of this message. For callers that
    /// tabulate the text of small fields once ([`FrameReader::bits`]).
    #[inline]
    pub fn py_value_of_bits(&self, sig: SignalId, bits: u64, choices: bool) -> Option<PyValue<'_>> {
        let s = self.signals.get(sig.0)?;
        Some(s.py_value(bits & s.layout.mask, choices))
    }

    /// The field of a signal that is not multiplexed (always present), for reading it from
    /// many frames of this message with [`FrameReader::field_bits`] without looking the
    /// signal up each time. `None` for a multiplexed signal or a signal id not of this message.
    pub fn field(&self, sig: SignalId) -> Option<Field> {
        let s = self.signals.get(sig.0)?;
        s.multiplexed_by.is_none().then_some(Field { layout: s.layout })
    }

    /// Check a frame once (kind and length, as [`Message::decode_signal`] does) and decode
    /// several of its signals from the returned [`FrameReader`] without checking again.
    #[inline]
    pub fn reader<'a>(&'a self, frame: &'a Frame) -> Result<FrameReader<'a>, DecodeError> {
        self.check_frame(frame)?;
        Ok(FrameReader { message: self, data: frame.padded_data() })
    }
    /// Decode every signal into `out` (index = signal index; extra slots untouched, missing
    /// slots skipped). Absent multiplexed signals are written as NaN. No allocation.
    pub fn decode_all(&self, frame: &Frame, out: &mut [f64]) -> Result<(), DecodeError> {
        self.check_frame(frame)?;
        let data = &frame.padded_data()[..];
        for (i, (s, o)) in self.signals.iter().zip(out.iter_mut()).enumerate() {
            *o = if s.multiplexed_by.is_some() && !self.present(data, i) { f64::NAN } else { s.physical(s.layout.extract(data)) };
        }
        Ok(())
    }

    /// Write `Name(sig: value unit, ...)` as cantools' single-line format prints the decoded
    /// message: signals in cantools' order (by start bit), absent multiplexed signals left out,
    /// numbers as Python's `str()` (ints for integer signals with integral factor and offset,
    /// else `repr(float)`), value-table names instead of numbers (and without unit) unless
    /// `raw`. A frame longer than the message is decoded from its declared bytes.
    pub fn fmt_decoded(&self, frame: &Frame, raw: bool, w: &mut impl fmt::Write) -> Result<(), FormatError> {
        self.check_frame(frame)?;
        let data = &frame.padded_data()[..];
        w.write_str(&self.name)?;
        w.write_char('(')?;
        let mut first = true;
        for &i in &self.display_order {
            let Some(s) = self.signals.get(i) else { continue };
            if s.multiplexed_by.is_some() && !self.present(data, i) {
                continue;
            }
            if !first {
                w.write_str(", ")?;
            }
            first = false;
            w.write_str(&s.name)?;
            w.write_str(": ")?;
            s.fmt_value(s.layout.extract(data), raw, w)?;
        }
        w.write_char(')')?;
        Ok(())
    }

    /// Start encoding a frame of this message (all bytes zero). No allocation.
    pub fn encoder(&self) -> MessageEncoder<'_> {
        MessageEncoder { message: self, data: [0; crate::frame::MAX_DATA_LEN] }
    }
}

/// A frame already checked against its message ([`Message::reader`]: kind and length), so that
/// several signals decode from it without repeating the checks, exactly as
/// [`Message::decode_signal`] / [`Message::decode_raw`] would. Fields are read in place from
/// the frame's zero-padded buffer ([`Frame`] keeps the bytes after its length zero), so the
/// 16-byte window of `layout` applies without a copy.
#[derive(Debug, Clone, Copy)]
pub struct FrameReader<'a> {
    message: &'a Message,
    /// The frame's zero-padded payload buffer (at least the message length is checked).
    data: &'a [u8],
}

impl<'a> FrameReader<'a> {
    /// The signal's stored bits; `None` when the id is not the message's or a multiplexed
    /// signal is absent.
    #[inline]
    fn extract(&self, sig: SignalId) -> Option<(&'a Signal, u64)> {
        let m = self.message;
        let s = m.signals.get(sig.0)?;
        if s.multiplexed_by.is_some() && !m.present(self.data, sig.0) {
            return None;
        }
        Some((s, s.layout.extract(self.data)))
    }

    /// Physical value, as [`Message::decode_signal`].
    #[inline]
    pub fn signal(&self, sig: SignalId) -> Option<f64> {
        self.extract(sig).map(|(s, bits)| s.physical(bits))
    }

    /// Raw value, as [`Message::decode_raw`].
    #[inline]
    pub fn raw(&self, sig: SignalId) -> Option<i64> {
        self.extract(sig).map(|(s, bits)| s.raw_i64(bits))
    }

    /// The value cantools' `decode` gives this signal (value-table names only with
    /// `choices`); what [`Message::fmt_decoded`] prints, before the unit.
    #[inline]
    pub fn py_value(&self, sig: SignalId, choices: bool) -> Option<PyValue<'a>> {
        self.extract(sig).map(|(s, bits)| s.py_value(bits, choices))
    }

    /// The signal's field bits (zero-extended, as stored: `size` low bits); see
    /// [`Message::py_value_of_bits`].
    #[inline]
    pub fn bits(&self, sig: SignalId) -> Option<u64> {
        self.extract(sig).map(|(_, bits)| bits)
    }
}

/// Where one always-present signal lives in its message's frames ([`Message::field`]).
#[derive(Debug, Clone, Copy)]
pub struct Field {
    layout: BitLayout,
}

impl FrameReader<'_> {
    /// The bits of a field of this reader's message ([`Message::field`]), as
    /// [`FrameReader::bits`] gives them. A field of another message reads that message's bit
    /// positions from this frame (no panic).
    #[inline(always)]
    pub fn field_bits(&self, f: &Field) -> u64 {
        f.layout.extract(self.data)
    }
}

/// Builds one frame of a message on the stack.
#[derive(Debug)]
pub struct MessageEncoder<'a> {
    /// The message being encoded.
    pub message: &'a Message,
    /// Payload being built.
    pub data: [u8; crate::frame::MAX_DATA_LEN],
}

impl MessageEncoder<'_> {
    /// Set a signal's physical value: rounds to the nearest raw value, errors when out of range.
    ///
    /// Matches cantools' `Message.encode(..., scaling=True, strict=True)`:
    /// - raw = (value − offset) / factor, rounded to the nearest integer with **ties to even**
    ///   (Python's `round`, which cantools uses; `2.5 → 2`, `3.5 → 4`);
    /// - when the DBC has min < max, a value below `min − |factor|·1e-6` or above
    ///   `max + |factor|·1e-6` is [`EncodeError::OutOfRange`] — unless the rounded raw value is
    ///   a value-table entry (cantools skips the range check then);
    /// - a raw value that does not fit the field is [`EncodeError::OutOfRange`] (never wrapped);
    /// - integer signals reject NaN/∞ ([`EncodeError::NotFinite`]);
    /// - float32 signals: raw rounded to the nearest f32; a finite value beyond the f32 range
    ///   is `OutOfRange` (cantools' C packer would store ∞). NaN is stored as NaN.
    pub fn set(&mut self, sig: SignalId, value: f64) -> Result<&mut Self, EncodeError> {
        let s = self.message.signals.get(sig.0).ok_or(EncodeError::NoSuchSignal)?;
        let bits = s.encode_value(value)?;
        s.layout.insert64(&mut self.data, bits);
        Ok(self)
    }
    /// Set a signal's raw integer value, erroring when it does not fit.
    /// Float signals take their IEEE bit pattern (f32: `0..=u32::MAX`).
    pub fn set_raw(&mut self, sig: SignalId, raw: i64) -> Result<&mut Self, EncodeError> {
        let s = self.message.signals.get(sig.0).ok_or(EncodeError::NoSuchSignal)?;
        let bits = s.check_raw(raw)?;
        s.layout.insert64(&mut self.data, bits);
        Ok(self)
    }
    /// The payload so far (message length).
    pub fn payload(&self) -> &[u8] {
        &self.data[..self.message.len]
    }
    /// Mutable payload (message length), e.g. to compute a CRC over the bytes before it.
    pub fn payload_mut(&mut self) -> &mut [u8] {
        &mut self.data[..self.message.len]
    }
    /// Clear the payload to all zero, to reuse the encoder.
    pub fn clear(&mut self) {
        self.data = [0; crate::frame::MAX_DATA_LEN];
    }
    /// The finished frame (classic or FD with BRS, as the DBC declares).
    pub fn frame(&self) -> Frame {
        let m = self.message;
        let r = if m.fd {
            Frame::fd(m.id, self.payload(), FdFlags(if m.brs { FdFlags::BRS } else { 0 }))
        } else {
            Frame::classic(m.id, self.payload())
        };
        // The length was validated when the DBC was loaded, so the fallback is never taken.
        r.unwrap_or(m.template)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn frame_reader_decodes_as_decode_signal_and_decode_raw() {
        // Every message and signal of the project's DBC files over pseudo-random payloads of
        // the declared length and longer; the reader agrees bit for bit with the per-signal
        // calls, and refuses what they refuse.
        let dbs = Database::builtin().unwrap_or_else(|_| unreachable!());
        let mut x = 0x2545_F491_4F6C_DD1Du64;
        let mut checked = 0;
        for db in &dbs {
            for m in &db.messages {
                for extra in [0usize, 1] {
                    let len = crate::frame::FD_LENGTHS.iter().map(|&l| usize::from(l)).find(|&l| l >= m.len + extra).unwrap_or(m.len);
                    for _ in 0..50 {
                        let data: Vec<u8> = (0..len)
                            .map(|_| {
                                x ^= x << 13;
                                x ^= x >> 7;
                                x ^= x << 17;
                                x as u8
                            })
                            .collect();
                        let frame = if len <= 8 && !m.fd { Frame::classic(m.id, &data) } else { Frame::fd(m.id, &data, FdFlags(0)) };
                        let Ok(frame) = frame else { continue };
                        let r = m.reader(&frame).unwrap_or_else(|e| unreachable!("{e}"));
                        for i in 0..m.signals.len() + 1 {
                            let s = SignalId(i);
                            let a = m.decode_signal(&frame, s).unwrap_or_else(|e| unreachable!("{e}"));
                            assert_eq!(r.signal(s).map(f64::to_bits), a.map(f64::to_bits), "{} {i}", m.name);
                            assert_eq!(r.raw(s), m.decode_raw(&frame, s).unwrap_or_else(|e| unreachable!("{e}")), "{} {i}", m.name);
                            checked += 1;
                        }
                    }
                }
                if m.len > 0 {
                    let short = Frame::fd(m.id, &[0; 0], FdFlags(0)).unwrap_or_else(|_| unreachable!());
                    assert_eq!(m.reader(&short).map(|_| ()), Err(DecodeError::WrongLength { got: 0, expected: m.len }));
                }
            }
        }
        assert!(checked > 1000, "{checked}");
    }
}
