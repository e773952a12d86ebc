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
//!   ([`FrameReader`]). [`Message::display_order`] is cantools' signal order and
//!   [`Message::invalid_multiplexer`] its multiplexer check (for the cantools-compatible
//!   text of `hodo-inspect`); [`SignalFilter`] does the `Message` / `Message.signal` glob
//!   filters.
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
//! ```
//!
//! # Semantics (checked against cantools 45, `tests/integration/dbc_cantools.rs`)
//! - Layouts: Intel and Motorola byte order (DBC start-bit conventions, see `layout`), 1..=64
//!   bits at any bit position, signed (two's complement) or unsigned, IEEE float32/float64 via
//!   `SIG_VALTYPE_`, scale/offset, value tables, simple (`M`/`mN`) and extended
//!   (`SG_MUL_VAL_`, nested `mNM` or `M`) multiplexing read as cantools' loader reads it (see
//!   `docs/dbc.md`). A page is selected by the multiplexer number
//!   ([`Signal::mux_number`]: the signed, scaled value as an integer); the values of the
//!   multiplexor's value table are valid (possibly empty) pages too. A multiplexed signal
//!   whose page is not selected decodes as `Ok(None)`.
//! - Names: the `SystemMessageLongSymbol` / `SystemSignalLongSymbol` attribute when given.
//!   Text: UTF-8 when the file is valid UTF-8, else Windows-1252 ([`DbcEncoding`]).
//! - Ids: DBC id bit 31 set = 29-bit extended id; `0x301` standard and `0x00000301` extended are
//!   different messages. Frame format from `VFrameFormat` (`StandardCAN_FD`/`ExtendedCAN_FD` =
//!   CAN FD; a message over 8 bytes is CAN FD in any case), bit rate switch from `CANFD_BRS`
//!   (default on), period from `GenMsgCycleTime`, bus facts from `DBName`, `BusType`,
//!   `Baudrate`, `BaudrateCANFD`.
//! - Decoding: physical = raw · factor + offset in f64 (the raw value itself when factor = 1 and
//!   offset = 0), bit-identical to cantools. Remote and error frames and frames shorter than the
//!   DBC length are typed errors; longer frames decode from the declared bytes.
//! - Encoding rounds like cantools, i.e. Python's `round`: **to nearest, ties to even**
//!   (`2.5 → 2`, `3.5 → 4`) — not ties away from zero. Out of the raw field or of the DBC range
//!   (when min < max, with cantools' tolerance of |factor|·1e-6; value-table entries exempt) is
//!   [`EncodeError::OutOfRange`], never wrapped. Float32 signals round the f64 to the nearest
//!   f32. See [`MessageEncoder::set`].
//! - Load-time checks: syntax errors name the file, line and column (and the character, when
//!   it is outside ASCII); signals beyond the message, overlapping signals, duplicate ids,
//!   message names or signal names within a message (with their lines), messages over 64
//!   bytes, ids that do not fit 11/29 bits, `SG_MUL_VAL_` naming no multiplexor, multiplexor
//!   cycles are [`DbcError::Invalid`] naming the message and signal. [`Catalogue::load`]
//!   refuses a frame id defined in two of its files, naming both files and lines. A length
//!   between the CAN FD lengths (e.g. 10) loads, as in cantools: no frame has it.

#[cfg(feature = "parse")]
mod build;
pub mod catalogue;
pub mod crc;
mod decode;
mod encode;
mod layout;
#[cfg(feature = "parse")]
mod lines;
mod message;
mod signal;

pub use catalogue::{glob_match, Catalogue, SignalFilter};
pub use decode::{Field, FrameReader};
pub use encode::MessageEncoder;
pub use layout::ByteOrder;
pub use message::{Database, Message};
pub use signal::{MuxCondition, Signal, ValueKind};

use crate::frame::CanId;

/// The project's DBC files, embedded at build time so the binary needs no files at run time.
pub const BUILTIN_DBC: &[(&str, &str)] = &[
    (
        "dbc/sensors.dbc",
        include_str!("../../../../dbc/sensors.dbc"),
    ),
    (
        "dbc/gateway.dbc",
        include_str!("../../../../dbc/gateway.dbc"),
    ),
    ("dbc/truth.dbc", include_str!("../../../../dbc/truth.dbc")),
];

/// How the bytes of a DBC file become text. DBC files carry no encoding; Vector's tools write
/// Windows-1252 (cp1252), newer tools often UTF-8. Names and keywords are ASCII either way:
/// the encoding shows only in units, value-table names and comments.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub enum DbcEncoding {
    /// UTF-8 when the whole file is valid UTF-8, else Windows-1252. A UTF-8 file prints
    /// right, where cantools (always cp1252) prints its non-ASCII characters as mojibake.
    #[default]
    Auto,
    /// Always Windows-1252, as cantools reads DBC files: identical text to cantools also for
    /// UTF-8 files (`°C` written in UTF-8 becomes `Â°C`).
    Cp1252,
}

/// Windows-1252 for 0x80..=0x9F (Latin-1 elsewhere); the five bytes cp1252 leaves undefined
/// decode as U+FFFD, as Python's `cp1252` codec with `errors='replace'` (cantools) does.
const CP1252_HIGH: [char; 32] = [
    '€', '\u{FFFD}', '‚', 'ƒ', '„', '…', '†', '‡', 'ˆ', '‰', 'Š', '‹', 'Œ', '\u{FFFD}', 'Ž',
    '\u{FFFD}', '\u{FFFD}', '‘', '’', '“', '”', '•', '–', '—', '˜', '™', 'š', '›', 'œ', '\u{FFFD}',
    'ž', 'Ÿ',
];

impl DbcEncoding {
    /// The text of a DBC file's bytes.
    pub fn decode(self, bytes: Vec<u8>) -> String {
        let bytes = match self {
            DbcEncoding::Auto => match String::from_utf8(bytes) {
                Ok(s) => return s,
                Err(e) => e.into_bytes(),
            },
            DbcEncoding::Cp1252 => bytes,
        };
        bytes
            .iter()
            .map(|&b| match b {
                0x80..=0x9F => CP1252_HIGH[usize::from(b - 0x80)],
                _ => char::from(b),
            })
            .collect()
    }
}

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

/// Index of a signal within its message, resolved once at start-up. Only the codec makes
/// one: by name ([`Message::signal`], [`Message::signals_by_name`]) or by iterating a
/// message's signals ([`Message::signal_ids`], [`Message::display_order`]). Used with
/// another message than its own it names that message's signal at the same index, or none
/// (decoding then gives `None`, encoding [`EncodeError::NoSuchSignal`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct SignalId(usize);

impl SignalId {
    /// The signal's index in its message's [`Message::signals`].
    #[inline]
    pub const fn index(self) -> usize {
        self.0
    }
}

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
