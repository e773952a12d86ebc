//! Encoding: physical and raw values into a frame, with cantools' rounding and range rules.

use super::{EncodeError, Message, Signal, SignalId, ValueKind};
use crate::frame::Frame;

impl Signal {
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
            ValueKind::Integer if self.signed => {
                (-(1i128 << (size - 1)), (1i128 << (size - 1)) - 1)
            }
            ValueKind::Integer => (0, (1i128 << size) - 1),
            ValueKind::Float32 => (0, u32::MAX as i128),
            ValueKind::Float64 => (i64::MIN as i128, i64::MAX as i128),
        };
        EncodeError::OutOfRange {
            value: raw as f64,
            min: lo as f64,
            max: hi as f64,
        }
    }

    /// The error of a physical value that cannot be encoded (cold path).
    #[cold]
    #[inline(never)]
    fn out_of_range(&self, value: f64) -> EncodeError {
        EncodeError::OutOfRange {
            value,
            min: self.enc_min,
            max: self.enc_max,
        }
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
                let raw = if self.identity {
                    value
                } else {
                    (value - self.offset) / self.factor
                };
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
                Ok(if self.identity {
                    value
                } else {
                    (value - self.offset) / self.factor
                }
                .to_bits())
            }
            ValueKind::Integer => self.encode_integer(value),
        }
    }

    fn encode_integer(&self, value: f64) -> Result<u64, EncodeError> {
        if !value.is_finite() {
            return Err(EncodeError::NotFinite);
        }
        let raw = if self.identity {
            value
        } else {
            (value - self.offset) / self.factor
        };
        if !raw.is_finite() {
            return Err(self.out_of_range(value));
        }
        let raw = raw.round_ties_even();
        let in_table = !self.choices.is_empty()
            && raw.abs() < 9.2e18
            && self.choice_name(raw as i64).is_some();
        if !in_table && !self.in_dbc_range(value) {
            return Err(self.out_of_range(value));
        }
        if raw < self.raw_lo || raw >= self.raw_hi_excl {
            return Err(self.out_of_range(value));
        }
        Ok(if self.signed {
            (raw as i64 as u64) & self.layout.mask
        } else {
            raw as u64
        })
    }

    /// cantools' range check: `value < min − |factor|·1e-6` or `value > max + |factor|·1e-6`
    /// is out of range (NaN passes, as in cantools). The bounds are precomputed at load time
    /// with the same f64 operations (±∞ when the DBC has no range, min ≥ max).
    #[inline]
    fn in_dbc_range(&self, value: f64) -> bool {
        !(value < self.range_lo || value > self.range_hi)
    }
}

impl Message {
    /// Start encoding a frame of this message (all bytes zero). No allocation.
    pub fn encoder(&self) -> MessageEncoder<'_> {
        MessageEncoder {
            message: self,
            data: [0; crate::frame::MAX_DATA_LEN],
        }
    }
}

/// Builds one frame of a message on the stack.
#[derive(Debug)]
pub struct MessageEncoder<'a> {
    /// The message being encoded.
    pub message: &'a Message,
    /// Payload being built. The bytes from the message length on must stay zero:
    /// [`MessageEncoder::frame`] moves the whole buffer into the frame as its padding.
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
        let s = self
            .message
            .signals
            .get(sig.0)
            .ok_or(EncodeError::NoSuchSignal)?;
        let bits = s.encode_value(value)?;
        s.layout.insert64(&mut self.data, bits);
        Ok(self)
    }
    /// Set a signal's raw integer value, erroring when it does not fit.
    /// Float signals take their IEEE bit pattern (f32: `0..=u32::MAX`).
    pub fn set_raw(&mut self, sig: SignalId, raw: i64) -> Result<&mut Self, EncodeError> {
        let s = self
            .message
            .signals
            .get(sig.0)
            .ok_or(EncodeError::NoSuchSignal)?;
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
    /// The finished frame (classic or FD with BRS, as the DBC declares): the message's
    /// template frame (built and validated when the DBC was loaded) with this payload. The
    /// payload buffer moves into the frame whole: every signal lies within the message length
    /// (checked at load time too), so the bytes from the length on are still zero, as a
    /// frame's padding must be, and no length-dependent copy is needed.
    pub fn frame(&self) -> Frame {
        let t = &self.message.template;
        Frame::data_from_padded(t.id(), t.is_fd(), t.flags(), self.data, t.len())
    }
}

#[cfg(test)]
#[allow(clippy::expect_used, clippy::unwrap_used)]
mod tests {
    use super::super::Database;
    use crate::frame::{FdFlags, Frame};

    /// Every message of the built-in DBCs, with every signal set: the encoder's frame equals
    /// the one the checked constructors build from its payload (same header, zero padding).
    #[test]
    fn frame_equals_the_checked_constructors_on_every_builtin_message() {
        let mut fd_seen = false;
        let mut classic_seen = false;
        for db in Database::builtin().expect("builtin") {
            for m in &db.messages {
                let mut e = m.encoder();
                for (i, _) in m.signals.iter().enumerate() {
                    let _ = e.set_raw(super::super::SignalId(i), 1);
                }
                let want = if m.fd {
                    fd_seen = true;
                    Frame::fd(
                        m.id,
                        e.payload(),
                        FdFlags(if m.brs { FdFlags::BRS } else { 0 }),
                    )
                } else {
                    classic_seen = true;
                    Frame::classic(m.id, e.payload())
                }
                .expect("valid length");
                assert_eq!(e.frame(), want, "{}", m.name);
                assert_eq!(e.frame().padded_data(), want.padded_data());
            }
        }
        assert!(fd_seen && classic_seen);
    }
}
