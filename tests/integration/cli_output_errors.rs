//! Every subcommand that writes to the standard output, into a pipe whose reader is already
//! gone (ends quietly, exit 0, nothing on stderr) and into `/dev/full` (exit 4 with a message).

use crate::support;

use std::path::{Path, PathBuf};
use std::process::Command;
use support::stdout_edges::{
    assert_exit_4_saying, assert_quiet_exit_0, into_closed_pipe, into_dev_full,
};
use support::{hodo_gateway, TempDir};

fn root() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

fn log() -> PathBuf {
    root().join("tests/data/logs/robot_5ms.log")
}

/// The subcommands under test, each writing at least one line to the standard output.
fn commands(dir: &TempDir) -> Vec<(&'static str, Command)> {
    let csv = dir.write("in.csv", "t,a\n0,1\n1,2\n2,3\n");
    let mut v = Vec::new();
    let mut c = hodo_gateway();
    c.arg("check-config");
    v.push(("check-config", c));
    let mut c = hodo_gateway();
    c.arg("busload");
    v.push(("busload", c));
    let mut c = hodo_gateway();
    c.arg("filter").arg(&csv);
    v.push(("filter", c));
    let mut c = hodo_gateway();
    c.arg("replay").arg(log()).args(["-o", "-"]);
    v.push(("replay -o -", c));
    let mut c = hodo_gateway();
    c.arg("replay").arg(log()).args(["-o", "/dev/stdout"]);
    v.push(("replay -o /dev/stdout", c));
    let mut c = hodo_gateway();
    c.arg("dump").arg("--log").arg(log());
    v.push(("dump", c));
    let mut c = hodo_gateway();
    c.arg("dump")
        .arg("--log")
        .arg(log())
        .args(["--csv", "--period", "1ms"]);
    v.push(("dump --csv --period", c));
    let mut c = hodo_gateway();
    // The shortest demo with statistics (a shorter window is refused).
    c.args(["demo", "--duration", "2", "--iface", "in-process"]);
    v.push(("demo", c));
    v
}

#[test]
fn a_closed_pipe_ends_quietly_with_exit_0() {
    let dir = TempDir::new("closed-pipe");
    for (name, mut c) in commands(&dir) {
        assert_quiet_exit_0(name, &into_closed_pipe(&mut c));
    }
}

#[test]
fn a_full_disk_is_exit_4_with_a_message() {
    let dir = TempDir::new("dev-full");
    for (name, mut c) in commands(&dir) {
        let r = into_dev_full(&mut c);
        assert_exit_4_saying(name, &r, "No space left on device");
        assert!(r.err.contains("writing"), "{name}: {}", r.err);
    }
}

#[test]
fn replay_into_dev_full_as_output_file_is_exit_4() {
    let o = hodo_gateway()
        .arg("replay")
        .arg(log())
        .args(["-o", "/dev/full"])
        .output()
        .expect("run");
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(4), "{err}");
    assert!(
        err.contains("writing /dev/full") && err.contains("No space left on device"),
        "{err}"
    );
}

#[test]
fn replay_into_a_directory_it_cannot_write_names_the_output_and_what_to_do() {
    use std::os::unix::fs::PermissionsExt;
    let dir = TempDir::new("read-only-out");
    let ro = dir.join("ro");
    std::fs::create_dir(&ro).unwrap();
    std::fs::set_permissions(&ro, std::fs::Permissions::from_mode(0o555)).unwrap();
    // A read-only directory (not read-only for root, who may write anywhere) and /sys, where
    // no file can be created by anyone.
    let mut targets = vec![PathBuf::from("/sys/out.log")];
    if std::fs::write(ro.join("probe"), "").is_err() {
        targets.push(ro.join("out.log"));
    }
    for out in &targets {
        let o = support::replay(log(), out).output().expect("run");
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(4), "{err}");
        assert!(
            err.contains(&format!("cannot write {}", out.display()))
                && err.contains("or give -o - and redirect"),
            "{err}"
        );
        assert!(!out.exists());
    }
    std::fs::set_permissions(&ro, std::fs::Permissions::from_mode(0o755)).unwrap();
}
