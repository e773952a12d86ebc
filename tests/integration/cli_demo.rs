//! `hodo-gateway demo` via the built binary: runs with no hardware and no files, prints decoded
//! estimates and the RMS table, on every scenario `vcan-sim --list` prints (the list is
//! `vcan_sim::Scenario::list()`), with the config that fits the scenario's robot.

use support::hodo_gateway;

use crate::support;

struct Demo {
    code: Option<i32>,
    out: String,
    err: String,
}

fn demo(args: &[&str]) -> Demo {
    let o = hodo_gateway().arg("demo").args(args).output().expect("run");
    Demo {
        code: o.status.code(),
        out: String::from_utf8_lossy(&o.stdout).into_owned(),
        err: String::from_utf8_lossy(&o.stderr).into_owned(),
    }
}

/// The numbers of the table row starting with `name` (`-` cells are left out).
fn row(out: &str, name: &str) -> Vec<f64> {
    let l = out
        .lines()
        .find(|l| l.starts_with(name))
        .unwrap_or_else(|| panic!("no row {name}: {out}"));
    l[name.len()..]
        .split_whitespace()
        .filter_map(|x| x.parse().ok())
        .collect()
}

fn truth_rms(out: &str) -> f64 {
    out.split("acceleration in the window: ")
        .nth(1)
        .and_then(|s| s.split_whitespace().next())
        .and_then(|s| s.parse().ok())
        .unwrap_or_else(|| panic!("truth rms: {out}"))
}

const ROWS: [&str; 6] = [
    "HODO (filtered)",
    "HODO (raw)",
    "SOSML",
    "momentum observer",
    "accelerometers",
    "fused",
];

#[test]
fn demo_runs_and_prints_the_rms_table() {
    // The default run (case2, seed 1, 5 s): the window 1–5 s holds several of the human's
    // torque pulses (a 1 s window may hold none: truth RMS 1.5 against 5 rad/s² over 1–3 s).
    let d = demo(&[]);
    assert_eq!(d.code, Some(0), "{}{}", d.out, d.err);
    let out = &d.out;
    assert!(
        out.lines()
            .filter(|l| l.contains(":: Joint2_Estimates("))
            .count()
            >= 49,
        "every 100th cycle: {out}"
    );
    assert!(out.contains("every 100th Joint2_Estimates frame:"), "{out}");
    assert!(
        out.contains("FusedAccel: "),
        "the fused signal is decoded: {out}"
    );
    assert!(out.contains("window t >= 1 s"), "{out}");
    for name in ROWS {
        let r = row(out, name);
        assert_eq!(r.len(), 3, "{name}: {r:?}");
        assert!(r[0].is_finite() && r[1].is_finite(), "{name}: {r:?}");
        assert_eq!(r[2], 0.0, "{name}: no invalid samples in a fault-free run");
    }
    // Every filtered estimate must track case2's joint-2 acceleration far better than its own
    // magnitude: the lag of the 50 Hz Butterworth alone costs ≈ 0.2 × the truth RMS on case2
    // (≈ 1.0 of ≈ 5 rad/s²), so 0.4 × leaves room for the estimator's noise. Without the
    // gravity compensation (on by default) the accelerometer row is 1.4 × the truth RMS (7.6
    // against 5.4 rad/s² on a 20 s run).
    let truth = truth_rms(out);
    assert!(truth > 1.0, "case2 moves joint 2: {truth}");
    for name in [
        "HODO (filtered)",
        "SOSML",
        "momentum observer",
        "accelerometers",
    ] {
        let r = row(out, name);
        assert!(
            r[0] < 0.4 * truth,
            "{name}: joint 2 RMS {} vs truth RMS {truth}",
            r[0]
        );
    }
    // The fused estimate, without the Butterworth's lag, beats every other one on this run; the
    // 0.7× target over 3 seeds × 3 scenarios is tests/integration/fusion_target.rs. Measured
    // here: 0.57 × over 1–3 s; the bound 0.85 × allows for one short run's variance.
    let best = [
        "HODO (filtered)",
        "SOSML",
        "momentum observer",
        "accelerometers",
    ]
    .iter()
    .map(|n| row(out, n)[0])
    .fold(f64::INFINITY, f64::min);
    let fused = row(out, "fused")[0];
    assert!(fused < 0.85 * best, "fused {fused} vs best {best}");
}

