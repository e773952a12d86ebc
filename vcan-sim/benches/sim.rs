//! Simulating 60 s of the 3-link robot with all sensor models (encoders, piezo accelerometers
//! with vibration, timing jitter, faults) into an in-memory candump log must take ≤ 1 s
//! (≥ 60× real time). Prints the real-time factor (best of 3 after a warm-up, wall and
//! thread CPU time) for an in-memory log and for a log file written as `vcan-sim --log` does.
//!
//! `cargo bench -p vcan-sim --bench sim -- --quick`
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]
use criterion::{criterion_group, criterion_main, Criterion};
use std::hint::black_box;
use std::time::{Duration, Instant};
use vcan_sim::engine::Engine;
use vcan_sim::{Scenario, Simulator};

const SECONDS: f64 = 60.0;

fn scenario(name: &str) -> Scenario {
    // case2: human torques, every sensor model (encoder quantization + noise, piezo high-pass,
    // structural vibration, accelerometer noise, bus latency and jitter); case2-faults adds
    // every fault path.
    Scenario::builtin(name).unwrap_or_else(|e| panic!("{e}"))
}

fn log_60s(name: &str) -> usize {
    let mut log: Vec<u8> = Vec::with_capacity(40 << 20);
    log_60s_into(name, &mut log);
    log.len()
}

fn log_60s_into(name: &str, log: &mut dyn std::io::Write) {
    let mut sim = Simulator::new(&scenario(name), 1).unwrap_or_else(|e| panic!("{e}"));
    let samples = vcan_sim::cli::samples_for(SECONDS);
    vcan_sim::cli::simulate_offline(&mut sim, samples, Some(log), None)
        .unwrap_or_else(|e| panic!("{e}"));
}

/// The `vcan-sim --log FILE` path: a file in the temp directory, as the CLI opens it.
fn log_60s_file(name: &str) -> u64 {
    let path =
        std::env::temp_dir().join(format!("vcan-sim-bench-{}-{name}.log", std::process::id()));
    {
        let f = std::fs::File::create(&path).unwrap_or_else(|e| panic!("{e}"));
        let mut w = std::io::BufWriter::with_capacity(1 << 16, f);
        log_60s_into(name, &mut w);
        std::io::Write::flush(&mut w).unwrap_or_else(|e| panic!("{e}"));
    }
    let len = std::fs::metadata(&path).map(|m| m.len()).unwrap_or(0);
    let _ = std::fs::remove_file(&path);
    len
}

/// Best of `runs` (wall, CPU) seconds of `f`, after one untimed warm-up run.
fn best_of(runs: usize, mut f: impl FnMut() -> u64) -> (f64, f64, u64) {
    let mut out = f();
    let (mut wall, mut cpu) = (f64::INFINITY, f64::INFINITY);
    for _ in 0..runs {
        let (t0, c0) = (Instant::now(), thread_cpu_s());
        out = black_box(f());
        wall = wall.min(t0.elapsed().as_secs_f64());
        cpu = cpu.min(thread_cpu_s() - c0);
    }
    (wall, cpu, out)
}

fn engine_60s() {
    let mut e = Engine::new(&scenario("case2").spec, 1).unwrap_or_else(|e| panic!("{e}"));
    for _ in 0..vcan_sim::cli::samples_for(SECONDS) {
        black_box(e.step_sample());
    }
}

/// CPU time of this thread (s): on a shared, overloaded machine wall time overstates the cost.
fn thread_cpu_s() -> f64 {
    nix::time::clock_gettime(nix::time::ClockId::CLOCK_THREAD_CPUTIME_ID)
        .map_or(0.0, |ts| ts.tv_sec() as f64 + ts.tv_nsec() as f64 * 1e-9)
}

fn bench(c: &mut Criterion) {
    // Headline figures (wall and CPU time of this thread), best of 3 after a warm-up run. On a
    // shared machine the CPU figure is the meaningful one; wall time includes waiting for a core.
    for name in ["case2", "case2-faults"] {
        for (sink, file) in [("in-memory", false), ("file", true)] {
            let (el, cpu, bytes) = best_of(3, || {
                if file {
                    log_60s_file(name)
                } else {
                    log_60s(name) as u64
                }
            });
            println!(
                "vcan-sim: 60 s of {name} (3-link, all sensor models) into a {bytes}-byte {sink} candump log: wall {el:.3} s = {:.1}× real time, CPU {cpu:.3} s = {:.1}× real time (requirement ≥ 60×)",
                SECONDS / el,
                SECONDS / cpu
            );
        }
    }
    let (el_e, cpu_e, _) = best_of(3, || {
        engine_60s();
        0
    });
    println!("vcan-sim: engine only (plant + sensors, no frames): wall {el_e:.3} s = {:.1}×, CPU {cpu_e:.3} s = {:.1}× real time", SECONDS / el_e, SECONDS / cpu_e);
    let mut g = c.benchmark_group("sim");
    g.sample_size(10)
        .measurement_time(Duration::from_secs(8))
        .warm_up_time(Duration::from_secs(1));
    g.bench_function("case2_60s_to_log", |b| {
        b.iter(|| black_box(log_60s("case2")))
    });
    g.bench_function("case2_faults_60s_to_log", |b| {
        b.iter(|| black_box(log_60s("case2-faults")))
    });
    g.bench_function("engine_60s", |b| b.iter(engine_60s));
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
