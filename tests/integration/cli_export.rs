//! `hodo-gateway export`: the files read back with the lab's tools (the `mcap` package,
//! pyarrow, DuckDB: tests/export/readback.py), the CSV equal to `dump --csv --period`, the
//! fleet query of docs/export.md run by DuckDB, and the errors (exit 2, 3, 4).
//!
//! The logs are 2 s of `vcan-sim` `case2`, sensor frames only: the export replays them through
//! the core. The reference for the MCAP messages is `replay --all` of the same log.

use crate::support::{candump_log, hodo_gateway, TempDir};
use std::path::{Path, PathBuf};
use std::process::Command;
use vcan_sim::{Scenario, Simulator};

/// 2 s of `case2` with this seed, sensor frames only, as a candump log in `dir`.
fn sim_log(dir: &TempDir, name: &str, seed: u64) -> PathBuf {
    let s = Scenario::builtin("case2").unwrap();
    let mut sim = Simulator::new(&s, seed).unwrap();
    dir.write(name, candump_log(&mut sim, 2000))
}

fn run(c: &mut Command) -> (i32, String, String) {
    let o = c.output().unwrap();
    (
        o.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&o.stdout).into_owned(),
        String::from_utf8_lossy(&o.stderr).into_owned(),
    )
}

/// The messages a sensor-only `vcan-sim` log gives, with the core's outputs (no operator
/// panel, so no assist command; no truth): a table's rows start once every column has a value.
const IN_THE_LOG: [&str; 3] = [
    "--filter=Joint*",
    "--filter=InteractionForce",
    "--filter=GatewayStatus",
];

fn export(log: &Path, out: &Path) {
    let mut c = hodo_gateway();
    c.arg("export").arg(log).arg("-o").arg(out);
    if out.extension().is_some_and(|e| e != "mcap") {
        c.args(IN_THE_LOG);
    }
    let (code, _, err) = run(&mut c);
    assert_eq!(code, 0, "export -o {}: {err}", out.display());
    assert!(err.contains("estimates replayed"), "{err}");
}

fn readback() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/export/readback.py")
}

/// Fails the test, saying how to install them, when the pinned Python packages are missing.
fn require_python_packages() {
    let (code, _, err) = run(Command::new("python3").arg(readback()).arg("check-imports"));
    assert_eq!(
        code, 0,
        "the read-back tests need Python's mcap, pyarrow and duckdb: {err}"
    );
}

/// Run readback.py with `args`; its JSON summary.
fn python(args: &[&Path]) -> serde_json::Value {
    require_python_packages();
    let mut c = Command::new("python3");
    c.arg(readback()).args(args);
    let (code, out, err) = run(&mut c);
    assert_eq!(code, 0, "readback.py {args:?} failed:\n{err}");
    serde_json::from_str(out.trim()).unwrap_or_else(|e| panic!("{e}: {out}"))
}

#[test]
fn mcap_reads_back_with_the_mcap_package_one_channel_per_message() {
    let dir = TempDir::new("export-mcap");
    let log = sim_log(&dir, "case2.log", 1);
    let out = dir.join("case2.mcap");
    export(&log, &out);
    let all = dir.join("all.log");
    let (code, _, err) = run(hodo_gateway()
        .arg("replay")
        .arg(&log)
        .arg("-o")
        .arg(&all)
        .arg("--all"));
    assert_eq!(code, 0, "{err}");
    let s = python(&[Path::new("mcap"), &out, &all]);
    // Every frame of `replay --all` is a message of its message's channel, in order, with
    // its time and bytes (readback.py compares them one by one).
    assert_eq!(s["messages"], s["log_frames"], "{s}");
    let topics = s["topics"].as_object().unwrap();
    for t in [
        "/Joint1_MotorEncoder",
        "/Joint3_Accelerometer",
        "/Joint1_Estimates",
        "/InteractionForce",
        "/GatewayStatus",
    ] {
        assert!(topics.contains_key(t), "no channel {t}: {s}");
    }
    assert_eq!(s["topics"]["/Joint1_MotorEncoder"], 2000, "{s}");
    // About one estimates frame per 1 ms sample.
    let est = s["estimates_checked"].as_u64().unwrap();
    assert!((1900..=2001).contains(&est), "{s}");
    assert_eq!(s["hodo_unit"], "rad/s^2");
    assert!(s["hodo_valid_share"].as_f64().unwrap() > 0.5, "{s}");
}

