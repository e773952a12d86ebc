//! `dump --csv --period`: one row per period, forward-filled, no empty cell, so the output
//! feeds `filter` directly. Checked against the per-timestamp CSV of the same log (each period
//! row must equal the last per-timestamp row before the period's end).

use std::ffi::OsStr;
use std::path::PathBuf;
use support::{hodo_gateway, TempDir};

use crate::support;

fn log() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/data/report/case2-faults.log")
}

fn dump(args: &[&str]) -> (String, String, Option<i32>) {
    let log = log();
    let out = support::dump(
        [OsStr::new("--log"), log.as_os_str()]
            .into_iter()
            .chain(args.iter().map(OsStr::new)),
    );
    (
        String::from_utf8(out.stdout).unwrap(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
        out.status.code(),
    )
}

/// (time in ns, the rest of the row) from CSV text without its header.
fn rows(csv: &str) -> Vec<(u64, String)> {
    csv.lines()
        .skip(1)
        .map(|l| {
            let (t, rest) = l.split_once(',').unwrap();
            let (s, frac) = t.split_once('.').unwrap();
            let ns = s.parse::<u64>().unwrap() * 1_000_000_000
                + format!("{frac:0<9}").parse::<u64>().unwrap();
            (ns, rest.to_string())
        })
        .collect()
}

#[test]
fn one_forward_filled_row_per_period_without_empty_cells() {
    let filters = [
        "--filter",
        "Joint2_Estimates.HodoAccel",
        "--filter",
        "Joint2_LinkEncoder.Count",
        "--filter",
        "Truth_Joint2.Ddq",
    ];
    let mut a = vec!["--csv", "--period", "1ms"];
    a.extend_from_slice(&filters);
    let (period_csv, err, code) = dump(&a);
    assert_eq!(code, Some(0), "{err}");
    let mut b = vec!["--csv"];
    b.extend_from_slice(&filters);
    let (plain_csv, _, _) = dump(&b);
    assert_eq!(
        period_csv.lines().next(),
        plain_csv.lines().next(),
        "same header"
    );
    let p = rows(&period_csv);
    let q = rows(&plain_csv);
    assert!(p.len() > 2000, "{} rows", p.len());
    for w in p.windows(2) {
        assert_eq!(w[1].0 - w[0].0, 1_000_000, "rows 1 ms apart");
    }
    assert_eq!(p[0].0 % 1_000_000, 0, "on the grid of multiples of 1 ms");
    for (t, rest) in &p {
        assert!(
            !rest.split(',').any(str::is_empty),
            "empty cell at {t}: {rest}"
        );
        // The last per-timestamp row before the end of the period.
        let last = q.iter().rev().find(|(u, _)| *u < t + 1_000_000).unwrap();
        assert_eq!(rest, &last.1, "row {t}");
    }
    // The first row is the first period by which every column has a value.
    let first_full = q
        .iter()
        .find(|(_, r)| !r.split(',').any(str::is_empty))
        .unwrap()
        .0;
    assert_eq!(p[0].0, first_full - first_full % 1_000_000);
    // The last row is the period of the last frame.
    let last_time = q.last().unwrap().0;
    assert!(p.last().unwrap().0 <= last_time && last_time < p.last().unwrap().0 + 1_000_000);

    // `filter` takes it as it is (it refuses empty cells).
    let dir = TempDir::new("dump-period");
    let csv = dir.write("p.csv", &period_csv);
    let out = hodo_gateway()
        .args([
            "filter",
            "--zero-phase",
            "--columns",
            "Joint2_Estimates.HodoAccel",
        ])
        .arg(&csv)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
}

#[test]
fn a_column_that_never_has_a_value_is_named() {
    let (csv, err, code) = dump(&[
        "--csv",
        "--period",
        "10ms",
        "--filter",
        "AssistCommand.Joint1Torque",
        "--filter",
        "Joint1_LinkEncoder.Count",
    ]);
    assert_eq!(code, Some(0));
    assert_eq!(csv.lines().count(), 1, "header only");
    assert!(
        err.contains("no value for AssistCommand.Joint1Torque"),
        "{err}"
    );
}

#[test]
fn a_period_needs_a_unit_and_csv() {
    let (_, err, code) = dump(&["--csv", "--period", "5"]);
    assert_eq!(code, Some(2));
    assert!(err.contains("give a unit"), "{err}");
    let (_, _, code) = dump(&["--period", "1ms"]);
    assert_eq!(code, Some(2));
}

/// `case2-faults.log` with its time changed: the first half as it is, then the second half a
/// day (86,400 s) later, with one stray Joint1_LinkEncoder line 1,000,000 s after its time
/// among its first lines. Returns the log text.
fn log_with_jumps() -> String {
    let text = std::fs::read_to_string(log()).unwrap();
    let t0: u64 = 1_700_000_000_000_000;
    let half = t0 + 1_250_000;
    let mut out = String::new();
    let mut stray_done = false;
    for line in text.lines() {
        let (t, rest) = line[1..].split_once(')').unwrap();
        let (s, us) = t.split_once('.').unwrap();
        let us = s.parse::<u64>().unwrap() * 1_000_000 + us.parse::<u64>().unwrap();
        let us = if us < half {
            us
        } else {
            if !stray_done && rest.contains(" 102##") {
                let far = us + 1_000_000_000_000;
                out.push_str(&format!(
                    "({}.{:06}){rest}\n",
                    far / 1_000_000,
                    far % 1_000_000
                ));
                stray_done = true;
            }
            us + 86_400_000_000
        };
        out.push_str(&format!(
            "({}.{:06}){rest}\n",
            us / 1_000_000,
            us % 1_000_000
        ));
    }
    assert!(stray_done);
    out
}

#[test]
fn a_day_gap_and_a_stray_future_line_end_the_grid_and_keep_the_rows_bounded() {
    use std::io::BufRead;
    let dir = TempDir::new("dump-period-jumps");
    let path = dir.write("jumps.log", log_with_jumps());
    let mut child = hodo_gateway()
        .args(["dump", "--csv", "--period", "1ms"])
        .args(["--filter", "Joint1_LinkEncoder.Count", "--log"])
        .arg(&path)
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    // 2.5 s of data at 1 ms: about 2,500 rows. The rows are read as they come, so a grid that
    // runs over the day (86 million rows) fails here at once instead of filling the disk.
    let limit = 3_000;
    let mut lines = Vec::new();
    for l in std::io::BufReader::new(child.stdout.take().unwrap()).lines() {
        lines.push(l.unwrap());
        if lines.len() > limit {
            let _ = child.kill();
            let _ = child.wait();
            panic!("more than {limit} rows: the grid runs over the gap");
        }
    }
    let out = child.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(0), "{err}");
    let p = rows(&(lines.join("\n") + "\n"));
    let (t0, day, stray) = (
        1_700_000_000_000_000_000u64,
        86_400_000_000_000u64,
        1_000_000_000_000_000u64,
    );
    // Three grids: the first half, the stray line's period, the second half a day later (the
    // few lines of the second half before the stray one fill no column: no row).
    let first: Vec<u64> = p.iter().map(|r| r.0).filter(|&t| t < t0 + day).collect();
    let second: Vec<u64> = p
        .iter()
        .map(|r| r.0)
        .filter(|&t| (t0 + day..t0 + stray).contains(&t))
        .collect();
    let strays: Vec<u64> = p.iter().map(|r| r.0).filter(|&t| t >= t0 + stray).collect();
    assert_eq!(strays.len(), 1, "the stray line's own row");
    assert_eq!(
        first.len() + second.len() + strays.len(),
        p.len(),
        "no row elsewhere"
    );
    for (name, g, from, to) in [
        ("first half", &first, t0, t0 + 1_250_000_000),
        (
            "second half",
            &second,
            t0 + day + 1_250_000_000,
            t0 + day + 2_500_000_000,
        ),
    ] {
        assert!(
            g.first().is_some_and(|&t| t < from + 5_000_000),
            "{name} starts at its data"
        );
        assert!(
            g.last().is_some_and(|&t| t >= to - 5_000_000 && t < to),
            "{name} ends at its data: {:?}",
            g.last()
        );
        for w in g.windows(2) {
            assert_eq!(w[1] - w[0], 1_000_000, "{name}: rows 1 ms apart");
        }
    }
    // The grid resumes in order: first half, stray, then the second half (time going back).
    let stray_at = p.iter().position(|r| r.0 >= t0 + stray).unwrap();
    assert_eq!(
        stray_at,
        first.len(),
        "the stray row follows the first half"
    );
    // The gap, the stray line, the jump back from it.
    assert!(
        err.contains(":21374: time jumps forward by 86400.000")
            && err.contains("resumes at the next frame")
            && err.contains("(3 such silences in all)"),
        "{err}"
    );
}

