//! Helpers of the root crate's integration tests: the binary under test and its most used
//! commands, candump logs of the simulator, and the shared test helpers of `hodo-testkit` under
//! the names the tests use.

#![allow(dead_code)] // each test module uses a part of it

pub use hodo_testkit::{isclose, repo_path, stdout_edges, TempDir};

use hodo_gateway::config::{load_validated, ValidatedConfig};
use hodo_testkit::gateway::SensorFrames;

use std::ffi::OsStr;
use std::io::Write;
use std::process::{Command, Output, Stdio};

/// The `hodo-gateway` binary built for this test run.
pub fn hodo_gateway() -> Command {
    Command::new(env!("CARGO_BIN_EXE_hodo-gateway"))
}

/// The embedded default config, validated.
pub fn default_validated() -> ValidatedConfig {
    load_validated(None).unwrap_or_else(|e| panic!("the embedded default config validates: {e}"))
}

/// The sensor frames of `v`'s roles.
pub fn sensor_frames(v: &ValidatedConfig) -> SensorFrames {
    let joints = v.roles.joints.iter();
    let names = joints.map(|r| [&r.motor_encoder, &r.link_encoder, &r.accelerometer]);
    SensorFrames::new(&v.sensors_db, names, v.sensors_iface)
}

/// `hodo-gateway replay INPUT -o OUTPUT`, to which a test adds its options.
pub fn replay(input: impl AsRef<OsStr>, output: impl AsRef<OsStr>) -> Command {
    let mut c = hodo_gateway();
    c.arg("replay").arg(input).arg("-o").arg(output);
    c
}

/// `hodo-gateway dump ARGS`, run to its end.
pub fn dump<S: AsRef<OsStr>>(args: impl IntoIterator<Item = S>) -> Output {
    hodo_gateway()
        .arg("dump")
        .args(args)
        .output()
        .expect("run hodo-gateway")
}

/// `hodo-gateway dump ARGS` with `input` on its standard input, written from a thread (so an
/// input larger than the pipe cannot block against the output; a write the command refuses by
/// exiting early is ignored: its exit code tells).
pub fn dump_stdin<S: AsRef<OsStr>>(args: impl IntoIterator<Item = S>, input: &[u8]) -> Output {
    let mut child = hodo_gateway()
        .arg("dump")
        .args(args)
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("spawn");
    let mut stdin = child.stdin.take().expect("stdin");
    let input = input.to_vec();
    let writer = std::thread::spawn(move || {
        let _ = stdin.write_all(&input);
    });
    let out = child.wait_with_output().expect("wait");
    writer.join().expect("writer");
    out
}

/// The standard error of `o`, lossily decoded.
pub fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// The frames of the first `samples` samples of `sim` as a candump log, in time order.
pub fn candump_log(sim: &mut vcan_sim::Simulator, samples: usize) -> Vec<u8> {
    let mut frames = Vec::new();
    for _ in 0..samples {
        sim.step(&mut frames);
    }
    frames.sort_by_key(|f| f.time);
    let mut log = Vec::new();
    for f in &frames {
        hodo_can::candump::write_line(&mut log, f).expect("write");
    }
    log
}