#[test]
fn parquet_reads_back_with_pyarrow_and_duckdb_and_equals_the_csv() {
    let dir = TempDir::new("export-parquet");
    let log = sim_log(&dir, "case2.log", 1);
    let pq = dir.join("case2.parquet");
    let csv = dir.join("case2.csv");
    export(&log, &pq);
    export(&log, &csv);
    // The CSV export is `dump --csv --period` of the frames `replay --all` gives.
    let all = dir.join("all.log");
    let (code, _, err) = run(hodo_gateway()
        .arg("replay")
        .arg(&log)
        .arg("-o")
        .arg(&all)
        .arg("--all"));
    assert_eq!(code, 0, "{err}");
    let (code, dumped, err) = run(hodo_gateway()
        .args(["dump", "--csv", "--period", "1ms"])
        .args(IN_THE_LOG)
        .arg("--log")
        .arg(&all));
    assert_eq!(code, 0, "{err}");
    let exported = std::fs::read_to_string(&csv).unwrap();
    assert!(
        exported == dumped,
        "export -o .csv differs from dump --csv --period 1ms (first lines: {:?} / {:?})",
        exported.lines().next(),
        dumped.lines().next()
    );
    let s = python(&[Path::new("parquet"), &pq, &csv]);
    let rows = s["rows"].as_u64().unwrap();
    assert!((1900..=2001).contains(&rows), "{s}");
    assert_eq!(s["duckdb_rows"], rows);
    assert_eq!(s["duckdb_unit"], "rad/s^2");
    assert_eq!(s["duckdb_hodo_type"], "FLOAT");
    assert!(
        s["duckdb_time_type"]
            .as_str()
            .unwrap()
            .starts_with("TIMESTAMP"),
        "{s}"
    );
    // GatewayStatus comes every 10 ms: fresh in one row of ten; the estimates in (nearly) all.
    let status = s["status_fresh_share"].as_f64().unwrap();
    assert!((0.08..=0.12).contains(&status), "{s}");
    assert!(s["estimates_fresh_share"].as_f64().unwrap() > 0.95, "{s}");
}

#[test]
fn an_unfiltered_export_of_a_sensor_only_log_has_rows_with_null_columns_of_missing_messages() {
    let dir = TempDir::new("export-unfiltered");
    let log = sim_log(&dir, "case2.log", 4);
    let pq = dir.join("case2.parquet");
    let (code, _, err) = run(hodo_gateway().arg("export").arg(&log).arg("-o").arg(&pq));
    assert_eq!(code, 0, "{err}");
    assert!(err.contains("no frame of AssistEnable"), "{err}");
    let s = python(&[Path::new("unfiltered"), &pq]);
    // One row per 1 ms period from the first frame's: no operator panel, no truth, and yet rows.
    let rows = s["rows"].as_u64().unwrap();
    assert!((1990..=2001).contains(&rows), "{s}");
    let never: Vec<&str> = s["never"]
        .as_array()
        .unwrap()
        .iter()
        .filter_map(|v| v.as_str())
        .collect();
    assert!(
        never.contains(&"AssistEnable") && never.contains(&"Truth_Joint1"),
        "{s}"
    );
    assert!(!never.iter().any(|m| m.starts_with("Joint")), "{s}");
    // The sensors have a value from the first row, the estimates from the core's first
    // cycles on (readback.py checks: non-null from their first frame to the end).
    for j in 1..=3 {
        let enc = format!("Joint{j}_MotorEncoder.Count");
        assert_eq!(s["leading"][&enc], 0, "{enc}: {s}");
        let est = format!("Joint{j}_Estimates.HodoAccel");
        assert!(s["leading"][&est].as_u64().unwrap() <= 2, "{est}: {s}");
    }
    // The CSV of the same log has no row (a CSV row needs every column): the warning names
    // the filters that give rows, and they do.
    let csv = dir.join("case2.csv");
    let (code, _, err) = run(hodo_gateway().arg("export").arg(&log).arg("-o").arg(&csv));
    assert_eq!(code, 0, "{err}");
    assert_eq!(std::fs::read_to_string(&csv).unwrap().lines().count(), 1);
    let filters: Vec<String> = err
        .split("--filter '")
        .skip(1)
        .filter_map(|f| f.split_once('\'').map(|(f, _)| format!("--filter={f}")))
        .collect();
    assert!(
        err.contains("AssistEnable") && filters.iter().any(|f| f == "--filter=Joint*"),
        "{err}"
    );
    let (code, _, err) = run(hodo_gateway()
        .arg("export")
        .arg(&log)
        .arg("-o")
        .arg(&csv)
        .args(&filters));
    assert_eq!(code, 0, "{err}");
    let lines = std::fs::read_to_string(&csv).unwrap().lines().count();
    assert!(lines > 1900, "{filters:?}: {lines} lines; {err}");
}