#[test]
fn demo_runs_every_scenario_with_a_finite_table() {
    for (name, _) in vcan_sim::Scenario::list() {
        let d = demo(&["--scenario", name, "--duration", "2", "--every", "0"]);
        assert_eq!(d.code, Some(0), "{name}: {}{}", d.out, d.err);
        let out = &d.out;
        assert!(
            out.contains("frames printed (--every 0)") && !out.contains("0th"),
            "{name}: {out}"
        );
        for bad in ["NaN", "nan", "inf"] {
            assert!(!out.contains(bad), "{name}: `{bad}` in {out}");
        }
        assert!(truth_rms(out).is_finite(), "{name}");
        for r in ROWS {
            let v = row(out, r);
            // Value(s) and the invalid count; a fault-free run has valid samples on every row.
            assert!(v.len() >= 2, "{name}: row {r}: {v:?} in {out}");
            assert!(v.iter().all(|x| x.is_finite()), "{name}: {r}: {v:?}");
        }
        // The paper-002 scenarios print the force table next to it.
        let paper2 = name.starts_with("load") || *name == "comanip";
        assert_eq!(
            out.contains("RMS error |F_est - F|"),
            paper2,
            "{name}: {out}"
        );
        if paper2 {
            for r in ["GM observer", "NDOB (nominal load)"] {
                let v = row(out, r);
                assert!(v[0].is_finite(), "{name}: {r}: {v:?}");
            }
        }
    }
}

#[test]
fn paper2_assist_scenarios_close_the_loop() {
    let d = demo(&["--scenario", "comanip", "--duration", "2", "--every", "0"]);
    assert_eq!(d.code, Some(0), "{}{}", d.out, d.err);
    assert!(d.out.contains("assist loop closed"), "{}", d.out);
    // The robust force is valid only while the loop is closed: no invalid sample here.
    let r = row(&d.out, "robust (paper 002)");
    assert_eq!(r.len(), 2, "{r:?}");
    assert_eq!(r[1], 0.0, "{}", d.out);
}

/// Lichiardopol et al.'s comparison (Sec. 5.1.2, Fig. 9–10), as the gateway emits it: the NDOB with
/// the paper's nominal 30 kg and `L = 500 I` (config/comanip.toml) against the robust
/// estimator, on the comanipulation run whose load `40 e^{−t/2} + 10` kg falls from 34 kg to
/// 13 kg over the window 1–5 s. The NDOB's error holds `(m − 30)` times the load's
/// acceleration, so it grows as the mass leaves the nominal one; the robust estimator has no
/// nominal mass. Measured (seed of the demo): robust 9.6 N, NDOB 41.5 N, GM observer 22.2 N
/// RMS, against 5.2 N RMS of the true force. The bound: the robust error at most half the
/// NDOB's (the paper's figures show the NDOB error an order of magnitude above).
///
/// On `load` the arm is held still by its position controller, so the mass-mismatch term is
/// small and the NDOB follows the true force (measured 2.3 N RMS against 10 N of force):
/// bounded by a third of the force's RMS, which a wrong sign or a missing term exceeds.
#[test]
fn the_ndob_baseline_is_emitted_and_the_robust_estimator_beats_it_under_the_unknown_mass() {
    let d = demo(&["--scenario", "comanip", "--duration", "5", "--every", "0"]);
    assert_eq!(d.code, Some(0), "{}{}", d.out, d.err);
    let robust = row(&d.out, "robust (paper 002)");
    let ndob = row(&d.out, "NDOB (nominal load)");
    assert_eq!(ndob[1], 0.0, "the NDOB needs no closed loop: {}", d.out);
    assert!(robust[0] < 0.5 * ndob[0], "{}", d.out);

    let d = demo(&["--scenario", "load", "--duration", "2", "--every", "0"]);
    assert_eq!(d.code, Some(0), "{}{}", d.out, d.err);
    let ndob = row(&d.out, "NDOB (nominal load)");
    let truth = d
        .out
        .lines()
        .find_map(|l| l.strip_prefix("(RMS of the true |F|: "))
        .and_then(|l| l.split(' ').next())
        .and_then(|v| v.parse::<f64>().ok())
        .expect("true force RMS");
    assert!(ndob[1] == 0.0 && ndob[0] < truth / 3.0, "{}", d.out);
}

