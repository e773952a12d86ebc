#![allow(clippy::expect_used, clippy::unwrap_used)]
use super::*;

/// The gains and the mass range, with no `ρ` target, no discrete checks (Theorem 4, the
/// sampled loop) and the required `ς = 0.5`.
fn input(gains: &[f64], mass_bounds_kg: (f64, f64)) -> GainCheckInput {
    GainCheckInput {
        gains: gains.to_vec(),
        mass_bounds_kg,
        rho_target: None,
        estimation_s: None,
        varsigma: 0.5,
        dt_s: None,
    }
}

#[test]
fn p2_numerical_certifies_a_hurwitz_design() {
    // (m − 0.5) λ² + 200 λ + 1e4: Hurwitz over 1..5 kg.
    let rep = verify(&GainCheckInput {
        estimation_s: Some(0.2),
        dt_s: Some(1e-4),
        ..input(&[1e4, 200.0, -0.5], (1.0, 5.0))
    });
    assert!(
        rep.side_conditions_ok && rep.feasible && rep.rho_max > 0.0,
        "{rep}"
    );
    // The LMI holds at both vertices with the reported P and rho; P is reported normalised
    // to λ_max = 1 (cargo-mutants: the normalisation dropped passed).
    let p = DMatrix::from_row_slice(2, 2, &rep.p_matrix);
    let (lo, hi) = sym_eigs(&p);
    assert!((hi - 1.0).abs() < 1e-12 && lo > 0.0, "λ(P) = {lo}, {hi}");
    assert!((rep.p_condition - hi / lo).abs() < 1e-9 * rep.p_condition);
    for alpha in [1.0 / 4.5, 1.0 / 0.5] {
        let a = companion(&rep.gains, alpha);
        let s = &p * &a + a.transpose() * &p + &p * rep.rho;
        let (_, hi) = sym_eigs(&s);
        assert!(hi <= 1e-9 * rep.rho, "alpha {alpha}: {hi}");
    }
    assert!(rep.discrete.as_ref().is_some_and(|d| d.feasible), "{rep}");
    assert!(rep.sampled_pole_max.is_some_and(|r| r < 1.0));
}

/// Theorem 4 for p = 1 in closed form: `ς_max = 1 − exp(−2 K_0 T_0/(M_max + K_1))`, feasible
/// when it reaches the required `ς = 0.5`: `T_0 = 25 ms` does at 10–50 kg, `T_0 = 0.1 ms`
/// does not (too short an estimation phase to converge).
#[test]
fn theorem_4_for_p1_matches_its_closed_form() {
    for (t0, feasible) in [(0.025, true), (1e-4, false)] {
        let rep = verify(&GainCheckInput {
            estimation_s: Some(t0),
            ..input(&[4000.0, -1.0], (10.0, 50.0))
        });
        let d = rep.discrete.as_ref().expect("T_0 given");
        let want = 1.0 - (-2.0 * 4000.0 * t0 / 49.0_f64).exp();
        assert!(
            (d.varsigma_max - want).abs() < 1e-12,
            "{} vs {want}",
            d.varsigma_max
        );
        assert_eq!(d.feasible, feasible, "T_0 = {t0}: {rep}");
    }
    // A required `ς = 0` (no contraction over a cycle) certifies nothing, for p = 1 (closed
    // form) and p = 2 (the Ω search), though `ς_max ≥ 0` (cargo-mutants: `ς > 0` as
    // `ς ≥ 0` in the closed form's verdict passed).
    for gains in [&[4000.0, -1.0][..], &[1e5, 2000.0, -1.0][..]] {
        let rep = verify(&GainCheckInput {
            estimation_s: Some(0.025),
            varsigma: 0.0,
            ..input(gains, (10.0, 50.0))
        });
        let d = rep.discrete.as_ref().expect("T_0 given");
        assert!(d.varsigma_max > 0.0 && !d.feasible, "{gains:?}: {rep}");
    }
    // A `T_0` that is no duration skips Theorem 4 (cargo-mutants: `finite && > 0` as `||`
    // ran it for −10 ms and ∞).
    for t0 in [-0.01, 0.0, f64::INFINITY, f64::NAN] {
        let rep = verify(&GainCheckInput {
            estimation_s: Some(t0),
            ..input(&[4000.0, -1.0], (10.0, 50.0))
        });
        assert!(
            rep.discrete.is_none() && rep.estimation_exceeds_settling.is_none(),
            "T_0 = {t0}: {rep}"
        );
        // Likewise a period that is no duration skips the sampled loop (cargo-mutants:
        // `finite && > 0` as `||` there too).
        let rep = verify(&GainCheckInput {
            dt_s: Some(t0),
            ..input(&[4000.0, -1.0], (10.0, 50.0))
        });
        assert!(rep.sampled_pole_max.is_none(), "dt = {t0}: {rep}");
    }
}

