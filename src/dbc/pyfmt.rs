//! Number formatting exactly as Python's `str()` prints it, so that decoded frames print
//! byte-for-byte like `cantools decode` (which formats values with f-strings, i.e. `str(value)`).
//!
//! - `int`: decimal digits.
//! - `float` (`repr`, "short" style): the shortest digit string that round-trips, in fixed
//!   notation when the decimal exponent `e` (value = d.ddd × 10^e) satisfies `-4 <= e < 16`,
//!   always with at least one digit after the point (`1.0`); otherwise scientific with the
//!   mantissa's point only when it has more than one digit and an exponent of at least two
//!   digits with sign (`1e-05`, `1.5e+16`). `inf`, `-inf`, `nan`, `-0.0`.
//!
//! Rust's `{:e}` also prints the shortest round-tripping digits, so only the layout differs.
//! No heap allocation: digits go through a small stack buffer.

use core::fmt::{self, Write};

/// A fixed-capacity stack string for formatting without allocation.
pub(crate) struct StackBuf<const N: usize> {
    buf: [u8; N],
    len: usize,
}

impl<const N: usize> StackBuf<N> {
    pub(crate) const fn new() -> Self {
        Self { buf: [0; N], len: 0 }
    }
    pub(crate) fn as_bytes(&self) -> &[u8] {
        &self.buf[..self.len]
    }
}

impl<const N: usize> Write for StackBuf<N> {
    fn write_str(&mut self, s: &str) -> fmt::Result {
        let b = s.as_bytes();
        let end = self.len.checked_add(b.len()).ok_or(fmt::Error)?;
        if end > N {
            return Err(fmt::Error);
        }
        self.buf[self.len..end].copy_from_slice(b);
        self.len = end;
        Ok(())
    }
}

/// Write `x` as Python's `repr(float)` does.
pub fn write_py_float(w: &mut impl Write, x: f64) -> fmt::Result {
    if x.is_nan() {
        return w.write_str("nan");
    }
    if x.is_infinite() {
        return w.write_str(if x < 0.0 { "-inf" } else { "inf" });
    }
    if x.is_sign_negative() {
        w.write_char('-')?;
    }
    let a = x.abs();
    if a == 0.0 {
        return w.write_str("0.0");
    }
    let mut sci = StackBuf::<40>::new();
    write!(sci, "{a:e}")?;
    let s = sci.as_bytes();
    let e_pos = s.iter().position(|&c| c == b'e').ok_or(fmt::Error)?;
    let mut digits = StackBuf::<24>::new();
    for &c in &s[..e_pos] {
        if c.is_ascii_digit() {
            digits.write_char(c as char)?;
        }
    }
    let exp: i32 = core::str::from_utf8(&s[e_pos + 1..]).ok().and_then(|t| t.parse().ok()).ok_or(fmt::Error)?;
    let d = digits.as_bytes();
    let dstr = core::str::from_utf8(d).map_err(|_| fmt::Error)?;
    let n = d.len() as i32;
    if !(-4..16).contains(&exp) {
        w.write_str(&dstr[..1])?;
        if n > 1 {
            w.write_char('.')?;
            w.write_str(&dstr[1..])?;
        }
        let sign = if exp < 0 { '-' } else { '+' };
        write!(w, "e{sign}{:02}", exp.unsigned_abs())
    } else if exp >= 0 {
        let int_len = exp + 1;
        if n <= int_len {
            w.write_str(dstr)?;
            for _ in 0..(int_len - n) {
                w.write_char('0')?;
            }
            w.write_str(".0")
        } else {
            w.write_str(&dstr[..int_len as usize])?;
            w.write_char('.')?;
            w.write_str(&dstr[int_len as usize..])
        }
    } else {
        w.write_str("0.")?;
        for _ in 0..(-exp - 1) {
            w.write_char('0')?;
        }
        w.write_str(dstr)
    }
}

#[cfg(test)]
mod tests {
    use super::write_py_float;

    fn py(x: f64) -> String {
        let mut s = String::new();
        let _ = write_py_float(&mut s, x);
        s
    }

    #[test]
    fn matches_python_repr() {
        // Expected strings are what CPython 3.11 prints for repr(x).
        let cases: &[(f64, &str)] = &[
            (0.0, "0.0"),
            (-0.0, "-0.0"),
            (1.0, "1.0"),
            (-2.5, "-2.5"),
            (0.1, "0.1"),
            (0.0002, "0.0002"),
            (0.0001, "0.0001"),
            (0.00001, "1e-05"),
            (1.5e-7, "1.5e-07"),
            (123456.789, "123456.789"),
            (1e15, "1000000000000000.0"),
            (1e16, "1e+16"),
            (1.2345678901234567e16, "1.2345678901234568e+16"),
            (3.4e38, "3.4e+38"),
            (f64::from(0.1f32), "0.10000000149011612"),
            (f64::INFINITY, "inf"),
            (f64::NEG_INFINITY, "-inf"),
            (f64::NAN, "nan"),
            (5e-324, "5e-324"),
            (1.7976931348623157e308, "1.7976931348623157e+308"),
            (-6.5536, "-6.5536"),
            (100.0, "100.0"),
        ];
        for (x, want) in cases {
            assert_eq!(py(*x), *want, "formatting {x:?}");
        }
    }
}
