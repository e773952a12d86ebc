//! Butterworth design in zeros/poles/gain form and its conversion to second-order sections,
//! replicating `scipy.signal.butter(N, Wn, output='sos')` (SciPy 1.17) step by step:
//! `buttap` → `lp2lp_zpk` → `bilinear_zpk` → `zpk2sos(pairing='nearest')`.
//!
//! The arithmetic follows NumPy's evaluation order where it is cheap to do so (complex division by
//! Smith's method as in NumPy's `divide` loop, `_cplxreal` sorting and averaging, `argmin`/`argsort`
//! tie-breaking by first index), so the coefficients usually agree with SciPy to the last bit and
//! always within 1e-12 (checked against `tests/data/scipy/butter.csv`).
//!
//! This runs once at start-up; it allocates (small `Vec`s) and is not on the per-sample path.

use super::{FilterError, MAX_SECTIONS};

/// A complex number with NumPy's arithmetic (only what the design needs).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct C64 {
    pub re: f64,
    pub im: f64,
}

impl C64 {
    pub(crate) const fn new(re: f64, im: f64) -> Self {
        Self { re, im }
    }
    fn real(re: f64) -> Self {
        Self { re, im: 0.0 }
    }
    fn add(self, o: Self) -> Self {
        Self::new(self.re + o.re, self.im + o.im)
    }
    fn sub(self, o: Self) -> Self {
        Self::new(self.re - o.re, self.im - o.im)
    }
    fn neg(self) -> Self {
        Self::new(-self.re, -self.im)
    }
    fn conj(self) -> Self {
        Self::new(self.re, -self.im)
    }
    fn mul(self, o: Self) -> Self {
        Self::new(
            self.re * o.re - self.im * o.im,
            self.re * o.im + self.im * o.re,
        )
    }
    /// NumPy's complex division (Smith's algorithm, `loops_arithm_fp` in NumPy 2.x).
    fn div(self, o: Self) -> Self {
        let (ar, ai, br, bi) = (self.re, self.im, o.re, o.im);
        if br.abs() >= bi.abs() {
            if br == 0.0 && bi == 0.0 {
                return Self::new(ar / br.abs(), ai / br.abs());
            }
            let rat = bi / br;
            let scl = 1.0 / (br + bi * rat);
            Self::new((ar + ai * rat) * scl, (ai - ar * rat) * scl)
        } else {
            let rat = br / bi;
            let scl = 1.0 / (bi + br * rat);
            Self::new((ar * rat + ai) * scl, (ai * rat - ar) * scl)
        }
    }
    fn abs(self) -> f64 {
        self.re.hypot(self.im)
    }
    /// `np.isreal`: the imaginary part is exactly zero.
    fn is_real(self) -> bool {
        self.im == 0.0
    }
}

/// Digital Butterworth low-pass as (zeros, poles, gain) for normalized cutoff `wn` in (0, 1)
/// (1 = Nyquist), exactly as `butter(order, wn, output='zpk')`.
pub(crate) fn butter_zpk(order: usize, wn: f64) -> (Vec<C64>, Vec<C64>, f64) {
    // iirfilter: pre-warp with fs = 2.
    let fs = 2.0_f64;
    let warped = 2.0 * fs * (std::f64::consts::PI * wn / fs).tan();

    // buttap: p = -exp(1j*pi*m/(2N)), m = -N+1, -N+3, ..., N-1. NumPy evaluates
    // `(1j*pi*m) / (2N)` as a complex division by (2N + 0j), i.e. a multiplication by 1/(2N).
    let n = order as f64;
    let inv_2n = 1.0 / (2.0 * n);
    let poles_analog: Vec<C64> = (0..order)
        .map(|i| {
            let m = -(n - 1.0) + 2.0 * i as f64;
            let theta = (std::f64::consts::PI * m) * inv_2n;
            let (s, c) = theta.sin_cos();
            C64::new(-c, -s)
        })
        .collect();

    // lp2lp_zpk: p *= wo; k *= wo^degree (no zeros, so degree = N).
    let p_lp: Vec<C64> = poles_analog
        .iter()
        .map(|p| C64::new(warped * p.re, warped * p.im))
        .collect();
    let k_lp = warped.powf(n);

    // bilinear_zpk with fs2 = 2*fs = 4: poles (fs2 + p)/(fs2 - p), N zeros at -1,
    // k *= Re(prod(fs2 - z) / prod(fs2 - p)) with prod over no zeros = 1.
    let fs2 = C64::real(2.0 * fs);
    let p_z: Vec<C64> = p_lp.iter().map(|&p| fs2.add(p).div(fs2.sub(p))).collect();
    let z_z: Vec<C64> = vec![C64::real(-1.0); order];
    let mut den = C64::real(1.0);
    for (i, &p) in p_lp.iter().enumerate() {
        den = if i == 0 {
            fs2.sub(p)
        } else {
            den.mul(fs2.sub(p))
        };
    }
    let k_z = k_lp * C64::real(1.0).div(den).re;
    (z_z, p_z, k_z)
}

