//! Signals to a running `hodo-gateway run`: SIGUSR1 prints the counters and it keeps running;
//! SIGTERM (with the sensors still streaming) flushes the open cycle, prints the final counters
//! and exits 0, and every cycle it counted went out as a set of estimate frames.

use crate::common::*;
use crate::session::Session;
use crate::source::Source;
use std::time::Duration;

/// `cycles=N` of the gateway's `final counters` line.
fn final_cycles(stderr: &str) -> Option<usize> {
    let l = stderr
        .lines()
        .find(|l| l.starts_with("hodo-gateway: final counters:"))?;
    l.split([' ', ';'])
        .find_map(|w| w.strip_prefix("cycles="))
        .and_then(|v| v.parse().ok())
}

#[test]
fn sigusr1_prints_counters_sigterm_flushes_and_exits_0() {
    let _g = serial();
    let cat = Catalog::load();
    let mut s = Session::start("signals", false);
    let src = Source::start(21);
    src.advance(30);
    // the periodic counters line comes every 10 s; SIGUSR1's must come within 5 s of the signal
    let counters = |e: &str| {
        e.lines()
            .filter(|l| l.contains("counters: frames:") && !l.contains("final counters"))
            .count()
    };
    let gw = s.gateway.as_mut().expect("gateway");
    let before = counters(&gw.stderr());
    gw.signal(libc::SIGUSR1);
    let printed = wait_until(Duration::from_secs(5), || counters(&gw.stderr()) > before);
    assert!(
        printed,
        "no counters line within 5 s of SIGUSR1:\n{}",
        gw.stderr_tail()
    );
    src.advance(20);
    assert!(
        gw.alive(),
        "the gateway exited after SIGUSR1:\n{}",
        gw.stderr_tail()
    );
    gw.assert_no_panic();
    // SIGTERM while the sensors still stream
    gw.signal(libc::SIGTERM);
    let st = gw.wait_timeout(Duration::from_secs(20));
    src.finish();
    assert!(
        st.is_some(),
        "the gateway did not exit within 20 s of SIGTERM:\n{}",
        gw.stderr_tail()
    );
    assert_eq!(
        st.and_then(|s| s.code()),
        Some(0),
        "exit status after SIGTERM:\n{}",
        gw.stderr_tail()
    );
    gw.assert_no_panic();
    let err = gw.stderr();
    let cycles = final_cycles(&err).unwrap_or_else(|| panic!("no final counters line:\n{err}"));
    std::thread::sleep(Duration::from_millis(300));
    let rx = s.capture.take().expect("capture").finish();
    let tl = Timeline::new(&cat, rx);
    let complete = tl.sets.iter().filter(|x| x.complete()).count();
    println!("SIGUSR1 counters printed; after SIGTERM: exit 0, final cycles={cycles}, estimate sets on the bus {} ({complete} complete)", tl.sets.len());
    assert!(cycles >= 50, "too few cycles ({cycles})");
    assert_eq!(
        tl.sets.len(),
        cycles,
        "cycles counted vs estimate sets on the bus (the flushed last cycle lost?)"
    );
    assert_eq!(complete, cycles, "every set has all four frames");
    assert!(
        err.contains("send errors 0"),
        "output frames were refused:\n{err}"
    );
}
