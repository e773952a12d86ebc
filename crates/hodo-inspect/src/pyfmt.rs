//! Number formatting exactly as Python's `str()` prints it, so that decoded frames print
//! byte-for-byte like `cantools decode` (which formats values with f-strings, i.e. `str(value)`).
//! The one Python number formatter of the project: [`crate::cantools`] and [`crate::dump`]
//! both print through it.
//!
//! - `int`: decimal digits ([`PyIntBuf`]).
//! - `float` (`repr`, "short" style, [`PyFloatBuf`]): the shortest digit string that
//!   round-trips and, of the candidates of that length, the one nearest to the value, **exact
//!   ties to the even last digit** (David Gay's `dtoa` mode 0, which CPython uses). Fixed
//!   notation when the decimal exponent `e` (value = d.ddd × 10^e) satisfies `-4 <= e < 16`,
//!   always with at least one digit after the point (`1.0`); otherwise scientific, the
//!   mantissa's point only when it has more than one digit, an exponent of at least two
//!   digits with sign (`1e-05`, `1.5e+16`). `inf`, `-inf`, `nan`, `-0.0`.
//!
//! The digits come from `zmij` (Schubfach: shortest, nearest, ties to even, as Gay's); only
//! the layout outside `zmij`'s fixed range is done here. Rust's own `{:e}` is *not* usable: on
//! an exact tie it may take the upper candidate (`3.52060699462890625` → `…063`, Python
//! `…062`); such ties are common among widened f32 values. Checked against Python's `repr` on
//! 9022 values (`tests/data/logs/py_float_repr.txt`, `scripts/gen_dump_fixtures.py`) and on 38
//! exact ties (`tests/data/py_float_ties.txt`, `scripts/gen_py_float_ties.py`).
//!
//! Scaled-integer signals with decimal scale and offset (`0.0002 V`) take a decimal fast path
//! when it provably gives the same text ([`DecimalScale`], [`PyFloatBuf::format_scaled`]);
//! everything else goes through `zmij`.
//!
//! No heap allocation and no `core::fmt` machinery: digits go to small stack buffers
//! (`heapless::Vec`) and come back as `&str`.

use core::fmt::{self, Write};
use heapless::Vec as StackVec;

/// Scratch space for [`PyFloatBuf::format`]; cheap to create (no initialisation of the digit
/// buffer), reusable.
pub struct PyFloatBuf {
    digits: zmij::Buffer,
    /// Scientific layouts (longest: `-2.2250738585072014e-308`, 24 bytes) and the decimal
    /// fast path's text (right-aligned in all [`TEXT_CAP`] bytes).
    text: StackVec<u8, TEXT_CAP>,
}

/// Capacity of [`PyFloatBuf`]'s text.
const TEXT_CAP: usize = 32;

impl fmt::Debug for PyFloatBuf {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str("PyFloatBuf")
    }
}

impl Default for PyFloatBuf {
    fn default() -> Self {
        Self::new()
    }
}

impl PyFloatBuf {
    /// A fresh buffer.
    #[inline]
    pub fn new() -> Self {
        Self {
            digits: zmij::Buffer::new(),
            text: StackVec::new(),
        }
    }

    /// `repr(x)` as Python prints it (see the module docs).
    #[inline]
    pub fn format(&mut self, x: f64) -> &str {
        let a = x.abs();
        if (1e-4..1e16).contains(&a) {
            // zmij's own layout is Python's in this range (fixed, at least one decimal; zmij
            // is fixed for decimal exponents -5..=15), sign included.
            return self.digits.format_finite(x);
        }
        self.format_other(x)
    }

    /// `repr(x)` for `x`, the physical value of raw value `raw` of a signal with this
    /// decimal scale (see [`DecimalScale`]): the decimal `(raw·c + o)·10^-k` when it is
    /// `repr(x)`, else [`PyFloatBuf::format`].
    #[inline]
    pub fn format_scaled(&mut self, x: f64, raw: i64, d: &DecimalScale) -> &str {
        core::str::from_utf8(self.format_scaled_bytes(x, raw, d)).unwrap_or("")
    }