/// p = 2, the ISS gain per unit `sup|v|` (eq. 21 with Lichiardopol et al.'s `B(α)` of eq. 16,
/// whose only nonzero row is `(K_1 α, 1)`): `γ_v = γ·max_{α ∈ {α_lo, α_hi}} √(1 + (K_1 α)²)`
/// (cargo-mutants: `(K_i α)²` written as a sum survived, every other test being p = 1).
#[test]
fn iss_gain_per_unit_v_uses_the_papers_b_for_p2() {
    let (k0, k1, k2) = (1e5, 2000.0, -1.0);
    let (mmin, mmax) = (10.0, 50.0);
    let rep = verify(&input(&[k0, k1, k2], (mmin, mmax)));
    assert!(rep.feasible && rep.iss_gain_s.is_finite(), "{rep}");
    let b = |a: f64| (1.0 + (k1 * a).powi(2)).sqrt();
    let want = rep.iss_gain_s * b(1.0 / (mmax + k2)).max(b(1.0 / (mmin + k2)));
    assert!(
        (rep.iss_gain_v - want).abs() <= 1e-12 * want,
        "{} vs {want}",
        rep.iss_gain_v
    );
}

/// p = 2, the ISS figures of Theorem 2 from the reported `ρ` and `P` (Lichiardopol et al., eq.
/// 20, 21 and Sec. 4.4): `γ = (4/ρ) λ_max/λ_min`, the rate of `β` is `(λ_min/λ_max) ρ/4`, and
/// `T_s = 3 (4/ρ) λ_max/λ_min`. With p = 2 the condition of `P` is not 1, so each factor shows
/// (cargo-mutants: `(4/ρ)·cond` as `(4/ρ)/cond` passed, every other test of `γ` being p = 1 or
/// relative).
#[test]
fn iss_figures_are_eq_20_and_21_with_the_reported_p() {
    let rep = verify(&input(&[1e5, 2000.0, -1.0], (10.0, 50.0)));
    let cond = rep.p_condition;
    assert!(rep.feasible && cond > 1.5 && cond.is_finite(), "{rep}");
    let gamma = 4.0 / rep.rho * cond;
    for (got, want) in [
        (rep.iss_gain_s, gamma),
        (rep.beta_rate_per_s, rep.rho / 4.0 / cond),
        (rep.settling_s, 3.0 * gamma),
    ] {
        assert!((got - want).abs() <= 1e-12 * want, "{got} vs {want}: {rep}");
    }
}

