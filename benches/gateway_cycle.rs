//! The whole gateway cycle with the default config: the sensor frames of one sample in
//! (`Gateway::handle_frame` through the drivers' `feed_frame`, deadlines included), the cycle's
//! emitted frames out (estimates, forces, status, encoded with counters and CRCs). Frames come
//! from vcan-sim's `case2` (every sensor model), pre-generated and time-ordered, so only the core
//! is timed.
//!
//! The headline is the **thread CPU time per cycle** (best of 5 passes over 20 s of samples),
//! printed as `gateway_cycle_3joint: X µs CPU time per cycle`, to read beside
//! `estimator_cycle_3joint` (`cargo bench --bench cycle`): the gap between the two is the
//! gateway's own cost (assembly, the force step, encoding). Criterion then times one pass.
//!
//! Run: `cargo bench --bench gateway_cycle -- --quick`.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use criterion::{criterion_group, criterion_main, Criterion, Throughput};
use hodo_can::frame::TimedFrame;
use hodo_core::drive::{feed_frame, flush_cycles};
use hodo_core::{Gateway, GatewayParams};
use std::hint::black_box;
use vcan_sim::{Scenario, Simulator};

#[path = "support/cpu_time.rs"]
mod cpu_time;
use cpu_time::thread_cpu_s;

const SAMPLES: usize = 20_000;

fn frames() -> Vec<TimedFrame> {
    let sc = Scenario::builtin("case2").expect("case2");
    let mut sim = Simulator::new(&sc, 1).expect("sim");
    let mut frames = Vec::new();
    for _ in 0..SAMPLES {
        sim.step(&mut frames);
    }
    frames.sort_by_key(|f| f.time);
    frames
}

/// One pass: every frame in, every emitted frame drained; returns (cycles, frames out).
fn pass(params: &GatewayParams, frames: &[TimedFrame]) -> (u64, u64) {
    let mut gw = Gateway::new(params);
    let mut out = 0u64;
    for tf in frames {
        feed_frame(&mut gw, tf, |o| {
            black_box(o);
            out += 1;
        });
    }
    flush_cycles(&mut gw, |o| {
        black_box(o);
        out += 1;
    });
    (gw.stats().cycles, out)
}

fn bench(c: &mut Criterion) {
    let params = hodo_gateway::config::load_validated(None)
        .expect("the embedded default config validates")
        .params;
    let frames = frames();
    let (cycles, out) = pass(&params, &frames);
    let runs = 5;
    let best = (0..runs)
        .map(|_| {
            let t = thread_cpu_s();
            black_box(pass(&params, black_box(&frames)));
            thread_cpu_s() - t
        })
        .fold(f64::INFINITY, f64::min);
    println!(
        "gateway_cycle_3joint: {:.3} µs CPU time per cycle (best of {runs} passes of {cycles} cycles; \
         {:.2} input and {:.2} output frames per cycle)",
        best / cycles as f64 * 1e6,
        frames.len() as f64 / cycles as f64,
        out as f64 / cycles as f64,
    );

    let mut g = c.benchmark_group("gateway");
    g.throughput(Throughput::Elements(cycles));
    g.sample_size(10);
    g.bench_function("gateway_cycle_3joint_20s", |b| {
        b.iter(|| pass(&params, black_box(&frames)))
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