    /// [`PyFloatBuf::format_scaled`] as bytes (ASCII), without the UTF-8 check.
    #[inline]
    pub fn format_scaled_bytes(&mut self, x: f64, raw: i64, d: &DecimalScale) -> &[u8] {
        match self.scaled_fast(x, raw, d) {
            Some(len) => self.text.get(TEXT_CAP - len..).unwrap_or_default(),
            None => self.format(x).as_bytes(),
        }
    }

    /// The fast path of [`PyFloatBuf::format_scaled`]: the text right-aligned in `text`,
    /// its length; `None` when not applicable.
    #[inline]
    fn scaled_fast(&mut self, x: f64, raw: i64, d: &DecimalScale) -> Option<usize> {
        let n = raw.checked_mul(d.c)?.checked_add(d.o)?;
        let mut u = n.unsigned_abs();
        let mut frac = usize::from(d.k);
        if u == 0
            || u >= POW10_I64[15] as u64
            || (n as f64) / POW10_F64[frac] != x
            || x.abs() < 1e-4
        {
            return None;
        }
        // Trailing zeros of the fraction go (u != 0: the loop ends).
        while frac > 0 && u % 10 == 0 {
            u /= 10;
            frac -= 1;
        }
        // Right to left: at most 15 digits, the point, a `0` (integral value, or the integer
        // part of `0.0012`) and the sign: 18 bytes of the 32. Two digits at a time.
        self.text.clear();
        self.text.resize(TEXT_CAP, 0).ok()?;
        let b = self.text.as_mut_slice();
        let mut i = b.len();
        if frac == 0 {
            i -= 2;
            b[i..i + 2].copy_from_slice(b".0");
        } else {
            // The fraction: `frac` digits (leading zeros included), then the point.
            let mut left = frac;
            while left >= 2 {
                let r = (u % 100) as usize;
                u /= 100;
                i -= 2;
                b[i..i + 2].copy_from_slice(&DIGIT_PAIRS[2 * r..2 * r + 2]);
                left -= 2;
            }
            if left == 1 {
                i -= 1;
                b[i] = b'0' + (u % 10) as u8;
                u /= 10;
            }
            i -= 1;
            b[i] = b'.';
        }
        while u >= 100 {
            let r = (u % 100) as usize;
            u /= 100;
            i -= 2;
            b[i..i + 2].copy_from_slice(&DIGIT_PAIRS[2 * r..2 * r + 2]);
        }
        if u >= 10 {
            i -= 2;
            b[i..i + 2].copy_from_slice(&DIGIT_PAIRS[2 * u as usize..2 * u as usize + 2]);
        } else {
            i -= 1;
            b[i] = b'0' + u as u8;
        }
        if n < 0 {
            i -= 1;
            b[i] = b'-';
        }
        Some(b.len() - i)
    }

    /// Everything outside the fixed range: zero, non-finite, scientific notation.
    #[cold]
    fn format_other(&mut self, x: f64) -> &str {
        if x.is_nan() {
            return "nan";
        }
        if x.is_infinite() {
            return if x < 0.0 { "-inf" } else { "inf" };
        }
        if x == 0.0 {
            return if x.is_sign_negative() { "-0.0" } else { "0.0" };
        }
        let Some((digits, exp)) = split_decimal(self.digits.format_finite(x.abs()).as_bytes())
        else {
            return "nan"; // not reached: zmij prints digits, a point and an exponent only
        };
        let d = digits.as_slice();
        // At most 1 + 17 + 1 + 1 + 1 + 3 bytes: every push fits the 32.
        let t = &mut self.text;
        t.clear();
        if x.is_sign_negative() {
            let _ = t.push(b'-');
        }
        // |x| < 1e-4 or >= 1e16: the decimal exponent is outside -4..16 here.
        let _ = t.push(d[0]);
        if d.len() > 1 {
            let _ = t.push(b'.');
            let _ = t.extend_from_slice(&d[1..]);
        }
        let _ = t.push(b'e');
        let _ = t.push(if exp < 0 { b'-' } else { b'+' });
        let e = exp.unsigned_abs();
        if e >= 100 {
            let _ = t.push(b'0' + (e / 100) as u8);
        }
        let _ = t.push(b'0' + (e / 10 % 10) as u8);
        let _ = t.push(b'0' + (e % 10) as u8);
        // ASCII by construction.
        core::str::from_utf8(t).unwrap_or("")
    }
}