/// p = 2, Theorem 4: whatever `Ω` the search finds, the contraction over the estimation
/// phase cannot beat the spectral radius of the phase's transition `Γ(σ) = exp(Q(σ))`,
/// `Q = [[0, T_0], [−K_0 σ, −K_1 σ]]`, `σ = T_0 α` (eq. 16 over `T_0` in scaled states:
/// the eigenvalues are `T_0` times those of `A(α)`), so
/// `ς_max ≤ 1 − max_σ ρ(Γ(σ))²`, with `ρ(Γ) = max |e^λ|` over the eigenvalues `λ` of `Q`
/// (closed form for 2 × 2), at the ends of the σ range. An upper bound only, and loose
/// (0.56 where the search finds 0.25 at `T_0 = 20 ms`): the cargo-mutants survivor
/// `−K_i σ` → `−K_i/σ` (0.49) stays under it, see `docs/mutants.md`.
#[test]
fn theorem_4_for_p2_respects_the_spectral_bound() {
    let (k0, k1, k2) = (1e5, 2000.0, -1.0);
    let (mmin, mmax) = (10.0, 50.0);
    for t0 in [0.002, 0.005, 0.02] {
        let rep = verify(&GainCheckInput {
            estimation_s: Some(t0),
            ..input(&[k0, k1, k2], (mmin, mmax))
        });
        let d = rep.discrete.as_ref().expect("T_0 given");
        let rho_of = |sigma: f64| {
            // λ² + K_1 σ λ + K_0 σ T_0 = 0.
            let (b, c) = (k1 * sigma, k0 * sigma * t0);
            let disc = b * b - 4.0 * c;
            let re_max = if disc >= 0.0 {
                (-b + disc.sqrt()) / 2.0
            } else {
                -b / 2.0
            };
            re_max.exp()
        };
        // σ = T_0 α (the code's σ range: T_0/(M_max + K_p) .. T_0/(M_min + K_p)).
        let worst = rho_of(t0 / (mmax + k2)).max(rho_of(t0 / (mmin + k2)));
        let bound = 1.0 - worst * worst;
        println!(
            "T_0 = {t0}: ς_max {:.6}, spectral bound {bound:.6}",
            d.varsigma_max
        );
        assert!(
            d.varsigma_max <= bound + 1e-9,
            "T_0 = {t0}: ς_max {} above the spectral bound {bound}",
            d.varsigma_max
        );
    }
}

/// p = 2, Theorem 4: the reported `Ω` is a certificate (`ς(Ω)` recomputed here over the
/// phase transitions `Γ(σ) = exp([[0, T_0], [−K_0 σ, −K_1 σ]])` on 65 points of
/// `σ ∈ [T_0/(M_max + K_2), T_0/(M_min + K_2)]`, is the reported `ς_max`), and the search does better than `Ω = I`, whose `ς`
/// is `1 − max_σ ‖Γ(σ)‖₂²` (cargo-mutants: the discrete Lyapunov candidates dropped, or
/// never kept, passed every other test).
#[test]
fn theorem_4_for_p2_the_search_beats_the_identity_and_its_omega_certifies() {
    let (k0, k1, k2) = (1e5, 2000.0, -1.0);
    let (mmin, mmax) = (10.0, 50.0);
    for t0 in [0.005, 0.02] {
        let rep = verify(&GainCheckInput {
            estimation_s: Some(t0),
            varsigma: 0.1,
            ..input(&[k0, k1, k2], (mmin, mmax))
        });
        let d = rep.discrete.as_ref().expect("T_0 given");
        let omega = nalgebra::Matrix2::from_row_slice(&d.omega);
        // Reported normalised to λ_max = 1 (cargo-mutants: the normalisation dropped passed).
        let lam = omega.symmetric_eigenvalues();
        assert!((lam.max() - 1.0).abs() < 1e-12, "λ(Ω) = {lam:?}");
        let omega_inv = omega.try_inverse().expect("Ω invertible");
        let (mut v_identity, mut v_omega) = (f64::INFINITY, f64::INFINITY);
        let (s_lo, s_hi) = (t0 / (mmax + k2), t0 / (mmin + k2));
        for i in 0..=64 {
            let sigma = s_lo + (s_hi - s_lo) * i as f64 / 64.0;
            let g = nalgebra::Matrix2::new(0.0, t0, -k0 * sigma, -k1 * sigma).exp();
            let n = g.singular_values().max();
            v_identity = v_identity.min(1.0 - n * n);
            // λ_max(Ω⁻¹ Γᵀ Ω Γ): the eigenvalues of Ω^{-1/2} Γᵀ Ω Γ Ω^{-1/2}.
            let e = (omega_inv * g.transpose() * omega * g).eigenvalues();
            let hi = e.map_or(f64::NAN, |e| e.max());
            v_omega = v_omega.min(1.0 - hi);
        }
        println!(
            "T_0 = {t0}: ς_max {:.6}, ς(Ω) recomputed {v_omega:.6}, ς(I) {v_identity:.6}",
            d.varsigma_max
        );
        assert!(
            (v_omega - d.varsigma_max).abs() < 1e-6,
            "T_0 = {t0}: ς(Ω) {v_omega} vs reported {}",
            d.varsigma_max
        );
        assert!(
            d.varsigma_max > v_identity + 0.01,
            "T_0 = {t0}: the search ({}) does not beat Ω = I ({v_identity})",
            d.varsigma_max
        );
    }
}

