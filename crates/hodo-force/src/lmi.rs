//! Gain verification of the robust estimator: the LMIs of Theorem 2 of S. Lichiardopol, N. van de
//! Wouw, H. Nijmeijer, "Robust disturbance estimation for human–robotic comanipulation" (John Wiley
//! & Sons, 2013) (eq. 17–19), the ISS bounds (eq. 20–21), the settling time of Sec. 4.4 and the
//! discrete-time check of Theorem 4 for the assist cycle. Runs once at start-up (`check-config`),
//! so it may allocate.
//!
//! # Theorem 2 (continuous time, per channel j)
//! `α ∈ [α_lo, α_hi] = [1/(M_max + K_p), 1/(M_min + K_p)]`; the error dynamics matrix
//! `A(α)` (companion form, last row `−α·(K_0, …, K_{p−1})`) is affine in `α`, so the vertex LMIs
//! `P A_i + A_iᵀ P ≤ −ρ P` (i = 1, 2; `A_1 = A(α_lo)`, `A_2 = A(α_hi)`) are necessary and
//! sufficient for the whole interval (a convex combination of the vertices).
//! - `p = 1` (analytic): `A = −K_0 α` is scalar; `P > 0` scales out and the LMI is
//!   `ρ ≤ 2 K_0 α_lo = 2 K_0/(M_max + K_1)` (the largest feasible `ρ`; `P = 1`).
//! - `p > 1` (numerical, *sufficient*): no SDP solver crate is pulled in. For a fixed `P` the
//!   best `ρ` is exactly `ρ(P) = min_i λ_min(−L⁻¹ (P A_i + A_iᵀ P) L⁻ᵀ)` with `P = L Lᵀ`
//!   (a generalized eigenvalue at each vertex: exact because `A` is affine in `α`). `P` is
//!   searched over the Lyapunov solutions `A(α)ᵀ P + P A(α) = −I` for `α` on a 33-point grid of
//!   `[α_lo, α_hi]` and over `P_lo + P_hi`; the best `ρ(P) > 0` certifies feasibility. A
//!   negative result does not prove infeasibility.
//! - Ultimate bound (eq. 21): `|ε| ≤ γ·sup|v̄|`, `γ = (4/ρ)·λ_max(P)/λ_min(P)`; for `p = 1`,
//!   `v̄ = u̇` (the time derivative of the external force). For `p > 1`, `v̄ = B(α) v` and the
//!   report also gives `γ·max_α ‖B(α)‖₂` as the gain on `sup|v|`.
//! - Settling time (Sec. 4.4, 5 % of the initial error): `T_s = 3·(4/ρ)·λ_max(P)/λ_min(P)`.
//!
//! # Theorem 4 (assist cycle: estimation `T_0`, hold `T − T_0`)
//! Sampled at the start of each cycle, `ε_{k+1} = e^{Q(σ)} ε_k + ω_k` with
//! `Q(σ) = U + σ L` (eq. 27, 31) and `σ ∈ [T_0/(M_max + K_p), T_0/(M_min + K_p)]`.
//! - `p = 1`: `Γ = e^{−K_0 σ} ∈ [e^{−K_0 T_0/(M_min+K_p)}, e^{−K_0 T_0/(M_max+K_p)}]`; with
//!   `Ω = 1` the LMI (41) `Γ² − 1 ≤ −ς` holds for all `ς ≤ 1 − Γ_max²`.
//! - `p > 1`: instead of the paper's Cayley–Hamilton polytope with a truncated series
//!   (Theorem 3), `e^{Q(σ)}` is evaluated exactly (Padé scaling and squaring) on a 65-point grid
//!   of `σ`, `Ω` solves the discrete Lyapunov equation at mid-`σ` and the reported `ς` is the
//!   smallest `λ_min(I − Ω^{-1/2} Γᵀ Ω Γ Ω^{-1/2})` over the grid. Gridded, hence a check, not
//!   a certificate.
//!
//! # Sampled estimation loop (sample period `dt`)
//! For the discretisation used by [`super::robust`] the loop with an ideal plant of mass `m`
//! (state `η^(0..p−1)` and the last integrator input) is linear; the report gives its largest
//! pole modulus over a grid of `m ∈ [M_min, M_max]` (`< 1` needed). For `p = 1` the poles are
//! the roots of `m z² + (K_1 − m + K_0 dt) z − K_1`.

