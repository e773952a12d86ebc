//! Precomputed bit layout of one signal: where its bits live in the payload and how to move
//! them in and out of a `u64`, with no allocation and no panics.
//!
//! # Bit numbering (as in the DBC format and cantools)
//! - Intel (`@1`, little endian): the DBC start bit `s` is the least significant bit, counted
//!   LSB-first within each byte and bytes in order (bit `8·k + b` is bit `b` of byte `k`). The
//!   signal occupies bits `s .. s + size` of the payload read as one little-endian integer.
//! - Motorola (`@0`, big endian): the DBC start bit is the *most* significant bit in the same
//!   "sawtooth" numbering. Converted to network order (bit 0 = MSB of byte 0:
//!   `n = 8·(s/8) + 7 − s%8`), the signal occupies network bits `n .. n + size` of the payload
//!   read as one big-endian integer.
//!
//! Either way the signal spans at most 9 consecutive bytes (64 bits at an odd offset); the
//! layout records the first byte, the byte count and the right shift of the field inside
//! those bytes read as a `u128`.

/// Byte order of a signal.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ByteOrder {
    /// Intel, `@1`.
    LittleEndian,
    /// Motorola, `@0`.
    BigEndian,
}

/// Where a signal's bits live.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct BitLayout {
    pub(crate) order: ByteOrder,
    /// First payload byte touched.
    pub(crate) byte_lo: u8,
    /// Number of payload bytes touched (1..=9).
    pub(crate) nbytes: u8,
    /// Right shift of the field inside the `nbytes` read as an integer in `order`.
    pub(crate) shift: u8,
    /// Field width in bits (1..=64).
    pub(crate) size: u8,
    /// Right shift of the field inside a 16-byte window starting at `byte_lo` (fast path).
    pub(crate) shift16: u8,
    /// `size` low bits set.
    pub(crate) mask: u64,
    /// Encode fast path: first byte of an 8-byte window (`<= 56`) of a 64-byte payload that
    /// holds the whole field, read as a `u64` in `order`…
    pub(crate) win: u8,
    /// … and the right shift of the field inside that `u64`.
    pub(crate) wshift: u8,
    /// The field fits no 8-byte window (over 57 bits at an odd offset): [`BitLayout::insert`].
    pub(crate) wide: bool,
}

/// Padding so that a 16-byte window at any start byte of a 64-byte payload stays in bounds
/// (tests compare in-place reads against it; decoders read [`crate::frame::Frame`]'s own
/// zero-padded buffer).
#[cfg(test)]
pub(crate) const PADDED_LEN: usize = 80;

/// The payload copied into a zero-padded buffer for the fixed-window fast path.
#[cfg(test)]
pub(crate) fn padded(data: &[u8]) -> [u8; PADDED_LEN] {
    let mut buf = [0u8; PADDED_LEN];
    let n = data.len().min(64);
    buf[..n].copy_from_slice(&data[..n]);
    buf
}

impl BitLayout {
    /// The layout of a signal, or `None` when it does not fit in `len_bytes`
    /// (or `size` is not 1..=64). Used by the DBC builder (feature `parse`) and the tests.
    #[cfg_attr(not(feature = "parse"), allow(dead_code))]
    pub(crate) fn new(
        order: ByteOrder,
        start_bit: u64,
        size: u64,
        len_bytes: usize,
    ) -> Option<Self> {
        if !(1..=64).contains(&size) {
            return None;
        }
        let total_bits = 8 * len_bytes as u64;
        let (first_bit, byte_lo) = match order {
            ByteOrder::LittleEndian => (start_bit, start_bit / 8),
            ByteOrder::BigEndian => {
                let n = 8 * (start_bit / 8) + 7 - (start_bit % 8);
                (n, n / 8)
            }
        };
        if first_bit.checked_add(size)? > total_bits {
            return None;
        }
        let off = first_bit % 8;
        let nbytes = (off + size).div_ceil(8);
        let shift = match order {
            ByteOrder::LittleEndian => off,
            ByteOrder::BigEndian => 8 * nbytes - off - size,
        };
        let shift16 = match order {
            ByteOrder::LittleEndian => off,
            ByteOrder::BigEndian => 128 - off - size,
        };
        let mask = if size == 64 {
            u64::MAX
        } else {
            (1u64 << size) - 1
        };
        // The 8-byte window: at the first byte touched, moved back to byte 56 at the end of a
        // 64-byte payload. LE: the field's low bit is window bit `first_bit − 8·win`; BE: the
        // field's first network bit is window bit `first_bit − 8·win` counted from the MSB.
        let win = byte_lo.min(56);
        let rel = first_bit - 8 * win;
        let wide = rel + size > 64;
        let wshift = match order {
            _ if wide => 0,
            ByteOrder::LittleEndian => rel,
            ByteOrder::BigEndian => 64 - rel - size,
        };
        Some(Self {
            order,
            byte_lo: byte_lo as u8,
            nbytes: nbytes as u8,
            shift: shift as u8,
            size: size as u8,
            shift16: shift16 as u8,
            mask,
            win: win as u8,
            wshift: wshift as u8,
            wide,
        })
    }

