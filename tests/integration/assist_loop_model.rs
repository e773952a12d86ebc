//! The assist loop model (`force::loop_model`) against a closed-loop time simulation over a
//! grid of gains, sources, loads and arm inertias: predicted unstable → the simulation
//! diverges; predicted stable → it settles.
//!
//! The simulation does not use the model's matrices: a continuous double integrator of mass
//! `Λ + m` integrated in 50 sub-steps per 1 ms sample, the command taking effect at its sample
//! time plus the delay (an event inside the sample), the production filter and observers
//! (`filter::SosFilter` for the Butterworth after HODO, `force::NumDiff`,
//! `force::AidedVelocity`) on the sampled position and acceleration, the p = 1 chain of
//! `force::robust` (`η += dt w`, `F̂ = −K_0 η − K_1 w`) and the command `Λ w + F̂`.
//!
//! Verdict of the simulation, from a 10 mm/s initial error of the velocity reference over 3 s:
//! *diverged* when the acceleration of the last 0.2 s exceeds 100 times the largest of the
//! first 20 samples; *settled* when the
//! velocity change over the last 0.2 s is below 1e-6 of the initial error. A pole at
//! |z| ≥ 1.002 grows by ≥ e⁶ over 3000 samples, one at |z| ≤ 0.995 decays by ≤ e⁻¹⁵; cases
//! whose predicted pole lies in between are skipped as too close to call in 3 s.

use hodo_estimation::filter::{SosCoeffs, SosFilter};
use hodo_force::loop_model::{pole_max, LoopModelInput};
use hodo_force::{
    AccelSource, AidedVelocity, AidedVelocityParams, NumDiff, NumDiffParams, VelocitySource,
};
use hodo_model::JointVector;

const DT: f64 = 1e-3;
const SUB: usize = 50;

struct Case {
    k0: f64,
    k1: f64,
    /// `K_2` for a p = 2 chain (`None`: p = 1).
    k2: Option<f64>,
    m: f64,
    lambda: f64,
    delay_s: f64,
    velocity: VelocitySource,
    acceleration: AccelSource,
}

/// The production filter after HODO: 5th-order Butterworth, 50 Hz at 1 kHz.
fn hodo_butterworth() -> SosCoeffs {
    SosCoeffs::butterworth_lowpass(5, 50.0, 1000.0).unwrap()
}

/// The loop model's input for one design, with the production observers: the aided velocity
/// at 3 Hz, the backward difference without low-pass, [`hodo_butterworth`].
fn model_input(
    gains: Vec<f64>,
    mass_bounds_kg: (f64, f64),
    task_inertia_kg: (f64, f64),
    command_delay_s: f64,
    velocity: VelocitySource,
    acceleration: AccelSource,
) -> LoopModelInput {
    LoopModelInput {
        gains,
        mass_bounds_kg,
        task_inertia_kg,
        dt_s: DT,
        command_delay_s,
        velocity,
        aided_gains: AidedVelocityParams::from_bandwidth(3.0, DT)
            .unwrap()
            .gains(),
        acceleration,
        numdiff_beta: NumDiffParams::new(DT, 0.0).unwrap().beta(),
        hodo_filter: hodo_butterworth(),
    }
}

/// The rehabilitation robot's assist design (`K_0 = 4000`, `K_1 = −1`, 3–15 kg, arm 0.6–8.5 kg,
/// 0.5 ms command delay) with the sources the assist accepts.
fn aided_numdiff_design() -> LoopModelInput {
    model_input(
        vec![4000.0, -1.0],
        (3.0, 15.0),
        (0.6, 8.5),
        0.5e-3,
        VelocitySource::AccelerometerAided,
        AccelSource::Numdiff,
    )
}