use std::fmt;

use nalgebra::{Complex, DMatrix, DVector};

use super::robust::RobustParams;
use super::MAX_ORDER;

/// Inputs of the gain check (per channel; all channels share the gains).
#[derive(Debug, Clone, PartialEq)]
pub struct GainCheckInput {
    /// `[K_0, …, K_p]`.
    pub gains: Vec<f64>,
    /// `[M_min, M_max]` (kg).
    pub mass_bounds_kg: (f64, f64),
    /// The `ρ` to verify (s⁻¹); `None` (or a value ≤ 0) → report the largest found.
    pub rho_target: Option<f64>,
    /// Estimation phase `T_0` (s) for Theorem 4; `None` → skipped.
    pub estimation_s: Option<f64>,
    /// Required `ς` of Theorem 4 (the paper uses 0.5).
    pub varsigma: f64,
    /// Sample period (s) for the sampled-loop check; `None` → skipped.
    pub dt_s: Option<f64>,
}

impl GainCheckInput {
    /// From validated estimator parameters.
    pub fn from_params(
        p: &RobustParams,
        rho_target: Option<f64>,
        estimation_s: Option<f64>,
    ) -> Self {
        let k = p.gains();
        Self {
            gains: k[..=p.order()].to_vec(),
            mass_bounds_kg: p.mass_bounds_kg(),
            rho_target,
            estimation_s,
            varsigma: 0.5,
            dt_s: Some(p.dt_s()),
        }
    }
}

/// Result of Theorem 4's check.
#[derive(Debug, Clone, PartialEq)]
pub struct DiscreteCheck {
    /// `T_0` (s).
    pub estimation_s: f64,
    /// `σ` range (s/kg).
    pub sigma_range: (f64, f64),
    /// For `p = 1`, the range of `Γ = e^{Q}`; for `p > 1`, the range of `‖e^{Q}‖₂` over the grid.
    pub gamma_range: (f64, f64),
    /// `Ω` (row-major, `p × p`).
    pub omega: Vec<f64>,
    /// Largest `ς` for which (41) holds with this `Ω`.
    pub varsigma_max: f64,
    /// Required `ς`.
    pub varsigma_required: f64,
    /// `varsigma_max ≥ varsigma_required > 0`.
    pub feasible: bool,
}

/// Report of the gain verification (shown by `hodo-gateway check-config`).
#[derive(Debug, Clone, PartialEq)]
pub struct GainReport {
    /// Order `p`.
    pub order: usize,
    /// `[K_0, …, K_p]`.
    pub gains: Vec<f64>,
    /// `[M_min, M_max]` (kg).
    pub mass_bounds_kg: (f64, f64),
    /// The paper's side conditions: `K_i ≥ 0 (i < p)`, `m + K_p > 0` and a Hurwitz
    /// characteristic polynomial `(m + K_p) λ^p + Σ_{i<p} K_i λ^i` over the mass range.
    pub side_conditions_ok: bool,
    /// `true` when the analytic (`p = 1`) solution was used.
    pub analytic: bool,
    /// Largest `ρ` found (exact for `p = 1`), s⁻¹.
    pub rho_max: f64,
    /// `ρ` used for the bounds (the target if given and feasible, else `rho_max`), s⁻¹.
    pub rho: f64,
    /// Theorem 2's LMIs hold with `rho` and `p_matrix`.
    pub feasible: bool,
    /// `P` (row-major, `p × p`).
    pub p_matrix: Vec<f64>,
    /// `λ_max(P)/λ_min(P)`.
    pub p_condition: f64,
    /// `γ = (4/ρ)·λ_max/λ_min`: the ultimate bound is `γ·sup|v̄|` (`v̄ = u̇` for `p = 1`), s.
    pub iss_gain_s: f64,
    /// `γ·max_α ‖B(α)‖₂`: bound per unit of `sup|v|`.
    pub iss_gain_v: f64,
    /// Exponential rate of `β` (eq. 20): `(λ_min/λ_max)·ρ/4`, s⁻¹.
    pub beta_rate_per_s: f64,
    /// Settling time `T_s = 3·(4/ρ)·λ_max/λ_min` (s).
    pub settling_s: f64,
    /// Theorem 4, when `T_0` was given.
    pub discrete: Option<DiscreteCheck>,
    /// Largest pole modulus of the sampled estimation loop over the mass range, when `dt` given.
    pub sampled_pole_max: Option<f64>,
    /// `T_0 > T_s` (Sec. 4.4), when `T_0` was given.
    pub estimation_exceeds_settling: Option<bool>,
}

