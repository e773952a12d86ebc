//! A database (one DBC file) and its messages: lookups by id and name, signal ids, cantools'
//! signal order and the multiplexing rules.

#[cfg(feature = "parse")]
use super::{build, DbcEncoding, DbcError, BUILTIN_DBC};
use super::{BusInfo, DecodeError, Signal, SignalId};
use crate::frame::{CanId, Frame, FrameKind};
#[cfg(feature = "parse")]
use std::path::Path;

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
    /// Signal ids in the order cantools prints them (sorted by start bit, stable).
    pub(super) display_order: Vec<SignalId>,
    /// A valid frame of this message (zero payload), the never-taken fallback of `frame()`.
    pub(super) template: Frame,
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
    pub(super) by_id: Vec<(CanId, usize)>,
}

impl Database {
    /// Parse DBC text; `origin` names it in errors.
    #[cfg(feature = "parse")]
    pub fn parse(text: &str, origin: &str) -> Result<Self, DbcError> {
        build::build(text, origin)
    }
    /// Read and parse a DBC file: UTF-8 when the file is valid UTF-8, else Windows-1252
    /// ([`DbcEncoding::Auto`]).
    #[cfg(feature = "parse")]
    pub fn load(path: &Path) -> Result<Self, DbcError> {
        Self::load_with(path, DbcEncoding::Auto)
    }
    /// Read and parse a DBC file whose text is in `encoding`.
    #[cfg(feature = "parse")]
    pub fn load_with(path: &Path, encoding: DbcEncoding) -> Result<Self, DbcError> {
        let origin = path.display().to_string();
        let bytes = std::fs::read(path).map_err(|source| DbcError::Io {
            origin: origin.clone(),
            source,
        })?;
        Self::parse(&encoding.decode(bytes), &origin)
    }
    /// The project's embedded DBC files, in [`BUILTIN_DBC`] order.
    #[cfg(feature = "parse")]
    pub fn builtin() -> Result<Vec<Self>, DbcError> {
        BUILTIN_DBC
            .iter()
            .map(|(name, text)| Self::parse(text, name))
            .collect()
    }
    /// The message with this id.
    pub fn message_by_id(&self, id: CanId) -> Option<&Message> {
        self.message_index_by_id(id)
            .and_then(|i| self.messages.get(i))
    }
    /// Index into [`Database::messages`] of the message with this id (binary search, no allocation).
    pub fn message_index_by_id(&self, id: CanId) -> Option<usize> {
        self.by_id
            .binary_search_by(|(k, _)| k.cmp(&id))
            .ok()
            .and_then(|p| self.by_id.get(p))
            .map(|(_, i)| *i)
    }
    /// The message with this name.
    pub fn message_by_name(&self, name: &str) -> Option<&Message> {
        self.messages.iter().find(|m| m.name == name)
    }
    /// Index into [`Database::messages`] of the message with this name.
    pub fn message_index_by_name(&self, name: &str) -> Option<usize> {
        self.messages.iter().position(|m| m.name == name)
    }
}

impl Message {
    /// Resolve a signal by name (once, at start-up).
    pub fn signal(&self, name: &str) -> Option<SignalId> {
        self.signals
            .iter()
            .position(|s| s.name == name)
            .map(SignalId)
    }

