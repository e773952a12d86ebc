//! The one-pass fast path of the parser: candump's own canonical line shape, with
//! word-at-a-time timestamp digits and four data bytes at a time. Whenever it accepts a line,
//! the general parser gives the same frame (tested below on every fixture line and on random
//! mutations).

use super::HEX_VAL;
use crate::frame::{CanId, FdFlags, Frame, IfaceName, TimedFrame, Timestamp, MAX_DATA_LEN};

/// The fast path of [`super::parse_bytes`]: only the canonical `candump -l` shape,
/// `(SECS.FRAC) IFACE ID#HEX` or `ID##FHEX`, single spaces, an optional ` R`/` T`, a standard
/// id <= 7FF or an extended id without flag bits, printable-ASCII interface name; `None` for
/// anything else (blank, malformed, remote, error frame, raw DLC, dots, tabs, ...), which
/// the general parser then handles. Whenever this returns a frame, the general parser returns
/// the same frame for the same line (the tests below check both on every fixture line and on
/// random mutations); it just gets there in one pass with no field splitting.
#[inline]
pub(super) fn parse_canonical(line: &[u8]) -> Option<TimedFrame> {
    let mut s = line;
    if let [rest @ .., b'\n'] = s {
        s = rest;
    }
    while let [rest @ .., b'\r'] = s {
        s = rest;
    }
    let (tf, i) = canonical_head(s, &mut IfaceCache::default())?;
    // The end of the line, or ` R` / ` T` and the end.
    match &s[i..] {
        [] | [b' ', b'R' | b'T'] => Some(tf),
        _ => None,
    }
}

/// The last two interface names seen, so that a log of one or two interfaces (`can0` in,
/// `can1` out, interleaved) does not validate the same name on every line.
#[derive(Debug, Default, Clone, Copy)]
pub(super) struct IfaceCache {
    /// The name's bytes (at most 15) as a little-endian `u128`, its length, the validated
    /// name: the latest first.
    last: Option<(u128, usize, IfaceName)>,
    prev: Option<(u128, usize, IfaceName)>,
}

impl IfaceCache {
    /// The name `s[start..end]` (at most 15 bytes). With 16 bytes of `s` from `start` (a
    /// canonical line has them) it is compared as one masked `u128`.
    #[inline]
    fn get(&mut self, s: &[u8], start: usize, end: usize) -> Option<IfaceName> {
        let len = end.checked_sub(start)?;
        let Some(Ok(w)) = s.get(start..start + 16).map(<[u8; 16]>::try_from) else {
            return IfaceName::new(core::str::from_utf8(s.get(start..end)?).ok()?);
        };
        // len <= 15: the shift is at most 120.
        let key = u128::from_le_bytes(w) & ((1u128 << (8 * len.min(15))) - 1);
        match (self.last, self.prev) {
            (Some((k, l, name)), _) if k == key && l == len => return Some(name),
            (_, Some((k, l, name))) if k == key && l == len => {
                core::mem::swap(&mut self.last, &mut self.prev);
                return Some(name);
            }
            _ => {}
        }
        let name = IfaceName::new(core::str::from_utf8(s.get(start..end)?).ok()?)?;
        self.prev = self.last.replace((key, len, name));
        Some(name)
    }
}

/// The frame of a canonical line (see [`parse_canonical`]) up to the end of its data: the
/// frame and the index just after the last data digit, or `None` (not canonical, or `s` ends
/// inside the line). What follows the data is the caller's to check.
#[inline]
pub(super) fn canonical_head(s: &[u8], ifaces: &mut IfaceCache) -> Option<(TimedFrame, usize)> {
    // `(SECS.FRAC) ` with 1..=20 second digits and 1..=9 fraction digits.
    if s.first() != Some(&b'(') {
        return None;
    }
    // The usual shape, `(SSSSSSSSSS.UUUUUU) `, with word-at-a-time digits; any other shape
    // digit by digit ([`general_time`], the same value for this one).
    let (time, mut i) = match ten_dot_six(s) {
        Some(t) => t,
        None => general_time(s)?,
    };
    let time = Timestamp(time);
    // IFACE: 1..=15 printable ASCII bytes other than `/`, then one space.
    let iface_start = i;
    while let Some(&c) = s.get(i) {
        if c == b' ' {
            break;
        }
        if !(0x21..0x7F).contains(&c) || c == b'/' {
            return None;
        }
        i += 1;
    }
    if i == iface_start || i - iface_start > 15 || s.get(i) != Some(&b' ') {
        return None;
    }
    let iface = ifaces.get(s, iface_start, i)?;
    i += 1;
    canonical_frame(s, i, time, iface)
}

