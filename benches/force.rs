//! Per-cycle cost of the force layer: robust estimator step (3-link force form, 1 kHz defaults;
//! 2-link paper setting), NDOB step, assist plan + command.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use criterion::{criterion_group, criterion_main, Criterion};
use hodo_force::{
    AssistParams, AssistState, AssistTorques, NdobParams, NdobState, RobustInput, RobustParams,
    RobustState,
};
use hodo_model::JointVector;
use std::hint::black_box;

fn bench(c: &mut Criterion) {
    let input = RobustInput {
        q: JointVector::new(-0.9, -0.8, 0.7),
        dq: JointVector::new(0.1, -0.2, 0.3),
        ddq: JointVector::new(1.0, -0.5, 0.2),
    };
    let p3 = RobustParams::rehab_default();
    let mut s3 = RobustState::new(&p3);
    c.bench_function("robust_step_3link", |b| {
        b.iter(|| black_box(s3.step(&p3, black_box(&input), false)))
    });
    let p2 = match RobustParams::paper_2link(1e-4) {
        Ok(p) => p,
        Err(e) => panic!("{e}"),
    };
    let mut s2 = RobustState::new(&p2);
    c.bench_function("robust_step_2link", |b| {
        b.iter(|| black_box(s2.step(&p2, black_box(&input), false)))
    });
    let pn = match NdobParams::paper_2link(1e-4) {
        Ok(p) => p,
        Err(e) => panic!("{e}"),
    };
    let mut sn = NdobState::new(&pn);
    c.bench_function("ndob_step_2link", |b| {
        b.iter(|| black_box(sn.step(&pn, &input.q, &input.dq, &input.ddq)))
    });
    let ap = AssistParams::rehab_default().with_enabled(true);
    let mut sa = AssistState::new();
    let mut k = 0u64;
    let t = AssistTorques {
        valid: true,
        tau_lin_nm: JointVector::new(1.0, 2.0, 3.0),
        control_nm: JointVector::new(0.1, 0.2, 0.3),
        estimate_nm: JointVector::new(0.1, 0.1, 0.1),
    };
    c.bench_function("assist_plan_command", |b| {
        b.iter(|| {
            k += 1;
            let now_ns = k * 1_000_000;
            sa.handle_enable(now_ns, true);
            let plan = sa.plan(&ap, now_ns, true);
            black_box(sa.command(&ap, &plan, black_box(&t)))
        })
    });
}

criterion_group!(benches, bench);
criterion_main!(benches);