    /// Resolve several signals by name at once: their ids in the order of `names`, or the
    /// first name that is not a signal of this message.
    pub fn signals_by_name<'n, const N: usize>(
        &self,
        names: [&'n str; N],
    ) -> Result<[SignalId; N], &'n str> {
        let mut ids = [SignalId(0); N];
        for (id, name) in ids.iter_mut().zip(names) {
            *id = self.signal(name).ok_or(name)?;
        }
        Ok(ids)
    }

    /// The signal with this id.
    pub fn signal_by_id(&self, sig: SignalId) -> Option<&Signal> {
        self.signals.get(sig.0)
    }

    /// The ids of all signals, in DBC order ([`Message::signals`] order).
    pub fn signal_ids(
        &self,
    ) -> impl ExactSizeIterator<Item = SignalId> + DoubleEndedIterator + Clone {
        (0..self.signals.len()).map(SignalId)
    }

    /// The ids of all signals in the order cantools prints them (`sort_signals_by_start_bit`:
    /// the Intel start bit, or for Motorola the start bit renumbered `8·(sb/8) + 7 − sb%8`;
    /// stable for equal keys).
    pub fn display_order(&self) -> &[SignalId] {
        &self.display_order
    }

    /// Kind and length checks shared by every decode path. Frames longer than the DBC
    /// length decode from the declared bytes.
    #[inline]
    pub fn check_frame(&self, frame: &Frame) -> Result<(), DecodeError> {
        match frame.kind() {
            FrameKind::Remote => Err(DecodeError::Remote),
            FrameKind::Error => Err(DecodeError::ErrorFrame),
            FrameKind::Data if frame.len() < self.len => Err(DecodeError::WrongLength {
                got: frame.len(),
                expected: self.len,
            }),
            FrameKind::Data => Ok(()),
        }
    }

    /// The distinct multiplexer numbers (ascending) that select a page of multiplexor
    /// `switch`: the values of its pages (`mN`, `SG_MUL_VAL_`) and of its own value table (a
    /// value with a table entry and no signal is a valid, empty page, as in cantools). What
    /// cantools lists in "expected multiplexer id 0, 1 or 2". No allocation: each step finds
    /// the next larger value over all ranges.
    pub fn multiplexer_values(&self, switch: SignalId) -> impl Iterator<Item = i64> + '_ {
        let table = self
            .signals
            .get(switch.0)
            .map_or(&[][..], |s| s.choices.as_slice());
        let mut next: Option<i64> = Some(i64::MIN);
        core::iter::from_fn(move || {
            let from = next?;
            let pages = self
                .signals
                .iter()
                .filter_map(|s| s.multiplexed_by.as_ref())
                .filter(|c| c.switch == switch)
                .flat_map(|c| c.ranges.iter())
                .filter(|&&(_, hi)| hi >= from)
                .map(|&(lo, _)| lo.max(from));
            let named = table.iter().map(|&(v, _)| v).filter(|&v| v >= from);
            let v = pages.chain(named).min();
            next = v.and_then(|x| x.checked_add(1));
            v
        })
    }

    /// Whether multiplexor `switch` has pages (signals on it, or a value table): only then
    /// does cantools check its value.
    fn has_pages(&self, switch: usize) -> bool {
        self.signals
            .get(switch)
            .is_some_and(|s| !s.choices.is_empty())
            || self.signals.iter().any(|s| {
                s.multiplexed_by
                    .as_ref()
                    .is_some_and(|c| c.switch.0 == switch)
            })
    }

    /// Whether multiplexer number `v` of multiplexor `switch` selects a page.
    fn selects_page(&self, switch: usize, v: i64) -> bool {
        self.signals
            .get(switch)
            .is_some_and(|s| s.choice_name(v).is_some())
            || self.signals.iter().any(|s| {
                s.multiplexed_by
                    .as_ref()
                    .is_some_and(|c| c.switch.0 == switch && c.contains(v))
            })
    }

    /// Whether signal `sig` is present in this payload (its multiplexor chain selects it),
    /// pages selected as cantools' `decode` selects them (value tables decoded).
    #[inline]
    pub(super) fn present(&self, data: &[u8], sig: usize) -> bool {
        self.present_with(data, sig, true)
    }

    /// [`Message::present`], the multiplexer numbers taken with or without the value tables
    /// (`choices`, see [`Signal::mux_number`]).
    pub(super) fn present_with(&self, data: &[u8], sig: usize, choices: bool) -> bool {
        let mut cur = sig;
        // Chains are acyclic (checked at load); the bound is belt and braces.
        for _ in 0..=self.signals.len() {
            let Some(s) = self.signals.get(cur) else {
                return false;
            };
            match &s.multiplexed_by {
                None => return true,
                Some(c) => {
                    let Some(sw) = self.signals.get(c.switch.0) else {
                        return false;
                    };
                    if !c.contains(sw.mux_number(sw.layout.extract(data), choices)) {
                        return false;
                    }
                    cur = c.switch.0;
                }
            }
        }
        false
    }

    /// The multiplexor cantools' `decode` stops at in this frame's payload, with its
    /// multiplexer number ([`Signal::mux_number`], value tables decoded): a present
    /// multiplexor whose number selects no page. cantools checks the multiplexors of the
    /// unconditional signals in its signal order ([`Message::display_order`]), each one's page
    /// (and the multiplexors on it) before the next. cantools refuses to decode such a frame;
    /// [`Message::decode_signal`] decodes its unconditional signals and reports the page's
    /// signals absent.
    pub fn invalid_multiplexer(&self, frame: &Frame) -> Option<(SignalId, i64)> {
        self.invalid_multiplexer_with(frame, true)
    }

    /// [`Message::invalid_multiplexer`] with the multiplexer numbers taken with or without
    /// the value tables (`choices = false`: as `cantools decode -c`).
    pub fn invalid_multiplexer_with(
        &self,
        frame: &Frame,
        choices: bool,
    ) -> Option<(SignalId, i64)> {
        self.first_invalid(&frame.padded_data()[..], None, choices, 0)
    }

    /// Depth-first over the multiplexing tree: the node of `page` (`None`: the unconditional
    /// signals; `Some((switch, number))`: that page).
    fn first_invalid(
        &self,
        data: &[u8],
        page: Option<(usize, i64)>,
        choices: bool,
        depth: usize,
    ) -> Option<(SignalId, i64)> {
        if depth > self.signals.len() {
            return None;
        }
        for &SignalId(i) in &self.display_order {
            let Some(s) = self.signals.get(i) else {
                continue;
            };
            if !s.is_multiplexor {
                continue;
            }
            let on_node = match (page, &s.multiplexed_by) {
                (None, None) => true,
                (Some((sw, v)), Some(c)) => c.switch.0 == sw && c.contains(v),
                _ => false,
            };
            if !on_node || !self.has_pages(i) {
                continue;
            }
            let v = s.mux_number(s.layout.extract(data), choices);
            if !self.selects_page(i, v) {
                return Some((SignalId(i), v));
            }
            if let Some(bad) = self.first_invalid(data, Some((i, v)), choices, depth + 1) {
                return Some(bad);
            }
        }
        None
    }
}
