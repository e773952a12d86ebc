//! `dump -t d` / `-t z` on a log whose time goes backward: the span is shown negative
//! (`(-000.000100)`), never clamped to `(000.000000)`; the CSV time column likewise.

use crate::support;

/// Three frames of an unknown id (printed without decoding): forward 1 ms, back 1.1 ms (to
/// 100 µs before the first), forward 2 s.
const LOG: &str = "\
(1.001000) can0 7FF#00
(1.002000) can0 7FF#01
(1.000900) can0 7FF#02
(3.000900) can0 7FF#03
";

fn dump(args: &[&str]) -> String {
    dump_log(LOG, args)
}

fn dump_log(log: &str, args: &[&str]) -> String {
    let o = support::dump_stdin(["--log", "-"].iter().chain(args), log.as_bytes());
    assert_eq!(
        o.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    String::from_utf8(o.stdout).unwrap()
}

fn stamps(out: &str) -> Vec<&str> {
    out.lines()
        .map(|l| &l[..l.find(')').expect(")") + 1])
        .collect()
}

#[test]
fn delta_mode_shows_backward_time_as_a_negative_span() {
    assert_eq!(
        stamps(&dump(&["-t", "d"])),
        [
            "(000.000000)",
            "(000.001000)",
            "(-000.001100)",
            "(002.000000)"
        ]
    );
}

#[test]
fn zero_mode_shows_times_before_the_first_frame_as_negative() {
    assert_eq!(
        stamps(&dump(&["-t", "z"])),
        [
            "(000.000000)",
            "(000.001000)",
            "(-000.000100)",
            "(001.999900)"
        ]
    );
}

#[test]
fn the_rest_of_the_line_is_unchanged() {
    let out = dump(&["-t", "d"]);
    let third = out.lines().nth(2).unwrap();
    assert!(
        third.starts_with("(-000.001100) can0 7FF#02 :: Unknown frame id 2047 (0x7ff)"),
        "{third}"
    );
}

#[test]
fn csv_time_column_is_negative_too() {
    let log = "(1.001000) can1 090#0100\n(1.000900) can1 090#0101\n(1.001900) can1 090#0102\n";
    let out = dump_log(log, &["--csv", "-t", "d", "--filter", "AssistEnable"]);
    assert_eq!(
        out,
        "time,AssistEnable.Enable,AssistEnable.Counter\n0.000000,1,0\n-0.000100,1,1\n0.001000,1,2\n"
    );
}
