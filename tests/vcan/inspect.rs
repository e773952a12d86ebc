//! `hodo-gateway dump vcan0` shows the live estimates decoded.

use crate::can::parse_candump_line;
use crate::common::*;
use crate::session::Session;
use crate::source::Source;
use std::process::Command;
use std::time::Duration;

#[test]
fn dump_shows_live_estimates_decoded() {
    let _g = serial();
    let cat = Catalog::load();
    let s = Session::start("inspect", false);
    let src = Source::start(3);
    src.advance(20);
    let mut c = Command::new("timeout");
    c.arg("120").arg(gateway_bin()).args(["dump", IFACE]);
    let mut dump = Proc::spawn("dump", &s.dir, c);
    let seen = wait_until(Duration::from_secs(60), || {
        let out = dump.stdout();
        !out.is_empty()
            && out.matches("Joint1_Estimates").count() >= 20
            && out.contains("InteractionForce")
    });
    dump.stop(Duration::from_secs(5));
    src.finish();
    drop(s);
    let out = dump.stdout();
    assert!(
        seen,
        "dump showed no decoded estimates within 60 s; stdout:\n{}\nstderr:\n{}",
        out.lines().take(10).collect::<Vec<_>>().join("\n"),
        dump.stderr_tail()
    );
    // Each Joint1_Estimates line carries the frame; its decoded Torque must be printed.
    let mut checked = 0;
    for line in out.lines().filter(|l| l.contains("Joint1_Estimates")) {
        let Some((head, tail)) = line.split_once("::") else {
            continue;
        };
        let Some((_, _, f)) = parse_candump_line(head.trim()) else {
            continue;
        };
        let torque = cat.value(&f, "Torque").expect("Torque");
        let printed = tail
            .split(", Torque: ")
            .nth(1)
            .and_then(|t| t.split([' ', ',', ')']).next())
            .and_then(|t| t.parse::<f64>().ok())
            .unwrap_or_else(|| panic!("no `Torque: <number>` in: {line}"));
        assert!(
            (printed - torque).abs() <= 1e-4 * torque.abs().max(1.0),
            "dump printed Torque {printed}, the frame holds {torque}: {line}"
        );
        assert!(
            tail.contains("HodoAccel") && tail.contains("rad/s^2"),
            "signals or units missing: {line}"
        );
        checked += 1;
    }
    assert!(
        checked >= 10,
        "only {checked} Joint1_Estimates lines could be checked"
    );
    println!("dump: {checked} Joint1_Estimates lines checked against the frames");
}
