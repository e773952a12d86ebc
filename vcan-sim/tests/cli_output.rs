//! `vcan-sim`'s outputs at the edges: every mode that writes to the standard output into a pipe
//! whose reader is gone (exit 0, quietly) and into `/dev/full` (exit 4 with a message); `--log`
//! and `--truth` naming one file (exit 2, the file untouched); times that would wrap (exit 2).
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]
use hodo_testkit::stdout_edges::{
    assert_exit_4_saying, assert_quiet_exit_0, into_closed_pipe, into_dev_full,
};
use hodo_testkit::TempDir;
use std::process::Command;

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_vcan-sim"))
}

/// Every way `vcan-sim` writes to its standard output. `--realtime` at 20× real time paces
/// 100 samples into 5 ms; the offline runs are long enough (2 s: 18,000 lines, over 700 kB) to
/// write well past any pipe or stdio buffer.
fn commands(dir: &TempDir) -> Vec<(&'static str, Command)> {
    let truth = dir.join("t.csv");
    let log = dir.join("l.log");
    let mut v: Vec<(&'static str, Command)> = Vec::new();
    let mut c = bin();
    c.arg("--list");
    v.push(("--list", c));
    let mut c = bin();
    c.arg("--help");
    v.push(("--help", c));
    let mut c = bin();
    c.arg("--version");
    v.push(("--version", c));
    let mut c = bin();
    c.args(["--log", "-", "--duration", "2"]);
    v.push(("--log -", c));
    let mut c = bin();
    c.args(["--log", "-", "--duration", "2", "--truth"])
        .arg(&truth);
    v.push(("--log - --truth FILE", c));
    let mut c = bin();
    c.args(["--truth", "-", "--duration", "2", "--log"])
        .arg(&log);
    v.push(("--truth - --log FILE", c));
    let mut c = bin();
    c.args([
        "--log",
        "-",
        "--duration",
        "0.1",
        "--realtime",
        "--speed",
        "20",
    ]);
    v.push(("--log - --realtime", c));
    v
}

#[test]
fn a_closed_pipe_ends_quietly_with_exit_0() {
    let dir = TempDir::new("sim-closed-pipe");
    for (name, mut c) in commands(&dir) {
        assert_quiet_exit_0(name, &into_closed_pipe(&mut c));
    }
}

#[test]
fn a_full_disk_is_exit_4_with_a_message() {
    let dir = TempDir::new("sim-dev-full");
    for (name, mut c) in commands(&dir) {
        if name == "--help" || name == "--version" {
            continue; // clap prints these itself (exit 0 whatever the write gave)
        }
        let r = into_dev_full(&mut c);
        assert_exit_4_saying(name, &r, "writing standard output: No space left on device");
    }
    // A file argument that is full names it.
    let o = bin()
        .args(["--log", "/dev/full", "--duration", "0.1"])
        .output()
        .expect("run");
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(4), "{err}");
    assert!(
        err.contains("writing log /dev/full: No space left on device"),
        "{err}"
    );
}

#[test]
fn log_and_truth_in_one_file_are_refused_before_writing() {
    let dir = TempDir::new("sim-same-file");
    let x = dir.write("x", "keep me");
    std::fs::hard_link(&x, dir.join("hard")).unwrap();
    std::os::unix::fs::symlink(&x, dir.join("soft")).unwrap();
    for other in ["x", "hard", "soft", "./x"] {
        let o = bin()
            .arg("--log")
            .arg(&x)
            .arg("--truth")
            .arg(dir.path().join(other))
            .args(["--duration", "0.1"])
            .output()
            .expect("run");
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{other}: {err}");
        assert!(err.contains("are the same file"), "{other}: {err}");
        assert_eq!(std::fs::read(&x).unwrap(), b"keep me", "{other}");
    }
    // A new file named twice (nothing exists yet) and the standard output redirected to the
    // truth file.
    let new = dir.join("new.log");
    let o = bin()
        .arg("--log")
        .arg(&new)
        .arg("--truth")
        .arg(&new)
        .args(["--duration", "0.1"])
        .output()
        .expect("run");
    assert_eq!(o.status.code(), Some(2));
    assert!(!new.exists());
    let o = bin()
        .args(["--log", "-", "--duration", "0.1", "--truth"])
        .arg(&x)
        .stdout(std::fs::OpenOptions::new().append(true).open(&x).unwrap())
        .output()
        .expect("run");
    assert_eq!(o.status.code(), Some(2));
    assert_eq!(std::fs::read(&x).unwrap(), b"keep me");
    // Nothing left behind: no temporary file beside the targets.
    let mut names: Vec<String> = std::fs::read_dir(dir.path())
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    names.sort();
    assert_eq!(names, ["hard", "soft", "x"]);
}

#[test]
fn a_failed_run_leaves_the_old_file_and_no_temporary() {
    let dir = TempDir::new("sim-atomic");
    let log = dir.write("a.log", "old");
    // The truth output fails at once (/dev/full), after the log was opened: the log must keep
    // its old content.
    let o = bin()
        .arg("--log")
        .arg(&log)
        .args(["--truth", "/dev/full", "--duration", "0.5"])
        .output()
        .expect("run");
    assert_eq!(o.status.code(), Some(4));
    assert_eq!(std::fs::read(&log).unwrap(), b"old");
    assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 1);
    let o = bin()
        .arg("--log")
        .arg(&log)
        .args(["--duration", "0.01"])
        .output()
        .expect("run");
    assert_eq!(o.status.code(), Some(0));
    assert_eq!(
        std::fs::read_to_string(&log).unwrap().lines().count(),
        90,
        "10 samples of 9 sensor frames"
    );
    assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 1);
}

#[test]
fn start_times_that_would_wrap_are_refused() {
    for (start, duration) in [
        ("18446744073.709", "0.1"), // u64 nanoseconds would wrap during the run
        ("9223372036.854775808", "0.001"), // one past 2^63 - 1 ns
        ("9223372036.0", "0.1"),    // starts in range, ends after it
    ] {
        let o = bin()
            .args(["--log", "-", "--start-time", start, "--duration", duration])
            .output()
            .expect("run");
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{start}: {err}");
        assert!(err.contains("9223372036.854775807"), "{start}: {err}");
        assert!(o.stdout.is_empty(), "{start}");
    }
    // The latest start that fits: a run of 10 ms plus the 1 s margin for late frames.
    let o = bin()
        .args([
            "--log",
            "-",
            "--start-time",
            "9223372035.844775807",
            "--duration",
            "0.01",
        ])
        .output()
        .expect("run");
    assert_eq!(
        o.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    let text = String::from_utf8(o.stdout).unwrap();
    let last = text.lines().last().unwrap();
    assert!(last.starts_with("(9223372035.85"), "{last}");
}