/// Closed-loop simulation; returns (first |a|, max |a| over the last 0.2 s, |Δv| over the last
/// 0.2 s).
fn simulate(c: &Case, bw: &SosCoeffs) -> (f64, f64, f64) {
    let aided_p = AidedVelocityParams::from_bandwidth(3.0, DT).unwrap();
    let nd_p = NumDiffParams::new(DT, 0.0).unwrap();
    let mut aided = AidedVelocity::new();
    let mut nd = NumDiff::new();
    let mut filt = SosFilter::new(*bw);
    let total = c.m + c.lambda;
    let (mut x, mut v) = (0.0f64, 0.0f64);
    let mut y_prev = 0.0;
    // The initial error: the velocity reference off by 10 mm/s (η = v + 0.01).
    let mut eta = 0.01;
    // p = 2: η̇, the chain's second state (η is then position-like, η̇ the velocity).
    let mut eta1 = 0.0;
    // Commands waiting for their time: (time, force); the force in effect.
    let mut pending: Vec<(f64, f64)> = vec![];
    let mut f_now = 0.0;
    let steps = 3000;
    let (mut first_a, mut late_a, mut v_late0, mut v_end) = (None, 0.0f64, 0.0, 0.0);
    let mut primed = false;
    for k in 0..steps {
        let t = k as f64 * DT;
        // Sample: position and the acceleration at the instant.
        let a = f_now / total;
        let v_enc = if primed { (x - y_prev) / DT } else { v };
        primed = true;
        y_prev = x;
        let vm = match c.velocity {
            VelocitySource::Encoder => v_enc,
            VelocitySource::AccelerometerAided => aided.step(&aided_p, x, Some(a), v_enc),
        };
        let d = nd.step(&nd_p, &JointVector::new(vm, 0.0, 0.0))[0];
        let h = filt.step(a);
        let w = match c.acceleration {
            AccelSource::Numdiff => d,
            AccelSource::Hodo => h,
        };
        let fhat = match c.k2 {
            None => {
                eta += DT * w;
                -c.k0 * eta - c.k1 * w
            }
            Some(k2) => {
                // robust.rs: η_k = η + dt η̇ + dt²/2 w, η̇_k = η̇ + dt w (update, then output).
                eta += DT * eta1 + 0.5 * DT * DT * w;
                eta1 += DT * w;
                -c.k0 * eta - c.k1 * eta1 - k2 * w
            }
        };
        pending.push((t + c.delay_s, c.lambda * w + fhat));
        if k < 20 {
            first_a = Some(first_a.unwrap_or(0.0f64).max(a.abs()));
        }
        if k >= steps - 200 {
            late_a = late_a.max(a.abs());
        }
        if k == steps - 200 {
            v_late0 = v;
        }
        // Plant over the sample, commands taking effect at their time.
        let h_s = DT / SUB as f64;
        for s in 0..SUB {
            let ts = t + s as f64 * h_s;
            while let Some(&(tc, f)) = pending.first() {
                if tc <= ts + 1e-12 {
                    f_now = f;
                    pending.remove(0);
                } else {
                    break;
                }
            }
            let acc = f_now / total;
            x += h_s * v + 0.5 * h_s * h_s * acc;
            v += h_s * acc;
        }
        v_end = v;
        if !v.is_finite() || v.abs() > 1e6 {
            return (first_a.unwrap_or(1e-9), f64::INFINITY, f64::INFINITY);
        }
    }
    (first_a.unwrap_or(1e-9), late_a, (v_end - v_late0).abs())
}

#[test]
fn loop_model_verdict_matches_the_closed_loop_simulation() {
    let bw = hodo_butterworth();
    let (mut stable, mut unstable, mut skipped) = (0, 0, 0);
    for velocity in [VelocitySource::Encoder, VelocitySource::AccelerometerAided] {
        for acceleration in [AccelSource::Hodo, AccelSource::Numdiff] {
            for (k0, k1) in [
                (60.0, -1.0),
                (500.0, -1.0),
                (2000.0, -1.0),
                (4000.0, -1.0),
                (4000.0, 2.0),
                (12000.0, -1.0),
            ] {
                for (m, lambda) in [(3.0, 0.6), (15.0, 8.5), (9.0, 0.0)] {
                    for delay_s in [0.2e-3, 0.5e-3, 1.5e-3] {
                        let c = Case {
                            k0,
                            k1,
                            k2: None,
                            m,
                            lambda,
                            delay_s,
                            velocity,
                            acceleration,
                        };
                        let inp = model_input(
                            vec![k0, k1],
                            (m, m),
                            (lambda, lambda),
                            delay_s,
                            velocity,
                            acceleration,
                        );
                        let r = pole_max(&inp, m, lambda, delay_s);
                        assert!(r.is_finite(), "pole {r} for {velocity:?}/{acceleration:?} K0 {k0} K1 {k1} m {m} Λ {lambda}");
                        let (a0, a_late, dv_late) = simulate(&c, &bw);
                        let tag = format!("{velocity:?}/{acceleration:?} K0 {k0} K1 {k1} m {m} Λ {lambda} delay {delay_s}: |z| = {r:.4}, sim a0 {a0:.3e} a_late {a_late:.3e} dv_late {dv_late:.3e}");
                        if r >= 1.002 {
                            unstable += 1;
                            assert!(
                                a_late > 100.0 * a0,
                                "predicted unstable, did not diverge: {tag}"
                            );
                        } else if r <= 0.995 {
                            stable += 1;
                            assert!(
                                dv_late < 1e-6 * 0.01,
                                "predicted stable, did not settle: {tag}"
                            );
                        } else {
                            skipped += 1;
                            println!("too close to call: {tag}");
                        }
                    }
                }
            }
        }
    }
    println!("{stable} predicted stable and settled, {unstable} predicted unstable and diverged, {skipped} too close to call");
    assert!(
        stable >= 20 && unstable >= 20,
        "the grid covers both verdicts: {stable} / {unstable}"
    );
}