/// Eight ASCII digits (the first in the low byte) → their value, or `None` if one is not a
/// digit. (A byte below `0`, or at or above `:`, sets its high bit in one of the two terms; a
/// borrow or carry between bytes needs such a byte: the check never accepts a non-digit.)
#[inline]
fn eight_digits(w: u64) -> Option<u64> {
    const ZEROS: u64 = 0x3030_3030_3030_3030;
    if (w.wrapping_sub(ZEROS) | w.wrapping_add(0x4646_4646_4646_4646)) & 0x8080_8080_8080_8080 != 0
    {
        return None;
    }
    // Digit pairs, then quads, then all eight (Lemire's SWAR parse).
    let d = w - ZEROS;
    let d = d.wrapping_mul(10).wrapping_add(d >> 8);
    let d = ((d & 0x0000_00FF_0000_00FF)
        .wrapping_mul(100 + (1_000_000 << 32))
        .wrapping_add(((d >> 16) & 0x0000_00FF_0000_00FF).wrapping_mul(1 + (10_000 << 32))))
        >> 32;
    Some(d)
}

/// `(SSSSSSSSSS.UUUUUU) ` (10 second digits, 6 fraction digits: candump's own format) →
/// nanoseconds and the index after the `) `.
#[inline]
fn ten_dot_six(s: &[u8]) -> Option<(u64, usize)> {
    let h = s.get(..20)?;
    if h[11] != b'.' || h[18] != b')' || h[19] != b' ' {
        return None;
    }
    let word = |a: usize| {
        h.get(a..a + 8)
            .and_then(|b| <[u8; 8]>::try_from(b).ok())
            .map(u64::from_le_bytes)
    };
    let hi = eight_digits(word(1)?)?;
    let (s9, s10) = (h[9].wrapping_sub(b'0'), h[10].wrapping_sub(b'0'));
    if s9 > 9 || s10 > 9 {
        return None;
    }
    let secs = hi * 100 + u64::from(s9) * 10 + u64::from(s10);
    // Bytes 10..18 are `S.UUUUUU`: the first two replaced by `00`.
    let frac = eight_digits((word(10)? & !0xFFFF) | 0x3030)?;
    let t = secs * 1_000_000_000 + frac * 1_000;
    // Later than the latest time: the general parser says so.
    (t <= Timestamp::LATEST.0).then_some((t, 20))
}

/// `(SECS.FRAC) ` with 1..=20 second digits and 1..=9 fraction digits → nanoseconds and the
/// index after the `) `.
#[inline]
fn general_time(s: &[u8]) -> Option<(u64, usize)> {
    let mut i = 1;
    let mut secs: u64 = 0;
    while let Some(&c) = s.get(i) {
        let d = c.wrapping_sub(b'0');
        if d > 9 {
            break;
        }
        secs = secs.checked_mul(10)?.checked_add(u64::from(d))?;
        i += 1;
    }
    if i == 1 || i > 21 || s.get(i) != Some(&b'.') {
        return None;
    }
    i += 1;
    let frac_start = i;
    let mut ns: u64 = 0;
    while let Some(&c) = s.get(i) {
        let d = c.wrapping_sub(b'0');
        if d > 9 {
            break;
        }
        ns = ns * 10 + u64::from(d);
        i += 1;
        if i - frac_start > 9 {
            return None;
        }
    }
    let frac_len = i - frac_start;
    if frac_len == 0 || s.get(i..i + 2) != Some(b") ") {
        return None;
    }
    ns *= POW10[9 - frac_len];
    let t = secs.checked_mul(1_000_000_000)?.checked_add(ns)?;
    (t <= Timestamp::LATEST.0).then_some((t, i + 2))
}

