//! In-process flood: the gateway core (through `hodo_core::drive::feed_frame`,
//! as live and replay feed it) under 10 times the nominal frame rate, half of it garbage.
//!
//! Traffic per 1 ms sample: 90 frames, 10 × the robot's 9 sensor frames.
//! - 45 well-formed: the 9 sensor frames of `vcan-sim`'s `case2` sample (the real estimator
//!   runs on them), and 36 frames of other nodes (ids 0x600.. without a role in the config).
//! - 45 garbage, 9 of each kind: unknown ids with random payloads, sensor ids with wrong lengths
//!   (and remote frames), duplicates of the sample's frames, stale counters (a sensor frame of
//!   the sample 5 ms earlier), SocketCAN error frames.
//!
//! Checked:
//! - every frame is counted in exactly one class (`FrameStats::total` = frames fed, and each
//!   class at least the garbage of its kind);
//! - memory stays flat: RSS (`/proc/self/statm`) sampled every 5 s of simulated time; growth
//!   after the warm-up (the first 60 s) under 1 MB;
//! - after the flood, with the 9 clean frames per sample only, every joint's HODO estimate is
//!   valid again within 10 cycles. So that this is a recovery and not a no-op, the flood's
//!   last 50 samples lose every well-formed frame of joint 2's link encoder (the genuine one,
//!   its duplicates and stale copies): the estimates that need all encoders are invalid when
//!   the flood ends (asserted).
//!
//! Length: 10 minutes of simulated time, warm-up 60 s, when `HODO_FULL_LENGTH=1`
//! (`scripts/test-all` runs `HODO_FULL_LENGTH=1 cargo test --workspace --test flood` in the
//! test build it has just made); otherwise (the workspace test run) 20 s of simulated time with
//! the same checks, warm-up 5 s.
#![allow(clippy::expect_used, clippy::unwrap_used, clippy::panic)]

use hodo_testkit::gateway as testkit;

use hodo_can::frame::{CanId, Frame, TimedFrame, Timestamp};
use hodo_core::drive::{feed_frame, flush_cycles};
use hodo_core::Gateway;
use hodo_gateway::config::load_validated;
use rand::{RngExt, SeedableRng};
use vcan_sim::{Scenario, SimOptions, Simulator};

/// Simulated flood length and warm-up (s).
fn flood_and_warmup_s() -> (u64, u64) {
    if testkit::full_length() {
        (600, 60)
    } else {
        (20, 5)
    }
}
/// Clean samples after the flood.
const AFTER: u64 = 200;
/// Last samples of the flood without joint 2's link encoder.
const BLACKOUT: u64 = 50;
/// Allowed RSS growth after warm-up: under 1 MB.
const MAX_GROWTH_KB: i64 = 1024;

/// Resident set size of this process (kB).
fn rss_kb() -> i64 {
    let statm = std::fs::read_to_string("/proc/self/statm").expect("statm");
    let pages: i64 = statm
        .split_whitespace()
        .nth(1)
        .and_then(|v| v.parse().ok())
        .expect("resident pages");
    pages * 4 // 4 kB pages (x86_64, aarch64 default)
}

