//! `hodo-gateway export` of a 1-hour recording to each format, the binary as a user runs it:
//! the requirement is ≤ 30 s and ≤ 1 GB of RSS per export.
//!
//! The recording is a simulated `case2` run (`vcan-sim`, seed 1) of `HODO_EXPORT_BENCH_S`
//! seconds (default 3600), sensor frames only, written to a temporary candump log first (not
//! timed, removed at the end): the export replays it through the core, the costlier case. Then
//! each format is exported once (MCAP and Parquet without `--filter`, every message of the
//! catalogue; the CSV of the messages the log has, since a CSV row needs every column), and the headline prints per format the wall-clock time, the
//! child's CPU time and its peak RSS (`wait4`), and the output's size. Not a criterion
//! benchmark: one run takes seconds.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use hodo_can::candump::write_line;
use std::io::Write;
use std::process::Command;
use vcan_sim::{Scenario, Simulator};

fn main() {
    let seconds: u64 = std::env::var("HODO_EXPORT_BENCH_S")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(3600);
    let dir = std::env::temp_dir().join(format!("hodo-bench-export-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    let log = dir.join("case2.log");
    let mut sim = Simulator::new(&Scenario::builtin("case2").expect("case2"), 1).expect("sim");
    let mut out =
        std::io::BufWriter::with_capacity(1 << 20, std::fs::File::create(&log).expect("log"));
    let (mut frames, mut n) = (Vec::new(), 0u64);
    for _ in 0..seconds * 1000 {
        frames.clear();
        sim.step(&mut frames);
        frames.sort_by_key(|f| f.time);
        for f in &frames {
            write_line(&mut out, f).expect("write");
        }
        n += frames.len() as u64;
    }
    out.flush().expect("flush");
    drop(out);
    let size = std::fs::metadata(&log).map(|m| m.len()).unwrap_or(0);
    println!(
        "export: {seconds} s of case2, sensor frames only: {n} frames, {:.2} GB (the core replays them)",
        size as f64 / 1e9
    );
    let bin = env!("CARGO_BIN_EXE_hodo-gateway");
    for ext in ["mcap", "parquet", "csv"] {
        let target = dir.join(format!("case2.{ext}"));
        let filters: &[&str] = if ext == "csv" {
            &[
                "--filter=Joint*",
                "--filter=InteractionForce",
                "--filter=GatewayStatus",
            ]
        } else {
            &[]
        };
        let t0 = std::time::Instant::now();
        // Reaped by `wait4` below, which also gives its resource usage.
        #[allow(clippy::zombie_processes)]
        let child = Command::new(bin)
            .arg("export")
            .arg(&log)
            .arg("-o")
            .arg(&target)
            .args(filters)
            .stderr(std::process::Stdio::piped())
            .spawn()
            .expect("run hodo-gateway");
        let pid = child.id() as libc::pid_t;
        let stderr = child.stderr;
        // SAFETY: `usage` and `status` are valid out-pointers; `pid` is our child.
        let mut usage: libc::rusage = unsafe { std::mem::zeroed() };
        let mut status = 0;
        let r = unsafe { libc::wait4(pid, &mut status, 0, &mut usage) };
        let wall = t0.elapsed().as_secs_f64();
        let mut said = String::new();
        if let Some(mut e) = stderr {
            let _ = std::io::Read::read_to_string(&mut e, &mut said);
        }
        assert!(
            r == pid && libc::WIFEXITED(status) && libc::WEXITSTATUS(status) == 0,
            "export -o {}: {said}",
            target.display()
        );
        let s = |t: libc::timeval| t.tv_sec as f64 + t.tv_usec as f64 * 1e-6;
        let cpu = s(usage.ru_utime) + s(usage.ru_stime);
        let out_size = std::fs::metadata(&target).map(|m| m.len()).unwrap_or(0);
        println!(
            "export -o .{ext:<7}: {wall:6.1} s wall, {cpu:6.1} s CPU ({:.1} user, {:.1} system), peak RSS {:.0} MB, output {:.2} GB",
            s(usage.ru_utime),
            s(usage.ru_stime),
            usage.ru_maxrss as f64 / 1024.0,
            out_size as f64 / 1e9
        );
        if let Some(line) = said.lines().rev().find(|l| l.starts_with("export:")) {
            println!("  {line}");
        }
        let _ = std::fs::remove_file(&target);
    }
    let _ = std::fs::remove_dir_all(&dir);
}
