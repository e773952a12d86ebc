//! `hodo-gateway dump` run as a program on the fixture logs of `tests/data/logs/`, compared with
//! what cantools printed for them (`scripts/gen_dump_fixtures.py`).

use crate::support::{dump, dump_stdin, hodo_gateway as bin, repo_path};
use std::io::Read;
use std::path::{Path, PathBuf};
use std::process::{Output, Stdio};

fn data(name: &str) -> PathBuf {
    repo_path("tests/data/logs").join(name)
}

fn read(name: &str) -> String {
    std::fs::read_to_string(data(name)).expect("fixture")
}

fn ok_stdout(out: &Output) -> String {
    assert_eq!(
        out.status.code(),
        Some(0),
        "stderr: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8(out.stdout.clone()).expect("utf-8")
}

/// Line-by-line comparison with a readable failure.
fn assert_same_lines(got: &str, want: &str) {
    for (i, (g, w)) in got.lines().zip(want.lines()).enumerate() {
        assert_eq!(g, w, "line {} differs", i + 1);
    }
    assert_eq!(
        got.lines().count(),
        want.lines().count(),
        "line counts differ"
    );
    assert_eq!(got, want);
}

fn log_path(name: &str) -> String {
    data(name).display().to_string()
}

#[test]
fn default_output_is_what_cantools_prints() {
    let got = ok_stdout(&dump(["--log", &log_path("robot_5ms.log")]));
    assert_same_lines(&got, &read("robot_5ms.cantools.txt"));
}

#[test]
fn unknown_ids_bad_lengths_remote_error_and_fd_flags_like_cantools() {
    let got = ok_stdout(&dump(["--log", &log_path("odd.log")]));
    assert_same_lines(&got, &read("odd.cantools.txt"));
}

#[test]
fn one_dbc_file_like_the_cantools_command_line() {
    let dbc = Path::new(env!("CARGO_MANIFEST_DIR")).join("dbc/sensors.dbc");
    let got = ok_stdout(&dump([
        "--dbc",
        &dbc.display().to_string(),
        "--log",
        &log_path("robot_5ms.log"),
    ]));
    assert_same_lines(&got, &read("robot_5ms.sensors.cantools.txt"));
}

#[test]
fn stdin_and_crlf_give_the_same_output() {
    let log = read("robot_5ms.log").replace('\n', "\r\n");
    let got = ok_stdout(&dump_stdin(["--log", "-"], log.as_bytes()));
    assert_same_lines(&got, &read("robot_5ms.cantools.txt"));
}

#[test]
fn message_filter_keeps_exactly_the_matching_frames() {
    let got = ok_stdout(&dump([
        "--log",
        &log_path("robot_5ms.log"),
        "--filter",
        "Joint2*",
    ]));
    let want: String = read("robot_5ms.cantools.txt")
        .lines()
        .filter(|l| l.contains(":: Joint2_"))
        .map(|l| format!("{l}\n"))
        .collect();
    assert!(want.lines().count() >= 15, "fixture has joint 2 frames");
    assert_same_lines(&got, &want);
    // Two patterns add up.
    let got = ok_stdout(&dump([
        "--log",
        &log_path("robot_5ms.log"),
        "--filter",
        "Joint2*",
        "--filter",
        "InteractionForce",
    ]));
    assert_eq!(got.lines().count(), want.lines().count() + 5);
}

#[test]
fn signal_filter_shows_only_those_signals_with_cantools_values() {
    let got = ok_stdout(&dump([
        "--log",
        &log_path("robot_5ms.log"),
        "--filter",
        "Joint?_Estimates.Hodo*",
    ]));
    let full: Vec<&str> = read("robot_5ms.cantools.txt")
        .leak()
        .lines()
        .filter(|l| l.contains("_Estimates("))
        .collect();
    let lines: Vec<&str> = got.lines().collect();
    assert_eq!(lines.len(), full.len());
    for (g, f) in lines.iter().zip(&full) {
        // e.g. `Joint1_Estimates(HodoAccelRaw: nan rad/s^2, HodoAccel: -1.73… rad/s^2, HodoValid: Invalid)`
        let inner = g.split(":: ").nth(1).expect("decoded part");
        let sigs: Vec<&str> = inner[inner.find('(').expect("(") + 1..inner.len() - 1]
            .split(", ")
            .collect();
        let names: Vec<&str> = sigs
            .iter()
            .map(|s| s.split(": ").next().unwrap_or(""))
            .collect();
        assert_eq!(names, ["HodoAccelRaw", "HodoAccel", "HodoValid"], "{g}");
        for s in sigs {
            assert!(f.contains(s), "`{s}` not in cantools line `{f}`");
        }
    }
}

#[test]
fn relative_timestamps_as_candump() {
    let want = read("robot_5ms.cantools.txt");
    let stamps: Vec<u64> = read("robot_5ms.log")
        .lines()
        .map(|l| {
            let t = &l[1..l.find(')').expect(")")];
            let (s, us) = t.split_once('.').expect(".");
            s.parse::<u64>().expect("s") * 1_000_000 + us.parse::<u64>().expect("us")
        })
        .collect();
    for (mode, expect_us) in [
        (
            "z",
            stamps.iter().map(|t| t - stamps[0]).collect::<Vec<_>>(),
        ),
        (
            "d",
            stamps
                .iter()
                .enumerate()
                .map(|(i, t)| t - stamps[i.saturating_sub(1)])
                .collect(),
        ),
    ] {
        let got = ok_stdout(&dump(["--log", &log_path("robot_5ms.log"), "-t", mode]));
        assert_eq!(got.lines().count(), want.lines().count());
        for ((g, w), us) in got.lines().zip(want.lines()).zip(&expect_us) {
            let stamp = format!("({:03}.{:06})", us / 1_000_000, us % 1_000_000);
            assert!(
                g.starts_with(&stamp),
                "-t {mode}: `{g}` should start with {stamp}"
            );
            assert_eq!(&g[g.find(')').expect(")")..], &w[w.find(')').expect(")")..]);
        }
    }
}

#[test]
fn raw_values_scale_to_the_cantools_values() {
    let got = ok_stdout(&dump([
        "--log",
        &log_path("robot_5ms.log"),
        "--raw",
        "--filter",
        "Joint1_Accelerometer",
    ]));
    let want: Vec<&str> = read("robot_5ms.cantools.txt")
        .leak()
        .lines()
        .filter(|l| l.contains(":: Joint1_Accelerometer("))
        .collect();
    assert_eq!(got.lines().count(), want.len());
    let value = |line: &str, sig: &str| -> f64 {
        let rest = &line[line.find(&format!("{sig}: ")).expect(sig) + sig.len() + 2..];
        rest.split([',', ' ', ')'])
            .next()
            .expect("value")
            .parse()
            .expect("number")
    };
    for (g, w) in got.lines().zip(want) {
        for axis in ["AxisX", "AxisY", "AxisZ"] {
            let (raw, phys) = (value(g, axis), value(w, axis));
            assert!(
                (raw * 0.0002 - phys).abs() <= 1e-12,
                "{axis}: raw {raw} vs {phys}"
            );
            assert_eq!(raw.fract(), 0.0);
        }
        assert!(g.contains("OverloadX: 0"), "{g}");
        assert!(!g.contains(" V,"), "no units with --raw: {g}");
    }
}

#[test]
fn csv_matches_the_cantools_table() {
    let got = ok_stdout(&dump(["--log", &log_path("robot_5ms.log"), "--csv"]));
    assert_same_lines(&got, &read("robot_5ms.csv"));
    let got = ok_stdout(&dump([
        "--log",
        &log_path("robot_5ms.log"),
        "--csv",
        "--filter",
        "Joint2*",
    ]));
    assert_same_lines(&got, &read("robot_5ms.joint2.csv"));
}

#[test]
fn csv_merges_equal_timestamps_and_holds_values() {
    let log = "(10.000000) can1 090#0101\n(10.000000) can1 090#0102\n(10.000000) can0 123#00\n(10.000500) can1 090#0003\n";
    let got = ok_stdout(&dump_stdin(
        ["--log", "-", "--csv", "--filter", "AssistEnable", "-t", "z"],
        log.as_bytes(),
    ));
    assert_eq!(
        got,
        "time,AssistEnable.Enable,AssistEnable.Counter\n0.000000,1,2\n0.000500,0,3\n"
    );
}

#[test]
fn missing_file_is_exit_4() {
    let out = dump(["--log", "/nonexistent/dir/x.log"]);
    assert_eq!(out.status.code(), Some(4));
    assert!(String::from_utf8_lossy(&out.stderr).contains("/nonexistent/dir/x.log"));
    let out = dump(["--dbc", "/nonexistent/x.dbc", "--log", &log_path("odd.log")]);
    assert_eq!(out.status.code(), Some(4));
}

#[test]
fn malformed_line_is_exit_3_naming_the_line() {
    let mut log = read("robot_5ms.log");
    log.push_str("(1765686000.005000) can0 101##1ABC\n");
    let out = dump_stdin(["--log", "-"], log.as_bytes());
    assert_eq!(out.status.code(), Some(3));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("line 97: odd number of hex digits"), "{err}");
    // What came before is still printed.
    assert_eq!(String::from_utf8_lossy(&out.stdout).lines().count(), 96);
}