    /// Bits of the payload this signal occupies, as a 512-bit mask (bit `i` of word `i/64` =
    /// payload bit `i` in little-endian numbering), for overlap checks at load time.
    #[cfg_attr(not(feature = "parse"), allow(dead_code))]
    pub(crate) fn occupied(&self) -> [u64; 8] {
        let mut m = [0u64; 8];
        let field = self.field_mask() << self.shift;
        for k in 0..self.nbytes as usize {
            let byte_mask = match self.order {
                ByteOrder::LittleEndian => (field >> (8 * k)) as u8,
                ByteOrder::BigEndian => (field >> (8 * (self.nbytes as usize - 1 - k))) as u8,
            };
            let byte = self.byte_lo as usize + k;
            if byte < 64 {
                m[byte / 8] |= (byte_mask as u64) << (8 * (byte % 8));
            }
        }
        m
    }

    #[inline]
    fn field_mask(&self) -> u128 {
        (1u128 << self.size) - 1
    }

    #[inline]
    fn read_window(&self, data: &[u8]) -> u128 {
        let lo = self.byte_lo as usize;
        let hi = lo + self.nbytes as usize;
        let bytes = match data.get(lo..hi) {
            Some(b) => b,
            None => return 0,
        };
        let mut v: u128 = 0;
        match self.order {
            ByteOrder::LittleEndian => {
                for (k, b) in bytes.iter().enumerate() {
                    v |= (*b as u128) << (8 * k);
                }
            }
            ByteOrder::BigEndian => {
                for b in bytes {
                    v = (v << 8) | *b as u128;
                }
            }
        }
        v
    }

    /// The field's raw bits, zero-extended. `data` must be at least the message length
    /// (checked by the caller; a shorter slice yields 0, never a panic).
    #[inline]
    pub(crate) fn extract(&self, data: &[u8]) -> u64 {
        let lo = self.byte_lo as usize;
        // Fast path: one 16-byte load (always taken on a `padded` buffer).
        if let Some(Ok(w)) = data.get(lo..lo + 16).map(<[u8; 16]>::try_from) {
            let v = match self.order {
                ByteOrder::LittleEndian => u128::from_le_bytes(w),
                ByteOrder::BigEndian => u128::from_be_bytes(w),
            };
            return ((v >> self.shift16) as u64) & self.mask;
        }
        // One 8-byte load when the window starts at the first byte touched and fits `data`
        // (the usual case for a field in a short classic or FD payload).
        let w = usize::from(self.win);
        if w == lo && !self.wide {
            if let Some(Ok(word)) = data.get(w..w + 8).map(<[u8; 8]>::try_from) {
                let v = match self.order {
                    ByteOrder::LittleEndian => u64::from_le_bytes(word),
                    ByteOrder::BigEndian => u64::from_be_bytes(word),
                };
                return (v >> self.wshift) & self.mask;
            }
        }
        ((self.read_window(data) >> self.shift) & self.field_mask()) as u64
    }