/// `load3` (the 3-link robot holding a 50 → 10 kg load, `config/load3.toml`): the robust
/// estimator is its own closed loop in the estimation phase, and its estimate is the external
/// force *including the load's weight* (`F + m g`, `load_gravity = "in_estimate"`), which the
/// demo compares it with. `config/load3.toml` has `T_0 = T`, so the demo's 5 s never reach an
/// amplification phase: one would drop the load (with `T = 9 s`, `T_0 = 4.5 s`, 843 N of
/// error, the joints at hundreds of rad/s²). Bound: a fifth of the true force's RMS (10 N; measured
/// 0.98 N): the weight left out of the reference (100–500 N) or a dropped load exceeds it.
#[test]
fn load3_holds_the_load_and_the_robust_estimate_is_the_force_plus_the_weight() {
    let d = demo(&["--scenario", "load3", "--every", "0"]);
    assert_eq!(d.code, Some(0), "{}{}", d.out, d.err);
    let robust = row(&d.out, "robust (paper 002)");
    assert!(robust[1] == 0.0 && robust[0] < 2.0, "{}", d.out);
    assert!(
        d.out.contains("its row is |F_est - (F + m g)|"),
        "the table says what the robust row is compared with: {}",
        d.out
    );
    // Over 30 s the load creeps into a near-singular pose (the scenario's mass falls from 50 to
    // 10 kg while the held weight is the first 0.2 s's): there every reported force is flagged
    // invalid by the same rule, σ_min(J) ≥ 0.02 m (`force.min_singular_value_m`, the GM
    // force's), so the three rows count the same invalid samples and the robust row stays within
    // the true force's RMS (measured 5.8 N; 229.6 N when the flag ignored the pose).
    let d = demo(&["--scenario", "load3", "--duration", "30", "--every", "0"]);
    assert_eq!(d.code, Some(0), "{}{}", d.out, d.err);
    let (robust, ndob, gm) = (
        row(&d.out, "robust (paper 002)"),
        row(&d.out, "NDOB (nominal load)"),
        row(&d.out, "GM observer"),
    );
    assert!(
        robust[1] > 0.0 && robust[1] == ndob[1] && ndob[1] == gm[1],
        "{}",
        d.out
    );
    assert!(robust[0] < 10.0, "{}", d.out);
}

#[test]
fn a_config_for_another_robot_is_refused_naming_the_one_that_fits() {
    let comanip = concat!(env!("CARGO_MANIFEST_DIR"), "/config/comanip.toml");
    let d = demo(&["--scenario", "case2", "--config", comanip]);
    assert_eq!(d.code, Some(3), "{}{}", d.out, d.err);
    assert!(
        d.err.contains("2-joint robot")
            && d.err.contains("3-joint robot")
            && d.err.contains("config/default.toml"),
        "{}",
        d.err
    );
    let d = demo(&["--scenario", "comanip", "--duration", "2", "--every", "0"]);
    assert_eq!(d.code, Some(0), "{}", d.err);
    let d = demo(&["--scenario", "chirp", "--config", comanip]);
    assert_eq!(d.code, Some(3), "{}", d.err);
    assert!(d.err.contains("single_joint_sec4"), "{}", d.err);
}

#[test]
fn a_window_too_short_for_the_statistics_is_refused() {
    let d = demo(&["--duration", "1"]);
    assert_eq!(d.code, Some(2), "{}{}", d.out, d.err);
    assert!(
        d.err.contains("1 s transient") && d.err.contains("--duration 2"),
        "{}",
        d.err
    );
    assert!(d.out.is_empty(), "nothing printed: {}", d.out);
}