#[test]
fn skip_bad_counts_on_stderr_and_exits_0() {
    let log =
        "(1.000000) can1 090#0101\nnot a frame\n(2.000000) can1 090#01\n(3.000000) can1 090#0102\n";
    let out = dump_stdin(["--log", "-", "--skip-bad"], log.as_bytes());
    let stdout = ok_stdout(&out);
    assert_eq!(stdout.lines().count(), 3);
    assert!(
        stdout.contains("(2.000000) can1 090#01 :: Wrong data size: 1 instead of 2 bytes"),
        "{stdout}"
    );
    assert!(String::from_utf8_lossy(&out.stderr).contains("skipped 1 malformed line"));
}

#[test]
fn closed_pipe_ends_quietly() {
    // A log long enough that the output outgrows any pipe buffer.
    let one = read("robot_5ms.log");
    let path = Path::new(env!("CARGO_TARGET_TMPDIR")).join("cli_dump_pipe.log");
    std::fs::write(&path, one.repeat(500)).expect("write temp log");
    let mut child = bin()
        .args(["dump", "--log"])
        .arg(&path)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("spawn");
    let mut stdout = child.stdout.take().expect("stdout");
    let mut first = [0u8; 64];
    stdout.read_exact(&mut first).expect("some output");
    drop(stdout);
    let out = child.wait_with_output().expect("wait");
    assert_eq!(
        out.status.code(),
        Some(0),
        "stderr: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(
        out.stderr.is_empty(),
        "quiet: {}",
        String::from_utf8_lossy(&out.stderr)
    );
}

