//! `hodo-gateway report` on inputs it cannot judge as they are: time jumps, stray timestamps,
//! time going backward, overlapping logs of different runs, truth that does not belong to the
//! log, a config of another robot, and what it leaves behind in the output directory. The
//! logs and truth CSVs are made here with `vcan-sim`'s library (2.5 s of `case2`), so every
//! input is the real thing with one thing wrong.

use hodo_can::candump::write_line;
use serde_json::Value;
use std::path::{Path, PathBuf};
use std::process::Output;
use support::{hodo_gateway, TempDir};
use vcan_sim::{Scenario, Simulator, TruthSample};

use crate::support;
use support::stderr;

const SAMPLES: usize = 2500;

/// A `case2` run of [`SAMPLES`] samples: its log lines and truth CSV.
fn run(seed: u64) -> (Vec<String>, String) {
    let s = Scenario::builtin("case2").unwrap();
    let mut sim = Simulator::new(&s, seed).unwrap();
    let mut log = Vec::new();
    let mut csv = TruthSample::csv_header(3).into_bytes();
    csv.push(b'\n');
    let mut out = Vec::new();
    for _ in 0..SAMPLES {
        out.clear();
        let t = sim.step(&mut out);
        t.write_csv_row(&mut csv).unwrap();
        for f in &out {
            let mut l = Vec::new();
            write_line(&mut l, f).unwrap();
            log.push(String::from_utf8(l).unwrap());
        }
    }
    (log, String::from_utf8(csv).unwrap())
}

fn write(dir: &Path, name: &str, text: &str) -> PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, text).unwrap();
    p
}

/// The line with its timestamp moved by `dt_us` microseconds.
fn shifted(line: &str, dt_us: i64) -> String {
    let (ts, rest) = line[1..].split_once(')').unwrap();
    let (s, us) = ts.split_once('.').unwrap();
    let t = s.parse::<i64>().unwrap() * 1_000_000 + us.parse::<i64>().unwrap() + dt_us;
    format!("({}.{:06}){rest}", t / 1_000_000, t % 1_000_000)
}

fn report(args: &[&Path], extra: &[&str], out: &Path) -> Output {
    hodo_gateway()
        .arg("report")
        .args(args)
        .args(["--margin", "0.1"])
        .args(extra)
        .arg("-o")
        .arg(out)
        .output()
        .unwrap()
}

fn json(out: &Path) -> Value {
    serde_json::from_str(&std::fs::read_to_string(out.join("report.json")).unwrap()).unwrap()
}

fn hodo_rms(v: &Value, joint: usize) -> f64 {
    v["report"]["joints"][joint - 1]["estimates"]
        .as_array()
        .unwrap()
        .iter()
        .find(|e| e["name"] == "HodoAccel")
        .unwrap()["vs_reference"]["rms"]
        .as_f64()
        .unwrap()
}

const DAY_US: i64 = 86_400_000_000;

#[test]
fn a_day_long_gap_and_a_stray_future_timestamp_end_a_session_and_cost_no_memory() {
    let d = TempDir::new("report-gap");
    let (log, csv) = run(1);
    let clean = write(d.path(), "clean.log", &log.concat());
    let truth = write(d.path(), "truth.csv", &csv);
    let o = report(&[&clean], &[], &d.path().join("clean"));
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let base = hodo_rms(&json(&d.path().join("clean")), 2);

    // The second half a day later.
    let half = log.len() / 2;
    let gap: String = log[..half]
        .iter()
        .cloned()
        .chain(log[half..].iter().map(|l| shifted(l, DAY_US)))
        .collect();
    let gap = write(d.path(), "gap.log", &gap);
    let o = report(&[&gap], &[], &d.path().join("gap"));
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let e = stderr(&o);
    assert!(
        e.contains("time jumps forward by 86400.") && e.contains("new session"),
        "{e}"
    );
    let v = json(&d.path().join("gap"));
    assert_eq!(v["input"]["sessions"].as_array().unwrap().len(), 2);
    let md = std::fs::read_to_string(d.path().join("gap/report.md")).unwrap();
    assert!(md.contains("**Warning:** time jumps forward"), "{md}");
    let segs = v["report"]["joints"][1]["segments"].as_array().unwrap();
    assert!(
        segs.iter()
            .any(|s| s["start_s"].as_f64().unwrap() > 86_400.0),
        "{segs:?}"
    );
    // Samples in the window: those of the two halves, not the day between.
    assert!(v["report"]["joints"][1]["samples"].as_u64().unwrap() <= SAMPLES as u64);

    // One stray line a year ahead, in the middle of the log (and the truth still lines up).
    let mut stray = log.clone();
    stray[half] = shifted(&stray[half], 365 * DAY_US);
    let stray = write(d.path(), "stray.log", &stray.concat());
    let o = report(
        &[&stray],
        &["--truth", truth.to_str().unwrap()],
        &d.path().join("stray"),
    );
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let e = stderr(&o);
    assert!(e.contains("time goes backward at 1 of"), "{e}");
    let got = hodo_rms(&json(&d.path().join("stray")), 2);
    assert!(
        (got - base).abs() <= 0.05 * base,
        "HODO RMS {got} against {base} without the stray line"
    );
}