/// p = 3: `A(α)` is Hurwitz iff `K_2 α · K_1 α > K_0 α` (Routh), i.e. for `m + K_3 <
/// K_1 K_2/K_0`: with `K = (1, 10, 10, 0)` below 100 kg. The side conditions hold over
/// 1–50 kg and fail over 1–150 kg (cargo-mutants: the mass grid stretched past `M_max`
/// passed every other test, whose designs are Hurwitz for every mass).
#[test]
fn side_conditions_follow_the_mass_range_for_p3() {
    for (mmax, ok) in [(50.0, true), (99.0, true), (150.0, false)] {
        let rep = verify(&input(&[1.0, 10.0, 10.0, 0.0], (1.0, mmax)));
        assert_eq!(rep.side_conditions_ok, ok, "1..{mmax} kg: {rep}");
    }
    // With `K_3 = −0.5` the effective mass is `m + K_3`: Routh's `K_2 K_1 > K_0 (m + K_3)`
    // holds up to m = 100.5 kg, so 1..100 kg is Hurwitz and 1..101 kg is not (cargo-mutants:
    // `1/(m + K_p)` as `1/(m − K_p)`, the same for `K_3 = 0`, passed).
    for (mmax, ok) in [(100.0, true), (101.0, false)] {
        let rep = verify(&input(&[1.0, 10.0, 10.0, -0.5], (1.0, mmax)));
        assert_eq!(
            rep.side_conditions_ok, ok,
            "1..{mmax} kg, K_3 = -0.5: {rep}"
        );
    }
    // Theorem 4 runs for p = 3 too (a 3 × 3 Ω from the 9 × 9 Kronecker system;
    // cargo-mutants: its identity sized `p + p`, right for p = 2 only, passed).
    let rep = verify(&GainCheckInput {
        estimation_s: Some(0.5),
        varsigma: 0.1,
        ..input(&[1.0, 10.0, 10.0, 0.0], (1.0, 50.0))
    });
    let d = rep.discrete.as_ref().expect("T_0 given");
    assert_eq!(d.omega.len(), 9, "{rep}");
    assert!(d.varsigma_max.is_finite(), "{rep}");
}

/// A zero lower mass bound is refused even where `M_min + K_p > 0` would let the rest of
/// the check run (cargo-mutants: `M_min > 0` as `≥ 0` passed, every other test's `K_p`
/// being negative, which the `M_min + K_p > 0` guard refuses on its own).
#[test]
fn a_zero_lower_mass_bound_is_refused() {
    let check = |mmin: f64| verify(&input(&[1e4, 200.0, 0.5], (mmin, 5.0)));
    assert!(check(1.0).feasible, "the same design from 1 kg is feasible");
    let rep = check(0.0);
    assert!(!rep.feasible && !rep.side_conditions_ok, "{rep}");
}

/// A `ρ` target (p = 1: `ρ_max = 2 K_0/(M_max + K_1)` = 163.3 s⁻¹ for 10–50 kg) is verified
/// when it is at most `ρ_max` and reported as infeasible, with the target, above it; no
/// target (or a non-positive one) takes `ρ_max` (cargo-mutants: the "above" arm's `t > 0`
/// as `t == 0` passed, no test setting a target).
#[test]
fn a_rho_target_is_verified_up_to_rho_max_and_refused_above() {
    let check = |t: Option<f64>| {
        verify(&GainCheckInput {
            rho_target: t,
            ..input(&[4000.0, -1.0], (10.0, 50.0))
        })
    };
    let rho_max = 2.0 * 4000.0 / 49.0;
    for t in [None, Some(-1.0), Some(0.0)] {
        let r = check(t);
        assert!(r.feasible && (r.rho - rho_max).abs() < 1e-9, "{t:?}: {r}");
    }
    let r = check(Some(100.0));
    assert!(r.feasible && r.rho == 100.0, "{r}");
    let r = check(Some(200.0));
    assert!(
        !r.feasible && r.rho == 200.0 && (r.rho_max - rho_max).abs() < 1e-9,
        "{r}"
    );
}