#[test]
fn the_silence_can_be_set_and_is_at_least_the_period() {
    let (_, err, code) = dump(&["--csv", "--period", "10ms", "--max-silence", "1ms"]);
    assert_eq!(code, Some(2), "{err}");
    assert!(err.contains("shorter than --period"), "{err}");
    let (_, _, code) = dump(&["--csv", "--max-silence", "1s"]);
    assert_eq!(code, Some(2), "--max-silence needs --period");
    // case2-faults.log has no gap over 1 s; its frames come in bursts, one a millisecond, about
    // 40 µs apart. A silence of 1 ms (at least the period) ends no grid: the same rows as by
    // default. One of 10 µs ends the grid at nearly every frame: each Joint1_LinkEncoder frame
    // is then a grid of one row (two when a duplicate follows within 10 µs across a period
    // boundary), instead of the 250,000 rows of 10 µs over the 2.5 s.
    let f = ["--filter", "Joint1_LinkEncoder.Count"];
    let (csv_default, err, code) = dump(&[&["--csv", "--period", "1ms"][..], &f].concat());
    assert_eq!(code, Some(0), "{err}");
    assert!(!err.contains("silence"), "{err}");
    let (csv_1ms, err, _) = dump(
        &[
            &["--csv", "--period", "1ms", "--max-silence", "1ms"][..],
            &f,
        ]
        .concat(),
    );
    assert!(!err.contains("silence"), "{err}");
    assert_eq!(csv_default, csv_1ms);
    let (csv_short, err, code) = dump(
        &[
            &["--csv", "--period", "10us", "--max-silence", "10us"][..],
            &f,
        ]
        .concat(),
    );
    assert_eq!(code, Some(0), "{err}");
    assert!(err.contains("silences in all"), "{err}");
    let encoder_frames = std::fs::read_to_string(log())
        .unwrap()
        .lines()
        .filter(|l| l.contains(" 102##"))
        .count();
    let n = rows(&csv_short).len();
    assert!(
        n <= encoder_frames * 11 / 10 && n > encoder_frames * 9 / 10,
        "{n} rows for {encoder_frames} frames"
    );
}

