//! One signal: its DBC attributes, its precomputed layout and the raw ↔ physical arithmetic.

use super::layout::{sign_extend, BitLayout, ByteOrder};
use super::SignalId;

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

/// When a multiplexed signal is present: its switch's multiplexer number
/// ([`Signal::mux_number`]) lies in one of `ranges`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct MuxCondition {
    /// The multiplexor (switch) signal.
    pub switch: SignalId,
    /// Inclusive ranges of the switch's multiplexer number for which the signal is present
    /// (`mN` and the `SG_MUL_VAL_` ranges; numbers above `i64::MAX` are clamped to it).
    pub ranges: Vec<(i64, i64)>,
}

impl MuxCondition {
    /// Whether the multiplexer number `v` selects the signal.
    pub(super) fn contains(&self, v: i64) -> bool {
        self.ranges.iter().any(|&(lo, hi)| lo <= v && v <= hi)
    }
}

/// One signal's precomputed layout.
#[derive(Debug, Clone)]
pub struct Signal {
    /// Signal name: the `SystemSignalLongSymbol` attribute when the DBC gives one (names over
    /// 32 characters), else the `SG_` name.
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
    pub(super) layout: BitLayout,
    /// factor == 1 and offset == 0: the physical value is the raw value (no arithmetic).
    pub(super) identity: bool,
    /// Encodable physical range (DBC range ∩ raw field range), for error reports.
    pub(super) enc_min: f64,
    pub(super) enc_max: f64,
    /// Integer signals: smallest raw value and 2^bits (unsigned) / 2^(bits−1) (signed), exact.
    pub(super) raw_lo: f64,
    pub(super) raw_hi_excl: f64,
    /// cantools' range check precomputed: `min − |factor|·1e-6` and `max + |factor|·1e-6`
    /// (−∞ / +∞ when the DBC gives no range), see [`Signal::in_dbc_range`].
    pub(super) range_lo: f64,
    pub(super) range_hi: f64,
    /// Raw values [`super::MessageEncoder::set_raw`] accepts (the field's range clamped to `i64`).
    pub(super) set_raw_min: i64,
    pub(super) set_raw_max: i64,
    /// How [`Signal::mux_number`] computes the number of a multiplexor.
    pub(super) mux_key: MuxKey,
    /// The value table can give another number than `mux_key` (a scaled or float field with
    /// a value table, or a table that repeats a name): [`Signal::mux_number`] looks it up.
    pub(super) mux_choices: bool,
}

/// How a multiplexor's field becomes its multiplexer number, precomputed at load.
// Made by the DBC builder only, which is the `parse` feature's.
#[cfg_attr(not(feature = "parse"), allow(dead_code))]
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum MuxKey {
    /// Integer with factor 1 and offset 0: the raw value (sign-extended when signed).
    Raw,
    /// Integer with integral factor and offset: `raw · factor + offset` in integers.
    IntScaled,
    /// Anything else: the physical value truncated toward zero.
    Truncated,
}

impl Signal {
    /// Name of the value-table entry for this raw value, if any.
    pub fn choice_name(&self, raw: i64) -> Option<&str> {
        self.choices
            .iter()
            .find(|(v, _)| *v == raw)
            .map(|(_, n)| n.as_str())
    }

    /// Raw value of a value-table entry by name.
    pub fn choice_value(&self, name: &str) -> Option<i64> {
        self.choices
            .iter()
            .find(|(_, n)| n == name)
            .map(|(v, _)| *v)
    }

    /// Smallest and largest physical value [`super::MessageEncoder::set`] accepts.
    pub fn encodable_range(&self) -> (f64, f64) {
        (self.enc_min, self.enc_max)
    }

    /// The physical value of a field holding `bits` (its `size` low bits; as
    /// [`super::FrameReader::bits`] / [`super::FrameReader::field_bits`] give them): what
    /// [`super::Message::decode_signal`] returns for a frame with these bits.
    #[inline]
    pub fn physical_from_bits(&self, bits: u64) -> f64 {
        self.physical(bits & self.layout.mask)
    }

    /// The raw value of a field holding `bits` (its `size` low bits): what
    /// [`super::Message::decode_raw`] returns for a frame with these bits (signed integers
    /// sign-extended, everything else the bits as stored).
    #[inline]
    pub fn raw_from_bits(&self, bits: u64) -> i64 {
        self.raw_i64(bits & self.layout.mask)
    }

    /// The multiplexer number of a multiplexor holding field bits `bits`, as cantools selects
    /// pages: the decoded value as an integer, i.e. the physical value (`raw · factor +
    /// offset`, signed fields sign-extended) truncated toward zero, saturating at the `i64`
    /// bounds (NaN gives 0). With `choices` (cantools' default, `decode_choices=True`) a raw
    /// value that has a value-table entry gives the number of that entry's name instead (the
    /// last raw value with that name): the raw value itself unless the table repeats a name.
    #[inline]
    pub fn mux_number(&self, bits: u64, choices: bool) -> i64 {
        let bits = bits & self.layout.mask;
        if choices && self.mux_choices {
            if let Some(n) = self.choice_number(bits) {
                return n;
            }
        }
        match self.mux_key {
            MuxKey::Raw => self.raw_i64(bits),
            MuxKey::IntScaled => {
                let raw = if self.signed {
                    i128::from(self.raw_i64(bits))
                } else {
                    i128::from(bits)
                };
                let v = raw
                    .saturating_mul(self.factor as i128)
                    .saturating_add(self.offset as i128);
                v.clamp(i128::from(i64::MIN), i128::from(i64::MAX)) as i64
            }
            // `as` truncates toward zero and saturates.
            MuxKey::Truncated => self.physical(bits) as i64,
        }
    }

    /// The value-table number cantools' `choice_to_number` gives back for the entry of this
    /// field's raw value (`int()` of it for float signals), if it has one.
    #[cold]
    fn choice_number(&self, bits: u64) -> Option<i64> {
        let key = match self.kind {
            ValueKind::Integer => self.raw_i64(bits),
            ValueKind::Float32 | ValueKind::Float64 => {
                let x = if self.kind == ValueKind::Float32 {
                    f64::from(f32::from_bits(bits as u32))
                } else {
                    f64::from_bits(bits)
                };
                if !(x.is_finite() && x.abs() < 9.2e18) {
                    return None;
                }
                x.trunc() as i64
            }
        };
        let name = self.choice_name(key)?;
        self.choices
            .iter()
            .rev()
            .find(|(_, n)| n == name)
            .map(|(v, _)| *v)
    }

    /// Physical value of raw bits (as [`BitLayout::extract`] returns them).
    #[inline]
    pub(super) fn physical(&self, bits: u64) -> f64 {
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

    /// Raw value of raw bits (signed integers sign-extended).
    #[inline]
    pub(super) fn raw_i64(&self, bits: u64) -> i64 {
        match self.kind {
            ValueKind::Integer if self.signed => sign_extend(bits, self.layout.size),
            _ => bits as i64,
        }
    }
}
