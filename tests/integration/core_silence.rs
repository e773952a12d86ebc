//! Time that jumps, through the core's one driving rule (`hodo_core::drive`): a silence longer
//! than `cycle.max_silence_ms` ends the session with one stale status and resumes at the new
//! time; time that goes backward is counted; no input causes more than
//! `MAX_OUTPUTS_PER_INPUT` output frames.

use crate::support::default_validated;
use hodo_can::frame::{TimedFrame, Timestamp};
use hodo_core::drive::{feed_frame, flush_cycles, MAX_OUTPUTS_PER_INPUT};
use hodo_core::{Gateway, TimeStep};
use hodo_testkit::gateway as testkit;
use testkit::SensorFrames;

const MS: u64 = 1_000_000;
const T0: u64 = 1_700_000_000_000_000_000;

/// Feed samples `ks` at `t0 + k ms`, returning the outputs per input frame.
fn feed(
    gw: &mut Gateway,
    sf: &SensorFrames,
    ks: std::ops::Range<u64>,
    t0: u64,
    per_input: &mut Vec<Vec<TimedFrame>>,
) {
    for k in ks {
        for f in sf.sample(k, Timestamp(t0 + k * MS), 20_000) {
            let mut outs = Vec::new();
            feed_frame(gw, &f, |o| outs.push(o));
            per_input.push(outs);
        }
    }
}

#[test]
fn a_jump_ends_the_session_with_one_stale_status_then_resumes() {
    let v = default_validated();
    let status_id = v
        .gateway_db
        .message_by_name("GatewayStatus")
        .expect("status")
        .id;
    let sf = crate::support::sensor_frames(&v);
    let mut gw = Gateway::new(&v.params);
    let mut per_input = Vec::new();
    feed(&mut gw, &sf, 0..100, T0, &mut per_input);
    let before = per_input.len();
    // 2.7e9 s: a jump of about a thousand million seconds (status every 10 ms would be 1e11 frames).
    let t1 = 2_700_000_000_000_000_000;
    assert!(matches!(
        gw.time_step(Timestamp(t1)),
        TimeStep::Silence { .. }
    ));
    feed(&mut gw, &sf, 100..200, t1 - 100 * MS, &mut per_input);
    flush_cycles(&mut gw, |o| per_input.last_mut().unwrap().push(o));
    assert_eq!(gw.stats().silences, 1);
    // The first input after the jump: its own outputs plus the session's end, few frames.
    let jump = &per_input[before];
    let statuses: Vec<_> = jump.iter().filter(|o| o.frame.id() == status_id).collect();
    assert_eq!(
        statuses.len(),
        1,
        "one stale status for the dead time: {jump:?}"
    );
    assert_eq!(
        statuses[0].time.0,
        T0 + 99 * MS + (sf.len() as u64 - 1) * 20_000 + 1000 * MS,
        "at the end of the allowed silence after the last input"
    );
    let max = per_input.iter().map(Vec::len).max().unwrap();
    assert!(max < 20, "{max} (bound {MAX_OUTPUTS_PER_INPUT})");
    // Resumed at the new time: statuses every 10 ms again after the jump (100 ms of samples).
    let after: Vec<u64> = per_input[before..]
        .iter()
        .flatten()
        .filter(|o| o.frame.id() == status_id)
        .map(|o| o.time.0)
        .collect();
    assert!((10..=11).contains(&after.len()), "{after:?}");
    assert!(after[1..].iter().all(|&t| t >= t1), "{after:?}");
    assert!(
        after.windows(2).skip(1).all(|w| w[1] - w[0] == 10 * MS),
        "{after:?}"
    );
}

#[test]
fn a_silence_within_the_limit_keeps_the_status_clock() {
    let v = default_validated();
    let status_id = v
        .gateway_db
        .message_by_name("GatewayStatus")
        .expect("status")
        .id;
    let sf = crate::support::sensor_frames(&v);
    let mut gw = Gateway::new(&v.params);
    let mut per_input = Vec::new();
    feed(&mut gw, &sf, 0..50, T0, &mut per_input);
    // 900 ms of silence (< 1000 ms): every status of it is sent, at its own time.
    feed(&mut gw, &sf, 950..960, T0, &mut per_input);
    assert_eq!(gw.stats().silences, 0);
    let n = per_input
        .iter()
        .flatten()
        .filter(|o| o.frame.id() == status_id)
        .count();
    assert_eq!(n, 95, "a status every 10 ms over 960 ms");
}

#[test]
fn backward_time_is_counted_and_causes_no_output_storm() {
    let v = default_validated();
    let sf = crate::support::sensor_frames(&v);
    let mut gw = Gateway::new(&v.params);
    let mut per_input = Vec::new();
    feed(&mut gw, &sf, 0..50, T0, &mut per_input);
    assert!(matches!(
        gw.time_step(Timestamp(T0)),
        TimeStep::Backward { .. }
    ));
    feed(&mut gw, &sf, 50..60, T0 - 500 * MS, &mut per_input);
    assert_eq!(gw.stats().time_backward, 10 * sf.len() as u64);
    assert!(per_input.iter().all(|o| o.len() <= MAX_OUTPUTS_PER_INPUT));
}

#[test]
fn the_worst_case_within_a_session_stays_within_the_bound() {
    // The most status frames one input can cause: a status every 1 ms, 1000 ms of silence allowed.
    let mut c = hodo_gateway::config::GatewayConfig::default();
    c.cycle.status_period_ms = 1;
    c.cycle.max_silence_ms = 1000;
    let v = c.validate("worst.toml").expect("valid");
    let sf = crate::support::sensor_frames(&v);
    let mut gw = Gateway::new(&v.params);
    let mut per_input = Vec::new();
    feed(&mut gw, &sf, 0..10, T0, &mut per_input);
    // Half a sample short of the limit after the last input of sample 9.
    feed(&mut gw, &sf, 1009..1010, T0, &mut per_input);
    assert_eq!(gw.stats().silences, 0);
    let worst = per_input.iter().map(Vec::len).max().unwrap();
    assert!(
        worst > 990 && worst <= MAX_OUTPUTS_PER_INPUT,
        "{worst} (bound {MAX_OUTPUTS_PER_INPUT})"
    );
    // One more sample period and it is a silence: a handful of frames instead.
    let mut gw = Gateway::new(&v.params);
    let mut per_input = Vec::new();
    feed(&mut gw, &sf, 0..10, T0, &mut per_input);
    feed(&mut gw, &sf, 1011..1012, T0, &mut per_input);
    assert_eq!(gw.stats().silences, 1);
    assert!(per_input.iter().map(Vec::len).max().unwrap() < 20);
}
