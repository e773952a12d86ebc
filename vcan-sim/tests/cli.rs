//! Integration tests of the built `vcan-sim` binary: exit codes and messages, reproducible logs,
//! the truth CSV, and logs that decode (through the project's codec) to the truth.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]
use hodo_can::candump::LogReader;
use hodo_can::dbc::Database;
use hodo_testkit::TempDir;
use std::path::Path;
use std::process::{Command, Output};

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_vcan-sim"))
}

fn run(args: &[&str]) -> Output {
    bin()
        .args(args)
        .output()
        .unwrap_or_else(|e| panic!("running vcan-sim: {e}"))
}

fn code(o: &Output) -> i32 {
    o.status.code().unwrap_or(-1)
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

fn read(p: &Path) -> Vec<u8> {
    std::fs::read(p).unwrap_or_else(|e| panic!("{}: {e}", p.display()))
}

#[test]
fn list_names_every_scenario() {
    let o = run(&["--list"]);
    assert_eq!(code(&o), 0);
    let out = String::from_utf8_lossy(&o.stdout);
    for name in [
        "case1",
        "case2",
        "case2-faults",
        "disturbance",
        "chirp",
        "load",
        "load-sawtooth",
        "load3",
        "load3-sawtooth",
        "comanip",
    ] {
        assert!(
            out.lines()
                .any(|l| l.split_whitespace().next() == Some(name)),
            "{name} missing in\n{out}"
        );
    }
}

#[test]
fn help_documents_exit_codes() {
    let o = run(&["--help"]);
    assert_eq!(code(&o), 0);
    let out = String::from_utf8_lossy(&o.stdout);
    for needle in [
        "Exit codes",
        "0  success",
        "2  usage",
        "3  bad scenario",
        "4  interface",
        "ip link add dev vcan0 type vcan",
    ] {
        assert!(out.contains(needle), "`{needle}` missing in --help");
    }
}

#[test]
fn unknown_scenario_lists_the_known_ones() {
    let o = run(&["--scenario", "case7", "--log", "-", "--duration", "0.01"]);
    assert_eq!(code(&o), 3);
    let e = stderr(&o);
    assert!(
        e.contains("unknown scenario `case7`")
            && e.contains("case2")
            && e.contains("load-sawtooth"),
        "{e}"
    );
}

#[test]
fn invalid_scenario_file_gives_line_and_column() {
    let dir = TempDir::new("vcan-sim");
    let p = dir.join("bad.toml");
    std::fs::write(
        &p,
        "base = \"case2\"\n[plant]\nmass_scale = 1.0\nstiffness_nm_per_rad = [800.0, 600.0\n",
    )
    .unwrap_or_else(|e| panic!("{e}"));
    let o = run(&[
        "--scenario-file",
        p.to_str().unwrap_or_default(),
        "--log",
        "-",
    ]);
    assert_eq!(code(&o), 3);
    let e = stderr(&o);
    let expect = format!("{}:4:", p.display());
    assert!(e.contains(&expect), "no file:line:col in {e}");

    std::fs::write(&p, "[sensors]\naccel_tau_d_s = -0.5\n").unwrap_or_else(|e| panic!("{e}"));
    let o = run(&[
        "--scenario-file",
        p.to_str().unwrap_or_default(),
        "--log",
        "-",
    ]);
    assert_eq!(code(&o), 3);
    assert!(
        stderr(&o).contains(&format!("{}:2:1:", p.display())),
        "{}",
        stderr(&o)
    );
}

#[test]
fn scenario_file_runs() {
    let dir = TempDir::new("vcan-sim");
    let p = dir.join("ok.toml");
    std::fs::write(
        &p,
        "base = \"chirp\"\nduration_s = 0.05\n[sensors]\njitter_us = 0.0\n",
    )
    .unwrap_or_else(|e| panic!("{e}"));
    let log = dir.join("ok.log");
    let o = run(&[
        "--scenario-file",
        p.to_str().unwrap_or_default(),
        "--log",
        log.to_str().unwrap_or_default(),
    ]);
    assert_eq!(code(&o), 0, "{}", stderr(&o));
    // 50 samples × 3 frames of the single-joint robot.
    assert_eq!(String::from_utf8_lossy(&read(&log)).lines().count(), 150);
}

#[test]
fn missing_interface_says_how_to_create_vcan0() {
    let o = run(&[
        "--scenario",
        "case1",
        "--iface",
        "vcannope7",
        "--duration",
        "0.01",
    ]);
    assert_eq!(code(&o), 4, "{}", stderr(&o));
    assert!(
        stderr(&o).contains("ip link add dev vcan0 type vcan && ip link set vcan0 mtu 72 up"),
        "{}",
        stderr(&o)
    );
}

#[test]
fn usage_errors_exit_2() {
    assert_eq!(code(&run(&["--scenario", "case1"])), 2, "nothing to do");
    assert_eq!(code(&run(&["--log", "-", "--speed", "0"])), 2);
    assert_eq!(code(&run(&["--log", "-", "--start-time", "yesterday"])), 2);
    assert_eq!(code(&run(&["--bogus-flag"])), 2);
}

#[test]
fn unwritable_log_exits_4() {
    let o = run(&[
        "--scenario",
        "case1",
        "--log",
        "/nonexistent-dir/x.log",
        "--duration",
        "0.01",
    ]);
    assert_eq!(code(&o), 4, "{}", stderr(&o));
    assert!(
        stderr(&o).contains("cannot write log /nonexistent-dir/x.log")
            && stderr(&o).contains("the directory /nonexistent-dir does not exist"),
        "{}",
        stderr(&o)
    );
    // A directory where no file can be created, also by root: the output is named, with what
    // to do.
    let o = run(&["--duration", "0.01", "--truth", "/sys/x.csv"]);
    assert_eq!(code(&o), 4, "{}", stderr(&o));
    assert!(
        stderr(&o).contains("cannot write truth CSV /sys/x.csv (creating /sys/.x.csv.tmp-")
            && stderr(&o).contains("write it elsewhere, or give - and redirect"),
        "{}",
        stderr(&o)
    );
}

#[test]
fn same_seed_same_log_bytes_different_seed_different() {
    let dir = TempDir::new("vcan-sim");
    let (a, b, c) = (dir.join("a.log"), dir.join("b.log"), dir.join("c.log"));
    for (p, seed) in [(&a, "1"), (&b, "1"), (&c, "2")] {
        let o = run(&[
            "--scenario",
            "case2-faults",
            "--duration",
            "1",
            "--seed",
            seed,
            "--log",
            p.to_str().unwrap_or_default(),
        ]);
        assert_eq!(code(&o), 0, "{}", stderr(&o));
    }
    let (la, lb, lc) = (read(&a), read(&b), read(&c));
    assert!(la.len() > 100_000);
    assert_eq!(la, lb, "same seed, same bytes");
    assert_ne!(la, lc, "different seed, different bytes");
    let first = String::from_utf8_lossy(&la)
        .lines()
        .next()
        .unwrap_or_default()
        .to_string();
    assert!(first.starts_with("(1700000000.000"), "fixed epoch: {first}");
    assert!(first.contains(" can0 "), "{first}");
}

#[test]
fn truth_csv_header_rows_and_units() {
    let dir = TempDir::new("vcan-sim");
    let csv = dir.join("load.csv");
    let o = run(&[
        "--scenario",
        "load",
        "--duration",
        "0.5",
        "--truth",
        csv.to_str().unwrap_or_default(),
    ]);
    assert_eq!(code(&o), 0, "{}", stderr(&o));
    let text = String::from_utf8_lossy(&read(&csv)).into_owned();
    let mut lines = text.lines();
    assert_eq!(
        lines.next(),
        Some("t,q1,q2,dq1,dq2,ddq1,ddq2,tau1,tau2,tau_ext1,tau_ext2,fx,fy,mass")
    );
    let rows: Vec<Vec<f64>> = lines
        .map(|l| {
            l.split(',')
                .map(|x| x.parse::<f64>().unwrap_or(f64::NAN))
                .collect()
        })
        .collect();
    assert_eq!(rows.len(), 500);
    for (k, r) in rows.iter().enumerate() {
        assert_eq!(r.len(), 14);
        assert!(r.iter().all(|x| x.is_finite()));
        let t = k as f64 * 1e-3;
        assert!((r[0] - t).abs() < 1e-12);
        // SI units: the load law in kg, the force in N, the angle in rad.
        assert!((r[13] - (40.0 * (-t / 2.0).exp() + 10.0)).abs() < 1e-9);
        assert!((r[11] - 10.0 * (std::f64::consts::TAU * t).cos()).abs() < 1e-9);
        assert!((r[1] - 0.5).abs() < 0.1);
    }
}

#[test]
fn log_decodes_to_the_truth() {
    let dir = TempDir::new("vcan-sim");
    let (log, csv) = (dir.join("case1.log"), dir.join("case1.csv"));
    let o = run(&[
        "--scenario",
        "case1",
        "--duration",
        "0.5",
        "--seed",
        "4",
        "--log",
        log.to_str().unwrap_or_default(),
        "--truth",
        csv.to_str().unwrap_or_default(),
    ]);
    assert_eq!(code(&o), 0, "{}", stderr(&o));
    let sensors = Database::builtin()
        .unwrap_or_else(|e| panic!("{e}"))
        .into_iter()
        .find(|d| d.origin.ends_with("sensors.dbc"))
        .unwrap_or_else(|| panic!("sensors.dbc"));
    let truth_text = String::from_utf8_lossy(&read(&csv)).into_owned();
    let truth: Vec<Vec<f64>> = truth_text
        .lines()
        .skip(1)
        .map(|l| {
            l.split(',')
                .map(|x| x.parse().unwrap_or(f64::NAN))
                .collect()
        })
        .collect();
    let file = std::fs::File::open(&log).unwrap_or_else(|e| panic!("{e}"));
    let link2 = sensors
        .message_by_name("Joint2_LinkEncoder")
        .unwrap_or_else(|| panic!("msg"));
    let (count_sig, counter_sig) = (
        link2.signal("Count").unwrap_or_else(|| panic!()),
        link2.signal("Counter").unwrap_or_else(|| panic!()),
    );
    let mut seen = 0;
    for (k, tf) in LogReader::new(std::io::BufReader::new(file), false)
        .filter_map(Result::ok)
        .filter(|f| f.frame.id() == link2.id)
        .enumerate()
    {
        let count = link2
            .decode_signal(&tf.frame, count_sig)
            .ok()
            .flatten()
            .unwrap_or(f64::NAN);
        let counter = link2
            .decode_signal(&tf.frame, counter_sig)
            .ok()
            .flatten()
            .unwrap_or(f64::NAN);
        assert_eq!(counter as usize, k % 256);
        // SENSORS.md: link encoder of joint 2, zero offset 131072, direction +1.
        let res = 262_144.0;
        let mut q = (count - 131_072.0).rem_euclid(res) / res * std::f64::consts::TAU;
        if q > std::f64::consts::PI {
            q -= std::f64::consts::TAU;
        }
        let q_true = truth[k][2];
        assert!(
            (q - q_true).abs() < 1.2e-5 + 6.0 * 1.851e-5,
            "sample {k}: {q} vs {q_true}"
        );
        // Bus time: within the sample's millisecond.
        let t_k = 1_700_000_000_000_000_000u64 + k as u64 * 1_000_000;
        assert!(tf.time.as_nanos() > t_k && tf.time.as_nanos() < t_k + 1_000_000);
        seen += 1;
    }
    assert_eq!(seen, 500);
}

#[test]
fn realtime_pacing_keeps_rate_and_frames() {
    let dir = TempDir::new("vcan-sim");
    let (paced, fast) = (dir.join("paced.log"), dir.join("fast.log"));
    let t0 = std::time::Instant::now();
    let o = run(&[
        "--scenario",
        "chirp",
        "--duration",
        "0.4",
        "--realtime",
        "--speed",
        "2",
        "--log",
        paced.to_str().unwrap_or_default(),
    ]);
    let wall = t0.elapsed().as_secs_f64();
    assert_eq!(code(&o), 0, "{}", stderr(&o));
    let e = stderr(&o);
    assert!(e.contains("achieved") && e.contains("late cycles"), "{e}");
    // 400 samples at 2 kHz: 0.2 s of pacing (absolute deadlines, so no accumulated drift).
    assert!(wall > 0.19, "paced run too fast: {wall} s");
    let rate: f64 = e
        .split("achieved ")
        .nth(1)
        .and_then(|r| r.split(' ').next())
        .and_then(|r| r.parse().ok())
        .unwrap_or_else(|| panic!("no rate in {e}"));
    assert!((1700.0..2100.0).contains(&rate), "achieved {rate} Hz");
    let o = run(&[
        "--scenario",
        "chirp",
        "--duration",
        "0.4",
        "--log",
        fast.to_str().unwrap_or_default(),
    ]);
    assert_eq!(code(&o), 0);
    assert_eq!(
        read(&paced),
        read(&fast),
        "pacing changes neither frames nor timestamps"
    );
}

#[test]
fn example_scenario_files_are_valid() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios");
    let mut n = 0;
    for entry in std::fs::read_dir(&dir).unwrap_or_else(|e| panic!("{e}")) {
        let p = entry.unwrap_or_else(|e| panic!("{e}")).path();
        if p.extension().is_some_and(|e| e == "toml") {
            let text = String::from_utf8_lossy(&read(&p)).into_owned();
            let s = vcan_sim::Scenario::from_toml(&text, &p.display().to_string())
                .unwrap_or_else(|e| panic!("{e}"));
            vcan_sim::Simulator::new(&s, 1).unwrap_or_else(|e| panic!("{}: {e}", p.display()));
            n += 1;
        }
    }
    assert!(n >= 2);
}