/// `10^k` for `k` = 0..=15, exact in `f64` and `i64`.
const POW10_F64: [f64; 16] = [
    1e0, 1e1, 1e2, 1e3, 1e4, 1e5, 1e6, 1e7, 1e8, 1e9, 1e10, 1e11, 1e12, 1e13, 1e14, 1e15,
];
const POW10_I64: [i64; 16] = {
    let mut t = [1i64; 16];
    let mut i = 1;
    while i < 16 {
        t[i] = t[i - 1] * 10;
        i += 1;
    }
    t
};

/// The scale and offset of a scaled-integer signal as decimals with a common exponent:
/// `scale` is the `f64` nearest to `c·10^-k` and `offset` the one nearest to `o·10^-k`
/// (`0.0002` → `c = 2, k = 4`; `0.05, -40` → `5, -4000, 2`). Found once per signal
/// ([`DecimalScale::new`]); then [`PyFloatBuf::format_scaled`] prints most values of the
/// signal with integer arithmetic instead of the shortest-digits search.
///
/// # Why the fast path prints `repr(v)`
/// For a raw value `r` the physical value is `v = r·scale + offset` in `f64` (the codec's
/// arithmetic, unchanged). Let `n = r·c + o` (exact, in `i64`) and `D = n·10^-k`, the value
/// the DBC's decimals describe. The fast path is taken only when
/// 1. `1 <= |n| < 10^15` (so `D` has at most 15 significant digits) and `1e-4 <= |v|`, and
/// 2. `v == (n as f64) / 10^k`: both operands are exact (`|n| < 2^53`, `10^k <= 10^15`), so
///    IEEE division returns the double nearest to `D` (Clinger's fast path): `D` round-trips
///    to `v`.
///
/// Any two distinct decimals of at most 15 significant digits in the normal range are distinct
/// doubles (`DBL_DIG = 15`). Python's `repr(v)` is the shortest decimal that round-trips to
/// `v`; it is no longer than `D`, so it has at most 15 digits too and, rounding to the same
/// `v`, is `D` itself. `D` is then printed with `repr`'s layout for `1e-4 <= |v| < 1e16`:
/// fixed notation, trailing zeros stripped, at least one digit after the point (`1.0`); `D`
/// and `v` lie on the same side of `1e-4` (a decimal below `0.0001` rounds to at most the
/// double of `0.0001`, and only `0.0001` itself rounds to it). Everything else — zero (whose
/// sign `n` does not know), `|v| < 1e-4`, a `v` that is not the double of `D` (e.g.
/// `17510·0.0002 = 3.5020000000000002`), overflow — goes to [`PyFloatBuf::format`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct DecimalScale {
    c: i64,
    o: i64,
    k: u8,
}

impl DecimalScale {
    /// The smallest `k <= 15` for which both `scale` and `offset` are `f64` parses of
    /// decimals with `k` places; `None` when there is none or `scale` is 0.
    pub fn new(scale: f64, offset: f64) -> Option<Self> {
        (0..POW10_F64.len()).find_map(|k| {
            let c = decimal_at(scale, k)?;
            let o = decimal_at(offset, k)?;
            (c != 0).then_some(Self { c, o, k: k as u8 })
        })
    }
}

/// `n` with `x` the `f64` nearest to `n·10^-k` (`|n| < 2^53`: the division is exact-operand,
/// correctly rounded), if there is such an `n` near `x·10^k`.
fn decimal_at(x: f64, k: usize) -> Option<i64> {
    let p = POW10_F64[k];
    let n = (x * p).round();
    if !n.is_finite() || n.abs() >= 9_007_199_254_740_992.0 {
        return None;
    }
    (n / p == x).then_some(n as i64)
}

/// Up to 24 significant digits.
type Digits = StackVec<u8, 24>;

