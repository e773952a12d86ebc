//! Gain verification against the numbers stated in S. Lichiardopol, N. van de Wouw, H. Nijmeijer,
//! "Robust disturbance estimation for human–robotic comanipulation" (John Wiley & Sons, 2013), Sec.
//! 5.2: K_1 = −5, K_0 = 1e5, load 10–50 kg → ρ = 4000 with P = 1 feasible, largest
//! ρ = 2 K_0/(M_max + K_1), ultimate bound 0.001·sup|u̇|, T_s = 0.003 s, Theorem 4 for
//! T_0 = 5 ms with Γ ∈ [e^−100, e^−100/9].
#![allow(clippy::expect_used, clippy::unwrap_used, clippy::panic)]

use hodo_force::lmi::{verify, GainCheckInput};
use hodo_force::{AssistParams, GainReport, RobustParams};
use hodo_testkit::isclose;

fn paper_report(rho: Option<f64>) -> GainReport {
    let p = RobustParams::paper_2link(1e-4).expect("paper gains are valid");
    let assist = AssistParams::paper_2link().expect("valid");
    verify(&GainCheckInput::from_params(
        &p,
        rho,
        Some(assist.estimation_s()),
    ))
}

#[test]
fn paper_rho_4000_with_p_1_is_feasible() {
    let rep = paper_report(Some(4000.0));
    println!("{rep}");
    assert!(rep.analytic && rep.feasible && rep.side_conditions_ok);
    assert_eq!(rep.rho, 4000.0);
    assert_eq!(rep.p_matrix, vec![1.0]);
    assert_eq!(rep.p_condition, 1.0);
    // largest feasible ρ = 2 K_0 / (M_max + K_1) = 2e5/45
    assert!(isclose(rep.rho_max, 2e5 / 45.0, 1e-12), "{}", rep.rho_max);
    // ultimate bound 4/ρ · sup|v̄| = 0.001 · sup|u̇|
    assert!(isclose(rep.iss_gain_s, 0.001, 1e-12), "{}", rep.iss_gain_s);
    assert!(isclose(rep.iss_gain_v, 0.001, 1e-12));
    // β(r, t) = r e^{−1000 t}, T_s = 3 · 4/ρ = 0.003 s
    assert!(isclose(rep.beta_rate_per_s, 1000.0, 1e-12));
    assert!(isclose(rep.settling_s, 0.003, 1e-12), "{}", rep.settling_s);
    assert_eq!(rep.estimation_exceeds_settling, Some(true));
    // The sampled loop at 10 kHz is stable over 10..50 kg.
    let r = rep.sampled_pole_max.expect("dt given");
    assert!(r < 1.0, "{r}");
    assert!(rep.all_ok());
}

#[test]
fn paper_theorem4_gamma_range_and_varsigma() {
    let rep = paper_report(Some(4000.0));
    let d = rep.discrete.expect("T_0 given");
    assert_eq!(d.estimation_s, 0.005);
    assert!(
        isclose(d.gamma_range.0, (-100.0f64).exp(), 1e-9),
        "{:e}",
        d.gamma_range.0
    );
    assert!(
        isclose(d.gamma_range.1, (-100.0f64 / 9.0).exp(), 1e-9),
        "{:e}",
        d.gamma_range.1
    );
    assert_eq!(d.omega, vec![1.0]);
    assert_eq!(d.varsigma_required, 0.5);
    assert!(d.feasible && d.varsigma_max > 0.99, "{}", d.varsigma_max);
}

#[test]
fn rho_above_the_maximum_is_infeasible() {
    let rep = paper_report(Some(4500.0));
    assert!(!rep.feasible && !rep.all_ok());
    let rep = paper_report(None);
    assert!(isclose(rep.rho, 2e5 / 45.0, 1e-12) && rep.feasible);
}

#[test]
fn display_names_the_figures() {
    let text = paper_report(Some(4000.0)).to_string();
    for needle in [
        "rho = 4000",
        "P = [1.000000]",
        "T_s = 0.003",
        "Theorem 4",
        "overall: OK",
    ] {
        assert!(text.contains(needle), "missing {needle:?} in\n{text}");
    }
}