/// The same comparison for a p = 2 chain (`F̂ = −K_0 η − K_1 η̇ − K_2 w`), whose discretisation
/// (`η_k = η + dt η̇ + dt²/2 w`) the model has to reproduce: the simulation's chain is written
/// from `force::robust`'s docs, not from the model (cargo-mutants: with the model's `η` fed by
/// `w` instead of `η̇` the p = 2 verdicts were wrong, and no p = 1 test could see it).
#[test]
fn loop_model_verdict_matches_the_simulation_for_p2() {
    let bw = hodo_butterworth();
    let (mut stable, mut unstable) = (0, 0);
    for velocity in [VelocitySource::Encoder, VelocitySource::AccelerometerAided] {
        for (k0, k1, k2) in [
            (1e4, 500.0, -1.0),
            (1e5, 2000.0, -1.0),
            (4e5, 4000.0, -1.0),
            (4e6, 4000.0, -1.0),
            (1e5, 12000.0, 2.0),
        ] {
            for (m, lambda) in [(3.0, 0.6), (15.0, 8.5)] {
                let delay_s = 0.5e-3;
                let c = Case {
                    k0,
                    k1,
                    k2: Some(k2),
                    m,
                    lambda,
                    delay_s,
                    velocity,
                    acceleration: AccelSource::Numdiff,
                };
                let inp = model_input(
                    vec![k0, k1, k2],
                    (m, m),
                    (lambda, lambda),
                    delay_s,
                    velocity,
                    AccelSource::Numdiff,
                );
                let r = pole_max(&inp, m, lambda, delay_s);
                assert!(r.is_finite(), "pole {r}");
                let (a0, a_late, dv_late) = simulate(&c, &bw);
                let tag = format!("{velocity:?} K {k0}/{k1}/{k2} m {m} Λ {lambda}: |z| = {r:.4}, sim a0 {a0:.3e} a_late {a_late:.3e} dv_late {dv_late:.3e}");
                println!("{tag}");
                if r >= 1.002 {
                    unstable += 1;
                    assert!(
                        a_late > 100.0 * a0,
                        "predicted unstable, did not diverge: {tag}"
                    );
                } else if r <= 0.995 {
                    stable += 1;
                    assert!(
                        dv_late < 1e-6 * 0.01,
                        "predicted stable, did not settle: {tag}"
                    );
                }
            }
        }
    }
    println!(
        "p = 2: {stable} predicted stable and settled, {unstable} predicted unstable and diverged"
    );
    assert!(
        stable >= 3 && unstable >= 3,
        "both verdicts: {stable} / {unstable}"
    );
}

/// The validation (used by `run`, `replay` and `check-config`) refuses the assist when the
/// model finds the loop unstable: the default sources (`hodo` after the 50 Hz Butterworth,
/// encoder velocity) on the horizontal arm's config, and accepts the shipped `comanip` design.
#[test]
fn validation_refuses_an_unstable_assist_loop_and_accepts_the_comanip_design() {
    use hodo_gateway::config::GatewayConfig;
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("config/comanip.toml");
    let good = GatewayConfig::load(&path).expect("comanip.toml");
    assert!(good.clone().validate("comanip.toml").is_ok());
    let mut bad = good;
    bad.force.robust.acceleration = AccelSource::Hodo;
    let e = bad
        .validate("comanip.toml")
        .map(|_| ())
        .expect_err("hodo source refused");
    let s = e.to_string();
    assert!(s.contains("force.robust") && s.contains("unstable"), "{s}");
}