/// A positive decimal in fixed (`123.45`, `0.001`, `100`) or scientific (`1.5e-7`, `1e16`,
/// `1E+16`) notation → (significant digits without leading/trailing zeros, decimal exponent of
/// the first digit).
fn split_decimal(s: &[u8]) -> Option<(Digits, i32)> {
    let (mant, sci_exp) = match s.iter().position(|&c| c == b'e' || c == b'E') {
        Some(p) => (
            &s[..p],
            core::str::from_utf8(&s[p + 1..])
                .ok()?
                .parse::<i32>()
                .ok()?,
        ),
        None => (s, 0),
    };
    let dot = mant.iter().position(|&c| c == b'.').unwrap_or(mant.len());
    let mut d = Digits::new();
    let mut exp = None;
    for (i, &c) in mant.iter().enumerate() {
        if c == b'.' {
            continue;
        }
        if !c.is_ascii_digit() {
            return None;
        }
        if d.is_empty() && c == b'0' {
            continue;
        }
        if d.is_empty() {
            // Position of this digit relative to the point.
            exp = Some(if i < dot {
                (dot - i - 1) as i32
            } else {
                -((i - dot) as i32)
            });
        }
        d.push(c).ok()?;
    }
    while d.len() > 1 && d.last() == Some(&b'0') {
        d.pop();
    }
    Some((d, exp? + sci_exp))
}

/// Scratch space for [`PyIntBuf::format`] (Python `str(int)`).
#[derive(Debug)]
pub struct PyIntBuf {
    buf: [u8; 40],
}

impl Default for PyIntBuf {
    fn default() -> Self {
        Self::new()
    }
}

impl PyIntBuf {
    /// A fresh buffer.
    #[inline]
    pub const fn new() -> Self {
        Self { buf: [0; 40] }
    }

    /// Decimal digits of `v`, `-` when negative (40 bytes hold any `i128`).
    #[inline]
    pub fn format(&mut self, v: i128) -> &str {
        core::str::from_utf8(self.format_bytes(v)).unwrap_or("")
    }

    /// [`PyIntBuf::format`] as bytes (ASCII), without the UTF-8 check.
    #[inline]
    pub fn format_bytes(&mut self, v: i128) -> &[u8] {
        let mut i = self.buf.len();
        let mut u = v.unsigned_abs();
        // u64 arithmetic for the usual sizes (u128 division is slow).
        while u > u128::from(u64::MAX) {
            i -= 1;
            self.buf[i] = b'0' + (u % 10) as u8;
            u /= 10;
        }
        let mut w = u as u64;
        // Two digits per division.
        while w >= 100 {
            let r = (w % 100) as usize;
            w /= 100;
            i -= 2;
            self.buf[i..i + 2].copy_from_slice(&DIGIT_PAIRS[2 * r..2 * r + 2]);
        }
        if w >= 10 {
            i -= 2;
            self.buf[i..i + 2].copy_from_slice(&DIGIT_PAIRS[2 * w as usize..2 * w as usize + 2]);
        } else {
            i -= 1;
            self.buf[i] = b'0' + w as u8;
        }
        if v < 0 {
            i -= 1;
            self.buf[i] = b'-';
        }
        &self.buf[i..]
    }
}

/// `00` to `99`.
static DIGIT_PAIRS: [u8; 200] = {
    let mut t = [0u8; 200];
    let mut i = 0;
    while i < 100 {
        t[2 * i] = b'0' + (i / 10) as u8;
        t[2 * i + 1] = b'0' + (i % 10) as u8;
        i += 1;
    }
    t
};

/// Write `x` as Python's `repr(float)` does.
pub fn write_py_float(w: &mut impl Write, x: f64) -> fmt::Result {
    w.write_str(PyFloatBuf::new().format(x))
}

/// Write `v` as Python's `str(int)` does.
pub fn write_py_int(w: &mut impl Write, v: i128) -> fmt::Result {
    w.write_str(PyIntBuf::new().format(v))
}

#[cfg(test)]
// The literals are the exact decimal expansions of the binary values under test.
#[allow(clippy::excessive_precision)]
mod tests {
    use super::{write_py_float, DecimalScale, PyFloatBuf, PyIntBuf, TEXT_CAP};

    fn py(x: f64) -> String {
        let mut s = String::new();
        let _ = write_py_float(&mut s, x);
        s
    }

