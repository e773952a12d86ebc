//! `--skip-bad` of `dump` and `replay`: the first skipped lines are shown with their numbers
//! and reasons; a log that is mostly (more than half) malformed, or holds no frame, still
//! fails with exit 3; an empty log and a DBC without messages are said on stderr.

use crate::support;

use std::ffi::OsStr;
use std::process::Output;
use support::{stderr, TempDir};

/// Seven good frames and eight malformed lines (more than 5, fewer than half of 16 lines with
/// the blank line, so `--skip-bad` passes).
fn mixed_log() -> String {
    let mut s = String::new();
    for i in 0..7 {
        s.push_str(&format!("({i}.000000) can1 090#0101\n"));
        s.push_str(&format!("bad line {i}\n"));
    }
    s.push_str("(8.000000) can1 090#0Z\n\n");
    s
}

fn dump(log: &std::path::Path, extra: &[&str]) -> Output {
    support::dump(
        [OsStr::new("--log"), log.as_os_str()]
            .into_iter()
            .chain(extra.iter().map(OsStr::new)),
    )
}

fn replay(dir: &TempDir, log: &std::path::Path) -> Output {
    support::replay(log, dir.join("out.log"))
        .current_dir(dir.path())
        .arg("--skip-bad")
        .output()
        .unwrap()
}

#[test]
fn dump_shows_the_first_five_skipped_lines_with_numbers_and_reasons() {
    let dir = TempDir::new("skip-bad-show");
    let log = dir.write("mixed.log", mixed_log());
    let out = dump(&log, &["--skip-bad"]);
    let err = stderr(&out);
    assert_eq!(out.status.code(), Some(0), "{err}");
    assert!(
        err.contains("skipped 8 malformed line(s) of 16, the first 5:"),
        "{err}"
    );
    for n in [2, 4, 6, 8, 10] {
        assert!(err.contains(&format!("mixed.log:{n}: ")), "line {n}: {err}");
    }
    assert!(!err.contains("mixed.log:12: "), "only five: {err}");
    assert!(err.contains("mixed.log:2: bad timestamp `bad`"), "{err}");
}

#[test]
fn replay_shows_the_skipped_lines_too() {
    let dir = TempDir::new("skip-bad-replay");
    let log = dir.write("mixed.log", mixed_log());
    let out = replay(&dir, &log);
    let err = stderr(&out);
    assert_eq!(out.status.code(), Some(0), "{err}");
    assert!(
        err.contains("skipped 8 malformed line(s) of 16, the first 5:"),
        "{err}"
    );
    assert!(
        err.contains("replay:   ") && err.contains("mixed.log:10: "),
        "{err}"
    );
}

#[test]
fn a_mostly_malformed_log_fails_even_with_skip_bad() {
    let dir = TempDir::new("skip-bad-limit");
    let mut s = String::from("(1.000000) can1 090#0101\n");
    for i in 0..3 {
        s.push_str(&format!("garbage {i}\n"));
    }
    let log = dir.write("mostly-bad.log", &s);
    let out = dump(&log, &["--skip-bad"]);
    let err = stderr(&out);
    assert_eq!(out.status.code(), Some(3), "{err}");
    assert!(err.contains("3 of 4 lines malformed"), "{err}");
    let out = replay(&dir, &log);
    let err = stderr(&out);
    assert_eq!(out.status.code(), Some(3), "{err}");
    assert!(err.contains("3 of 4 lines malformed"), "{err}");
    assert!(!dir.join("out.log").exists(), "no output file");

    // Not a single frame: exit 3 even when few lines are bad.
    let log = dir.write("no-frame.log", "bad\n\n\n\n");
    let out = dump(&log, &["--skip-bad"]);
    let err = stderr(&out);
    assert_eq!(out.status.code(), Some(3), "{err}");
    assert!(err.contains("1 of 4 lines malformed, no frame"), "{err}");
}

#[test]
fn an_empty_log_and_a_dbc_without_messages_are_said_on_stderr() {
    let dir = TempDir::new("skip-bad-empty");
    let log = dir.write("empty.log", "");
    let out = dump(&log, &[]);
    let err = stderr(&out);
    assert_eq!(out.status.code(), Some(0), "{err}");
    assert!(err.contains("empty.log: no frames in the log"), "{err}");
    let out = replay(&dir, &log);
    let err = stderr(&out);
    assert!(err.contains("empty.log: no frames in the log"), "{err}");

    let dbc = dir.write("none.dbc", "VERSION \"\"\n\nNS_ :\n\nBS_:\n\nBU_: A\n");
    let log = dir.write("one.log", "(1.000000) can0 100#00\n");
    let out = dump(&log, &["--dbc", dbc.to_str().unwrap()]);
    let err = stderr(&out);
    assert_eq!(out.status.code(), Some(0), "{err}");
    assert!(
        err.contains("none.dbc: the DBC defines no messages"),
        "{err}"
    );
}