/// The sampled estimation loop's largest pole, p = 1, against the roots of its
/// characteristic polynomial `m z² + (K_1 − m + K_0 dt) z − K_1` (`force::robust`'s docs)
/// over the check's 33 masses, solved here in closed form: stable at 1 kHz for
/// `K_0 = 4000` on 10–50 kg, unstable for `K_0 = 1e5` (cargo-mutants: `spectral_radius →
/// −1.0` passed, the tests asking only for a pole below 1).
#[test]
fn the_sampled_loop_pole_is_the_characteristic_polynomials() {
    let dt = 1e-3;
    for (k0, stable) in [(4000.0, true), (1e5, false)] {
        let k1 = -1.0;
        let rep = verify(&GainCheckInput {
            dt_s: Some(dt),
            ..input(&[k0, k1], (10.0, 50.0))
        });
        let worst = (0..=32)
            .map(|i| {
                let m = 10.0 + 40.0 * f64::from(i) / 32.0;
                let (b, c) = ((k1 - m + k0 * dt) / m, -k1 / m);
                let disc = b * b - 4.0 * c;
                if disc >= 0.0 {
                    ((-b + disc.sqrt()) / 2.0)
                        .abs()
                        .max(((-b - disc.sqrt()) / 2.0).abs())
                } else {
                    c.sqrt()
                }
            })
            .fold(0.0, f64::max);
        let got = rep.sampled_pole_max.expect("dt given");
        assert!((got - worst).abs() < 1e-9, "K_0 = {k0}: {got} vs {worst}");
        assert_eq!(got < 1.0, stable, "K_0 = {k0}: {got}");
    }
}

/// The sampled loop for p = 2, built here from the docs' difference equation (ZOH-exact
/// chain `η₀' = η₀ + dt η₁ + dt²/2 b'`, `η₁' = η₁ + dt b'`, input
/// `b' = −(K₀ η₀ + K₁ η₁ + K₂ b)/m`): the same largest pole over the 33 masses (cargo-mutants:
/// the chain's `dt^j/j!` written `dt·j`, which is the same for p = 1, passed).
#[test]
fn the_sampled_loop_for_p2_is_the_zoh_chain() {
    let (k, dt) = ([1e4, 200.0, -0.5], 1e-3);
    let rep = verify(&GainCheckInput {
        dt_s: Some(dt),
        ..input(&k, (1.0, 5.0))
    });
    let worst = (0..=32)
        .map(|i| {
            let m = 1.0 + 4.0 * f64::from(i) / 32.0;
            let r = [-k[0] / m, -k[1] / m, -k[2] / m];
            let a = nalgebra::Matrix3::new(
                1.0 + dt * dt / 2.0 * r[0],
                dt + dt * dt / 2.0 * r[1],
                dt * dt / 2.0 * r[2],
                dt * r[0],
                1.0 + dt * r[1],
                dt * r[2],
                r[0],
                r[1],
                r[2],
            );
            a.complex_eigenvalues()
                .iter()
                .map(|z| z.norm())
                .fold(0.0, f64::max)
        })
        .fold(0.0, f64::max);
    let got = rep.sampled_pole_max.expect("dt given");
    assert!((got - worst).abs() < 1e-9, "{got} vs {worst}");
}

/// The report prints `P` row by row, rows separated by `; ` (cargo-mutants: the row
/// separator's `r > 0` as `r < 0` printed the rows run together).
#[test]
fn the_report_prints_p_by_rows() {
    let mut rep = verify(&input(&[4000.0, -1.0], (3.0, 15.0)));
    rep.p_matrix = vec![1.0, 0.25, 0.25, 0.5];
    let text = rep.to_string();
    assert!(
        text.contains("P = [1.000000 0.250000; 0.250000 0.500000]"),
        "{text}"
    );
}

