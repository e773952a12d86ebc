//! `ip link delete vcan0`, then add it again (a new ifindex), while the gateway runs: it
//! survives, reopens the interface by name and resumes; how long after the interface returned
//! the first (valid) estimate appears is printed (the bound: resume within 100 ms). Under TCG the
//! wall clock is not the robot PC's: the bound that matters is the gateway's own recovery logic,
//! its link check every `REOPEN_BACKOFF` (20 ms) while down, which is printed next to it.

use crate::common::*;
use crate::session::Session;
use crate::source::Source;
use hodo_bus::socketcan::REOPEN_BACKOFF;
use std::process::Command;
use std::time::{Duration, SystemTime};

fn ip(args: &[&str]) {
    let mut c = Command::new("ip");
    c.args(args);
    let (st, _, err) = run_timeout(c, Duration::from_secs(10));
    assert!(
        st.is_some_and(|s| s.success()),
        "ip {args:?} failed: {st:?} {err}"
    );
}

fn now_ns() -> u64 {
    SystemTime::now()
        .duration_since(SystemTime::UNIX_EPOCH)
        .map_or(0, |d| d.as_nanos() as u64)
}

/// vcan0 exists again (CAN FD mtu, up) when the test ends, whatever happened.
struct Restore;
impl Drop for Restore {
    fn drop(&mut self) {
        let sh = format!("ip link show {IFACE} >/dev/null 2>&1 || ip link add dev {IFACE} type vcan; ip link set {IFACE} down; ip link set {IFACE} mtu 72; ip link set {IFACE} up");
        let mut c = Command::new("sh");
        c.args(["-c", &sh]);
        let _ = run_timeout(c, Duration::from_secs(20));
    }
}

/// ns since the epoch of the first `YYYY-MM-DDTHH:MM:SS.ffffffZ` in a tracing line.
fn tracing_time_ns(line: &str) -> Option<u64> {
    let b = line.as_bytes();
    let i = (0..(b.len() + 1).saturating_sub(27)).find(|&i| {
        b[i..i + 4].iter().all(u8::is_ascii_digit) && b[i + 4] == b'-' && b[i + 10] == b'T'
    })?;
    let t = line.get(i..i + 27)?;
    let num = |a: usize, b: usize| t.get(a..b).and_then(|x| x.parse::<i64>().ok());
    let (y, m, d) = (num(0, 4)?, num(5, 7)?, num(8, 10)?);
    let (hh, mm, ss, us) = (num(11, 13)?, num(14, 16)?, num(17, 19)?, num(20, 26)?);
    // days from the civil date (H. Hinnant's algorithm)
    let y = if m <= 2 { y - 1 } else { y };
    let era = y.div_euclid(400);
    let yoe = y - era * 400;
    let doy = (153 * (if m > 2 { m - 3 } else { m + 9 }) + 2) / 5 + d - 1;
    let doe = yoe * 365 + yoe / 4 - yoe / 100 + doy;
    let days = era * 146_097 + doe - 719_468;
    let s = days * 86_400 + hh * 3600 + mm * 60 + ss;
    Some(s as u64 * 1_000_000_000 + us as u64 * 1000)
}

#[test]
fn tracing_time_parses_utc() {
    assert_eq!(
        tracing_time_ns("\u{1b}[2m1970-01-01T00:00:01.000002Z\u{1b}[0m INFO x"),
        Some(1_000_002_000)
    );
    assert_eq!(
        tracing_time_ns("2026-12-15T14:33:19.382080Z"),
        Some(1_797_345_199_382_080_000)
    );
}