/// `_cplxreal`: complex values (one per conjugate pair, positive imaginary part, sorted by real
/// part then |imag|, pairs averaged) followed by the real values (sorted).
fn cplxreal(mut z: Vec<C64>) -> Result<Vec<C64>, FilterError> {
    let tol = 100.0 * f64::EPSILON;
    let cmp = |a: f64, b: f64| a.partial_cmp(&b).unwrap_or(std::cmp::Ordering::Equal);
    // np.lexsort((abs(z.imag), z.real)): primary real, secondary |imag|; stable.
    z.sort_by(|a, b| cmp(a.re, b.re).then(cmp(a.im.abs(), b.im.abs())));
    let is_real = |c: &C64| c.im.abs() <= tol * c.abs();
    let zr: Vec<C64> = z
        .iter()
        .filter(|c| is_real(c))
        .map(|c| C64::real(c.re))
        .collect();
    let rest: Vec<C64> = z.iter().filter(|c| !is_real(c)).copied().collect();
    let mut zp: Vec<C64> = rest.iter().filter(|c| c.im > 0.0).copied().collect();
    let mut zn: Vec<C64> = rest.iter().filter(|c| c.im < 0.0).copied().collect();
    if zp.len() != zn.len() {
        return Err(FilterError::BadSections(
            "complex value without a matching conjugate",
        ));
    }
    // Runs of (nearly) equal real parts are re-sorted by |imag|.
    let mut start = 0;
    while start < zp.len() {
        let mut stop = start + 1;
        while stop < zp.len() && zp[stop].re - zp[stop - 1].re <= tol * zp[stop - 1].abs() {
            stop += 1;
        }
        if stop - start > 1 {
            zp[start..stop].sort_by(|a, b| cmp(a.im.abs(), b.im.abs()));
            zn[start..stop].sort_by(|a, b| cmp(a.im.abs(), b.im.abs()));
        }
        start = stop;
    }
    let mut out = Vec::with_capacity(zp.len() + zr.len());
    for (a, b) in zp.iter().zip(zn.iter()) {
        if a.sub(b.conj()).abs() > tol * b.abs() {
            return Err(FilterError::BadSections(
                "complex value without a matching conjugate",
            ));
        }
        // (zp + conj(zn)) / 2, NumPy divides by (2 + 0j): the same as multiplying by 0.5.
        let s = a.add(b.conj());
        out.push(C64::new(s.re * 0.5, s.im * 0.5));
    }
    out.extend(zr);
    Ok(out)
}

/// `idx_worst` for digital filters: first index of min |1 - |p||.
fn idx_worst(p: &[C64]) -> Option<usize> {
    let mut best: Option<(usize, f64)> = None;
    for (i, c) in p.iter().enumerate() {
        let d = (1.0 - c.abs()).abs();
        let better = match best {
            None => true,
            Some((_, bd)) => d < bd,
        };
        if better {
            best = Some((i, d));
        }
    }
    best.map(|(i, _)| i)
}

#[derive(Clone, Copy, PartialEq)]
enum Which {
    Real,
    Complex,
    Any,
}

/// `_nearest_real_complex_idx`: the element of `fro` nearest to `to` (stable order on ties).
fn nearest_idx(fro: &[C64], to: C64, which: Which) -> Option<usize> {
    let mut order: Vec<usize> = (0..fro.len()).collect();
    order.sort_by(|&a, &b| {
        fro[a]
            .sub(to)
            .abs()
            .partial_cmp(&fro[b].sub(to).abs())
            .unwrap_or(std::cmp::Ordering::Equal)
    });
    order.into_iter().find(|&i| match which {
        Which::Any => true,
        Which::Real => fro[i].is_real(),
        Which::Complex => !fro[i].is_real(),
    })
}