#[test]
fn a_duration_under_one_sample_is_a_usage_error_naming_the_minimum() {
    let dir = TempDir::new("vcan-sim-short");
    let log = dir.join("short.log");
    for d in ["0.0004", "0.0001", "1e-9"] {
        let o = run(&["--duration", d, "--log", log.to_str().unwrap()]);
        assert_eq!(code(&o), 2, "{d}: {}", stderr(&o));
        assert!(stderr(&o).contains("give at least 0.001"), "{}", stderr(&o));
        assert!(!log.exists(), "{d}: no log");
    }
    // One sample: the 9 sensor frames of case2.
    let o = run(&["--duration", "0.001", "--log", log.to_str().unwrap()]);
    assert_eq!(code(&o), 0, "{}", stderr(&o));
    assert_eq!(String::from_utf8_lossy(&read(&log)).lines().count(), 9);
}

#[test]
fn a_truth_link_to_the_log_is_refused_also_before_the_log_exists() {
    let dir = TempDir::new("vcan-sim-dangling");
    let log = dir.join("x.log");
    // Dangling links (x.log does not exist yet), relative and absolute, and a chain of two.
    std::os::unix::fs::symlink("x.log", dir.join("rel")).unwrap();
    std::os::unix::fs::symlink(&log, dir.join("abs")).unwrap();
    std::os::unix::fs::symlink("rel", dir.join("chain")).unwrap();
    let sub = dir.join("sub");
    std::fs::create_dir(&sub).unwrap();
    std::os::unix::fs::symlink("../x.log", sub.join("up")).unwrap();
    for link in ["rel", "abs", "chain", "sub/up"] {
        let link = dir.join(link);
        for (l, t) in [(&log, &link), (&link, &log)] {
            let o = run(&[
                "--duration",
                "0.01",
                "--log",
                l.to_str().unwrap(),
                "--truth",
                t.to_str().unwrap(),
            ]);
            assert_eq!(code(&o), 2, "{l:?} {t:?}: {}", stderr(&o));
            assert!(stderr(&o).contains("are the same file"), "{}", stderr(&o));
            assert!(!log.exists(), "nothing written");
        }
    }
    // Alone, a dangling link is written through: the file it names appears, the link stays.
    let o = run(&[
        "--duration",
        "0.01",
        "--log",
        dir.join("chain").to_str().unwrap(),
    ]);
    assert_eq!(code(&o), 0, "{}", stderr(&o));
    assert_eq!(String::from_utf8_lossy(&read(&log)).lines().count(), 90);
    assert!(std::fs::symlink_metadata(dir.join("chain"))
        .unwrap()
        .file_type()
        .is_symlink());
}

