//! `hodo-gateway filter` run as a binary on fixture CSVs, compared with SciPy-generated expected
//! CSVs (`scripts/gen_scipy_fixtures.py`): filtered columns within 1e-10·max|x|, every other field
//! byte-identical.

use std::io::Write;
use std::path::PathBuf;
use std::process::{Output, Stdio};
use support::hodo_gateway;

use crate::support;

fn data(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("tests/data/scipy")
        .join(name)
}

fn run(args: &[&str], stdin: Option<&[u8]>) -> Output {
    let mut child = hodo_gateway()
        .arg("filter")
        .args(args)
        .stdin(if stdin.is_some() {
            Stdio::piped()
        } else {
            Stdio::null()
        })
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .env("RUST_LOG", "warn")
        .spawn()
        .expect("spawn hodo-gateway");
    if let Some(input) = stdin {
        // The binary may exit (e.g. on a bad argument) before reading stdin: a broken pipe here
        // is not a test failure; the exit code and stderr are checked by the caller.
        let _ = child.stdin.take().expect("stdin").write_all(input);
    }
    child.wait_with_output().expect("wait")
}

fn table(text: &str) -> Vec<Vec<String>> {
    text.lines()
        .map(|l| l.split(',').map(str::to_owned).collect())
        .collect()
}

/// Compare the binary's output with the expected CSV: `filtered` columns numerically
/// (1e-10·max|input column|), all other fields as text.
fn assert_matches(out: &Output, input: &str, expected: &str, filtered: &[&str]) {
    assert!(
        out.status.success(),
        "exit {:?}, stderr: {}",
        out.status.code(),
        String::from_utf8_lossy(&out.stderr)
    );
    let got = table(std::str::from_utf8(&out.stdout).expect("utf8 stdout"));
    let want = table(&std::fs::read_to_string(data(expected)).expect("expected csv"));
    let inp = table(&std::fs::read_to_string(data(input)).expect("input csv"));
    assert_eq!(got.len(), want.len(), "row count");
    assert_eq!(got[0], want[0], "header");
    let header = &want[0];
    for (c, name) in header.iter().enumerate() {
        if filtered.contains(&name.as_str()) {
            let amp = inp[1..]
                .iter()
                .map(|r| r[c].parse::<f64>().expect("num").abs())
                .fold(0.0, f64::max);
            let mut worst = 0.0_f64;
            for (g, w) in got[1..].iter().zip(&want[1..]) {
                let (g, w): (f64, f64) = (
                    g[c].parse().expect("got num"),
                    w[c].parse().expect("want num"),
                );
                worst = worst.max((g - w).abs() / amp);
            }
            println!("{expected}: column {name}: max error {worst:.2e}·max|x|");
            assert!(worst <= 1e-10, "{expected}: column {name}: {worst:e}");
        } else {
            for (i, (g, w)) in got[1..].iter().zip(&want[1..]).enumerate() {
                assert_eq!(
                    g[c],
                    w[c],
                    "{expected}: column {name} row {} must be unchanged",
                    i + 1
                );
            }
        }
    }
}

#[test]
fn causal_from_file_equals_scipy_sosfilt() {
    let file = data("cli_input.csv");
    let out = run(
        &[
            "--order",
            "5",
            "--cutoff",
            "50",
            "--fs",
            "1000",
            "--columns",
            "ax,ay,az",
            file.to_str().expect("path"),
        ],
        None,
    );
    assert_matches(
        &out,
        "cli_input.csv",
        "cli_expected_causal_o5_50.csv",
        &["ax", "ay", "az"],
    );
}

#[test]
fn zero_phase_from_stdin_equals_scipy_sosfiltfilt() {
    let input = std::fs::read(data("cli_input.csv")).expect("input");
    let out = run(
        &[
            "--order",
            "4",
            "--cutoff",
            "20",
            "--fs",
            "1000",
            "--zero-phase",
            "--columns",
            "ax,az",
        ],
        Some(&input),
    );
    assert_matches(
        &out,
        "cli_input.csv",
        "cli_expected_zerophase_o4_20_ax_az.csv",
        &["ax", "az"],
    );
}

fn assert_fails(out: &Output, code: i32, needle: &str) {
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(code), "stderr: {err}");
    assert!(
        err.contains(needle),
        "stderr {err:?} should contain {needle:?}"
    );
}

#[test]
fn bad_input_exits_3_with_file_and_line() {
    let file = data("cli_input.csv");
    let path = file.to_str().expect("path");
    // Default columns include the text column `label`, first data row is line 2.
    assert_fails(
        &run(
            &["--order", "5", "--cutoff", "50", "--fs", "1000", path],
            None,
        ),
        3,
        "cli_input.csv:2: column 'label'",
    );
    assert_fails(
        &run(&["--columns", "nope", path], None),
        3,
        "cli_input.csv:1: unknown column 'nope'",
    );
    assert_fails(
        &run(&[], Some(b"t,a\n0,1\n1,2,3\n")),
        3,
        "<stdin>:3: 3 fields, but the header has 2",
    );
    assert_fails(
        &run(&[], Some(b"t,a\n0,1\n1,1e\n")),
        3,
        "<stdin>:3: column 'a' (field 2): not a number: \"1e\"",
    );
    assert_fails(
        &run(&["--zero-phase"], Some(b"t,a\n0,1\n1,2\n")),
        3,
        "too short for zero-phase",
    );
}