/// Gains that are no design come back as an infeasible report, never a panic: none at all,
/// a non-finite one, more than `MAX_ORDER + 1` (cargo-mutants: the guard's `order out of
/// range || gain not finite` as `&&` let the empty list through to `K_p = k[p]`).
#[test]
fn gains_that_are_no_design_give_an_infeasible_report() {
    let too_many = [1.0; MAX_ORDER + 2];
    for gains in [
        &[][..],
        &[f64::NAN, -1.0][..],
        &[4000.0, f64::INFINITY][..],
        &too_many[..],
    ] {
        let rep = verify(&input(gains, (3.0, 15.0)));
        assert!(
            !rep.feasible && !rep.side_conditions_ok && !rep.all_ok(),
            "{gains:?}: {rep}"
        );
    }
}

#[test]
fn unstable_design_is_reported() {
    // K_1 = 0 with p = 2 gives a marginally stable double integrator: not Hurwitz.
    let rep = verify(&input(&[1e4, 0.0, 1.0], (1.0, 5.0)));
    assert!(!rep.side_conditions_ok && !rep.feasible && !rep.all_ok());
    // p = 1 with K_0 < 0: ρ_max = 2 K_0 α_lo < 0, P = 1 (finite condition). No ISS
    // figures are derived from a non-positive ρ: the gains stay infinite, not negative
    // (cargo-mutants: `ρ > 0 && cond finite` as `||` reported a negative gain).
    let rep = verify(&input(&[-100.0, 1.0], (1.0, 5.0)));
    assert!(rep.rho_max < 0.0 && !rep.feasible, "{rep}");
    // K_0 = 0: ρ_max = 0 exactly, P = 1. A zero rate certifies nothing (cargo-mutants:
    // `ρ > 0` as `ρ >= 0` in the verdict reported this design feasible).
    let zero = verify(&input(&[0.0, -1.0], (3.0, 15.0)));
    assert!(zero.rho_max == 0.0 && !zero.feasible, "{zero}");
    assert!(
        rep.iss_gain_s == f64::INFINITY
            && rep.iss_gain_v == f64::INFINITY
            && rep.settling_s == f64::INFINITY,
        "{rep}"
    );
}

/// Gains whose discretised `Q` has a 1-norm beyond what the matrix exponential can take (its
/// 10th power overflows f64, and nalgebra's `exp` would then square `u64::MAX` times) give an
/// infeasible discrete check at once. The gains are those of a config the `config` fuzz target
/// found hanging `check-config`.
#[test]
fn gains_beyond_the_exponentials_range_are_infeasible_and_the_check_ends() {
    // [5e129, -0, 2]: Q beyond the exponential's norm bound; [5.06e25, -0, -0, 2]: within it,
    // but e^Q overflows (and an SVD of it would never end).
    for gains in [&[5.0e129, -0.0, 2.0][..], &[5.0555e25, -0.0, -0.0, 2.0][..]] {
        let mut inp = input(gains, (3.0, 15.0));
        inp.estimation_s = Some(0.01);
        let rep = verify(&inp);
        let d = rep.discrete.as_ref().expect("discrete check");
        assert!(
            !d.feasible && d.varsigma_max == f64::NEG_INFINITY,
            "{gains:?}: {rep}"
        );
        assert!(!rep.all_ok());
    }
    // At the bound itself the exponential is still computed (a nilpotent matrix: finite).
    let at = |x: f64| DMatrix::from_column_slice(2, 2, &[0.0, 0.0, x, 0.0]);
    assert!(checked_exp(&at(-EXP_NORM_MAX)).is_some());
    assert!(checked_exp(&at(-EXP_NORM_MAX * 2.0)).is_none());
    assert!(checked_exp(&at(f64::NAN)).is_none());
}

/// Gains whose companion matrix the QR iteration cycles on (found by the `config` fuzz target,
/// where `check-config` never returned): the check ends, and certifies nothing it could not
/// compute.
#[test]
fn gains_whose_eigenvalues_do_not_converge_give_a_report() {
    let mut inp = input(&[40313.0, -0.0, 13.0, -0.0, 1.0], (3.0, 15.0));
    inp.estimation_s = Some(0.01);
    inp.dt_s = Some(0.001);
    let rep = verify(&inp);
    assert!(!rep.all_ok(), "{rep}");
}