    #[test]
    fn matches_python_repr() {
        // Expected strings are what CPython 3.11 prints for repr(x) (`python3 -c 'print(repr(x))'`).
        let cases: &[(f64, &str)] = &[
            (0.0, "0.0"),
            (-0.0, "-0.0"),
            (1.0, "1.0"),
            (-2.5, "-2.5"),
            (0.1, "0.1"),
            (0.0002, "0.0002"),
            (0.0001, "0.0001"),
            (0.00001, "1e-05"),
            (9.999999999999999e-05, "9.999999999999999e-05"),
            (0.00012345, "0.00012345"),
            (1.5e-7, "1.5e-07"),
            (1e-7, "1e-07"),
            (123456.789, "123456.789"),
            (1e15, "1000000000000000.0"),
            (9999999999999998.0, "9999999999999998.0"),
            (1e16, "1e+16"),
            (1.5e16, "1.5e+16"),
            (1.2345678901234567e16, "1.2345678901234568e+16"),
            (1.152921504606847e18, "1.152921504606847e+18"),
            (1e22, "1e+22"),
            (1e100, "1e+100"),
            (-1e300, "-1e+300"),
            (3.4e38, "3.4e+38"),
            (f64::from(0.1f32), "0.10000000149011612"),
            (f64::INFINITY, "inf"),
            (f64::NEG_INFINITY, "-inf"),
            (f64::NAN, "nan"),
            (5e-324, "5e-324"),
            (2.2250738585072014e-308, "2.2250738585072014e-308"),
            (-2.2250738585072014e-308, "-2.2250738585072014e-308"),
            (1.7976931348623157e308, "1.7976931348623157e+308"),
            (-6.5536, "-6.5536"),
            (100.0, "100.0"),
            (0.30000000000000004, "0.30000000000000004"),
            (-9.4643096923828125, "-9.464309692382812"),
            (0.5, "0.5"),
            (2.5e-5, "2.5e-05"),
        ];
        for (x, want) in cases {
            assert_eq!(py(*x), *want, "formatting {x:?}");
        }
    }

    /// `(hex bits, repr)` lines of a fixture → number of values checked.
    fn check_fixture(path: &str) -> usize {
        let text = std::fs::read_to_string(path).unwrap_or_default();
        let mut n = 0;
        for line in text.lines() {
            let (bits, want) = line.split_once(' ').unwrap_or_default();
            let x = f64::from_bits(u64::from_str_radix(bits, 16).unwrap_or_default());
            assert_eq!(py(x), want, "bits {bits}");
            n += 1;
        }
        n
    }

