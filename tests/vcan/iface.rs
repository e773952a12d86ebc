//! `ip link set vcan0 down`, then `up`, while the gateway runs: it survives and resumes.

use crate::common::*;
use crate::session::Session;
use crate::source::Source;
use std::process::Command;
use std::time::Duration;

fn ip_link(state: &str) {
    let mut c = Command::new("ip");
    c.args(["link", "set", IFACE, state]);
    let (st, _, err) = run_timeout(c, Duration::from_secs(10));
    assert!(
        st.is_some_and(|s| s.success()),
        "ip link set {IFACE} {state} failed: {st:?} {err}"
    );
}

/// Was a known failure (FaultInterfaceDown never on the bus, no cycles after `up`); three gateway
/// bugs, all fixed in the gateway: (1) the socket's `ENETDOWN` comes as `EPOLLERR` only, which
/// the tokio readable wait never saw; (2) the reopen poll was a sleep inside `Bus::recv`, re-created
/// (so reset) every time the live loop's 10 ms status deadline fired first, so a dropped socket was
/// never reopened; (3) the status frames due while down are lost with the interface, and they
/// cleared the latched fault, so the first frame after `up` said 0. Covered in-process by
/// `tests/integration/runtime_live_replay.rs::interface_down_flag_reaches_the_bus_after_up_and_cycles_resume`.
#[test]
fn interface_down_up_mid_run_gateway_survives_and_resumes() {
    let _g = serial();
    let cat = Catalog::load();
    let mut s = Session::start("iface_down_up", false);
    let src = Source::start(5);
    src.advance(50);
    let before = s.captured();
    ip_link("down");
    std::thread::sleep(Duration::from_secs(1));
    let errs_down = src.send_errors.load(std::sync::atomic::Ordering::Relaxed);
    ip_link("up");
    let up_at = s.captured();
    s.assert_gateway_alive("after the interface went down and up");
    src.advance(80);
    s.assert_gateway_alive("after resuming");
    src.finish();
    let (rx, _, gw_proc) = s.finish();
    let tl = Timeline::new(&cat, rx);
    println!(
        "source send errors while down: {errs_down}; frames before down {before}, at up {up_at}"
    );
    let pre = tl
        .sets
        .iter()
        .filter(|x| x.idx.iter().flatten().all(|&i| i < before))
        .count();
    let post: Vec<&EstSet> = tl
        .sets
        .iter()
        .filter(|x| x.idx.iter().flatten().all(|&i| i >= up_at))
        .collect();
    let est_before = tl.rx[..before]
        .iter()
        .filter(|r| cat.estimate_slot(&r.frame).is_some())
        .count();
    let status_before = tl.rx[..before]
        .iter()
        .filter(|r| cat.is_status(&r.frame))
        .count();
    println!("estimate sets before down: {pre} ({est_before} estimate frames, {status_before} status frames), after up: {}", post.len());
    assert!(
        pre >= 20,
        "too few estimate sets before the link went down ({pre})"
    );
    assert!(
        post.len() >= 50,
        "the gateway did not resume: {} estimate sets after up",
        post.len()
    );
    // After up, one set per cycle again: consecutive counters from the 10th set on, but for
    // the gaps the gateway itself counted (samples that never reached it, as when a starved
    // host lets its receive queue overflow); the down/up interval is one of them.
    let gw = gw_proc.stderr();
    let counted_gaps = gw
        .lines()
        .filter(|l| l.contains(" cycles="))
        .filter_map(|l| {
            l.split([' ', ';', ','])
                .find_map(|w| w.strip_prefix("gaps="))
                .and_then(|v| v.parse::<usize>().ok())
        })
        .next_back()
        .unwrap_or_else(|| panic!("no gaps= counter in the gateway's log:\n{gw}"));
    let tail = &post[10.min(post.len())..];
    let gaps = tail
        .windows(2)
        .filter(|w| w[1].counter != w[0].counter.wrapping_add(1))
        .count();
    println!("estimate counter breaks after resuming: {gaps}; cycle gaps the gateway counted: {counted_gaps}");
    assert!(
        gaps <= counted_gaps.saturating_sub(1),
        "estimate counters not consecutive after resuming: {gaps} breaks, {counted_gaps} gaps counted by the gateway"
    );
    let down_flag =
        (0..tl.status.len()).any(|k| tl.status_value(&cat, k, "FaultInterfaceDown") == 1.0);
    println!("GatewayStatus.FaultInterfaceDown raised: {down_flag}");
    assert!(
        down_flag,
        "no GatewayStatus frame reported FaultInterfaceDown"
    );
    assert!(
        gw.contains("interface-down events 1"),
        "the gateway did not count one interface-down event:\n{}",
        gw_proc.stderr_tail()
    );
}
