//! One full 3-joint estimation cycle (`EstimatorState::step` on the rehab defaults): encoder
//! unwrap and Hooke torque, velocity, M̂/Ĉ/ĝ, GM, SOSML, HODO and the sliding-mode momentum
//! observer, accelerometer conversion and triangular solve, the 5th-order Butterworth on all 12
//! output acceleration channels, and the GM end-effector force. Target: ≤ 2 µs per cycle.
//!
//! Run: `cargo bench --bench cycle -- --quick`.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use criterion::{criterion_group, criterion_main, Criterion};
use hodo_estimation::estimator::{EstimatorParams, EstimatorState};
use hodo_estimation::sensors::{AccelSample, CycleInput, EncoderSample, JointInput};
use std::hint::black_box;

#[path = "support/cpu_time.rs"]
mod cpu_time;
use cpu_time::thread_cpu_s;

fn inputs(p: &EstimatorParams, n: usize) -> Vec<CycleInput> {
    (0..n)
        .map(|k| {
            let t = k as f64 * 1e-3;
            let mut input = CycleInput::default();
            for i in 0..p.joints {
                let jp = &p.joint[i];
                let q = -0.4 + 0.3 * (3.1 * t + i as f64).sin();
                let tau = 3.0 * (2.0 * t).cos();
                input.joints[i] = JointInput {
                    motor: Some(EncoderSample {
                        count: jp
                            .motor_encoder
                            .count_for_angle(q + tau / jp.stiffness_nm_per_rad),
                        error: false,
                    }),
                    link: Some(EncoderSample {
                        count: jp.link_encoder.count_for_angle(q),
                        error: false,
                    }),
                    accel: Some(AccelSample {
                        volts: [0.05 * (20.0 * t).sin(), 0.4, 0.01],
                        overload: false,
                        fault: false,
                    }),
                };
            }
            input
        })
        .collect()
}

fn bench_cycle(c: &mut Criterion) {
    let p = EstimatorParams::rehab_default();
    let data = inputs(&p, 4096);
    let mut st = EstimatorState::new(&p);
    // Warm up past start-up (priming) so the steady per-cycle path is timed.
    for input in &data {
        st.step(&p, input);
    }
    let mut k = 0usize;
    c.bench_function("estimator_cycle_3joint", |b| {
        b.iter(|| {
            let out = st.step(&p, black_box(&data[k & 4095]));
            k = k.wrapping_add(1);
            black_box(out)
        })
    });
}

fn cpu_time_figure(_c: &mut Criterion) {
    let p = EstimatorParams::rehab_default();
    let data = inputs(&p, 4096);
    let mut st = EstimatorState::new(&p);
    for input in &data {
        st.step(&p, input);
    }
    let cycles = 200_000;
    let t0 = thread_cpu_s();
    for k in 0..cycles {
        black_box(st.step(&p, black_box(&data[k & 4095])));
    }
    let dt = thread_cpu_s() - t0;
    println!(
        "estimator_cycle_3joint: {:.3} µs CPU time per cycle over {cycles} cycles (target ≤ 2 µs)",
        dt / cycles as f64 * 1e6
    );
}

criterion_group!(benches, bench_cycle, cpu_time_figure);
criterion_main!(benches);