fn companion(k: &[f64], alpha: f64) -> DMatrix<f64> {
    let p = k.len() - 1;
    let mut a = DMatrix::zeros(p, p);
    for i in 0..p.saturating_sub(1) {
        a[(i, i + 1)] = 1.0;
    }
    for i in 0..p {
        a[(p - 1, i)] = -k[i] * alpha;
    }
    a
}

/// Solve `Aᵀ P + P A = −Q` (Kronecker form; small `p`).
fn lyap_ct(a: &DMatrix<f64>, q: &DMatrix<f64>) -> Option<DMatrix<f64>> {
    let p = a.nrows();
    let id = DMatrix::<f64>::identity(p, p);
    let at = a.transpose();
    let big = id.kronecker(&at) + at.kronecker(&id);
    let rhs = DVector::from_iterator(p * p, q.iter().map(|x| -x));
    let x = big.lu().solve(&rhs)?;
    let m = DMatrix::from_column_slice(p, p, x.as_slice());
    Some((&m + m.transpose()) * 0.5)
}

/// Solve `Aᵀ P A − P = −Q`.
fn lyap_dt(a: &DMatrix<f64>, q: &DMatrix<f64>) -> Option<DMatrix<f64>> {
    let p = a.nrows();
    let at = a.transpose();
    let big = at.kronecker(&at) - DMatrix::<f64>::identity(p * p, p * p);
    let rhs = DVector::from_iterator(p * p, q.iter().map(|x| -x));
    let x = big.lu().solve(&rhs)?;
    let m = DMatrix::from_column_slice(p, p, x.as_slice());
    Some((&m + m.transpose()) * 0.5)
}

/// The smallest and largest eigenvalue of the symmetric `m`; `(−∞, +∞)` when they cannot be
/// computed ([`hodo_model::eigen::symmetric_eigenvalues`]), which certifies nothing.
fn sym_eigs(m: &DMatrix<f64>) -> (f64, f64) {
    let Some(e) = hodo_model::eigen::symmetric_eigenvalues(m.clone()) else {
        return (f64::NEG_INFINITY, f64::INFINITY);
    };
    let lo = e.iter().cloned().fold(f64::INFINITY, f64::min);
    let hi = e.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
    (lo, hi)
}

/// `min_i λ_min(−L⁻¹ (P A_i + A_iᵀ P) L⁻ᵀ)`.
fn rho_of(p: &DMatrix<f64>, verts: &[DMatrix<f64>]) -> Option<f64> {
    let chol = p.clone().cholesky()?;
    let l = chol.l();
    let linv = l.clone().try_inverse()?;
    let mut best = f64::INFINITY;
    for a in verts {
        let s = p * a + a.transpose() * p;
        let m = -(&linv * s * linv.transpose());
        let (lo, _) = sym_eigs(&((&m + m.transpose()) * 0.5));
        best = best.min(lo);
    }
    Some(best)
}

/// State scalings `s` (rad/s) around the natural frequencies `(K_0 α)^{1/p}` of the vertices:
/// the Lyapunov weight `diag(1, s⁻², s⁻⁴, …)` makes the derivative states comparable.
fn scalings(k: &[f64], a_lo: f64, a_hi: f64) -> Vec<f64> {
    let p = (k.len() - 1) as f64;
    let w_lo = (k[0] * a_lo).abs().powf(1.0 / p).max(1e-9);
    let w_hi = (k[0] * a_hi).abs().powf(1.0 / p).max(w_lo);
    (0..=16)
        .map(|i| w_lo * 0.1 * (100.0 * w_hi / w_lo).powf(i as f64 / 16.0))
        .collect()
}