/// `verify` takes the worst pole over its grid of loads and arm inertias, inside the configured
/// ranges, and reports where (a node of the documented grid; cargo-mutants: an inertia grid
/// starting at 0 instead of `Λ_min` passed the range check); the brute-force maximum of `pole_max` over a finer grid of the
/// same ranges is no larger (up to the grid's resolution) and lies at a point of the ranges.
#[test]
fn the_worst_pole_is_searched_inside_the_configured_ranges() {
    use hodo_force::loop_model::verify;
    let inp = aided_numdiff_design();
    let rep = verify(&inp);
    let (m, lam) = rep.worst_at_kg;
    assert!(
        (3.0..=15.0).contains(&m) && (0.6..=8.5).contains(&lam),
        "worst at {:?}",
        rep.worst_at_kg
    );
    assert_eq!(rep.pole_max, pole_max(&inp, m, lam, 0.5e-3));
    // A node of the documented grid (module docs: 9 loads × 5 inertias, ends included).
    let node = |x: f64, lo: f64, hi: f64, n: u32| {
        (0..=n).any(|i| (x - (lo + (hi - lo) * f64::from(i) / f64::from(n))).abs() < 1e-12)
    };
    assert!(
        node(m, 3.0, 15.0, 8) && node(lam, 0.6, 8.5, 4),
        "worst at {:?}, not a node of the 9 × 5 grid",
        rep.worst_at_kg
    );
    // The margin's pole: the same grid with EXTRA_DELAY_SAMPLES more samples of delay
    // (cargo-mutants: that delay's `+` as `×` passed).
    use hodo_force::loop_model::EXTRA_DELAY_SAMPLES;
    let mut extra = 0.0f64;
    for i in 0..=8 {
        for j in 0..=4 {
            let (mi, lj) = (
                3.0 + 12.0 * f64::from(i) / 8.0,
                0.6 + 7.9 * f64::from(j) / 4.0,
            );
            extra = extra.max(pole_max(&inp, mi, lj, 0.5e-3 + EXTRA_DELAY_SAMPLES * 1e-3));
        }
    }
    assert!(
        (rep.pole_max_extra_delay - extra).abs() < 1e-12,
        "{} vs {extra}",
        rep.pole_max_extra_delay
    );
    let mut brute = 0.0f64;
    for i in 0..=24 {
        for j in 0..=16 {
            let (mi, lj) = (3.0 + 12.0 * i as f64 / 24.0, 0.6 + 7.9 * j as f64 / 16.0);
            brute = brute.max(pole_max(&inp, mi, lj, 0.5e-3));
        }
    }
    assert!(
        rep.pole_max <= brute + 1e-12 && rep.pole_max >= brute - 1e-3,
        "{} vs {brute}",
        rep.pole_max
    );
}

/// `verify` refuses each malformed input on its own (reported as an infinite pole, i.e.
/// unstable), whatever the other fields: a period or command delay out of range, fewer than
/// two gains, a non-finite gain, no positive mass, a negative or inverted inertia range
/// (cargo-mutants: one `&&` of the check as `||` let a bad period through when the later
/// fields were fine).
#[test]
fn verify_refuses_each_malformed_input() {
    use hodo_force::loop_model::verify;
    let good = aided_numdiff_design();
    assert!(verify(&good).pole_max < 1.0, "the good input is stable");
    type Spoil = fn(&mut LoopModelInput);
    let bad: [(&str, Spoil); 9] = [
        ("dt 0", |i| i.dt_s = 0.0),
        ("dt NaN", |i| i.dt_s = f64::NAN),
        ("delay 0", |i| i.command_delay_s = 0.0),
        ("delay 1 s", |i| i.command_delay_s = 1.0),
        ("one gain", |i| i.gains = vec![4000.0]),
        ("NaN gain", |i| i.gains = vec![4000.0, f64::NAN]),
        ("mass 0", |i| i.mass_bounds_kg = (0.0, 15.0)),
        ("negative inertia", |i| i.task_inertia_kg = (-0.1, 8.5)),
        ("inverted inertia", |i| i.task_inertia_kg = (8.5, 0.6)),
    ];
    for (name, f) in bad {
        let mut inp = good.clone();
        f(&mut inp);
        assert_eq!(verify(&inp).pole_max, f64::INFINITY, "{name}");
    }
}