#[test]
fn interface_deleted_and_recreated_mid_run_gateway_resumes() {
    let _g = serial();
    let cat = Catalog::load();
    let _restore = Restore;
    let mut s = Session::start("recreate", false);
    let src = Source::start(9);
    src.advance(40);
    // A loaded host can leave the gateway many samples behind the source: wait, by count, until
    // 30 of its estimate sets are captured (the source runs on meanwhile).
    let last_slot = cat.gw("Joint3_Estimates").id;
    let cap = s.capture.as_ref().expect("capture");
    let answered = wait_until(Duration::from_secs(60), || {
        cap.snapshot()
            .iter()
            .filter(|r| r.frame.id() == last_slot)
            .count()
            >= 30
    });
    assert!(
        answered,
        "the gateway answered fewer than 30 samples within 60 s"
    );
    let before = s.captured();
    ip(&["link", "delete", IFACE]);
    std::thread::sleep(Duration::from_millis(500));
    ip(&["link", "add", "dev", IFACE, "type", "vcan"]);
    ip(&["link", "set", IFACE, "mtu", "72"]);
    let t_up0 = now_ns();
    ip(&["link", "set", IFACE, "up"]);
    let t_up1 = now_ns();
    s.assert_gateway_alive("after vcan0 was deleted and re-created");
    src.advance(80);
    s.assert_gateway_alive("after resuming");
    src.finish();
    let (rx, _, gw) = s.finish();
    let err = gw.stderr();
    let tl = Timeline::new(&cat, rx);
    let pre = tl
        .sets
        .iter()
        .filter(|x| x.idx.iter().flatten().all(|&i| i < before))
        .count();
    let post: Vec<&EstSet> = tl.sets.iter().filter(|x| x.ts_ns > t_up0).collect();
    let valid = |x: &EstSet| {
        x.complete()
            && (0..3).all(|j| {
                ["HodoValid", "TorqueValid"]
                    .iter()
                    .all(|b| cat.value(tl.frame(x.idx[j].unwrap_or(0)), b) == Some(1.0))
            })
    };
    let first_sensor = tl
        .rx
        .iter()
        .find(|r| r.ts_ns > t_up0 && cat.is_sensor(&r.frame))
        .map(|r| r.ts_ns);
    let first_est = post.first().map(|x| x.ts_ns);
    let first_valid = post.iter().find(|x| valid(x)).map(|x| x.ts_ns);
    let back = err
        .lines()
        .find(|l| l.contains(&format!("interface {IFACE} is back")))
        .and_then(tracing_time_ns);
    let ms = |t: Option<u64>, from: u64| {
        t.map_or("none".to_string(), |t| {
            format!("{:.1} ms", (t as f64 - from as f64) / 1e6)
        })
    };
    println!(
        "estimate sets before delete: {pre}, after re-creation: {}",
        post.len()
    );
    // The link comes up somewhere inside the `ip link set up` command (slow exec in the VM);
    // the source tries every sample period, so its first frame that gets through is at most
    // one period (1 ms / speed) after the link came up: the reference for the figures.
    let period_ms = 1.0 / speed();
    match first_sensor {
        Some(f0) => println!(
            "TIMING recreate: link up inside [{}, {}] of the first sensor frame on the new interface (which is <= {period_ms:.0} ms after it); from that frame: gateway reopened (its log) {}, first estimate {}, first valid estimate {}; the gateway checks the link every {} ms while down (bound: 100 ms)",
            ms(Some(t_up0), f0),
            ms(Some(t_up1), f0),
            ms(back, f0),
            ms(first_est, f0),
            ms(first_valid, f0),
            REOPEN_BACKOFF.as_millis()
        ),
        None => println!("TIMING recreate: no sensor frame after re-creation"),
    }
    assert!(pre >= 20, "too few estimate sets before the delete ({pre})");
    assert!(
        err.contains("interface-down events 1"),
        "the gateway did not count one interface-down event:\n{}",
        gw.stderr_tail()
    );
    assert!(
        back.is_some(),
        "the gateway never logged the interface back:\n{}",
        gw.stderr_tail()
    );
    assert!(
        post.len() >= 50,
        "the gateway did not resume: {} estimate sets after re-creation",
        post.len()
    );
    assert!(first_valid.is_some(), "no valid estimate after re-creation");
    let tail = &post[10.min(post.len())..];
    let gaps = tail
        .windows(2)
        .filter(|w| w[1].counter != w[0].counter.wrapping_add(1))
        .count();
    assert_eq!(gaps, 0, "estimate counters not consecutive after resuming");
}
