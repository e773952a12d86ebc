//! Float comparison and RMS for tests. The comparison has the semantics of Python's
//! `math.isclose` (and numpy's `isclose` with a symmetric tolerance), so a tolerance reads the
//! same everywhere.

/// `a` and `b` are equal, or both finite and `|a − b| <= rel_tol · max(|a|, |b|)`.
///
/// Infinities are close only to themselves; NaN is close to nothing (use [`isclose_or_nan`]
/// where NaN is an expected value).
pub fn isclose(a: f64, b: f64, rel_tol: f64) -> bool {
    isclose_abs(a, b, rel_tol, 0.0)
}

/// [`isclose`] with an absolute floor: `|a − b| <= max(rel_tol · max(|a|, |b|), abs_tol)`.
pub fn isclose_abs(a: f64, b: f64, rel_tol: f64, abs_tol: f64) -> bool {
    if a == b {
        return true;
    }
    if !(a.is_finite() && b.is_finite()) {
        return false;
    }
    (a - b).abs() <= (rel_tol * a.abs().max(b.abs())).max(abs_tol)
}

/// [`isclose`], where two NaNs also count as equal (decoded values compared with a reference
/// that prints `nan`).
pub fn isclose_or_nan(a: f64, b: f64, rel_tol: f64) -> bool {
    (a.is_nan() && b.is_nan()) || isclose(a, b, rel_tol)
}

/// Root mean square of `x` (NaN for an empty slice).
pub fn rms(x: &[f64]) -> f64 {
    (x.iter().map(|v| v * v).sum::<f64>() / x.len() as f64).sqrt()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn isclose_follows_python() {
        assert!(isclose(1.0, 1.0 + 1e-13, 1e-12));
        assert!(!isclose(1.0, 1.0 + 1e-11, 1e-12));
        assert!(isclose(f64::INFINITY, f64::INFINITY, 0.0));
        assert!(!isclose(f64::INFINITY, 1e308, 1.0));
        assert!(!isclose(f64::NAN, f64::NAN, 1.0));
        assert!(isclose_or_nan(f64::NAN, f64::NAN, 0.0));
        assert!(!isclose(0.0, 1e-300, 1e-12));
        assert!(isclose_abs(0.0, 1e-300, 1e-12, 1e-299));
    }
}