#[test]
fn missing_interface_is_exit_4() {
    let out = dump(["nosuchcan7"]);
    assert_eq!(
        out.status.code(),
        Some(4),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
}

/// The raw values `--raw` and `--csv --raw` print for every signal kind (signed and unsigned
/// integers of 1 to 64 bits in both byte orders, float32 and float64) are cantools'
/// `decode_simple(decode_choices=False, scaling=False)` values (`raw_kinds.tsv`).
#[test]
fn raw_values_of_every_signal_kind_are_cantools_raw_values() {
    let dbc = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/dbc/raw_kinds.dbc");
    let dbc = dbc.to_str().unwrap();
    let log = log_path("raw_kinds.log");
    let want: Vec<(String, String)> = read("raw_kinds.tsv")
        .lines()
        .filter(|l| !l.starts_with('#'))
        .map(|l| {
            let (m, v) = l.split_once('\t').unwrap();
            let v = v.strip_prefix("V=").unwrap();
            (m.to_string(), v.to_string())
        })
        .collect();
    assert_eq!(want.len(), 2600);
    let same = |got: &str, want: &str, ctx: &str| {
        let (t, w) = want.split_once(':').unwrap();
        if t == "i" {
            assert_eq!(got, w, "{ctx}");
        } else {
            let (g, w): (f64, f64) = (got.parse().unwrap(), w.parse().unwrap());
            assert!(g == w || (g.is_nan() && w.is_nan()), "{ctx}: {g} vs {w}");
        }
    };
    let lines = ok_stdout(&dump(["--log", &log, "--dbc", dbc, "--raw"]));
    assert_eq!(lines.lines().count(), want.len());
    for (l, (m, w)) in lines.lines().zip(&want) {
        let v = l
            .split_once(&format!(":: {m}(V: "))
            .unwrap_or_else(|| panic!("{l}: {m}"))
            .1
            .strip_suffix(')')
            .unwrap();
        same(v, w, l);
    }
    let csv = ok_stdout(&dump(["--log", &log, "--dbc", dbc, "--raw", "--csv"]));
    let mut rows = csv.lines();
    let header: Vec<&str> = rows.next().unwrap().split(',').collect();
    let mut n = 0;
    for (row, (m, w)) in rows.zip(&want) {
        // Each row holds the latest value of every signal; the frame's own is in its column.
        let col = header.iter().position(|h| *h == format!("{m}.V")).unwrap();
        same(row.split(',').nth(col).unwrap(), w, row);
        n += 1;
    }
    assert_eq!(n, want.len());
}