/// The rest of [`canonical_head`] from the id at `s[i..]`.
#[inline]
fn canonical_frame(
    s: &[u8],
    mut i: usize,
    time: Timestamp,
    iface: IfaceName,
) -> Option<(TimedFrame, usize)> {
    // ID: 3 or 8 hex digits, then `#`.
    let id_start = i;
    let mut raw: u32 = 0;
    while let Some(&c) = s.get(i) {
        let v = HEX_VAL[usize::from(c)];
        if v > 0xF || i - id_start >= 8 {
            break;
        }
        raw = (raw << 4) | u32::from(v);
        i += 1;
    }
    let id = match i - id_start {
        3 if raw <= 0x7FF => CanId::Standard(raw as u16),
        8 if raw & 0xE000_0000 == 0 => CanId::Extended(raw),
        _ => return None,
    };
    if s.get(i) != Some(&b'#') {
        return None;
    }
    i += 1;
    let mut fd_flags = None;
    if s.get(i) == Some(&b'#') {
        let f = HEX_VAL[usize::from(*s.get(i + 1)?)];
        if f > 0xF {
            return None;
        }
        fd_flags = Some(FdFlags(f));
        i += 2;
    }
    // Hex pairs up to the end of the field: four bytes (eight digits) at a time while they
    // are all hex digits, then pair by pair.
    let mut buf = [0u8; MAX_DATA_LEN];
    let mut n = 0;
    while n + 4 <= MAX_DATA_LEN {
        let Some(Ok(c)) = s.get(i..i + 8).map(<[u8; 8]>::try_from) else {
            break;
        };
        let h = |k: usize| HEX_VAL[usize::from(c[k])];
        let (h0, h1, h2, h3, h4, h5, h6, h7) = (h(0), h(1), h(2), h(3), h(4), h(5), h(6), h(7));
        if (h0 | h1 | h2 | h3 | h4 | h5 | h6 | h7) > 0xF {
            break;
        }
        buf[n..n + 4].copy_from_slice(&[
            (h0 << 4) | h1,
            (h2 << 4) | h3,
            (h4 << 4) | h5,
            (h6 << 4) | h7,
        ]);
        n += 4;
        i += 8;
    }
    while let Some(pair) = s.get(i..i + 2) {
        let (hi, lo) = (HEX_VAL[usize::from(pair[0])], HEX_VAL[usize::from(pair[1])]);
        if (hi | lo) > 0xF || n == MAX_DATA_LEN {
            break;
        }
        buf[n] = (hi << 4) | lo;
        n += 1;
        i += 2;
    }
    // `buf` is zero after the `n` decoded bytes: the frame takes it as it is.
    let frame = match fd_flags {
        None if n <= 8 => Frame::data_from_padded(id, false, FdFlags::default(), buf, n),
        Some(flags) if matches!(n, 0..=8 | 12 | 16 | 20 | 24 | 32 | 48 | 64) => {
            Frame::data_from_padded(id, true, flags, buf, n)
        }
        _ => return None,
    };
    Some((TimedFrame { time, iface, frame }, i.min(s.len())))
}

/// Powers of ten for padding a 1..=9 digit fraction to nanoseconds.
const POW10: [u64; 10] = [
    1,
    10,
    100,
    1_000,
    10_000,
    100_000,
    1_000_000,
    10_000_000,
    100_000_000,
    1_000_000_000,
];

#[cfg(test)]
mod tests {
    use super::*;
    use crate::candump::parse::parse_general;

    #[test]
    fn word_at_a_time_timestamp_agrees_with_the_digit_loop() {
        // Every byte value at every position of candump's own shape (and one byte further):
        // whenever the word-at-a-time parse accepts, the digit loop gives the same time.
        let mut accepted = 0;
        for base in [
            &b"(1765686000.000300) can0"[..],
            b"(0000000000.000000) x",
            b"(1199999999.999999) y",
        ] {
            // (the third: nines wherever a mutation keeps the time within Timestamp::LATEST)
            assert_eq!(
                ten_dot_six(base),
                general_time(base),
                "{}",
                String::from_utf8_lossy(base)
            );
            for at in 0..21 {
                for b in 0..=255u8 {
                    let mut l = base.to_vec();
                    l[at] = b;
                    if let Some(t) = ten_dot_six(&l) {
                        assert_eq!(Some(t), general_time(&l), "{}", String::from_utf8_lossy(&l));
                        accepted += 1;
                    }
                }
            }
        }
        // Per base: any byte at 0 (the caller checks the `(`) and at 20 (after the shape), the
        // original `.`, `)`, ` `, and each of the 10 digits at each of the 16 digit positions.
        // Less one: `(9765686000.000300)`, after Timestamp::LATEST.
        assert_eq!(accepted, 3 * (256 + 256 + 3 + 16 * 10) - 1, "{accepted}");
        // After Timestamp::LATEST: refused by both.
        for late in [&b"(9999999999.999999) y"[..], b"(9223372036.854776) y"] {
            assert_eq!(
                (ten_dot_six(late), general_time(late)),
                (None, None),
                "{}",
                String::from_utf8_lossy(late)
            );
        }
        assert!(ten_dot_six(b"(9223372036.854775) y").is_some());
        // Eight digits against the plain loop, and a non-digit anywhere is refused.
        let mut x = 0x9E37_79B9_7F4A_7C15u64;
        for _ in 0..100_000 {
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            let digits: [u8; 8] = core::array::from_fn(|k| b'0' + ((x >> (5 * k)) % 10) as u8);
            let want = digits
                .iter()
                .fold(0u64, |v, &d| v * 10 + u64::from(d - b'0'));
            assert_eq!(eight_digits(u64::from_le_bytes(digits)), Some(want));
            let mut bad = digits;
            bad[(x >> 50) as usize % 8] = (x >> 56) as u8;
            let ok = bad.iter().all(u8::is_ascii_digit);
            assert_eq!(
                eight_digits(u64::from_le_bytes(bad)).is_some(),
                ok,
                "{bad:?}"
            );
        }
    }