fn weight(p: usize, s: f64) -> DMatrix<f64> {
    DMatrix::from_diagonal(&DVector::from_iterator(
        p,
        (0..p).map(|i| s.powi(-2 * i as i32)),
    ))
}

fn hurwitz(a: &DMatrix<f64>) -> bool {
    hodo_model::eigen::eigenvalues(a.clone()).is_some_and(|e| e.iter().all(|z| z.re < 0.0))
}

fn sampled_loop(k: &[f64], m: f64, dt: f64) -> DMatrix<f64> {
    // State x = (η^(0..p−1), b) with b the last integrator input. b' = −(Σ K_i η^(i) + K_p b)/m,
    // η' = Φ η + Γ b' (exact ZOH of the chain over one period).
    let p = k.len() - 1;
    let mut phi = DMatrix::zeros(p, p);
    let mut gam = DVector::zeros(p);
    for i in 0..p {
        let mut fac = 1.0;
        phi[(i, i)] = 1.0;
        for jj in 1..=(p - i) {
            fac *= dt / jj as f64;
            if i + jj < p {
                phi[(i, i + jj)] = fac;
            } else {
                gam[i] = fac;
            }
        }
    }
    let mut row = DVector::zeros(p + 1); // b' as a function of (η, b)
    for i in 0..p {
        row[i] = -k[i] / m;
    }
    row[p] = -k[p] / m;
    let mut a = DMatrix::zeros(p + 1, p + 1);
    for i in 0..p {
        for c in 0..p {
            a[(i, c)] = phi[(i, c)] + gam[i] * row[c];
        }
        a[(i, p)] = gam[i] * row[p];
    }
    for c in 0..=p {
        a[(p, c)] = row[c];
    }
    a
}

/// The eigenvalues of `a`; `None` for a matrix with a non-finite entry or one the QR
/// iteration does not converge on ([`hodo_model::eigen`]: no meaningful poles). Shared with
/// [`super::loop_model`].
pub(super) fn finite_eigenvalues(a: &DMatrix<f64>) -> Option<DVector<Complex<f64>>> {
    hodo_model::eigen::eigenvalues(a.clone())
}

/// The largest 1-norm (column-sum norm) of a matrix whose exponential is computed here.
/// nalgebra's `exp` (scaling and squaring with Padé approximants) picks its number of
/// squarings from norms of powers up to the 10th: a matrix whose 1-norm `N` has `N^10` above
/// `f64::MAX` makes that norm infinite and the squaring count `u64::MAX`, so the call never
/// returns. Below this bound every power it takes is finite; above it the exponential is not
/// computable in f64 anyway.
pub(crate) const EXP_NORM_MAX: f64 = 1.0e30;

/// `e^m`, or `None` when it cannot be computed: an entry of `m` not finite or its 1-norm
/// above [`EXP_NORM_MAX`] (nalgebra's `exp` would not return), or an entry of the result not
/// finite (it overflowed; an SVD or eigen-iteration of it would not return either).
pub(crate) fn checked_exp(m: &DMatrix<f64>) -> Option<DMatrix<f64>> {
    let computable = m.column_iter().all(|col| {
        let sum: f64 = col.iter().map(|x| x.abs()).sum();
        sum.is_finite() && sum <= EXP_NORM_MAX
    });
    let e = computable.then(|| m.exp())?;
    e.iter().all(|x| x.is_finite()).then_some(e)
}

/// Largest eigenvalue modulus; infinite for a matrix with a non-finite entry.
fn spectral_radius(a: &DMatrix<f64>) -> f64 {
    finite_eigenvalues(a).map_or(f64::INFINITY, |e| {
        e.iter().map(|z| z.norm()).fold(0.0, f64::max)
    })
}