    /// [`Self::insert`] into a full 64-byte payload (the encoder's buffer): one read-modify-write
    /// of the 8-byte window that holds the field (the `u128` path for the rare wider fields).
    #[inline(always)]
    pub(crate) fn insert64(&self, data: &mut [u8; crate::frame::MAX_DATA_LEN], bits: u64) {
        if self.wide {
            return self.insert_wide(data, bits);
        }
        let w = usize::from(self.win).min(crate::frame::MAX_DATA_LEN - 8);
        let Some(Ok(word)) = data.get_mut(w..w + 8).map(<&mut [u8; 8]>::try_from) else {
            return;
        };
        let m = self.mask << self.wshift;
        let put = (bits << self.wshift) & m;
        *word = match self.order {
            ByteOrder::LittleEndian => ((u64::from_le_bytes(*word) & !m) | put).to_le_bytes(),
            ByteOrder::BigEndian => ((u64::from_be_bytes(*word) & !m) | put).to_be_bytes(),
        };
    }

    #[cold]
    #[inline(never)]
    fn insert_wide(&self, data: &mut [u8], bits: u64) {
        self.insert(data, bits);
    }

    /// Write `bits` (already range-checked to `size` bits) into the field, leaving other bits.
    #[inline]
    pub(crate) fn insert(&self, data: &mut [u8], bits: u64) {
        let lo = self.byte_lo as usize;
        // Fast path: read-modify-write one 16-byte window (bits outside the field unchanged).
        if let Some(w) = data.get_mut(lo..lo + 16) {
            if let Ok(arr) = <[u8; 16]>::try_from(&*w) {
                let m = (self.mask as u128) << self.shift16;
                let put = ((bits as u128) << self.shift16) & m;
                let out = match self.order {
                    ByteOrder::LittleEndian => {
                        ((u128::from_le_bytes(arr) & !m) | put).to_le_bytes()
                    }
                    ByteOrder::BigEndian => ((u128::from_be_bytes(arr) & !m) | put).to_be_bytes(),
                };
                w.copy_from_slice(&out);
                return;
            }
        }
        let n = self.nbytes as usize;
        let mask = self.field_mask() << self.shift;
        let v = (self.read_window(data) & !mask) | (((bits as u128) << self.shift) & mask);
        let Some(bytes) = data.get_mut(lo..lo + n) else {
            return;
        };
        match self.order {
            ByteOrder::LittleEndian => {
                for (k, b) in bytes.iter_mut().enumerate() {
                    *b = (v >> (8 * k)) as u8;
                }
            }
            ByteOrder::BigEndian => {
                for (k, b) in bytes.iter_mut().enumerate() {
                    *b = (v >> (8 * (n - 1 - k))) as u8;
                }
            }
        }
    }
}