    /// Against Python's `repr()` of 9022 values (tests/data/logs/py_float_repr.txt,
    /// scripts/gen_dump_fixtures.py): widened f32, random f64 bit patterns, edge cases.
    #[test]
    fn floats_print_as_python_repr() {
        let n = check_fixture(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../../tests/data/logs/py_float_repr.txt"
        ));
        assert!(n > 9000, "fixture read ({n} values)");
    }

    /// Exact ties between two shortest candidates go to the even digit, as Python's repr
    /// (tests/data/py_float_ties.txt from scripts/gen_py_float_ties.py, which also asserts that
    /// every value there is an exact tie). Rounding ties up fails this, e.g. on
    /// `3.52060699462890625` (Python `3.5206069946289062`, tie-up `…063`).
    #[test]
    fn exact_ties_round_half_to_even_like_python() {
        let n = check_fixture(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../../tests/data/py_float_ties.txt"
        ));
        assert!(n >= 30, "fixture read ({n} values)");
        assert_eq!(py(3.52060699462890625), "3.5206069946289062");
        assert_eq!(py(-2.0265579223632812e-06), "-2.0265579223632812e-06");
    }

    /// The decimal fast path prints exactly what the shortest-digits path prints, for every
    /// raw value in ±20,000 and sampled raws up to 2^40, over many decimal scales (positive
    /// and negative, binary fractions too) and offsets; and it is taken for most values (else
    /// this test would only check the fallback).
    #[test]
    fn scaled_fast_path_equals_the_shortest_digits() {
        let scales = [
            0.1,
            0.01,
            0.001,
            0.0002,
            1e-5,
            0.05,
            0.0625,
            0.5,
            0.25,
            0.125,
            0.3,
            0.7,
            1.5,
            2.0,
            0.02,
            1e-4,
            -0.1,
            -0.001,
            -0.0002,
            0.00390625,
            3.0517578125e-5,
        ];
        let offsets = [
            0.0, -40.0, 0.5, 100.0, -0.25, 273.15, -1000.5, 0.001, -3.2768,
        ];
        let mut x = 0x2545_F491_4F6C_DD1Du64;
        let mut sampled = || {
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            (x >> 24) as i64 - (1i64 << 39)
        };
        let (mut fast, mut total) = (0u64, 0u64);
        for &scale in &scales {
            for &offset in &offsets {
                // 2^-15 needs 15 places: with a non-zero integral offset `o` would pass 2^53.
                let Some(d) = DecimalScale::new(scale, offset) else {
                    assert!(
                        scale == 3.0517578125e-5 && offset != 0.0,
                        "no decimal scale for {scale} / {offset}"
                    );
                    continue;
                };
                let raws = (-20_000i64..=20_000)
                    .chain((0..20_000).map(|_| sampled()))
                    .chain([i64::MAX, i64::MIN, 1 << 50, -(1 << 52)]);
                for raw in raws {
                    // The codec's arithmetic (Signal::physical).
                    let v = raw as f64 * scale + offset;
                    let mut a = PyFloatBuf::new();
                    let mut b = PyFloatBuf::new();
                    let took = a.scaled_fast(v, raw, &d);
                    let got = match took {
                        Some(len) => core::str::from_utf8(&a.text[TEXT_CAP - len..]).unwrap_or("?"),
                        None => a.format(v),
                    };
                    assert_eq!(got, b.format(v), "raw {raw} scale {scale} offset {offset}");
                    assert_eq!(a.format_scaled(v, raw, &d), b.format(v));
                    fast += u64::from(took.is_some());
                    total += 1;
                }
            }
        }
        assert!(fast * 2 > total, "fast path taken for {fast} of {total}");
        // What the DBC decimals are.
        assert_eq!(
            DecimalScale::new(0.0002, 0.0),
            Some(DecimalScale { c: 2, o: 0, k: 4 })
        );
        assert_eq!(
            DecimalScale::new(0.05, -40.0),
            Some(DecimalScale {
                c: 5,
                o: -4000,
                k: 2
            })
        );
        assert_eq!(DecimalScale::new(0.0, 1.0), None);
        assert_eq!(
            DecimalScale::new(f64::from(0.1f32), 0.0),
            None,
            "0.10000000149011612 needs 17 digits"
        );
        // Layouts: integral, leading zeros, negative, zero (fallback keeps the sign).
        let d = DecimalScale::new(0.0002, 0.0).unwrap_or_else(|| unreachable!());
        let mut b = PyFloatBuf::new();
        assert_eq!(b.format_scaled(1.0, 5000, &d), "1.0");
        assert_eq!(b.format_scaled(0.0002, 1, &d), "0.0002");
        assert_eq!(b.format_scaled(-6.5536, -32768, &d), "-6.5536");
        assert_eq!(
            b.format_scaled(3.5020000000000002, 17510, &d),
            "3.5020000000000002"
        );
        assert_eq!(b.format_scaled(-0.0, 0, &d), "-0.0");
        assert_eq!(b.format_scaled(0.0, 0, &d), "0.0");
    }

    #[test]
    fn ints_as_python_str() {
        let mut b = PyIntBuf::new();
        assert_eq!(b.format(0), "0");
        assert_eq!(b.format(-7), "-7");
        for v in [9i128, 10, 99, 100, 101, 999, 1000, 281782, -65536, 1 << 40] {
            assert_eq!(b.format(v), v.to_string());
        }
        assert_eq!(b.format(i128::from(i64::MIN)), "-9223372036854775808");
        assert_eq!(
            b.format(i128::from(u64::MAX) * 10 + 5),
            "184467440737095516155"
        );
        assert_eq!(
            b.format(i128::MIN),
            "-170141183460469231731687303715884105728"
        );
    }
}
