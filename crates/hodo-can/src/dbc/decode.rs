//! Decoding: one signal, all signals, or several from one checked frame ([`FrameReader`]).

use super::layout::BitLayout;
use super::{DecodeError, Message, Signal, SignalId};
use crate::frame::Frame;

impl Message {
    /// Decode one signal to its physical value. `Ok(None)` when a multiplexed signal is not
    /// present in this frame. Checks kind (data, not RTR/error) and length first.
    ///
    /// Integer signals: `raw · factor + offset` in f64 (the raw value itself when factor is 1
    /// and offset 0). Float signals: the stored f32/f64 (widened), then the same scaling.
    /// The frame's id is not compared with the message's.
    #[inline]
    pub fn decode_signal(&self, frame: &Frame, sig: SignalId) -> Result<Option<f64>, DecodeError> {
        Ok(self
            .extract_present(frame, sig)?
            .map(|(s, bits)| s.physical(bits)))
    }

    /// Decode one signal to its raw integer value (float signals: the bits as stored).
    /// Unsigned 64-bit values above `i64::MAX` come back as their two's-complement bit pattern.
    pub fn decode_raw(&self, frame: &Frame, sig: SignalId) -> Result<Option<i64>, DecodeError> {
        Ok(self
            .extract_present(frame, sig)?
            .map(|(s, bits)| s.raw_i64(bits)))
    }

    /// Check the frame, then extract the signal's stored bits; `None` when the signal id is not
    /// this message's or a multiplexed signal is absent from this frame.
    #[inline]
    fn extract_present<'a>(
        &'a self,
        frame: &'a Frame,
        sig: SignalId,
    ) -> Result<Option<(&'a Signal, u64)>, DecodeError> {
        Ok(self.reader(frame)?.extract(sig))
    }

    /// The field of a signal that is not multiplexed (always present), for reading it from
    /// many frames of this message with [`FrameReader::field_bits`] without looking the
    /// signal up each time. `None` for a multiplexed signal or a signal id not of this message.
    pub fn field(&self, sig: SignalId) -> Option<Field> {
        let s = self.signals.get(sig.0)?;
        s.multiplexed_by
            .is_none()
            .then_some(Field { layout: s.layout })
    }

    /// Check a frame once (kind and length, as [`Message::decode_signal`] does) and decode
    /// several of its signals from the returned [`FrameReader`] without checking again.
    #[inline]
    pub fn reader<'a>(&'a self, frame: &'a Frame) -> Result<FrameReader<'a>, DecodeError> {
        self.check_frame(frame)?;
        Ok(FrameReader {
            message: self,
            data: frame.padded_data(),
        })
    }

    /// Decode every signal into `out` (index = signal index; extra slots untouched, missing
    /// slots skipped). Absent multiplexed signals are written as NaN. No allocation.
    pub fn decode_all(&self, frame: &Frame, out: &mut [f64]) -> Result<(), DecodeError> {
        self.check_frame(frame)?;
        let data = &frame.padded_data()[..];
        for (i, (s, o)) in self.signals.iter().zip(out.iter_mut()).enumerate() {
            *o = if s.multiplexed_by.is_some() && !self.present(data, i) {
                f64::NAN
            } else {
                s.physical(s.layout.extract(data))
            };
        }
        Ok(())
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

    /// [`FrameReader::bits`] with the pages selected by multiplexer numbers taken with or
    /// without the value tables ([`Signal::mux_number`]; `choices = false` as
    /// `cantools decode -c`, `true` as [`FrameReader::bits`]).
    #[inline]
    pub fn bits_with(&self, sig: SignalId, choices: bool) -> Option<u64> {
        let m = self.message;
        let s = m.signals.get(sig.0)?;
        if s.multiplexed_by.is_some() && !m.present_with(self.data, sig.0, choices) {
            return None;
        }
        Some(s.layout.extract(self.data))
    }

    /// The message this frame was checked against.
    #[inline]
    pub fn message(&self) -> &'a Message {
        self.message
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

    /// The signal's field bits (zero-extended, as stored: `size` low bits), for
    /// [`Signal::physical_from_bits`] / [`Signal::raw_from_bits`] or a caller's own tables.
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::dbc::Database;
    use crate::frame::FdFlags;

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
                    let len = crate::frame::FD_LENGTHS
                        .iter()
                        .map(|&l| usize::from(l))
                        .find(|&l| l >= m.len + extra)
                        .unwrap_or(m.len);
                    for _ in 0..50 {
                        let data: Vec<u8> = (0..len)
                            .map(|_| {
                                x ^= x << 13;
                                x ^= x >> 7;
                                x ^= x << 17;
                                x as u8
                            })
                            .collect();
                        let frame = if len <= 8 && !m.fd {
                            Frame::classic(m.id, &data)
                        } else {
                            Frame::fd(m.id, &data, FdFlags(0))
                        };
                        let Ok(frame) = frame else { continue };
                        let r = m.reader(&frame).unwrap_or_else(|e| unreachable!("{e}"));
                        for i in 0..m.signals.len() + 1 {
                            let s = SignalId(i);
                            let a = m
                                .decode_signal(&frame, s)
                                .unwrap_or_else(|e| unreachable!("{e}"));
                            assert_eq!(
                                r.signal(s).map(f64::to_bits),
                                a.map(f64::to_bits),
                                "{} {i}",
                                m.name
                            );
                            assert_eq!(
                                r.raw(s),
                                m.decode_raw(&frame, s)
                                    .unwrap_or_else(|e| unreachable!("{e}")),
                                "{} {i}",
                                m.name
                            );
                            // An always-present signal's field reads the same bits
                            // (cargo-mutants: `field_bits` as 0 passed here, only the
                            // dump's tests reading fields); exactly those have a field, an
                            // id past the last signal none (`field` as `None` passed,
                            // skipping the check).
                            let field = m.field(s);
                            assert_eq!(
                                field.is_some(),
                                m.signals
                                    .get(i)
                                    .is_some_and(|sg| sg.multiplexed_by.is_none()),
                                "{} {i}",
                                m.name
                            );
                            if let Some(f) = field {
                                assert_eq!(Some(r.field_bits(&f)), r.bits(s), "{} {i}", m.name);
                            }
                            checked += 1;
                        }
                    }
                }
                if m.len > 0 {
                    let short =
                        Frame::fd(m.id, &[0; 0], FdFlags(0)).unwrap_or_else(|_| unreachable!());
                    assert_eq!(
                        m.reader(&short).map(|_| ()),
                        Err(DecodeError::WrongLength {
                            got: 0,
                            expected: m.len
                        })
                    );
                }
            }
        }
        assert!(checked > 1000, "{checked}");
    }
}