/// Sign-extend the low `size` bits of `bits`.
#[inline]
pub(crate) fn sign_extend(bits: u64, size: u8) -> i64 {
    if size >= 64 {
        bits as i64
    } else {
        let s = 64 - size as u32;
        ((bits << s) as i64) >> s
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `occupied` marks exactly the payload bits that `insert` writes, for both byte orders,
    /// one to 64 bits, at starts across byte boundaries (cargo-mutants: the big-endian byte
    /// index `nbytes − 1 − k` as `+ k` passed, no overlap test having a multi-byte Motorola
    /// signal).
    #[test]
    fn occupied_is_the_bits_insert_writes() {
        let mut checked = 0;
        for order in [ByteOrder::LittleEndian, ByteOrder::BigEndian] {
            for size in [1u64, 5, 8, 12, 16, 29, 33, 64] {
                for start in [0u64, 3, 7, 12, 23, 40, 63, 100] {
                    let nbytes = 16;
                    let Some(l) = BitLayout::new(order, start, size, nbytes) else {
                        continue;
                    };
                    let mut d = [0u8; 16];
                    l.insert(&mut d, u64::MAX);
                    let occ = l.occupied();
                    for (b, byte) in d.iter().enumerate() {
                        for j in 0..8 {
                            let i = 8 * b + j;
                            let want = byte >> j & 1 == 1;
                            let got = occ[i / 64] >> (i % 64) & 1 == 1;
                            assert_eq!(got, want, "{order:?} start {start} size {size} bit {i}");
                        }
                    }
                    checked += 1;
                }
            }
        }
        assert!(checked > 80, "{checked}");
    }

    #[test]
    fn intel_and_motorola_positions() {
        // Intel 12 bits at start 4: bits 4..16 → high nibble of byte 0 and all of byte 1.
        let l = BitLayout::new(ByteOrder::LittleEndian, 4, 12, 2).unwrap_or_else(|| unreachable!());
        assert_eq!(l.extract(&[0xA0, 0xBC]), 0xBCA);
        // Motorola 12 bits with MSB at sawtooth bit 7 (network bit 0): byte 0 then high nibble of 1.
        let m = BitLayout::new(ByteOrder::BigEndian, 7, 12, 2).unwrap_or_else(|| unreachable!());
        assert_eq!(m.extract(&[0xAB, 0xC0]), 0xABC);
        let mut d = [0u8; 2];
        m.insert(&mut d, 0x123);
        assert_eq!(d, [0x12, 0x30]);
        let mut wide = [0xFFu8; 32];
        m.insert(&mut wide, 0x123);
        assert_eq!(wide[..3], [0x12, 0x3F, 0xFF]);
        l.insert(&mut wide, 0x000);
        assert_eq!(wide[..3], [0x02, 0x00, 0xFF]);
        // Does not fit.
        assert!(BitLayout::new(ByteOrder::LittleEndian, 60, 8, 8).is_none());
        assert!(BitLayout::new(ByteOrder::BigEndian, 0, 2, 1).is_none());
        // Fast path (padded buffer) agrees with the exact-length path.
        let d = [0xAB, 0xC0];
        assert_eq!(m.extract(&padded(&d)), m.extract(&d));
        assert_eq!(l.extract(&padded(&[0xA0, 0xBC])), 0xBCA);
        assert_eq!(sign_extend(0xFFF, 12), -1);
        assert_eq!(sign_extend(0x7FF, 12), 2047);
    }

    #[test]
    fn insert64_agrees_with_insert_everywhere() {
        // Every start bit, size and byte order that fits a 64-byte payload, over a
        // pseudo-random background: the 8-byte-window fast path writes the same bytes.
        let mut x = 0x9E37_79B9_7F4A_7C15u64;
        let mut next = || {
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            x
        };
        let mut checked = 0;
        for order in [ByteOrder::LittleEndian, ByteOrder::BigEndian] {
            for size in 1..=64u64 {
                for start in 0..512u64 {
                    let Some(l) = BitLayout::new(order, start, size, 64) else {
                        continue;
                    };
                    let mut a = [0u8; 64];
                    for b in a.iter_mut() {
                        *b = next() as u8;
                    }
                    let mut b = a;
                    let bits = next() & l.mask;
                    l.insert(&mut a, bits);
                    l.insert64(&mut b, bits);
                    assert_eq!(a, b, "{order:?} start {start} size {size}");
                    assert_eq!(l.extract(&b), bits);
                    // Exact-length payloads (every extract path: 16-byte, 8-byte, byte loop).
                    let end = usize::from(l.byte_lo) + usize::from(l.nbytes);
                    for len in end..(end + 9).min(64) {
                        assert_eq!(
                            l.extract(&b[..len]),
                            bits,
                            "{order:?} start {start} size {size} len {len}"
                        );
                    }
                    checked += 1;
                }
            }
        }
        assert!(checked > 40_000, "{checked}");
    }

    #[test]
    fn sixty_four_bits_at_odd_offset() {
        let l = BitLayout::new(ByteOrder::LittleEndian, 3, 64, 9).unwrap_or_else(|| unreachable!());
        let mut d = [0u8; 9];
        l.insert(&mut d, 0xDEAD_BEEF_0123_4567);
        assert_eq!(l.extract(&d), 0xDEAD_BEEF_0123_4567);
        assert_eq!(l.extract(&padded(&d)), 0xDEAD_BEEF_0123_4567);
        let m = BitLayout::new(ByteOrder::BigEndian, 4, 64, 9).unwrap_or_else(|| unreachable!());
        let mut e = [0u8; 9];
        m.insert(&mut e, 0x0123_4567_89AB_CDEF);
        assert_eq!(
            (m.extract(&e), m.extract(&padded(&e))),
            (0x0123_4567_89AB_CDEF, 0x0123_4567_89AB_CDEF)
        );
        assert_eq!(d[0] & 0x07, 0);
    }
}