#[test]
fn two_logs_of_different_runs_overlapping_in_time_are_refused() {
    let d = TempDir::new("report-overlap");
    let a = write(d.path(), "a.log", &run(1).0.concat());
    let b = write(d.path(), "b.log", &run(2).0.concat());
    let o = report(&[&a, &b], &[], &d.path().join("r"));
    assert_eq!(o.status.code(), Some(3), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("two different frames of one sensor"),
        "{}",
        stderr(&o)
    );
    // The same log twice is one run read twice: identical frames, identical numbers.
    let o = report(&[&a, &a], &[], &d.path().join("twice"));
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let o1 = report(&[&a], &[], &d.path().join("once"));
    assert_eq!(o1.status.code(), Some(0));
    assert_eq!(
        hodo_rms(&json(&d.path().join("twice")), 1),
        hodo_rms(&json(&d.path().join("once")), 1)
    );
}

#[test]
fn truth_that_does_not_belong_to_the_log_is_refused_with_the_reason() {
    let d = TempDir::new("report-truth");
    let (log, csv) = run(1);
    let log = write(d.path(), "run.log", &log.concat());
    let other = write(d.path(), "other.csv", &run(2).1);
    let rows: Vec<&str> = csv.lines().collect();
    let quarter = write(
        d.path(),
        "quarter.csv",
        &(rows[..rows.len() / 4].join("\n") + "\n"),
    );
    let header = write(d.path(), "header.csv", &(rows[0].to_string() + "\n"));
    let doubled = write(
        d.path(),
        "doubled.csv",
        &(rows.join("\n") + "\n" + &rows[1..].join("\n") + "\n"),
    );
    let k = rows[0].split(',').position(|c| c == "ddq2").unwrap();
    let nan: String = rows
        .iter()
        .enumerate()
        .map(|(i, r)| {
            let mut f: Vec<&str> = r.split(',').collect();
            if i > 0 {
                f[k] = "NaN";
            }
            f.join(",") + "\n"
        })
        .collect();
    let nan = write(d.path(), "nan.csv", &nan);
    let good = write(d.path(), "good.csv", &csv);
    let o = report(
        &[&log],
        &["--truth", good.to_str().unwrap()],
        &d.path().join("ok"),
    );
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    for (t, why) in [
        (&other, "does not read the truth's angle"),
        (&quarter, "outside it"),
        (&header, "no data rows"),
        (&doubled, "not one per sample"),
        (&nan, "column `ddq2` has no finite value"),
    ] {
        let o = report(
            &[&log],
            &["--truth", t.to_str().unwrap()],
            &d.path().join("r"),
        );
        assert_eq!(o.status.code(), Some(3), "{}: {}", t.display(), stderr(&o));
        assert!(stderr(&o).contains(why), "{}: {}", t.display(), stderr(&o));
    }
}

#[test]
fn a_config_of_another_robot_and_a_missing_link_encoder_are_named() {
    let d = TempDir::new("report-config");
    let (log, _) = run(1);
    let full = write(d.path(), "run.log", &log.concat());
    let cfg = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("config/comanip.toml");
    let o = report(
        &[&full],
        &["--config", cfg.to_str().unwrap()],
        &d.path().join("r"),
    );
    assert_eq!(o.status.code(), Some(3), "{}", stderr(&o));
    let e = stderr(&o);
    assert!(
        e.contains("does not use") && e.contains("Joint3_LinkEncoder"),
        "{e}"
    );
    // Without any link encoder frame (ids 102, 105, 108... are the link encoders? find them
    // by name through the DBC instead of by id).
    let db = hodo_can::dbc::Database::builtin().unwrap();
    let ids: Vec<String> = db
        .iter()
        .flat_map(|d| d.messages.iter())
        .filter(|m| m.name.ends_with("_LinkEncoder"))
        .map(|m| format!(" {:03X}#", m.id.raw()))
        .collect();
    assert_eq!(ids.len(), 3);
    let nolink: String = log
        .iter()
        .filter(|l| {
            !ids.iter().any(|i| l.contains(&i[..]))
                && !ids.iter().any(|i| l.contains(&format!(" {}##", &i[1..4])))
        })
        .cloned()
        .collect();
    let nolink = write(d.path(), "nolink.log", &nolink);
    let o = report(&[&nolink], &[], &d.path().join("r2"));
    assert_eq!(o.status.code(), Some(3), "{}", stderr(&o));
    let e = stderr(&o);
    assert!(
        e.contains("no link encoder frame (Joint1_LinkEncoder)"),
        "{e}"
    );
}

