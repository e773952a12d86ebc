//! The per-cycle paths of `hodo_force` (robust estimator, numerical differentiation,
//! aided velocity, NDOB, assist plan/command, operator) do not allocate (counting global allocator) and never
//! panic, on seeded random inputs including NaN, ±∞, huge values and singular configurations.
#![allow(clippy::expect_used, clippy::unwrap_used, clippy::panic)]

use hodo_force::{
    AidedVelocity, AidedVelocityParams, AssistParams, AssistState, EtaForm, NdobParams, NdobState,
    NumDiff, NumDiffParams, RobustInput, RobustParams, RobustState,
};
use hodo_model::{ChainModel, JointVector};
use hodo_testkit::plant::assist_torques;
use rand::{RngExt, SeedableRng};
use vcan_sim::operator::{Operator, OperatorParams};

#[global_allocator]
static A: hodo_testkit::alloc::Counting = hodo_testkit::alloc::Counting;
use counting_alloc::ARMED;
use hodo_testkit::alloc as counting_alloc;

fn wild(rng: &mut rand_chacha::ChaCha8Rng) -> f64 {
    match rng.random_range(0..10u32) {
        0 => f64::NAN,
        1 => f64::INFINITY,
        2 => f64::NEG_INFINITY,
        3 => rng.random_range(-1e300..1e300),
        4 => 0.0,
        _ => rng.random_range(-10.0..10.0),
    }
}

fn vec3(rng: &mut rand_chacha::ChaCha8Rng, tame: bool) -> JointVector {
    let mut v = JointVector::zeros();
    for i in 0..3 {
        v[i] = if tame {
            rng.random_range(-3.0..3.0)
        } else {
            wild(rng)
        };
    }
    v
}

#[test]
fn per_cycle_paths_do_not_allocate_or_panic() {
    let params = [
        RobustParams::rehab_default(),
        RobustParams::paper_2link(1e-4).expect("valid"),
        RobustParams::new(
            ChainModel::rehab_3link(),
            EtaForm::Torque,
            &[100.0, 5.0, 1.0, 0.0, -0.5],
            1e-3,
            1.0,
            5.0,
        )
        .expect("valid"),
    ];
    let ndob = NdobParams::paper_2link(1e-4).expect("valid");
    let nd = NumDiffParams::new(1e-3, 0.002).expect("valid");
    let ap = AssistParams::rehab_default().with_enabled(true);
    let op = OperatorParams::paper(1e-4).expect("valid");
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
    let mut states: Vec<RobustState> = params.iter().map(RobustState::new).collect();
    let mut ns = NdobState::new(&ndob);
    let mut diff = NumDiff::new();
    let mut assist = AssistState::new();
    let mut human = Operator::new();
    let avp = AidedVelocityParams::from_bandwidth(3.0, 1e-3).expect("valid");
    let mut aided = AidedVelocity::new();
    let mut valid_outputs = 0usize;
    counting_alloc::reset();
    ARMED.with(|a| a.set(true));
    for k in 0..20_000u64 {
        let tame = rng.random_range(0..4u32) != 0;
        let q = vec3(&mut rng, tame);
        let dq = vec3(&mut rng, tame);
        let ddq = diff.step(&nd, &dq);
        let ddq = if rng.random_range(0..5u32) == 0 {
            vec3(&mut rng, false)
        } else {
            ddq
        };
        let now_ns = k * 1_000_000;
        if rng.random_range(0..3u32) != 0 {
            assist.handle_enable(now_ns, rng.random_range(0..8u32) != 0);
        }
        let plan = assist.plan(&ap, now_ns, rng.random_range(0..10u32) != 0);
        for (p, s) in params.iter().zip(states.iter_mut()) {
            if plan.restart {
                *s = RobustState::new(p);
            }
            let out = s.step(p, &RobustInput { q, dq, ddq }, plan.hold_estimate());
            if out.valid {
                valid_outputs += 1;
                assert!(out.command_torque_nm.iter().all(|x| x.is_finite()));
            } else {
                assert_eq!(out.command_torque_nm, JointVector::zeros());
            }
            let cmd = assist.command(&ap, &plan, &assist_torques(&out));
            assert!(cmd.torque_nm.iter().all(|x| x.is_finite()));
            assert!(cmd.active || cmd.torque_nm == [0.0; 3]);
        }
        let v = aided.step(
            &avp,
            q[0],
            (rng.random_range(0..4u32) != 0).then_some(ddq[0]),
            dq[0],
        );
        assert!(
            v.is_finite() || !dq[0].is_finite(),
            "aided velocity {v} from q {} a {} dq {}",
            q[0],
            ddq[0],
            dq[0]
        );
        let tau = vec3(&mut rng, tame);
        let o = ns.step(&ndob, &q, &dq, &tau);
        assert!(!o.valid || o.disturbance_nm.iter().all(|x| x.is_finite()));
        let f = human.step(&op, [wild(&mut rng), wild(&mut rng)]);
        assert!(f.force_n.iter().all(|x| x.is_finite() && x.abs() <= 250.0));
    }
    ARMED.with(|a| a.set(false));
    let allocs = counting_alloc::count();
    println!("60000 estimator steps ({valid_outputs} valid), 20000 NDOB/assist/operator steps: {allocs} allocations");
    assert_eq!(allocs, 0);
    assert!(valid_outputs > 10_000);
}