/// `np.poly` for up to two roots: coefficients of ∏(x − r), real parts.
fn poly(roots: &[C64]) -> Vec<f64> {
    let mut a = vec![C64::real(1.0)];
    for &r in roots {
        // np.convolve(a, [1, -r]): out[k] = a[k]·1 + a[k−1]·(−r).
        let mr = r.neg();
        let mut out = Vec::with_capacity(a.len() + 1);
        for k in 0..=a.len() {
            let this = a.get(k).map(|&c| c.mul(C64::real(1.0)));
            let prev = k.checked_sub(1).and_then(|j| a.get(j)).map(|&c| c.mul(mr));
            out.push(match (this, prev) {
                (Some(t), Some(q)) => t.add(q),
                (Some(t), None) => t,
                (None, Some(q)) => q,
                (None, None) => C64::real(0.0),
            });
        }
        a = out;
    }
    a.into_iter().map(|c| c.re).collect()
}

/// `_single_zpksos`: one section `[b0 b1 b2 a0 a1 a2]` from up to two zeros and poles, right-aligned.
fn single_zpksos(z: &[C64], p: &[C64]) -> [f64; 6] {
    let mut sos = [0.0; 6];
    let b = poly(z);
    let a = poly(p);
    for (i, &v) in b.iter().enumerate() {
        sos[3 - b.len() + i] = v;
    }
    for (i, &v) in a.iter().enumerate() {
        sos[6 - a.len() + i] = v;
    }
    sos
}