    /// Whenever the one-pass fast path accepts a line, the general parser gives the same
    /// frame: every line of the fixture logs, hand-picked edge cases and 200 random one-byte
    /// mutations of each (replace, insert, delete with bytes that matter to the syntax).
    #[test]
    fn canonical_fast_path_agrees_with_the_general_parser() {
        use rand::{RngExt, SeedableRng};
        let dir = concat!(env!("CARGO_MANIFEST_DIR"), "/../../tests/data/logs/");
        let robot = std::fs::read(format!("{dir}robot_5ms.log")).unwrap_or_default();
        let odd = std::fs::read(format!("{dir}odd.log")).unwrap_or_default();
        let mut lines: Vec<Vec<u8>> = robot
            .split(|&c| c == b'\n')
            .chain(odd.split(|&c| c == b'\n'))
            .map(<[u8]>::to_vec)
            .collect();
        let robot_lines = robot
            .split(|&c| c == b'\n')
            .filter(|l| !l.is_empty())
            .count();
        assert!(robot_lines > 90, "fixture read");
        for extra in [
            "(1.5) can0 123#",
            "(0.123456789) vcan1 7ff#0a0B",
            "(18446744073.709551615) can0 123#00",
            "(18446744073.709551616) can0 123#00",
            "(99999999999999999999.0) can0 123#00",
            "(1436509052.249713) can0 800#00",
            "(1436509052.249713) can0 1FFFFFFF#00",
            "(1436509052.249713) can0 3FFFFFFF#00",
            "(1436509052.249713) can0 123#001122334455667788",
            "(1436509052.249713) can0 123##F00112233445566778899AABB",
            "(1436509052.249713) can0 123##100112233445566778899AA",
            "(1436509052.249713) can0 123#0011 R\r\n",
            "(1436509052.249713) can0 123#0011 T ",
            "(1436509052.249713) can0 123#0011 X",
            "(1436509052.249713) abcdefghijklmnop 123#00",
            "(1436509052.249713) abcdefghijklmno 123#00",
            "(1436509052.249713) c\u{e9} 123#00",
            "(1436509052.249713) can0 123#11.22",
            "(1436509052.249713)\tcan0 123#00",
        ] {
            lines.push(extra.as_bytes().to_vec());
        }
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(0xFA57);
        let alphabet = b"0123456789abcdefABCDEF#(). RT_\t\r\n/x\x00\xff";
        let (mut fast, mut checked) = (0, 0);
        let mut check = |l: &[u8]| {
            checked += 1;
            if let Some(f) = parse_canonical(l) {
                fast += 1;
                assert_eq!(
                    parse_general(l, 7),
                    Ok(Some(f)),
                    "{}",
                    String::from_utf8_lossy(l)
                );
            }
        };
        for base in &lines {
            check(base);
            for _ in 0..200 {
                let mut l = base.clone();
                let c = alphabet[rng.random_range(0..alphabet.len())];
                let at = rng.random_range(0..=l.len());
                match rng.random_range(0..3u8) {
                    0 if at < l.len() => l[at] = c,
                    1 => l.insert(at, c),
                    _ if at < l.len() => {
                        l.remove(at);
                    }
                    _ => l.push(c),
                }
                check(&l);
            }
        }
        // The fast path must really be the common path: every robot_5ms.log line takes it.
        let robot_fast = robot
            .split(|&c| c == b'\n')
            .filter(|l| !l.is_empty() && parse_canonical(l).is_some())
            .count();
        assert_eq!(robot_fast, robot_lines);
        assert!(fast > 5_000 && checked > 20_000, "fast {fast} of {checked}");
    }
}
