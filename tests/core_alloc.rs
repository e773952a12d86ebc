//! Zero heap allocations per frame and per cycle in steady state, with the real estimation
//! pipeline, including junk frames of every class. The shared counting global allocator
//! (`hodo_testkit::alloc`) counts the allocations of this test's thread only.

#![allow(clippy::expect_used, clippy::unwrap_used, clippy::panic)]

use hodo_can::frame::{CanId, Frame, TimedFrame, Timestamp};
use hodo_core::drive::feed_frame;
use hodo_core::Gateway;
use hodo_force::VelocitySource;
use hodo_gateway::config::load_validated;
use hodo_gateway::config::{GatewayConfig, ValidatedConfig};
use hodo_testkit::gateway as testkit;
use testkit::SensorFrames;
#[global_allocator]
static A: hodo_testkit::alloc::Counting = hodo_testkit::alloc::Counting;
use hodo_testkit::alloc as counting_alloc;

#[test]
fn steady_state_cycles_do_not_allocate() {
    steady_state_cycles_do_not_allocate_with(
        load_validated(None).expect("the embedded default config validates"),
    );
}

/// The same with the robust estimator on the accelerometer-aided velocity and assist enabled
/// in config (no enable frame: the assist logic runs and inhibits).
#[test]
fn steady_state_cycles_with_aided_velocity_and_assist_do_not_allocate() {
    let mut cfg = GatewayConfig::embedded_default().expect("default");
    cfg.force.robust.velocity = VelocitySource::AccelerometerAided;
    let mut est = hodo_estimation::estimator::EstimatorConfig::rehab_default();
    est.accelerometer.gravity_compensation = true;
    cfg.estimator = Some(est);
    cfg.force.assist.enabled = true;
    cfg.force.assist.allow_on_gravity_robot = true;
    // What the validation accepts for the assist on this robot: the loop model's sources and
    // no amplification while gravity is in its plane (README, assist section).
    cfg.force.robust.acceleration = hodo_force::AccelSource::Numdiff;
    cfg.force.assist.phi = 0.0;
    steady_state_cycles_do_not_allocate_with(cfg.validate("aided.toml").expect("valid"));
}

fn steady_state_cycles_do_not_allocate_with(v: ValidatedConfig) {
    let params = v.params.clone();
    let names = v.roles.joints.iter();
    let names = names.map(|r| [&r.motor_encoder, &r.link_encoder, &r.accelerometer]);
    let sf = SensorFrames::new(&v.sensors_db, names, v.sensors_iface);
    let mut gw = Gateway::new(&params);
    let iface = v.sensors_iface;
    let mut frames: Vec<TimedFrame> = Vec::new();
    for k in 0..1200u64 {
        let t0 = 1_000_000_000 + k * 1_000_000;
        for i in 0..sf.len() {
            // Some frames missing, duplicated, flagged invalid.
            if k % 97 == 5 && i == 3 {
                continue;
            }
            let f = sf.frame_with(
                i,
                k,
                Timestamp(t0 + i as u64 * 20_000),
                k % 89 == 7 && i == 2,
            );
            frames.push(f);
            if k % 53 == 1 {
                frames.push(f);
            }
        }
        // Junk: unknown ids, wrong length, error frames, remote frames.
        let t = Timestamp(t0 + 500_000);
        frames.push(TimedFrame {
            time: t,
            iface,
            frame: Frame::classic(CanId::Standard((k % 0x7FF) as u16), &[k as u8; 8]).unwrap(),
        });
        frames.push(TimedFrame {
            time: t,
            iface,
            frame: Frame::classic(CanId::Standard(0x101), &[1, 2]).unwrap(),
        });
        frames.push(TimedFrame {
            time: t,
            iface,
            frame: Frame::error(0x10, &[0; 8]).unwrap(),
        });
        frames.push(TimedFrame {
            time: t,
            iface,
            frame: Frame::remote(CanId::Standard(0x111), 8).unwrap(),
        });
    }
    let mut out: Vec<TimedFrame> = Vec::with_capacity(frames.len() * 2);
    let warm = frames.len() / 6;
    for f in &frames[..warm] {
        feed_frame(&mut gw, f, |o| out.push(o));
    }
    // The counter works: a Vec allocates.
    let (v, n) = counting_alloc::armed(|| std::hint::black_box(vec![1u8; 16]));
    assert!(n > 0 && v.len() == 16);
    let cycles_before = gw.stats().cycles;
    let ((), n_alloc) = counting_alloc::armed(|| {
        for f in &frames[warm..] {
            feed_frame(&mut gw, f, |o| out.push(o));
        }
    });
    let cycles = gw.stats().cycles - cycles_before;
    println!(
        "{} frames, {cycles} cycles, {} outputs: {n_alloc} allocations",
        frames.len() - warm,
        out.len()
    );
    assert!(cycles > 900, "{cycles}");
    let s = gw.stats().frames;
    assert!(
        s.duplicate > 0
            && s.unknown_id > 0
            && s.wrong_length > 0
            && s.error_frame > 0
            && s.invalid_value > 0
    );
    assert_eq!(
        n_alloc, 0,
        "the per-frame / per-cycle path must not allocate"
    );
}
