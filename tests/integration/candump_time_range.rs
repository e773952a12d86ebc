//! Log timestamps never wrap: a time after `Timestamp::LATEST` (2^63 − 1 ns) or with more than 9
//! decimals is a malformed line, on the fast path and the general parser alike, and `replay`
//! refuses it (exit 3, naming the line) instead of writing wrapped times.

use crate::support;

use hodo_can::candump::parse_line;
use hodo_can::frame::Timestamp;
use support::TempDir;

fn time_of(line: &str) -> Result<u64, String> {
    parse_line(line, 7)
        .map(|f| f.expect("a frame").time.as_nanos())
        .map_err(|e| e.to_string())
}

#[test]
fn times_after_the_latest_are_refused_not_wrapped() {
    assert_eq!(
        time_of("(9223372036.854775807) can0 101#00"),
        Ok(Timestamp::LATEST.as_nanos())
    );
    for line in [
        "(18446744073.709551) can0 101##14B0A000000",
        "(18446744073.709551) can0 101#00",
        "(9223372036.854775808) can0 101#00",
        "(9999999999.000000) can0 101#00", // the canonical 10.6 shape of the fast path
        "(9223372037.000000) can0 101##14B0A000000",
        "(99999999999999999999.0) can0 101#00",
    ] {
        let e = time_of(line).expect_err(line);
        assert!(
            e.contains("line 7") && e.contains("out of range"),
            "{line}: {e}"
        );
    }
}

#[test]
fn more_than_nine_decimals_is_an_error() {
    assert_eq!(
        time_of("(1700000000.000063001) can0 101#00"),
        Ok(1_700_000_000_000_063_001)
    );
    for line in [
        "(1700000000.0000630001) can0 101#00",
        "(1700000000.0000630001) can0 101##14B0A000000",
    ] {
        let e = time_of(line).expect_err(line);
        assert!(e.contains("more than 9 decimals"), "{line}: {e}");
    }
}

#[test]
fn replay_refuses_a_time_that_would_wrap() {
    let dir = TempDir::new("replay-wrap");
    let inp = dir.write(
        "big.log",
        "(1700000000.000063) can0 101##14B0A000000\n(18446744073.709551) can0 101##14B0A000000\n",
    );
    let out = dir.join("out.log");
    let r = support::replay(&inp, &out).output().expect("run");
    let err = String::from_utf8_lossy(&r.stderr);
    assert_eq!(r.status.code(), Some(3), "{err}");
    assert!(
        err.contains("line 2") && err.contains("out of range"),
        "{err}"
    );
    assert!(!out.exists(), "no output under the final name");
}
