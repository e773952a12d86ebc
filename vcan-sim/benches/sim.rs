//! Simulating 60 s of the 3-link robot with all sensor models (encoders, piezo accelerometers
//! with vibration, timing jitter, faults) into an in-memory candump log must take ≤ 1 s
//! (≥ 60× real time). Prints the real-time factor.
//!
//! `cargo bench -p vcan-sim --bench sim -- --quick`
use criterion::{criterion_group, criterion_main, Criterion};
use hodo_gateway::sim::engine::Engine;
use hodo_gateway::sim::{Scenario, Simulator};
use std::hint::black_box;
use std::time::{Duration, Instant};

const SECONDS: f64 = 60.0;

fn scenario(name: &str) -> Scenario {
    // case2: human torques, every sensor model (encoder quantization + noise, piezo high-pass,
    // structural vibration, accelerometer noise, bus latency and jitter); case2-faults adds
    // every fault path.
    Scenario::builtin(name).unwrap_or_else(|e| panic!("{e}"))
}

fn log_60s(name: &str) -> usize {
    let mut sim = Simulator::new(&scenario(name), 1).unwrap_or_else(|e| panic!("{e}"));
    let mut log: Vec<u8> = Vec::with_capacity(40 << 20);
    let samples = vcan_sim::samples_for(SECONDS);
    vcan_sim::simulate_offline(&mut sim, samples, Some(&mut log), None).unwrap_or_else(|e| panic!("{e}"));
    log.len()
}

fn engine_60s() {
    let mut e = Engine::new(&scenario("case2").spec, 1).unwrap_or_else(|e| panic!("{e}"));
    for _ in 0..vcan_sim::samples_for(SECONDS) {
        black_box(e.step_sample());
    }
}

/// CPU time of this thread (s): on a shared, overloaded machine wall time overstates the cost.
fn thread_cpu_s() -> f64 {
    let mut ts = libc::timespec { tv_sec: 0, tv_nsec: 0 };
    // SAFETY: ts is a valid, writable timespec.
    unsafe { libc::clock_gettime(libc::CLOCK_THREAD_CPUTIME_ID, &mut ts) };
    ts.tv_sec as f64 + ts.tv_nsec as f64 * 1e-9
}

fn bench(c: &mut Criterion) {
    // One timed run up front for the headline figures (wall and CPU time).
    for name in ["case2", "case2-faults"] {
        let (t0, c0) = (Instant::now(), thread_cpu_s());
        let bytes = log_60s(name);
        let (el, cpu) = (t0.elapsed().as_secs_f64(), thread_cpu_s() - c0);
        println!(
            "vcan-sim: 60 s of {name} (3-link, all sensor models) into a {bytes}-byte candump log: wall {el:.3} s = {:.1}× real time, CPU {cpu:.3} s = {:.1}× real time (requirement ≥ 60×)",
            SECONDS / el,
            SECONDS / cpu
        );
    }
    let (t0, c0) = (Instant::now(), thread_cpu_s());
    engine_60s();
    let (el_e, cpu_e) = (t0.elapsed().as_secs_f64(), thread_cpu_s() - c0);
    println!("vcan-sim: engine only (plant + sensors, no frames): wall {el_e:.3} s = {:.1}×, CPU {cpu_e:.3} s = {:.1}× real time", SECONDS / el_e, SECONDS / cpu_e);
    let mut g = c.benchmark_group("sim");
    g.sample_size(10).measurement_time(Duration::from_secs(8)).warm_up_time(Duration::from_secs(1));
    g.bench_function("case2_60s_to_log", |b| b.iter(|| black_box(log_60s("case2"))));
    g.bench_function("case2_faults_60s_to_log", |b| b.iter(|| black_box(log_60s("case2-faults"))));
    g.bench_function("engine_60s", |b| b.iter(engine_60s));
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