#[test]
fn frames_due_after_the_last_sample_are_counted_and_reported() {
    // Every frame 5 ms after its sample instant, no jitter: the frames of the last 5 samples
    // (5 × 9) are due after the last one.
    let dir = TempDir::new("vcan-sim-in-flight");
    let p = dir.join("late.toml");
    std::fs::write(
        &p,
        "base = \"case2\"\n[sensors]\nlatency_us = 5000.0\njitter_us = 0.0\n",
    )
    .unwrap();
    let log = dir.join("late.log");
    let o = run(&[
        "--scenario-file",
        p.to_str().unwrap(),
        "--duration",
        "0.02",
        "--log",
        log.to_str().unwrap(),
    ]);
    assert_eq!(code(&o), 0, "{}", stderr(&o));
    let lines = String::from_utf8_lossy(&read(&log)).lines().count();
    let missing = 20 * 9 - lines;
    assert_eq!(missing, 45, "{lines} lines");
    assert!(
        stderr(&o).contains(&format!(
            "{missing} frames due after the last sample (late or jittered past it) not written"
        )),
        "{}",
        stderr(&o)
    );
    // Without such frames, nothing is said.
    let o = run(&["--duration", "0.02", "--log", log.to_str().unwrap()]);
    assert!(!stderr(&o).contains("due after"), "{}", stderr(&o));
}

