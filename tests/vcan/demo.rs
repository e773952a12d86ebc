//! `hodo-gateway demo --iface vcan0`: the demo's live mode, the simulator and the gateway meeting
//! on vcan0 through the kernel. Its RMS table must equal the in-process demo's for the same seed:
//! cycles are assembled by sample counter, not by time, so when every frame arrives the estimate
//! payloads are the same and so are the errors computed from them (the simulator sends each
//! sample's frames in one burst, paced at `speed()`). A VM whose vCPU is descheduled for longer
//! than the bounded wait inside a burst makes frames late; then the tables cannot be equal, and
//! the test checks instead that few samples are invalid and that HODO still tracks the truth.

use crate::common::*;
use std::process::Command;
use std::time::Duration;

fn rms_rows(out: &str) -> Vec<String> {
    let start = out
        .lines()
        .position(|l| l.starts_with("estimate "))
        .unwrap_or_else(|| panic!("no RMS table:\n{out}"));
    out.lines()
        .skip(start)
        .take(6)
        .map(str::to_string)
        .collect()
}

#[test]
fn demo_on_vcan0_equals_in_process() {
    let _g = serial();
    let duration = "2.5";
    let mut live = Command::new("timeout");
    live.arg("300").arg(gateway_bin()).args([
        "demo",
        "--iface",
        IFACE,
        "--duration",
        duration,
        "--every",
        "50",
    ]);
    live.args(["--speed", &speed().to_string()]);
    let (status, out, err) = run_timeout(live, Duration::from_secs(320));
    assert_eq!(
        status.and_then(|s| s.code()),
        Some(0),
        "live demo failed:\n{out}\n{err}"
    );
    assert!(
        out.contains(&format!("on {IFACE} through the kernel")),
        "not in the interface mode:\n{out}"
    );
    let printed = out
        .lines()
        .filter(|l| l.contains(&format!(") {IFACE} 202##")) && l.contains(":: Joint2_Estimates("))
        .count();
    assert!(
        printed >= 49,
        "every 50th Joint2_Estimates frame read back from {IFACE}: {printed}\n{out}"
    );

    let mut inproc = Command::new(gateway_bin());
    inproc.args([
        "demo",
        "--iface",
        "in-process",
        "--duration",
        duration,
        "--every",
        "0",
    ]);
    let (status, ref_out, ref_err) = run_timeout(inproc, Duration::from_secs(120));
    assert_eq!(
        status.and_then(|s| s.code()),
        Some(0),
        "in-process demo failed:\n{ref_out}\n{ref_err}"
    );
    let stats = out
        .lines()
        .find(|l| l.starts_with("gateway: frames:"))
        .unwrap_or_else(|| panic!("no stats line:\n{out}"));
    let count = |key: &str| -> u64 {
        stats
            .split_whitespace()
            .find_map(|w| w.strip_prefix(key)?.trim_end_matches(';').parse().ok())
            .unwrap_or_else(|| panic!("no {key} in {stats}"))
    };
    let (late, gaps, incomplete) = (count("late="), count("counter_gap="), count("incomplete="));
    if late == 0 && gaps == 0 && incomplete == 0 {
        assert_eq!(
            rms_rows(&out),
            rms_rows(&ref_out),
            "live table:\n{out}\nin-process table:\n{ref_out}"
        );
        println!("demo on {IFACE}: {printed} Joint2_Estimates lines read back; RMS table equals the in-process run:");
    } else {
        // Stalled VM: judge tracking instead (the in-process run has no invalid samples).
        let row = rms_rows(&out)
            .into_iter()
            .find(|r| r.starts_with("HODO (filtered)"))
            .expect("HODO row");
        let v: Vec<f64> = row["HODO (filtered)".len()..]
            .split_whitespace()
            .filter_map(|x| x.parse().ok())
            .collect();
        let truth: f64 = out
            .split("true joint-2 acceleration in the window: ")
            .nth(1)
            .and_then(|s| s.split_whitespace().next())
            .and_then(|s| s.parse().ok())
            .expect("truth rms");
        assert!(
            v.len() == 3 && v[0] < 0.5 * truth,
            "HODO joint-2 RMS {v:?} vs truth RMS {truth}:\n{out}"
        );
        assert!(
            v[2] <= 225.0,
            "too many invalid joint-samples (of 3 × 1500 in the window): {v:?}\n{out}"
        );
        println!("demo on {IFACE}: the VM stalled ({late} late frames, {gaps} counter gaps, {incomplete} incomplete cycles), so the table differs from in-process; HODO tracks:");
    }
    for r in rms_rows(&out) {
        println!("  {r}");
    }
}