#[test]
fn a_time_unordered_log_is_said_to_go_backward() {
    let d = TempDir::new("report-order");
    let (log, _) = run(1);
    // Blocks of 100 lines in reverse order.
    let shuffled: String = log.chunks(100).rev().flatten().cloned().collect();
    let p = write(d.path(), "rev.log", &shuffled);
    let o = report(&[&p], &[], &d.path().join("r"));
    assert_eq!(o.status.code(), Some(3), "{}", stderr(&o));
    assert!(stderr(&o).contains("time goes backward"), "{}", stderr(&o));
}

#[test]
fn a_huge_margin_is_a_usage_error() {
    let d = TempDir::new("report-margin");
    let p = write(d.path(), "run.log", &run(1).0[..2000].concat());
    for m in ["1e300", "1e10"] {
        let o = hodo_gateway()
            .args(["report", p.to_str().unwrap(), "--margin", m, "-o"])
            .arg(d.path().join("r"))
            .output()
            .unwrap();
        assert_eq!(o.status.code(), Some(2), "--margin {m}: {}", stderr(&o));
        assert!(stderr(&o).contains("--margin"));
    }
}

#[test]
fn an_earlier_runs_figures_are_removed_and_report_md_lists_the_figures_present() {
    let d = TempDir::new("report-litter");
    let p = write(d.path(), "run.log", &run(1).0.concat());
    let out = d.path().join("r");
    std::fs::create_dir_all(&out).unwrap();
    for f in [
        "joint3_spectra.png",
        "joint1_rms.png",
        "force.png",
        "notes.txt",
    ] {
        std::fs::write(out.join(f), "old").unwrap();
    }
    let o = report(&[&p], &["--joint", "2"], &out);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let mut present: Vec<String> = std::fs::read_dir(&out)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n.ends_with(".png"))
        .collect();
    present.sort();
    let md = std::fs::read_to_string(out.join("report.md")).unwrap();
    let mut listed: Vec<String> = md
        .lines()
        .filter_map(|l| {
            l.strip_prefix("![")
                .and_then(|l| l.split_once(']'))
                .map(|(n, _)| n.to_string())
        })
        .collect();
    listed.sort();
    assert_eq!(present, listed);
    assert!(
        present.iter().all(|f| f.starts_with("joint2_")),
        "{present:?}"
    );
    assert!(
        out.join("notes.txt").exists(),
        "files that are not the report's stay"
    );
    let litter: Vec<_> = std::fs::read_dir(d.path())
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n.starts_with('.'))
        .collect();
    assert!(litter.is_empty(), "{litter:?}");
}

#[test]
fn a_signal_leaves_no_temporary_files_and_exits_0() {
    let d = TempDir::new("report-signal");
    let (log, _) = run(1);
    // 10 copies of the run, one after the other (sessions apart): long enough to be caught.
    let long: String = (0..10)
        .flat_map(|k| log.iter().map(move |l| shifted(l, k * 3_000_000)))
        .collect();
    let p = write(d.path(), "long.log", &long);
    for sig in [libc::SIGTERM, libc::SIGINT] {
        let out = d.path().join("r");
        let child = hodo_gateway()
            .args(["report", p.to_str().unwrap(), "-o"])
            .arg(&out)
            .stderr(std::process::Stdio::piped())
            .spawn()
            .unwrap();
        std::thread::sleep(std::time::Duration::from_millis(300));
        // SAFETY: a signal to our own child.
        unsafe {
            libc::kill(child.id() as libc::pid_t, sig);
        }
        let o = child.wait_with_output().unwrap();
        assert_eq!(o.status.code(), Some(0), "signal {sig}: {}", stderr(&o));
        let litter: Vec<_> = std::fs::read_dir(d.path())
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .filter(|n| n.starts_with('.'))
            .collect();
        assert!(litter.is_empty(), "{litter:?}");
        // Either the report is complete, or nothing of it is there.
        if out.join("report.md").exists() {
            assert!(out.join("report.json").exists());
        }
    }
}