#[test]
fn time_going_back_starts_a_new_grid_beyond_the_silence_and_is_warned_within_it() {
    // The first 1.25 s of the log twice: the second copy goes back by about 1.25 s.
    let text = std::fs::read_to_string(log()).unwrap();
    let first: Vec<&str> = text
        .lines()
        .take_while(|l| l < &"(1700000001.250000)")
        .collect();
    let twice = format!("{}\n{}\n", first.join("\n"), first.join("\n"));
    let dir = TempDir::new("dump-period-back");
    let path = dir.write("twice.log", twice);
    let run = |extra: &[&str]| {
        let o = hodo_gateway()
            .args(["dump", "--csv", "--period", "1ms"])
            .args(["--filter", "Joint1_LinkEncoder.Count", "--log"])
            .arg(&path)
            .args(extra)
            .output()
            .unwrap();
        assert_eq!(o.status.code(), Some(0));
        (
            rows(&String::from_utf8(o.stdout).unwrap()),
            String::from_utf8_lossy(&o.stderr).into_owned(),
        )
    };
    // Back by more than the 1 s silence: a second grid, the copy's rows again.
    let (p, err) = run(&[]);
    assert!(err.contains("time goes back by 1.2"), "{err}");
    let n = p.len();
    assert!((2 * 1240..=2 * 1250).contains(&n), "{n} rows");
    assert_eq!(&p[..n / 2], &p[n / 2..], "the copy gives the same rows");
    // Within a silence of 2 s: the copy counts in the last period, and stderr says so.
    let (p, err) = run(&["--max-silence", "2s"]);
    assert!(
        err.contains("time goes back, by up to 1.2")
            && err.contains("count in the period in progress"),
        "{err}"
    );
    assert!((1240..=1250).contains(&p.len()), "{} rows", p.len());
}