/// Wait up to a minute for `child` to exit (a run that ignores the signal is killed and fails).
fn wait_exit(child: &mut std::process::Child) -> std::process::ExitStatus {
    for _ in 0..6000 {
        if let Some(s) = child.try_wait().unwrap() {
            return s;
        }
        std::thread::sleep(std::time::Duration::from_millis(10));
    }
    let _ = child.kill();
    let _ = child.wait();
    panic!("still running a minute after the signal");
}

#[test]
fn a_signal_ends_an_offline_run_with_exit_0_and_no_temporary_file() {
    use nix::sys::signal::{kill, Signal};
    use nix::unistd::Pid;
    for sig in [Signal::SIGINT, Signal::SIGTERM] {
        let dir = TempDir::new("vcan-sim-signal");
        let log = dir.write("x.log", "earlier\n");
        let truth = dir.join("x.csv");
        // Ten hours: far longer than the test waits.
        let mut child = bin()
            .args(["--scenario", "case2", "--duration", "36000", "--log"])
            .arg(&log)
            .arg("--truth")
            .arg(&truth)
            .stderr(std::process::Stdio::piped())
            .spawn()
            .unwrap();
        let pid = child.id();
        let tmps = [
            dir.join(&format!(".x.log.tmp-{pid}")),
            dir.join(&format!(".x.csv.tmp-{pid}")),
        ];
        let mut waited = 0;
        while !tmps.iter().all(|t| t.exists()) {
            assert!(
                child.try_wait().unwrap().is_none(),
                "ended before its outputs"
            );
            assert!(waited < 6000, "no temporary files after a minute");
            std::thread::sleep(std::time::Duration::from_millis(10));
            waited += 1;
        }
        kill(Pid::from_raw(pid as i32), sig).unwrap();
        let status = wait_exit(&mut child);
        let mut err = String::new();
        std::io::Read::read_to_string(&mut child.stderr.take().unwrap(), &mut err).unwrap();
        assert_eq!(status.code(), Some(0), "{sig}: {status:?}: {err}");
        assert!(
            err.contains("interrupted (SIGINT or SIGTERM) after"),
            "{err}"
        );
        let mut names: Vec<String> = std::fs::read_dir(dir.path())
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .collect();
        names.sort();
        assert_eq!(names, ["x.log"], "{sig}: no temporary file, no truth");
        assert_eq!(read(&log), b"earlier\n", "{sig}: the earlier log is kept");
    }
}