#[test]
fn missing_file_exits_4_and_bad_design_exits_2() {
    assert_fails(
        &run(&["/nonexistent/dir/x.csv"], None),
        4,
        "/nonexistent/dir/x.csv",
    );
    assert_fails(&run(&["--order", "0"], Some(b"t,a\n")), 2, "order 0");
    assert_fails(
        &run(&["--cutoff", "600", "--fs", "1000"], Some(b"t,a\n")),
        2,
        "cutoff 600",
    );
}

fn ok_stdout(out: &Output) -> String {
    assert!(
        out.status.success(),
        "exit {:?}, stderr: {}",
        out.status.code(),
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8(out.stdout.clone()).expect("utf8")
}

#[test]
fn numbers_are_printed_as_python_prints_them() {
    // A first-order filter of a constant: the first outputs are b0·x. Python's repr writes
    // 1e-05-sized values in exponent form and whole numbers with ".0", as `dump --csv` does.
    let out = ok_stdout(&run(
        &["--order", "1", "--cutoff", "1", "--fs", "1000"],
        Some(b"t,a,b\n0,0.001,0\n"),
    ));
    let row: Vec<&str> = out.lines().nth(1).expect("row").split(',').collect();
    let x: f64 = row[1].parse().expect("number");
    assert!(row[1].contains("e-06"), "{}", row[1]);
    // scipy.signal.sosfilt(scipy.signal.butter(1, 1, fs=1000, output='sos'), [0.001])[0];
    // 1e-18 absolute is 3e-13 relative: the rounding of two independent designs.
    assert!((x - 3.1317642291927055e-06).abs() < 1e-18, "{x}");
    assert_eq!(row[2], "0.0");
    assert_eq!(row[0], "0", "the unfiltered time column is copied");
}

#[test]
fn non_finite_values_and_gaps_are_errors_naming_line_and_column() {
    for zero_phase in [false, true] {
        let mut args = vec![];
        if zero_phase {
            args.push("--zero-phase");
        }
        let mut input = String::from("t,a\n");
        for i in 0..20 {
            input.push_str(&format!("{i},{}\n", if i == 12 { "NaN" } else { "1.5" }));
        }
        assert_fails(
            &run(&args, Some(input.as_bytes())),
            3,
            "<stdin>:14: column 'a' (field 2): \"NaN\" is not finite",
        );
        let input = input.replace("NaN", "");
        assert_fails(
            &run(&args, Some(input.as_bytes())),
            3,
            "<stdin>:14: column 'a' (field 2): empty cell after the column's first value",
        );
    }
}

#[test]
fn a_numerically_unusable_design_is_refused() {
    // 1e-6 Hz at 1 kHz: SciPy's and our sections lose the DC gain (sosfiltfilt gave NaN).
    assert_fails(
        &run(
            &["--zero-phase", "--cutoff", "0.000001"],
            Some(b"t,a\n0,1\n"),
        ),
        2,
        "numerically unusable design",
    );
    // 0.01 Hz is still fine (DC gain within 1e-6): a constant stays that constant.
    let mut input = String::from("t,a\n");
    for i in 0..100 {
        input.push_str(&format!("{i},2.5\n"));
    }
    let out = ok_stdout(&run(
        &["--zero-phase", "--cutoff", "0.01"],
        Some(input.as_bytes()),
    ));
    for l in out.lines().skip(1) {
        let v: f64 = l.split(',').nth(1).expect("a").parse().expect("num");
        assert!((v - 2.5).abs() < 2.5e-6, "{l}"); // MAX_DC_GAIN_ERROR relative, twice (forward and back)
    }
}

#[test]
fn dump_csv_feeds_filter_flags_and_counters_copied_and_refused_by_name() {
    let log = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/data/logs/robot_5ms.log");
    let csv = ok_stdout(
        &hodo_gateway()
            .args(["dump", "--csv", "--filter", "Joint1*", "--log"])
            .arg(&log)
            .output()
            .expect("dump"),
    );
    let out = run(&[], Some(csv.as_bytes()));
    let text = ok_stdout(&out);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("copied unfiltered")
            && err.contains("Joint1_MotorEncoder.Counter")
            && err.contains("Joint1_Estimates.HodoValid")
            && err.contains("Joint1_MotorEncoder.Error"),
        "{err}"
    );
    let (inp, got) = (table(&csv), table(&text));
    assert_eq!(inp.len(), got.len());
    for (c, name) in inp[0].iter().enumerate() {
        let discrete = [
            "Counter", "Crc", "Valid", "Error", "Warning", "Overload", "Fault",
        ]
        .iter()
        .any(|k| name.ends_with(k) || name.contains(&format!(".{k}")));
        let same = inp.iter().zip(&got).all(|(a, b)| a[c] == b[c]);
        if discrete || c == 0 {
            assert!(same, "{name} must be copied unchanged");
        } else if name.ends_with(".Count") {
            assert!(!same, "{name} must be filtered");
        }
    }
    assert_fails(
        &run(
            &["--columns", "Joint1_MotorEncoder.Counter"],
            Some(csv.as_bytes()),
        ),
        3,
        "column 'Joint1_MotorEncoder.Counter' is a counter: it cannot be filtered",
    );
}

