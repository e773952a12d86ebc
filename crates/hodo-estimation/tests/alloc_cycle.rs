//! Proves that `EstimatorState::step` performs zero heap allocations per cycle, over many
//! cycles with valid and invalid inputs (error flags, missing frames, NaN/∞ volts, out-of-range
//! counts, encoder glitches), with the counting `#[global_allocator]` of `hodo_testkit::alloc`.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use hodo_estimation::estimator::{EstimatorConfig, EstimatorParams, EstimatorState};
use hodo_estimation::sensors::VelocityFilter;
use hodo_estimation::sensors::{AccelSample, CycleInput, EncoderSample, JointInput};

#[global_allocator]
static A: hodo_testkit::alloc::Counting = hodo_testkit::alloc::Counting;
use hodo_testkit::alloc as counting_alloc;

fn inputs(p: &EstimatorParams, k: usize) -> CycleInput {
    let t = k as f64 * 1e-3;
    let mut input = CycleInput::default();
    for i in 0..p.joints {
        let jp = &p.joint[i];
        let q = 0.3 * (6.0 * t + i as f64).sin();
        let tau = 2.0 * (3.0 * t).cos();
        let link = Some(EncoderSample {
            count: jp.link_encoder.count_for_angle(q),
            error: false,
        });
        let motor = Some(EncoderSample {
            count: jp
                .motor_encoder
                .count_for_angle(q + tau / jp.stiffness_nm_per_rad),
            error: false,
        });
        let accel = Some(AccelSample {
            volts: [0.1 * (20.0 * t).sin(), 0.5, 0.0],
            overload: false,
            fault: false,
        });
        let mut j = JointInput { motor, link, accel };
        // Sprinkle every kind of bad input.
        match (k / 37 + i) % 11 {
            1 => j.link = j.link.map(|e| EncoderSample { error: true, ..e }),
            2 => j.motor = None,
            3 => {
                j.accel = Some(AccelSample {
                    volts: [f64::NAN, 0.0, 0.0],
                    overload: false,
                    fault: false,
                })
            }
            4 => {
                j.accel = Some(AccelSample {
                    volts: [f64::INFINITY, 0.0, 0.0],
                    overload: false,
                    fault: false,
                })
            }
            5 => {
                j.link = Some(EncoderSample {
                    count: u32::MAX,
                    error: false,
                })
            }
            6 => {
                j.accel = j.accel.map(|a| AccelSample {
                    overload: true,
                    ..a
                })
            }
            7 if k % 5 == 0 => {
                j.link = Some(EncoderSample {
                    count: (jp.link_encoder.count_for_angle(q) + 50_000) % 262_144,
                    error: false,
                })
            }
            _ => {}
        }
        input.joints[i] = j;
    }
    input
}

fn count_allocs(p: &EstimatorParams, cycles: usize) -> (usize, f64) {
    let mut st = EstimatorState::new(p);
    let precomputed: Vec<CycleInput> = (0..cycles).map(|k| inputs(p, k)).collect();
    let mut acc = 0.0;
    let ((), n) = counting_alloc::armed(|| {
        for input in &precomputed {
            let out = st.step(p, input);
            acc += out.joints[0].hodo + out.gm_force_n[0];
        }
    });
    (n, acc)
}

#[test]
fn step_never_allocates() {
    // The counter works: a Vec allocates.
    let (v, n) = counting_alloc::armed(|| std::hint::black_box(vec![1u8; 16]));
    assert!(n > 0 && v.len() == 16);
    let rehab = EstimatorParams::rehab_default();
    let mut cfg = EstimatorConfig::rehab_default();
    cfg.velocity.filter = VelocityFilter::Butterworth2 { cutoff_hz: 150.0 };
    cfg.accelerometer.gravity_compensation = true;
    let variant = EstimatorParams::from_config(&cfg).unwrap();
    let single = EstimatorParams::single_joint_sec4();
    for (name, p) in [
        ("rehab", &rehab),
        ("butterworth velocity + gravity compensation", &variant),
        ("single joint", &single),
    ] {
        let (n, acc) = count_allocs(p, 20_000);
        println!("{name}: {n} allocations in 20000 cycles (checksum {acc:.3})");
        assert_eq!(n, 0, "{name}: step allocated");
        assert!(acc.is_finite());
    }
}