fn discrete_check(k: &[f64], mb: (f64, f64), t0: f64, varsigma: f64) -> DiscreteCheck {
    let p = k.len() - 1;
    let kp = k[p];
    let s_lo = t0 / (mb.1 + kp);
    let s_hi = t0 / (mb.0 + kp);
    if p == 1 {
        let g_lo = (-k[0] * s_hi).exp();
        let g_hi = (-k[0] * s_lo).exp();
        let vmax = 1.0 - g_hi * g_hi;
        return DiscreteCheck {
            estimation_s: t0,
            sigma_range: (s_lo, s_hi),
            gamma_range: (g_lo, g_hi),
            omega: vec![1.0],
            varsigma_max: vmax,
            varsigma_required: varsigma,
            feasible: varsigma > 0.0 && vmax >= varsigma,
        };
    }
    let q_at = |sigma: f64| {
        let mut q = DMatrix::zeros(p, p);
        for i in 0..p - 1 {
            q[(i, i + 1)] = t0;
        }
        for i in 0..p {
            q[(p - 1, i)] = -k[i] * sigma;
        }
        q
    };
    let infeasible = DiscreteCheck {
        estimation_s: t0,
        sigma_range: (s_lo, s_hi),
        gamma_range: (f64::INFINITY, f64::INFINITY),
        omega: DMatrix::<f64>::identity(p, p).iter().cloned().collect(),
        varsigma_max: f64::NEG_INFINITY,
        varsigma_required: varsigma,
        feasible: false,
    };
    let grid: Vec<f64> = (0..65)
        .map(|i| s_lo + (s_hi - s_lo) * i as f64 / 64.0)
        .collect();
    // Gains so large that `e^Q` cannot be computed ([`checked_exp`]): no certificate.
    let Some(gammas) = grid
        .iter()
        .map(|&s| checked_exp(&q_at(s)))
        .collect::<Option<Vec<DMatrix<f64>>>>()
    else {
        return infeasible;
    };
    let mut nlo = f64::INFINITY;
    let mut nhi: f64 = 0.0;
    for g in &gammas {
        let n2 = g
            .clone()
            .singular_values()
            .iter()
            .cloned()
            .fold(0.0, f64::max);
        nlo = nlo.min(n2);
        nhi = nhi.max(n2);
    }
    // ς(Ω) = min over the grid of λ_min(I − Ω^{-1/2} Γᵀ Ω Γ Ω^{-1/2}).
    let varsigma_of = |omega: &DMatrix<f64>| -> f64 {
        let Some(ch) = omega.clone().cholesky() else {
            return f64::NEG_INFINITY;
        };
        let Some(linv) = ch.l().try_inverse() else {
            return f64::NEG_INFINITY;
        };
        let mut v = f64::INFINITY;
        for g in &gammas {
            let m = &linv * (g.transpose() * omega * g) * linv.transpose();
            let (_, hi) = sym_eigs(&((&m + m.transpose()) * 0.5));
            v = v.min(1.0 - hi);
        }
        v
    };
    let mut omega = DMatrix::identity(p, p);
    let mut vmax = varsigma_of(&omega);
    let a_lo = 1.0 / (mb.1 + kp);
    let a_hi = 1.0 / (mb.0 + kp);
    for s in scalings(k, a_lo, a_hi) {
        let q = weight(p, s * t0);
        for i in [0usize, 8, 16, 24, 32, 40, 48, 56, 64] {
            if let Some(c) = lyap_dt(&gammas[i], &q) {
                let v = varsigma_of(&c);
                if v > vmax {
                    vmax = v;
                    omega = c;
                }
            }
        }
    }
    let (_, ohi) = sym_eigs(&omega);
    if ohi > 0.0 {
        omega /= ohi;
    }
    DiscreteCheck {
        estimation_s: t0,
        sigma_range: (s_lo, s_hi),
        gamma_range: (nlo, nhi),
        omega: omega.transpose().iter().cloned().collect(),
        varsigma_max: vmax,
        varsigma_required: varsigma,
        feasible: varsigma > 0.0 && vmax >= varsigma,
    }
}

/// The largest decay rate `ρ` Theorem 2 certifies over the mass range (`a_lo`, `a_hi`: the
/// bounds of `1/(m + k_p)`) and its `P`: analytic for order 1, else the best of the
/// Lyapunov candidates over weightings and the range.
fn best_rate(k: &[f64], a_lo: f64, a_hi: f64) -> (f64, DMatrix<f64>) {
    let p = k.len() - 1;
    let verts = [companion(k, a_lo), companion(k, a_hi)];
    if p == 1 {
        (2.0 * k[0] * a_lo, DMatrix::from_element(1, 1, 1.0))
    } else {
        let mut best = (f64::NEG_INFINITY, DMatrix::identity(p, p));
        let mut cands: Vec<DMatrix<f64>> = vec![];
        for s in scalings(k, a_lo, a_hi) {
            let q = weight(p, s);
            for i in 0..=16 {
                if let Some(c) = lyap_ct(&companion(k, a_lo + (a_hi - a_lo) * i as f64 / 16.0), &q)
                {
                    cands.push(c);
                }
            }
            if let (Some(a), Some(b)) = (lyap_ct(&verts[0], &q), lyap_ct(&verts[1], &q)) {
                cands.push(a + b);
            }
        }
        for c in cands {
            if let Some(r) = rho_of(&c, &verts) {
                if r > best.0 {
                    best = (r, c);
                }
            }
        }
        best
    }
}

