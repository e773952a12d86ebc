//! The one DBC codec: parse DBC text once (with `can-dbc`) into precomputed per-signal layouts,
//! then decode and encode frames with no heap allocation.
//!
//! API CONTRACT (stubs; the foundation issue fills the bodies — keep these signatures):
//! - [`Database::parse`] / [`Database::load`] / [`Database::builtin`] build a database once.
//! - [`Database::message_by_id`] / [`Database::message_by_name`] find a [`Message`].
//! - [`Message::signal`] resolves a signal name to a [`SignalId`] once at start-up; the hot path
//!   then calls [`Message::decode_signal`] / [`MessageEncoder::set`] by id.

pub mod crc;

use crate::frame::{CanId, Frame};
use std::path::Path;

/// The project's DBC files, embedded at build time so the binary needs no files at run time.
pub const BUILTIN_DBC: &[(&str, &str)] = &[
    ("dbc/sensors.dbc", include_str!("../../dbc/sensors.dbc")),
    ("dbc/gateway.dbc", include_str!("../../dbc/gateway.dbc")),
    ("dbc/truth.dbc", include_str!("../../dbc/truth.dbc")),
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
    // Layout fields are private to the codec implementation.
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
}

impl Database {
    /// Parse DBC text; `origin` names it in errors.
    pub fn parse(_text: &str, _origin: &str) -> Result<Self, DbcError> {
        todo!("foundation issue")
    }
    /// Read and parse a DBC file.
    pub fn load(_path: &Path) -> Result<Self, DbcError> {
        todo!("foundation issue")
    }
    /// The project's embedded DBC files, in [`BUILTIN_DBC`] order.
    pub fn builtin() -> Result<Vec<Self>, DbcError> {
        BUILTIN_DBC.iter().map(|(name, text)| Self::parse(text, name)).collect()
    }
    /// The message with this id.
    pub fn message_by_id(&self, _id: CanId) -> Option<&Message> {
        todo!("foundation issue")
    }
    /// The message with this name.
    pub fn message_by_name(&self, _name: &str) -> Option<&Message> {
        todo!("foundation issue")
    }
}

impl Message {
    /// Resolve a signal by name (once, at start-up).
    pub fn signal(&self, _name: &str) -> Option<SignalId> {
        todo!("foundation issue")
    }
    /// Decode one signal to its physical value. `Ok(None)` when a multiplexed signal is not
    /// present in this frame. Checks kind (data, not RTR/error) and length first.
    pub fn decode_signal(&self, _frame: &Frame, _sig: SignalId) -> Result<Option<f64>, DecodeError> {
        todo!("foundation issue")
    }
    /// Decode one signal to its raw integer value (float signals: the bits as stored).
    pub fn decode_raw(&self, _frame: &Frame, _sig: SignalId) -> Result<Option<i64>, DecodeError> {
        todo!("foundation issue")
    }
    /// Start encoding a frame of this message (all bytes zero). No allocation.
    pub fn encoder(&self) -> MessageEncoder<'_> {
        todo!("foundation issue")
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
    pub fn set(&mut self, _sig: SignalId, _value: f64) -> Result<&mut Self, EncodeError> {
        todo!("foundation issue")
    }
    /// Set a signal's raw integer value, erroring when it does not fit.
    pub fn set_raw(&mut self, _sig: SignalId, _raw: i64) -> Result<&mut Self, EncodeError> {
        todo!("foundation issue")
    }
    /// The payload so far (message length).
    pub fn payload(&self) -> &[u8] {
        &self.data[..self.message.len]
    }
    /// The finished frame (classic or FD with BRS, as the DBC declares).
    pub fn frame(&self) -> Frame {
        todo!("foundation issue")
    }
}
