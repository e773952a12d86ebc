//! Per-sample cost of the causal Butterworth filter (`SosFilter::step`) and of offline
//! `sosfiltfilt`. Run: `cargo bench --bench filter -- --quick`.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion, Throughput};
use hodo_estimation::filter::{sosfiltfilt, SosCoeffs, SosFilter};
use std::hint::black_box;

fn bench_step(c: &mut Criterion) {
    let mut g = c.benchmark_group("sosfilter_step");
    g.throughput(Throughput::Elements(1));
    for order in [2usize, 5, 8, 16] {
        let coeffs = match SosCoeffs::butterworth_lowpass(order, 50.0, 1000.0) {
            Ok(c) => c,
            Err(e) => panic!("design: {e}"),
        };
        let mut f = SosFilter::new(coeffs);
        let mut x = 0.0_f64;
        g.bench_with_input(BenchmarkId::from_parameter(order), &order, |b, _| {
            b.iter(|| {
                x += 0.001;
                black_box(f.step(black_box(x)))
            })
        });
    }
    g.finish();
}

fn bench_filtfilt(c: &mut Criterion) {
    let coeffs = match SosCoeffs::butterworth_lowpass(5, 50.0, 1000.0) {
        Ok(c) => c,
        Err(e) => panic!("design: {e}"),
    };
    let x: Vec<f64> = (0..10_000).map(|i| (i as f64 * 0.01).sin()).collect();
    let mut g = c.benchmark_group("sosfiltfilt");
    g.throughput(Throughput::Elements(x.len() as u64));
    g.bench_function("order5_10k_samples", |b| {
        b.iter(|| black_box(sosfiltfilt(&coeffs, black_box(&x))))
    });
    g.finish();
}

fn bench_design(c: &mut Criterion) {
    c.bench_function("butterworth_lowpass_design_order5", |b| {
        b.iter(|| black_box(SosCoeffs::butterworth_lowpass(black_box(5), 50.0, 1000.0)))
    });
}

criterion_group!(benches, bench_step, bench_filtfilt, bench_design);
criterion_main!(benches);
