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
    let mut exp = exp;
    fix_tie(a, &mut digits, &mut exp)?;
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

/// Python (David Gay's dtoa) breaks an exact tie between two shortest candidates towards the
/// even last digit; Rust's shortest formatting may take the other one (`-9.4643096923828125`
/// prints as `…813` in Rust, `…812` in Python). Detect the tie with an exact expansion and
/// switch to the even candidate when it also round-trips.
fn fix_tie(a: f64, digits: &mut StackBuf<24>, exp: &mut i32) -> fmt::Result {
    let n = digits.len;
    if n == 0 || n >= 20 {
        return Ok(());
    }
    // Cheap screen: the (n+1)-th significant digit of the exact value must be 5.
    let mut probe = StackBuf::<48>::new();
    write!(probe, "{a:.n$e}")?;
    let pd: StackBuf<48> = sig_digits(probe.as_bytes())?;
    if pd.as_bytes().get(n) != Some(&b'5') {
        return Ok(());
    }
    // Exact expansion (a double has at most 767 significant digits).
    let mut exact = StackBuf::<840>::new();
    write!(exact, "{a:.800e}")?;
    let e_pos = exact.as_bytes().iter().position(|&c| c == b'e').ok_or(fmt::Error)?;
    let e_exp: i32 = core::str::from_utf8(&exact.as_bytes()[e_pos + 1..]).ok().and_then(|t| t.parse().ok()).ok_or(fmt::Error)?;
    let ed = sig_digits::<840>(exact.as_bytes())?;
    let eb = ed.as_bytes();
    if e_exp != *exp || eb.get(n) != Some(&b'5') || eb[n + 1..].iter().any(|&c| c != b'0') {
        return Ok(());
    }
    // Candidates: truncated (down) and down + 1 unit in the last place (up).
    let mut down = StackBuf::<24>::new();
    down.write_str(core::str::from_utf8(&eb[..n]).map_err(|_| fmt::Error)?)?;
    let mut up = StackBuf::<24>::new();
    up.write_str(core::str::from_utf8(&eb[..n]).map_err(|_| fmt::Error)?)?;
    let mut i = n;
    loop {
        if i == 0 {
            return Ok(()); // carry out of the top digit: leave Rust's choice
        }
        i -= 1;
        if up.buf[i] == b'9' {
            up.buf[i] = b'0';
        } else {
            up.buf[i] += 1;
            break;
        }
    }
    let even = if (down.buf[n - 1] - b'0') % 2 == 0 { down } else { up };
    if even.as_bytes() == digits.as_bytes() {
        return Ok(());
    }
    // Take it only if it round-trips.
    let mut text = StackBuf::<48>::new();
    let eb = even.as_bytes();
    text.write_char(eb[0] as char)?;
    text.write_char('.')?;
    text.write_str(core::str::from_utf8(&eb[1..]).map_err(|_| fmt::Error)?)?;
    write!(text, "0e{exp}")?;
    let back: Option<f64> = core::str::from_utf8(text.as_bytes()).ok().and_then(|t| t.parse().ok());
    if back == Some(a) {
        *digits = even;
    }
    Ok(())
}

/// The significant digits of a `{:e}`-formatted number (mantissa without the point).
fn sig_digits<const N: usize>(s: &[u8]) -> Result<StackBuf<N>, fmt::Error> {
    let mut out = StackBuf::<N>::new();
    for &c in s {
        if c == b'e' {
            break;
        }
        if c.is_ascii_digit() {
            out.write_char(c as char)?;
        }
    }
    Ok(out)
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
            (-9.4643096923828125, "-9.464309692382812"),
            (0.5, "0.5"),
            (2.5e-5, "2.5e-05"),
        ];
        for (x, want) in cases {
            assert_eq!(py(*x), *want, "formatting {x:?}");
        }
    }
}