/// `zpk2sos(z, p, k, pairing='nearest')` for a digital filter; returns the sections and their count.
pub(crate) fn zpk2sos_nearest(
    z: Vec<C64>,
    p: Vec<C64>,
    k: f64,
) -> Result<([[f64; 6]; MAX_SECTIONS], usize), FilterError> {
    const PAIRING: &str = "pole/zero pairing failed";
    let mut sos = [[0.0; 6]; MAX_SECTIONS];
    if z.is_empty() && p.is_empty() {
        sos[0] = [k, 0.0, 0.0, 1.0, 0.0, 0.0];
        return Ok((sos, 1));
    }
    let (mut z, mut p) = (z, p);
    while p.len() < z.len() {
        p.push(C64::real(0.0));
    }
    while z.len() < p.len() {
        z.push(C64::real(0.0));
    }
    let n_sections = p.len().div_ceil(2);
    if n_sections > MAX_SECTIONS {
        return Err(FilterError::BadSections("more than MAX_SECTIONS sections"));
    }
    if p.len() % 2 == 1 {
        p.push(C64::real(0.0));
        z.push(C64::real(0.0));
    }
    let mut z = cplxreal(z)?;
    let mut p = cplxreal(p)?;
    let count_real = |v: &[C64]| v.iter().filter(|c| c.is_real()).count();

    for si in (0..n_sections).rev() {
        let p1_idx = idx_worst(&p).ok_or(FilterError::BadSections(PAIRING))?;
        let p1 = p.remove(p1_idx);
        if p1.is_real() && count_real(&p) == 0 {
            // Special case (1): last remaining real pole.
            let z1_idx =
                nearest_idx(&z, p1, Which::Real).ok_or(FilterError::BadSections(PAIRING))?;
            let z1 = z.remove(z1_idx);
            sos[si] = single_zpksos(&[z1, C64::real(0.0)], &[p1, C64::real(0.0)]);
        } else if p.len() + 1 == z.len()
            && !p1.is_real()
            && count_real(&p) == 1
            && count_real(&z) == 1
        {
            // Special case (2): must pair with a complex zero to keep a real zero for the real pole.
            let z1_idx =
                nearest_idx(&z, p1, Which::Complex).ok_or(FilterError::BadSections(PAIRING))?;
            let z1 = z.remove(z1_idx);
            sos[si] = single_zpksos(&[z1, z1.conj()], &[p1, p1.conj()]);
        } else {
            let p2 = if p1.is_real() {
                let real_idx: Vec<usize> = (0..p.len()).filter(|&i| p[i].is_real()).collect();
                let reals: Vec<C64> = real_idx.iter().map(|&i| p[i]).collect();
                let j = idx_worst(&reals).ok_or(FilterError::BadSections(PAIRING))?;
                p.remove(real_idx[j])
            } else {
                p1.conj()
            };
            if z.is_empty() {
                sos[si] = single_zpksos(&[], &[p1, p2]);
            } else {
                let z1_idx =
                    nearest_idx(&z, p1, Which::Any).ok_or(FilterError::BadSections(PAIRING))?;
                let z1 = z.remove(z1_idx);
                if !z1.is_real() {
                    sos[si] = single_zpksos(&[z1, z1.conj()], &[p1, p2]);
                } else if !z.is_empty() {
                    let z2_idx = nearest_idx(&z, p1, Which::Real)
                        .ok_or(FilterError::BadSections(PAIRING))?;
                    let z2 = z.remove(z2_idx);
                    sos[si] = single_zpksos(&[z1, z2], &[p1, p2]);
                } else {
                    sos[si] = single_zpksos(&[z1], &[p1, p2]);
                }
            }
        }
    }
    if !p.is_empty() || !z.is_empty() {
        return Err(FilterError::BadSections(PAIRING));
    }
    for c in &mut sos[0][..3] {
        *c *= k;
    }
    Ok((sos, n_sections))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// NumPy's complex division by exactly zero (`loops_arithm_fp`, the `in2r == 0 && in2i == 0`
    /// branch): each part divided by `|0|`, so `(1 + 1j) / 0 = inf + inf·j`, `(−1 + 0j) / 0 =
    /// −inf + nan·j` (0/0). The bilinear transform never divides by zero, so only this pins it.
    #[test]
    fn complex_division_by_zero_follows_numpy() {
        let q = C64::new(1.0, 1.0).div(C64::new(0.0, 0.0));
        assert!(q.re == f64::INFINITY && q.im == f64::INFINITY, "{q:?}");
        let q = C64::new(-1.0, 0.0).div(C64::new(0.0, 0.0));
        assert!(q.re == f64::NEG_INFINITY && q.im.is_nan(), "{q:?}");
        // Smith's two branches away from zero: (1 + 2j) / (3 + 4j) = (11 + 2j) / 25.
        for (b, want) in [
            (C64::new(3.0, 4.0), C64::new(11.0 / 25.0, 2.0 / 25.0)),
            (C64::new(4.0, 3.0), C64::new(10.0 / 25.0, 5.0 / 25.0)),
        ] {
            let q = C64::new(1.0, 2.0).div(b);
            assert!(
                (q.re - want.re).abs() < 1e-15 && (q.im - want.im).abs() < 1e-15,
                "{q:?}"
            );
        }
    }

    /// SciPy's `_cplxreal` sorts by real part, then re-sorts each run of *nearly* equal real
    /// parts (within `100·eps·|z|`) by `|imag|`: `1 + 2j` and `(1 + 1e-15) + 1j` form one run, so
    /// the pair with the smaller imaginary part comes first although its real part is larger.
    /// Butterworth poles never share a real part, so the filter tests do not reach this.
    #[test]
    fn cplxreal_resorts_runs_of_nearly_equal_real_parts_by_imag() {
        let a = C64::new(1.0, 2.0);
        let b = C64::new(1.0 + 1e-15, 1.0);
        let z = vec![a, a.conj(), b, b.conj(), C64::real(-0.5)];
        let out = cplxreal(z).expect("conjugate pairs");
        assert_eq!(out.len(), 3);
        assert_eq!((out[0].re, out[0].im), (b.re, b.im));
        assert_eq!((out[1].re, out[1].im), (a.re, a.im));
        assert_eq!((out[2].re, out[2].im), (-0.5, 0.0));
        // Far apart real parts keep the real-part order.
        let c = C64::new(1.5, 1.0);
        let out = cplxreal(vec![a, a.conj(), c, c.conj()]).expect("pairs");
        assert_eq!((out[0].re, out[1].re), (1.0, 1.5));
        // "Nearly" is relative to the earlier value's modulus, `diff(re) <= tol * abs(zp[:-1])`:
        // SciPy 1.17 (`_cplxreal`) returns `[1+0.001j, 1+100j]` for these two pairs (a real-part
        // step of 1e-13 against 100 × 2.2e-14 · |1+100j|), which is a run; scaled by the later
        // value's modulus (≈ 1) it would not be (cargo-mutants: `zp[stop − 1]` as `zp[stop / 1]`).
        let big = C64::new(1.0, 100.0);
        let small = C64::new(1.0 + 1e-13, 0.001);
        let out = cplxreal(vec![big, big.conj(), small, small.conj()]).expect("pairs");
        assert_eq!((out[0].re, out[0].im), (small.re, small.im));
        assert_eq!((out[1].re, out[1].im), (big.re, big.im));
    }
}
