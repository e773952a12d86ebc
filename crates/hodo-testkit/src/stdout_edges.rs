//! Running a command with its standard output at the edges: a pipe whose reader is already gone,
//! and `/dev/full` (the output tests of both binaries). Standard library only.

use std::process::{Command, Stdio};

/// What the command did: its exit code and its standard error.
#[derive(Debug)]
pub struct Ran {
    /// Exit code (`None`: killed by a signal).
    pub code: Option<i32>,
    /// Standard error, lossily decoded.
    pub err: String,
}

fn run(c: &mut Command, stdout: Stdio) -> Ran {
    let o = c
        .stdout(stdout)
        .stderr(Stdio::piped())
        .output()
        .expect("run the command");
    Ran {
        code: o.status.code(),
        err: String::from_utf8_lossy(&o.stderr).into_owned(),
    }
}

/// Run `c` with its standard output a pipe whose reader is gone: every write fails with EPIPE.
/// (`std::io::pipe` is Rust 1.87: the test suite needs it, the crates' 1.85 MSRV is for
/// building them.)
#[allow(clippy::incompatible_msrv)]
pub fn into_closed_pipe(c: &mut Command) -> Ran {
    let (reader, writer) = std::io::pipe().expect("pipe");
    drop(reader);
    run(c, Stdio::from(writer))
}

/// Run `c` with its standard output `/dev/full`: every write fails with ENOSPC.
pub fn into_dev_full(c: &mut Command) -> Ran {
    let full = std::fs::OpenOptions::new()
        .write(true)
        .open("/dev/full")
        .expect("/dev/full");
    run(c, Stdio::from(full))
}

/// The closed pipe's contract: exit 0, no panic, no error message.
pub fn assert_quiet_exit_0(name: &str, r: &Ran) {
    assert_eq!(r.code, Some(0), "{name}: {}", r.err);
    assert!(
        !r.err.contains("panicked") && !r.err.contains("error"),
        "{name}: {}",
        r.err
    );
}

/// The full disk's contract: exit 4, a message containing `needle`, no panic.
pub fn assert_exit_4_saying(name: &str, r: &Ran, needle: &str) {
    assert_eq!(r.code, Some(4), "{name}: {}", r.err);
    assert!(r.err.contains(needle), "{name}: {}", r.err);
    assert!(!r.err.contains("panicked"), "{name}: {}", r.err);
}
