//! Replay throughput: the whole offline path (candump parse → core → estimator → encode →
//! candump write) over a simulated `case2` log held in memory, output to a sink. Criterion
//! reports input frames/s (`thrpt`); the requirement is ≥ 2 million input frames/s.

use criterion::{criterion_group, criterion_main, Criterion, Throughput};
use hodo_gateway::candump::write_line;
use hodo_gateway::core::testkit::default_validated;
use hodo_gateway::core::{Gateway, GatewayParams};
use hodo_gateway::runtime::replay::{replay, ReplayOptions};
use hodo_gateway::sim::{Scenario, Simulator};
use std::time::Instant;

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

fn bench(c: &mut Criterion) {
    let v = default_validated();
    let params = GatewayParams::from_validated(&v).expect("params");
    let (log, n) = sim_log(20_000);
    // One plain timed run, printed as a headline figure.
    let t = Instant::now();
    let mut gw = Gateway::new(&params);
    let sum = replay(&mut gw, &log[..], "bench.log", &mut std::io::sink(), ReplayOptions::default(), |_| {}).expect("replay");
    let secs = t.elapsed().as_secs_f64();
    println!(
        "replay: {} input frames ({} bytes of log) -> {} output frames in {:.3} s = {:.2} M input frames/s",
        sum.frames_in,
        log.len(),
        sum.frames_out,
        secs,
        sum.frames_in as f64 / secs / 1e6
    );
    let mut g = c.benchmark_group("replay");
    g.throughput(Throughput::Elements(n));
    g.sample_size(10);
    g.bench_function("case2_20s_to_sink", |b| {
        b.iter(|| {
            let mut gw = Gateway::new(&params);
            replay(&mut gw, &log[..], "bench.log", &mut std::io::sink(), ReplayOptions::default(), |_| {}).expect("replay")
        })
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