#[test]
fn flood_every_frame_counted_memory_flat_estimates_recover() {
    let v = load_validated(None).expect("the embedded default config validates");
    let mut gw = Gateway::new(&v.params);
    let sc = Scenario::builtin("case2").expect("case2");
    let opts = SimOptions {
        sensor_iface: v.sensors_iface,
        gateway_iface: v.gateway_iface,
        ..SimOptions::default()
    };
    let mut sim = Simulator::with_options(&sc, 7, opts).expect("sim");
    let gwdb = testkit::gateway_db();
    let est: Vec<_> = (1..=3)
        .map(|j| {
            let m = gwdb
                .message_by_name(&format!("Joint{j}_Estimates"))
                .unwrap()
                .clone();
            let s = m.signal("HodoValid").unwrap();
            (m, s)
        })
        .collect();
    let iface = v.sensors_iface;
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(13);
    let (mut frames, mut flood): (Vec<TimedFrame>, Vec<TimedFrame>) =
        (Vec::with_capacity(64), Vec::with_capacity(128));
    // The sensor frames of the last 8 samples (for stale counters).
    let mut history: std::collections::VecDeque<Vec<TimedFrame>> =
        std::collections::VecDeque::with_capacity(8);
    let mut fed = 0u64;
    let mut garbage = [0u64; 5];
    let link2 = v
        .sensors_db
        .message_by_name("Joint2_LinkEncoder")
        .expect("Joint2_LinkEncoder")
        .clone();
    // Well-formed copies of link2 removed by the blackout (genuine, duplicate or stale), and
    // each joint's last HodoValid sent during the flood.
    let (mut blacked_out, mut last_valid) = (0u64, [true; 3]);
    let mut outputs = 0u64;
    // Joint estimates sent with HodoValid = 0 during the flood.
    let mut invalid_during = 0u64;
    let (mut rss_warm, mut rss_max, mut samples_rss) = (0i64, 0i64, Vec::new());
    let (flood_s, warmup_s) = flood_and_warmup_s();
    let samples = flood_s * 1000;
    let started = std::time::Instant::now();
    for k in 0..samples {
        frames.clear();
        sim.step(&mut frames);
        frames.sort_by_key(|f| f.time);
        let t0 = frames.first().map_or(0, |f| f.time.as_nanos());
        flood.clear();
        flood.extend_from_slice(&frames);
        let at = |dt_us: u64| Timestamp::from_nanos(t0 + dt_us * 1_000);
        for i in 0..36u64 {
            let id = CanId::Standard(0x600 + (i as u16));
            flood.push(TimedFrame {
                time: at(10 + i * 20),
                iface,
                frame: Frame::classic(id, &[i as u8; 8]).unwrap(),
            });
        }
        for i in 0..9u64 {
            let t = at(5 + i * 100);
            // Unknown id, random payload.
            let len = rng.random_range(0..=8usize);
            let data: [u8; 8] = rng.random();
            flood.push(TimedFrame {
                time: t,
                iface,
                frame: Frame::classic(
                    CanId::Standard(0x700 + rng.random_range(0..0xFF)),
                    &data[..len],
                )
                .unwrap(),
            });
            // A sensor id with a wrong length (every third a remote frame).
            let real = frames[(i as usize) % frames.len()];
            let wrong = if i % 3 == 0 {
                Frame::remote(real.frame.id(), 4).unwrap()
            } else {
                let n = real.frame.data().len();
                let bad = if n > 1 { n - 1 } else { n + 1 };
                Frame::classic(real.frame.id(), &[0xAA; 8][..bad.min(8)]).unwrap()
            };
            flood.push(TimedFrame {
                time: t,
                iface,
                frame: wrong,
            });
            // A duplicate of the sample's frame.
            flood.push(TimedFrame {
                time: Timestamp::from_nanos(real.time.as_nanos() + 50_000),
                ..real
            });
            // A stale counter: the same sensor's frame of 5 samples ago, sent again now.
            let stale = history
                .front()
                .and_then(|h| h.get((i as usize) % h.len().max(1)))
                .copied()
                .unwrap_or(real);
            flood.push(TimedFrame {
                time: Timestamp::from_nanos(t.as_nanos() + 1_000),
                ..stale
            });
            flood.push(TimedFrame {
                time: t,
                iface,
                frame: Frame::error(0x04, &[0, 0x10, 0, 0, 0, 0, 0, 0]).unwrap(),
            });
            for g in &mut garbage {
                *g += 1;
            }
        }
        if history.len() == 5 {
            history.pop_front();
        }
        history.push_back(frames.clone());
        flood.sort_by_key(|f| f.time);
        if k + BLACKOUT >= samples {
            let before = flood.len();
            flood.retain(|f| {
                !(f.frame.id() == link2.id
                    && f.frame.kind() == hodo_can::frame::FrameKind::Data
                    && f.frame.len() == link2.len)
            });
            blacked_out += (before - flood.len()) as u64;
        }
        for f in &flood {
            feed_frame(&mut gw, f, |o| {
                outputs += 1;
                for (j, (m, sig)) in est.iter().enumerate() {
                    if o.frame.id() == m.id {
                        last_valid[j] = m.decode_raw(&o.frame, *sig).unwrap() == Some(1);
                        invalid_during += u64::from(!last_valid[j]);
                    }
                }
            });
        }
        fed += flood.len() as u64;
        if k % 5_000 == 4_999 {
            let r = rss_kb();
            samples_rss.push(r);
            if k + 1 == warmup_s * 1000 {
                rss_warm = r;
            }
            if k + 1 > warmup_s * 1000 {
                rss_max = rss_max.max(r);
            }
        }
    }
    let flood_wall = started.elapsed().as_secs_f64();
    let s = gw.stats().frames;
    // After the flood: clean samples; the first cycle with every joint's HODO valid.
    let cycles_at_end = gw.stats().cycles;
    let mut first_valid: Option<u64> = None;
    let mut cycle_outputs = 0u64;
    for _ in 0..AFTER {
        frames.clear();
        sim.step(&mut frames);
        frames.sort_by_key(|f| f.time);
        let mut valid = [false; 3];
        let mut seen = false;
        for f in &frames {
            feed_frame(&mut gw, f, |o| {
                for (j, (m, sig)) in est.iter().enumerate() {
                    if o.frame.id() == m.id {
                        seen = true;
                        valid[j] = m.decode_raw(&o.frame, *sig).unwrap() == Some(1);
                    }
                }
            });
        }
        if seen {
            cycle_outputs += 1;
            if first_valid.is_none() && valid.iter().all(|&v| v) {
                first_valid = Some(cycle_outputs);
            }
        }
        fed += frames.len() as u64;
    }
    flush_cycles(&mut gw, |_| ());
    let st = gw.stats();
    let total = st.frames.total();
    println!(
        "flood: {flood_s} s simulated in {flood_wall:.1} s wall; {fed} frames in, {total} classified: \
         used {} unknown_id {} wrong_length {} counter_gap {} duplicate {} late {} invalid_value {} error {}; \
         cycles {} (gaps {}, estimator resets {}), {outputs} outputs, {invalid_during} joint estimates invalid during the flood \
         ({blacked_out} frames of Joint2_LinkEncoder removed in its last {BLACKOUT} samples)",
        s.used, s.unknown_id, s.wrong_length, s.counter_gap, s.duplicate, s.late, s.invalid_value,
        s.error_frame, st.cycles, st.cycle_gaps, st.estimator_resets
    );
    println!(
        "flood: RSS after warm-up {rss_warm} kB, max after {rss_max} kB (growth {} kB); samples (kB, every 5 s): {:?}",
        rss_max - rss_warm,
        samples_rss
    );
    println!(
        "flood: after the flood every joint's HODO estimate valid at cycle {first_valid:?} (cycles {} after the flood)",
        st.cycles - cycles_at_end
    );
    assert_eq!(total, fed, "every frame in exactly one class");
    // Each garbage kind ends up in its class (stale and duplicate frames may also be late).
    assert!(s.unknown_id >= garbage[0] + 36 * samples, "{s:?}");
    assert!(s.wrong_length >= garbage[1], "{s:?}");
    assert!(s.error_frame >= garbage[4], "{s:?}");
    assert!(
        s.duplicate + s.late + s.counter_gap + blacked_out >= garbage[2] + garbage[3] + BLACKOUT,
        "{s:?}"
    );
    assert!(
        blacked_out >= BLACKOUT && last_valid.iter().all(|&v| !v),
        "the blackout invalidates the estimates before the flood ends: {last_valid:?}, {blacked_out} frames removed"
    );
    assert!(
        rss_max - rss_warm < MAX_GROWTH_KB,
        "RSS grew by {} kB after warm-up",
        rss_max - rss_warm
    );
    let first = first_valid.expect("estimates valid again after the flood");
    assert!(first <= 10, "valid again only at cycle {first}");
}