#[test]
fn the_fleet_query_of_the_docs_runs_on_a_folder_of_recordings() {
    let dir = TempDir::new("export-fleet");
    std::fs::create_dir_all(dir.join("fleet")).unwrap();
    for (name, seed) in [("a", 1), ("b", 2)] {
        let log = sim_log(&dir, &format!("{name}.log"), seed);
        export(&log, &dir.path().join(format!("fleet/{name}.parquet")));
    }
    let doc = Path::new(env!("CARGO_MANIFEST_DIR")).join("docs/export.md");
    let s = python(&[Path::new("fleet"), &doc, dir.path()]);
    let sql = s["sql"].as_array().unwrap();
    assert_eq!(sql.len(), 2, "one row per recording: {s}");
    for row in sql {
        let file = row["recording"].as_str().unwrap();
        let name = Path::new(file).file_name().unwrap().to_str().unwrap();
        let r = &s["reference"][name];
        let (rms, want) = (
            row["rms_joint1"].as_f64().unwrap(),
            r["rms"].as_f64().unwrap(),
        );
        assert!(
            (rms - want).abs() <= 1e-9 * want.abs().max(1.0) && rms > 0.0,
            "{name}: DuckDB {rms}, numpy {want}"
        );
        assert_eq!(row["rows"], r["rows"], "{s}");
    }
}

#[test]
fn an_unknown_extension_is_a_usage_error_naming_the_formats() {
    let dir = TempDir::new("export-ext");
    let log = dir.write("a.log", "(0.000000) can0 101##100000000FA\n");
    let (code, _, err) = run(hodo_gateway()
        .arg("export")
        .arg(&log)
        .arg("-o")
        .arg(dir.join("out.txt")));
    assert_eq!(code, 2, "{err}");
    assert!(err.contains(".mcap, .parquet or .csv"), "{err}");
    let (code, _, err) = run(hodo_gateway()
        .arg("export")
        .arg(&log)
        .args(["--period", "1ms", "-o"])
        .arg(dir.join("out.mcap")));
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("--period"), "{err}");
}

#[test]
fn a_full_disk_is_exit_4_naming_the_output_and_a_malformed_log_exit_3_naming_the_line() {
    let dir = TempDir::new("export-errors");
    let log = sim_log(&dir, "case2.log", 3);
    for format in ["mcap", "parquet", "csv"] {
        let (code, _, err) = run(hodo_gateway().arg("export").arg(&log).args([
            "--format",
            format,
            "-o",
            "/dev/full",
        ]));
        assert_eq!(code, 4, "{format}: {err}");
        assert!(err.contains("/dev/full"), "{format}: {err}");
    }
    let (code, _, err) = run(hodo_gateway()
        .arg("export")
        .arg(&log)
        .arg("-o")
        .arg(dir.join("no/such/dir/out.parquet")));
    assert_eq!(code, 4, "{err}");
    assert!(err.contains("out.parquet"), "{err}");
    let bad = dir.write(
        "bad.log",
        "(0.000000) can0 101##100000000FA\n(0.000100) can0 this is not a frame\n",
    );
    let out = dir.join("bad.parquet");
    let (code, _, err) = run(hodo_gateway().arg("export").arg(&bad).arg("-o").arg(&out));
    assert_eq!(code, 3, "{err}");
    assert!(err.contains("bad.log") && err.contains('2'), "{err}");
    // Nothing is left under the name, nor beside it.
    let left: Vec<_> = std::fs::read_dir(dir.path())
        .unwrap()
        .filter_map(|e| e.ok())
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .filter(|n| n.contains("bad.parquet"))
        .collect();
    assert!(left.is_empty(), "{left:?}");
}

#[test]
fn an_export_onto_its_own_input_log_is_refused_and_the_log_left_as_it_was() {
    let dir = TempDir::new("export-onto-input");
    let log = sim_log(&dir, "case2.csv", 4);
    let before = std::fs::read(&log).unwrap();
    let link = dir.join("link.csv");
    std::os::unix::fs::symlink(&log, &link).unwrap();
    for out in [&log, &link] {
        let (code, _, err) = run(hodo_gateway().arg("export").arg(&log).arg("-o").arg(out));
        assert_eq!(code, 2, "{err}");
        assert!(err.contains("refusing to overwrite the input"), "{err}");
    }
    assert_eq!(
        std::fs::read(&log).unwrap(),
        before,
        "the input log changed"
    );
}

/// `-o -` writes the table to the standard output, the same bytes as the file; an MCAP file,
/// written with seeks, cannot go there (exit 2, before any log is read).
#[test]
fn a_table_goes_to_the_standard_output_with_dash_and_mcap_is_refused_there() {
    let dir = TempDir::new("export-stdout");
    let log = sim_log(&dir, "a.log", 5);
    let file = dir.join("a.csv");
    export(&log, &file);
    let (code, out, err) = run(hodo_gateway()
        .arg("export")
        .arg(&log)
        .args(IN_THE_LOG)
        .args(["--format", "csv", "-o", "-"]));
    assert_eq!(code, 0, "{err}");
    assert!(err.contains("<stdout>"), "{err}");
    assert_eq!(out, std::fs::read_to_string(&file).unwrap());
    assert!(!dir.join("-").exists(), "a file named `-` was written");
    let (code, out, err) = run(hodo_gateway()
        .arg("export")
        .arg(&log)
        .args(["--format", "mcap", "-o", "-"]));
    assert_eq!(code, 2, "{err}");
    assert!(
        out.is_empty() && err.contains("give -o a file name"),
        "{err}"
    );
}