/// VmHWM (peak resident set) of a running process, in kB.
fn peak_rss_kb(pid: u32) -> u64 {
    let status = std::fs::read_to_string(format!("/proc/{pid}/status")).expect("status");
    status
        .lines()
        .find_map(|l| l.strip_prefix("VmHWM:"))
        .and_then(|v| v.trim().trim_end_matches("kB").trim().parse().ok())
        .expect("VmHWM")
}

#[test]
fn causal_mode_streams_in_constant_memory() {
    // 48 MB of CSV through stdin; the peak RSS is read while the child still waits for the
    // end of its input, so everything before has passed through it. Reading the whole input
    // (as before) needs more than the input's size; streaming needs the binary, the DBC
    // catalogue and a few buffers: the bound of 24 MB is half the input.
    let mut child = hodo_gateway()
        .args(["filter", "--columns", "a,b"])
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("spawn");
    let pid = child.id();
    let mut stdout = child.stdout.take().expect("stdout");
    let reader = std::thread::spawn(move || {
        let mut n = 0u64;
        let mut buf = vec![0u8; 1 << 16];
        loop {
            match std::io::Read::read(&mut stdout, &mut buf) {
                Ok(0) | Err(_) => return n,
                Ok(k) => n += k as u64,
            }
        }
    });
    let mut stdin = child.stdin.take().expect("stdin");
    let mut block = String::new();
    for i in 0..10_000 {
        block.push_str(&format!(
            "{i}.000000,{:.6},{:.6}\n",
            (i as f64).sin(),
            (i as f64).cos()
        ));
    }
    stdin.write_all(b"t,a,b\n").expect("header");
    let mut written = 0usize;
    while written < 48 << 20 {
        stdin.write_all(block.as_bytes()).expect("write");
        written += block.len();
    }
    stdin.flush().expect("flush");
    std::thread::sleep(std::time::Duration::from_millis(200));
    let peak_kb = peak_rss_kb(pid);
    drop(stdin);
    let out = child.wait_with_output().expect("wait");
    let bytes_out = reader.join().expect("reader");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    println!(
        "causal filter: {} MB in, {} MB out, peak RSS {peak_kb} kB",
        written >> 20,
        bytes_out >> 20
    );
    assert!(bytes_out > written as u64, "every row written");
    assert!(
        peak_kb < 24 * 1024,
        "peak RSS {peak_kb} kB for {written} bytes of input"
    );
}

#[test]
fn a_utf8_byte_order_mark_is_not_part_of_the_first_column() {
    let plain = b"t,a\n0,1\n1,2\n2,3\n".to_vec();
    let mut bom = b"\xEF\xBB\xBF".to_vec();
    bom.extend_from_slice(&plain);
    // The first column can be named, and the output is that of the same file without the mark.
    let args = ["--order", "1", "--cutoff", "10", "--columns", "t,a"];
    let with = ok_stdout(&run(&args, Some(&bom)));
    assert_eq!(with, ok_stdout(&run(&args, Some(&plain))));
    assert!(with.starts_with("t,a\n"), "{with:?}");
    // An unknown column's message shows the header without it.
    let out = run(&["--columns", "nope"], Some(&bom));
    assert_fails(&out, 3, "unknown column 'nope' (header: t,a)");
    assert!(!String::from_utf8_lossy(&out.stderr).contains('\u{feff}'));
}

#[test]
fn a_bad_sample_rate_is_blamed_on_fs() {
    for (fs, shown) in [
        ("0", "0"),
        ("-1000", "-1000"),
        ("nan", "NaN"),
        ("inf", "inf"),
    ] {
        let out = run(&[&format!("--fs={fs}")], Some(b"t,a\n0,1\n"));
        assert_fails(
            &out,
            2,
            &format!("--fs {shown}: the sample rate must be a positive number of Hz"),
        );
        assert!(!String::from_utf8_lossy(&out.stderr).contains("(0, 0)"));
    }
    assert_fails(
        &run(&["--cutoff", "0", "--fs", "1000"], Some(b"t,a\n")),
        2,
        "--cutoff 0 Hz: the cutoff must be in (0, 500) Hz",
    );
}