/// The ISS gains, the β rate and the settling time at the rate `rho` with `P`'s condition
/// number `cond` (`a`: the bounds of `1/(m + k_p)`).
fn iss_bounds(rep: &mut GainReport, k: &[f64], a: (f64, f64), rho: f64, cond: f64) {
    let p = k.len() - 1;
    rep.iss_gain_s = 4.0 / rho * cond;
    let bmax = [a.0, a.1]
        .iter()
        .map(|&al| {
            let mut s = 1.0;
            for &ki in &k[1..p] {
                s += (ki * al) * (ki * al);
            }
            s.sqrt()
        })
        .fold(0.0, f64::max);
    rep.iss_gain_v = rep.iss_gain_s * bmax;
    rep.beta_rate_per_s = rho / 4.0 / cond;
    rep.settling_s = 3.0 * 4.0 / rho * cond;
}

/// Run the gain verification. Never panics; degenerate inputs give `feasible = false`.
pub fn verify(input: &GainCheckInput) -> GainReport {
    let k = &input.gains;
    let (mmin, mmax) = input.mass_bounds_kg;
    let p = k.len().saturating_sub(1);
    let mut rep = GainReport {
        order: p,
        gains: k.clone(),
        mass_bounds_kg: (mmin, mmax),
        side_conditions_ok: false,
        analytic: p == 1,
        rho_max: 0.0,
        rho: 0.0,
        feasible: false,
        p_matrix: vec![],
        p_condition: f64::INFINITY,
        iss_gain_s: f64::INFINITY,
        iss_gain_v: f64::INFINITY,
        beta_rate_per_s: 0.0,
        settling_s: f64::INFINITY,
        discrete: None,
        sampled_pole_max: None,
        estimation_exceeds_settling: None,
    };
    if !(1..=MAX_ORDER).contains(&p)
        || !k.iter().all(|x| x.is_finite())
        || !(mmin > 0.0 && mmax >= mmin && mmax.is_finite())
    {
        return rep;
    }
    let kp = k[p];
    if mmin + kp <= 0.0 {
        return rep;
    }
    let a_lo = 1.0 / (mmax + kp);
    let a_hi = 1.0 / (mmin + kp);
    let masses: Vec<f64> = (0..=32)
        .map(|i| mmin + (mmax - mmin) * i as f64 / 32.0)
        .collect();
    rep.side_conditions_ok = k[..p].iter().all(|&x| x >= 0.0)
        && masses
            .iter()
            .all(|&m| hurwitz(&companion(k, 1.0 / (m + kp))));

    let (rho_max, pm) = best_rate(k, a_lo, a_hi);
    rep.rho_max = rho_max;
    // Normalise P to λ_max = 1 for the report.
    let (lo, hi) = sym_eigs(&pm);
    let pm = if hi > 0.0 { pm / hi } else { pm };
    let cond = if lo > 0.0 { hi / lo } else { f64::INFINITY };
    rep.p_matrix = pm.transpose().iter().cloned().collect();
    rep.p_condition = cond;
    // A positive target is verified as given (infeasible above ρ_max, below).
    let rho = match input.rho_target {
        Some(t) if t > 0.0 => t,
        _ => rho_max,
    };
    rep.rho = rho;
    rep.feasible = rho > 0.0 && rho <= rho_max && lo > 0.0;
    if rho > 0.0 && cond.is_finite() {
        iss_bounds(&mut rep, k, (a_lo, a_hi), rho, cond);
    }
    if let Some(t0) = input.estimation_s {
        if t0.is_finite() && t0 > 0.0 {
            rep.discrete = Some(discrete_check(k, (mmin, mmax), t0, input.varsigma));
            rep.estimation_exceeds_settling = Some(t0 > rep.settling_s);
        }
    }
    if let Some(dt) = input.dt_s {
        if dt.is_finite() && dt > 0.0 {
            rep.sampled_pole_max = Some(
                masses
                    .iter()
                    .map(|&m| spectral_radius(&sampled_loop(k, m, dt)))
                    .fold(0.0, f64::max),
            );
        }
    }
    rep
}

