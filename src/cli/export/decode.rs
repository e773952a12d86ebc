//! The decoded side of `export`: the selected messages and signals of the catalogue, each
//! signal with its type in the output ([`Kind`]), and a frame's typed values ([`Value`]).

use hodo_can::dbc::{Catalogue, FrameReader, Message, Signal, SignalFilter, SignalId, ValueKind};
use hodo_can::frame::{CanId, Frame, FrameKind};
use std::collections::HashMap;

/// How a signal is stored: the type its DBC definition gives its physical values.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Kind {
    /// A flag: 1 bit, unsigned, factor 1, offset 0 (the DBC's `*Valid`, `Error`, `Fault*`
    /// bits; a value table such as `0 "Invalid" 1 "Valid"` names its two states). `true` when
    /// the bit is 1.
    Bool,
    /// An integer with factor 1 and offset 0 (counters, counts, value-table numbers): the raw
    /// value, sign-extended when signed.
    Int,
    /// An IEEE float32 signal with factor 1 and offset 0 (the estimates): the stored float.
    Float32,
    /// Anything else (scaled integers, float64): the physical value `raw · factor + offset`.
    Float64,
}

impl Kind {
    /// The kind of `s`.
    pub fn of(s: &Signal) -> Self {
        let unscaled = s.factor == 1.0 && s.offset == 0.0;
        match s.kind {
            ValueKind::Integer if unscaled && s.size == 1 && !s.signed => Kind::Bool,
            // A 64-bit unsigned field may not fit `i64`: its physical value as a float.
            ValueKind::Integer if unscaled && (s.size < 64 || s.signed) => Kind::Int,
            ValueKind::Float32 if unscaled => Kind::Float32,
            _ => Kind::Float64,
        }
    }
}

/// One decoded value.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Value {
    /// [`Kind::Bool`].
    Bool(bool),
    /// [`Kind::Int`].
    Int(i64),
    /// [`Kind::Float32`].
    F32(f32),
    /// [`Kind::Float64`].
    F64(f64),
}

/// One selected signal of a message.
#[derive(Debug, Clone)]
pub struct Sig<'a> {
    /// Its id in its message.
    pub id: SignalId,
    /// The DBC's signal.
    pub signal: &'a Signal,
    /// How it is stored.
    pub kind: Kind,
}

impl Sig<'_> {
    /// The value of this signal in a frame checked by `p`; `None` when it is absent
    /// (a multiplexed signal of another page).
    #[inline]
    pub fn value(&self, p: &FrameReader<'_>) -> Option<Value> {
        let bits = p.bits(self.id)?;
        let s = self.signal;
        Some(match self.kind {
            Kind::Bool => Value::Bool(bits & 1 != 0),
            Kind::Int => Value::Int(s.raw_from_bits(bits)),
            Kind::Float32 => Value::F32(f32::from_bits(bits as u32)),
            Kind::Float64 => Value::F64(s.physical_from_bits(bits)),
        })
    }
}

/// One selected message: the DBC's message and its selected signals (cantools' display order,
/// as `dump` shows them).
#[derive(Debug, Clone)]
pub struct Msg<'a> {
    /// The DBC's message.
    pub message: &'a Message,
    /// The file it is defined in.
    pub origin: &'a str,
    /// Its selected signals.
    pub sigs: Vec<Sig<'a>>,
}

/// What a frame is to the export.
#[derive(Debug)]
pub enum Decoded<'f, 'a> {
    /// A data frame of a selected message, of the DBC's length: its reader.
    Values(usize, FrameReader<'f>),
    /// A frame of a selected message that cannot be decoded: a length other than the DBC's, a
    /// remote request or a raw DLC. `dump` shows it as `Wrong data size` or its line alone.
    Undecodable(usize, &'a Message),
    /// A frame of an unselected message (filtered out).
    Filtered,
    /// An id no DBC defines, or an error frame.
    Unknown,
}

/// The selected messages of a catalogue, found by id (first database first, as `dump`).
#[derive(Debug)]
pub struct Selection<'a> {
    /// The messages with at least one selected signal.
    pub msgs: Vec<Msg<'a>>,
    /// Standard id → index in `msgs` (`usize::MAX`: filtered out, `None`: unknown).
    standard: Vec<Option<usize>>,
    /// Extended id → the same.
    extended: HashMap<u32, usize>,
    /// No filter was given: frames of unknown ids are exported too (as `dump` shows them).
    pub unfiltered: bool,
}

/// Marks an id of a known but unselected message.
const FILTERED: usize = usize::MAX;

impl<'a> Selection<'a> {
    /// The messages and signals of `cat` that `filter` selects.
    pub fn new(cat: &'a Catalogue, filter: &SignalFilter) -> Self {
        let mut msgs = Vec::new();
        let mut standard = vec![None; 0x800];
        let mut extended = HashMap::new();
        for d in &cat.databases {
            for m in &d.messages {
                let known = match m.id {
                    CanId::Standard(raw) => standard
                        .get(usize::from(raw))
                        .is_some_and(|s: &Option<usize>| s.is_some()),
                    CanId::Extended(raw) => extended.contains_key(&raw),
                };
                if known {
                    continue;
                }
                let sigs: Vec<Sig<'a>> = if filter.message_selected(m) {
                    m.display_order()
                        .iter()
                        .copied()
                        .filter(|&id| filter.signal_selected(m, id))
                        .filter_map(|id| {
                            let signal = m.signal_by_id(id)?;
                            Some(Sig {
                                id,
                                signal,
                                kind: Kind::of(signal),
                            })
                        })
                        .collect()
                } else {
                    Vec::new()
                };
                let at = if sigs.is_empty() {
                    FILTERED
                } else {
                    msgs.push(Msg {
                        message: m,
                        origin: &d.origin,
                        sigs,
                    });
                    msgs.len() - 1
                };
                match m.id {
                    CanId::Standard(raw) => {
                        if let Some(slot) = standard.get_mut(usize::from(raw)) {
                            *slot = Some(at);
                        }
                    }
                    CanId::Extended(raw) => {
                        extended.insert(raw, at);
                    }
                }
            }
        }
        Self {
            msgs,
            standard,
            extended,
            unfiltered: filter.is_empty(),
        }
    }

    /// What `frame` is.
    #[inline]
    pub fn decode<'f>(&self, frame: &'f Frame) -> Decoded<'f, 'a>
    where
        'a: 'f,
    {
        if frame.kind() == FrameKind::Error {
            return Decoded::Unknown;
        }
        let at = match frame.id() {
            CanId::Standard(raw) => self.standard.get(usize::from(raw)).copied().flatten(),
            CanId::Extended(raw) => self.extended.get(&raw).copied(),
        };
        let Some(at) = at else {
            return Decoded::Unknown;
        };
        let Some(m) = self.msgs.get(at) else {
            return Decoded::Filtered;
        };
        if frame.kind() != FrameKind::Data
            || frame.raw_dlc().is_some()
            || frame.len() != m.message.len
        {
            return Decoded::Undecodable(at, m.message);
        }
        match m.message.reader(frame) {
            Ok(p) => Decoded::Values(at, p),
            Err(_) => Decoded::Undecodable(at, m.message),
        }
    }
}
