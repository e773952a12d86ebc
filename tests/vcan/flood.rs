//! `cangen` floods vcan0 beside `vcan-sim` while `hodo-gateway run` runs, with a
//! small receive buffer (4096 bytes, the config's minimum) so that the kernel drops frames from
//! the gateway's socket queue. Judged by counters, not wall-clock (the VM runs under TCG):
//! - the gateway keeps running through the flood and stops cleanly;
//! - its final counters add up: the frame classes sum to `total`;
//! - the kernel's drops (`SO_RXQ_OVFL`) are counted: `run` prints them, and the last
//!   `GatewayStatus.FramesRxOverflow` captured is the gateway's count modulo 2^16 at that time,
//!   never more than the final count.

use crate::common::*;
use crate::session::Session;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Duration;

/// The test config with the smallest receive buffer the config accepts.
fn small_rcvbuf_config(dir: &Path) -> PathBuf {
    let p = write_config(dir);
    let text = std::fs::read_to_string(&p).expect("config");
    std::fs::write(
        &p,
        text.replace("rcvbuf_bytes = 8388608", "rcvbuf_bytes = 4096"),
    )
    .expect("write config");
    p
}

/// `key=N` from the gateway's `final counters` line.
fn counter(line: &str, key: &str) -> u64 {
    line.split([' ', ';', ','])
        .find_map(|w| w.strip_prefix(&format!("{key}=")))
        .and_then(|v| v.parse().ok())
        .unwrap_or_else(|| panic!("no {key}= in {line}"))
}

#[test]
fn cangen_flood_beside_the_simulator_counters_add_up_and_overflow_is_counted() {
    let _g = serial();
    let cat = Catalog::load();
    let mut s = Session::start_with("flood", false, small_rcvbuf_config);
    // cangen: random ids, lengths and payloads (FD and classic), as fast as the VM sends them,
    // for the time of the simulation.
    let mut c = Command::new("timeout");
    c.args([
        "-s", "INT", "120", "cangen", IFACE, "-g", "0", "-I", "r", "-L", "r", "-D", "r", "-f", "-i",
    ]);
    let mut gen = Proc::spawn("cangen", &s.dir, c);
    let sim = s.run_sim(1.0, 3);
    s.assert_gateway_alive("during the flood");
    sim.assert_no_panic();
    gen.stop(Duration::from_secs(5));
    let (rx, _, gw) = s.finish();
    let err = gw.stderr();
    let line = err
        .lines()
        .find(|l| l.contains("final counters: frames:"))
        .unwrap_or_else(|| panic!("no final counters in:\n{err}"));
    let total = counter(line, "total");
    let classes: u64 = [
        "used",
        "unknown_id",
        "wrong_length",
        "counter_gap",
        "duplicate",
        "late",
        "invalid_value",
        "error",
    ]
    .iter()
    .map(|k| counter(line, k))
    .sum();
    let dropped: u64 = err
        .lines()
        .find_map(|l| l.split("(receive queue full, SO_RXQ_OVFL) ").nth(1))
        .and_then(|r| r.split(',').next())
        .and_then(|n| n.trim().parse().ok())
        .unwrap_or_else(|| panic!("no SO_RXQ_OVFL count in:\n{err}"));
    let status_id = cat.gw("GatewayStatus").id;
    // cangen's random ids hit 0x300 too: only the gateway's own frames. A valid CRC is not
    // enough (one random 32-byte frame in 256 has one): the gateway's CycleCounter also only
    // grows, by less than the run's cycles, while a random frame's is any 32-bit value.
    let mut last_cycle: Option<f64> = None;
    let reported: Vec<u64> = rx
        .iter()
        .filter(|r| r.frame.id() == status_id && Catalog::crc_ok(&r.frame))
        .filter(|r| {
            let Some(c) = cat.value(&r.frame, "CycleCounter") else {
                return false;
            };
            let ok = match last_cycle {
                None => c < 1e6,
                Some(l) => c >= l && c < l + 1e5,
            };
            if ok {
                last_cycle = Some(c);
            }
            ok
        })
        .filter_map(|r| cat.value(&r.frame, "FramesRxOverflow"))
        .map(|v| v as u64)
        .collect();
    println!(
        "vcan flood: {total} frames classified ({classes} in the classes), {dropped} dropped by the kernel, \
         {} status frames captured, last FramesRxOverflow {:?}",
        reported.len(),
        reported.last()
    );
    assert_eq!(classes, total, "the classes add up to the total: {line}");
    assert!(total > 1000, "the gateway saw the traffic: {line}");
    assert!(
        dropped > 0,
        "a 4 kB receive buffer under cangen -g 0 must overflow: {err}"
    );
    let last = *reported.last().expect("status frames during the flood");
    // The status frames sent after the flood stopped (the gateway runs on for 500 ms) carry the
    // final total, modulo 2^16 (a 16-bit signal).
    assert_eq!(
        last,
        dropped % 65536,
        "the last FramesRxOverflow is the final count {dropped} modulo 65536"
    );
    // Below 65,536 drops the signal never goes back. Above, it wraps, and the captured status
    // frames (the capture drops frames too under the flood) can be far apart: a step back can
    // be a wrap (a run in the VM dropped 181,703 frames, with consecutive captured values such
    // as 48,118 → 37,999), so the values in between are not judged.
    if dropped < 65536 {
        assert!(
            reported.windows(2).all(|w| w[1] >= w[0]),
            "FramesRxOverflow never goes back: {reported:?}"
        );
    }
}