impl GainReport {
    /// Everything required holds: Theorem 2 feasible, side conditions, sampled loop stable and
    /// (when checked) Theorem 4 feasible.
    pub fn all_ok(&self) -> bool {
        self.feasible
            && self.side_conditions_ok
            && self.sampled_pole_max.is_none_or(|r| r < 1.0)
            && self.discrete.as_ref().is_none_or(|d| d.feasible)
    }
}

fn fmt_mat(f: &mut fmt::Formatter<'_>, v: &[f64]) -> fmt::Result {
    let n = (v.len() as f64).sqrt().round() as usize;
    write!(f, "[")?;
    for r in 0..n {
        if r > 0 {
            write!(f, "; ")?;
        }
        for c in 0..n {
            if c > 0 {
                write!(f, " ")?;
            }
            write!(f, "{:.6}", v[r * n + c])?;
        }
    }
    write!(f, "]")
}

impl fmt::Display for GainReport {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        writeln!(
            f,
            "robust force estimator (paper 002), p = {}, gains K_0..K_p = {:?}, load {}..{} kg",
            self.order, self.gains, self.mass_bounds_kg.0, self.mass_bounds_kg.1
        )?;
        writeln!(
            f,
            "  side conditions (K_i >= 0, m + K_p > 0, Hurwitz over the mass range): {}",
            if self.side_conditions_ok {
                "ok"
            } else {
                "VIOLATED"
            }
        )?;
        writeln!(
            f,
            "  Theorem 2 ({}): rho = {:.6} 1/s ({}), largest rho = {:.6} 1/s",
            if self.analytic {
                "analytic"
            } else {
                "numerical, sufficient"
            },
            self.rho,
            if self.feasible {
                "feasible"
            } else {
                "NOT feasible"
            },
            self.rho_max
        )?;
        write!(f, "  P = ")?;
        fmt_mat(f, &self.p_matrix)?;
        writeln!(f, ", lambda_max/lambda_min = {:.6}", self.p_condition)?;
        writeln!(f, "  ISS ultimate bound (eq. 21): |e| <= {:.6e} s * sup|v| (p = 1: v = dF/dt); per unit sup|v|: {:.6e}", self.iss_gain_s, self.iss_gain_v)?;
        writeln!(
            f,
            "  beta(r, t) = sqrt(cond) r exp(-{:.6} t); settling time T_s = {:.6} s",
            self.beta_rate_per_s, self.settling_s
        )?;
        if let Some(d) = &self.discrete {
            writeln!(
                f,
                "  Theorem 4 (T_0 = {} s): sigma in [{:.6e}, {:.6e}], Gamma in [{:.6e}, {:.6e}], Omega = {:?}, varsigma_max = {:.6} (required {}): {}",
                d.estimation_s,
                d.sigma_range.0,
                d.sigma_range.1,
                d.gamma_range.0,
                d.gamma_range.1,
                d.omega,
                d.varsigma_max,
                d.varsigma_required,
                if d.feasible { "ISS" } else { "NOT verified" }
            )?;
        }
        if let Some(t) = self.estimation_exceeds_settling {
            writeln!(f, "  T_0 > T_s: {}", if t { "yes" } else { "NO" })?;
        }
        if let Some(r) = self.sampled_pole_max {
            writeln!(
                f,
                "  sampled estimation loop, ideal (no delays, exact acceleration; see the assist loop model): largest pole |z| = {:.6} ({})",
                r,
                if r < 1.0 { "stable" } else { "UNSTABLE" }
            )?;
        }
        write!(
            f,
            "  overall: {}",
            if self.all_ok() { "OK" } else { "FAILED" }
        )
    }
}

#[cfg(test)]
mod tests;
