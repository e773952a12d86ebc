//! `hodo-gateway demo --duration 2` via the built binary: runs with no hardware and no files,
//! prints decoded estimates and the RMS table.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use support::hodo_gateway;

mod support;

#[test]
fn demo_runs_and_prints_the_rms_table() {
    let o = hodo_gateway()
        .args(["demo", "--duration", "2"])
        .output()
        .expect("run");
    let out = String::from_utf8_lossy(&o.stdout);
    assert_eq!(
        o.status.code(),
        Some(0),
        "{out}{}",
        String::from_utf8_lossy(&o.stderr)
    );
    assert!(
        out.lines()
            .filter(|l| l.contains(":: Joint2_Estimates("))
            .count()
            >= 19,
        "every 100th cycle: {out}"
    );
    assert!(out.contains("window t >= 1 s"), "{out}");
    let row = |name: &str| -> Vec<f64> {
        let l = out
            .lines()
            .find(|l| l.starts_with(name))
            .unwrap_or_else(|| panic!("no row {name}: {out}"));
        l[name.len()..]
            .split_whitespace()
            .filter_map(|x| x.parse().ok())
            .collect()
    };
    for name in [
        "HODO (filtered)",
        "SOSML",
        "momentum observer",
        "accelerometers",
    ] {
        let r = row(name);
        assert_eq!(r.len(), 3, "{name}: {r:?}");
        assert!(r[0].is_finite() && r[1].is_finite(), "{name}: {r:?}");
        assert_eq!(r[2], 0.0, "{name}: no invalid samples in a fault-free run");
    }
    // The HODO estimate must track the truth far better than the truth's own magnitude.
    let hodo = row("HODO (filtered)");
    let truth_rms: f64 = out
        .split("true joint-2 acceleration in the window: ")
        .nth(1)
        .and_then(|s| s.split_whitespace().next())
        .and_then(|s| s.parse().ok())
        .expect("truth rms");
    assert!(
        hodo[0] < 0.5 * truth_rms.max(1.0),
        "HODO joint 2 RMS {} vs truth RMS {truth_rms}",
        hodo[0]
    );
}
