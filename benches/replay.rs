//! Replay throughput: the whole offline path (candump parse → core → estimator → encode →
//! candump write) over a simulated `case2` log held in memory, output to a sink. Criterion
//! reports input frames/s (`thrpt`); the requirement is ≥ 2 million input frames/s.
//!
//! Before criterion runs, a headline prints the **thread CPU time** per input frame (robust to
//! the shared 2-core machines, where wall-clock figures grow with the load average), best of
//! a few runs, for:
//! - `parse`: [`LogReader`] over the log only;
//! - `core`: pre-parsed frames through the gateway core (estimation, cycle assembly, encoding),
//!   outputs drained but not formatted;
//! - `write`: formatting the output frames as candump lines into a reused buffer;
//! - `full`: [`replay`] itself (parse → core → write, output to a sink).
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use criterion::{criterion_group, criterion_main, Criterion, Throughput};
use hodo_can::candump::{write_line, LogReader};
use hodo_can::frame::TimedFrame;
use hodo_core::drive::{feed_frame, flush_cycles};
use hodo_core::{Gateway, GatewayParams};
use hodo_gateway::runtime::replay::{replay, ReplayOptions};
use std::hint::black_box;
use vcan_sim::{Scenario, Simulator};

#[path = "support/cpu_time.rs"]
mod cpu_time;
use cpu_time::thread_cpu_s;

fn sim_log(samples: usize) -> (Vec<u8>, u64) {
    let sc = Scenario::builtin("case2").expect("case2");
    let mut sim = Simulator::new(&sc, 1).expect("sim");
    let mut frames = Vec::new();
    for _ in 0..samples {
        sim.step(&mut frames);
    }
    frames.sort_by_key(|f| f.time);
    let mut log = Vec::with_capacity(frames.len() * 64);
    for f in &frames {
        write_line(&mut log, f).expect("write");
    }
    (log, frames.len() as u64)
}

/// Best-of-`runs` thread CPU seconds of `f`.
fn best_cpu(runs: usize, mut f: impl FnMut()) -> f64 {
    (0..runs)
        .map(|_| {
            let t = thread_cpu_s();
            f();
            thread_cpu_s() - t
        })
        .fold(f64::INFINITY, f64::min)
}

fn parse_all(log: &[u8]) -> Vec<TimedFrame> {
    let mut r = LogReader::new(log, false);
    let mut v = Vec::new();
    while let Some(f) = r.next_frame().expect("parse") {
        v.push(f);
    }
    v
}

/// The core alone over pre-parsed frames: every output frame, in order.
fn core_only(params: &GatewayParams, frames: &[TimedFrame], mut sink: impl FnMut(TimedFrame)) {
    let mut gw = Gateway::new(params);
    for tf in frames {
        feed_frame(&mut gw, tf, &mut sink);
    }
    flush_cycles(&mut gw, &mut sink);
}

fn bench(c: &mut Criterion) {
    let v =
        hodo_gateway::config::load_validated(None).expect("the embedded default config validates");
    let params = v.params.clone();
    let (log, n) = sim_log(20_000);
    let frames = parse_all(&log);
    let mut outputs = Vec::new();
    core_only(&params, &frames, |o| outputs.push(o));
    let mut text = Vec::with_capacity(outputs.len() * 160);

    // Headline: CPU time per input frame, best of 5.
    let runs = 5;
    let parse = best_cpu(runs, || {
        let mut r = LogReader::new(&log[..], false);
        while let Some(f) = r.next_frame().expect("parse") {
            black_box(&f);
        }
    });
    let core = best_cpu(runs, || {
        core_only(&params, black_box(&frames), |o| {
            black_box(o);
        })
    });
    let write = best_cpu(runs, || {
        text.clear();
        for o in &outputs {
            write_line(&mut text, o).expect("write");
        }
        black_box(&text);
    });
    let mut sum = None;
    let full = best_cpu(runs, || {
        let mut gw = Gateway::new(&params);
        sum = Some(
            replay(
                &mut gw,
                &log[..],
                "bench.log",
                &mut std::io::sink(),
                ReplayOptions::default(),
                |_| {},
            )
            .expect("replay"),
        );
    });
    let sum = sum.expect("ran");
    let per = |s: f64| s / n as f64 * 1e9;
    println!(
        "replay: {} input frames ({} bytes of log) -> {} output frames; CPU time per input frame (best of {runs}): \
         parse {:.0} ns, core {:.0} ns, write {:.0} ns, full {:.0} ns = {:.2} M input frames/s (target >= 2)",
        sum.frames_in,
        log.len(),
        sum.frames_out,
        per(parse),
        per(core),
        per(write),
        per(full),
        n as f64 / full / 1e6
    );

    let mut g = c.benchmark_group("replay");
    g.throughput(Throughput::Elements(n));
    g.sample_size(10);
    g.bench_function("parse_only", |b| {
        b.iter(|| {
            let mut r = LogReader::new(&log[..], false);
            while let Some(f) = r.next_frame().expect("parse") {
                black_box(&f);
            }
        })
    });
    g.bench_function("core_only", |b| {
        b.iter(|| {
            core_only(&params, black_box(&frames), |o| {
                black_box(o);
            })
        })
    });
    g.bench_function("case2_20s_to_sink", |b| {
        b.iter(|| {
            let mut gw = Gateway::new(&params);
            replay(
                &mut gw,
                &log[..],
                "bench.log",
                &mut std::io::sink(),
                ReplayOptions::default(),
                |_| {},
            )
            .expect("replay")
        })
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
