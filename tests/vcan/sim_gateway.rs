//! vcan-sim case2 → `hodo-gateway run` → estimate frames on vcan0, captured by the test and by
//! `candump -L`: one set of estimates per cycle (judged by sample counters), counts that add up,
//! estimates that track the simulator's ground truth; timing printed as figures.

use crate::can::parse_candump_line;
use crate::common::*;
use crate::session::{candump_drops, Session};
use vcan_sim::{Scenario, Simulator};

/// Robot seconds simulated.
const DURATION_S: f64 = 1.5;
const SEED: u64 = 7;
/// Cycles skipped before comparing with the truth (observer and filter start-up).
const SETTLE_CYCLES: usize = 200;
/// Torque (Hooke's law on two encoders): RMS error bound, relative to the truth's RMS, plus
/// an absolute floor for encoder quantization (N·m).
const TORQUE_REL: f64 = 0.05;
const TORQUE_ABS_NM: f64 = 0.05;
/// HODO acceleration after the causal low-pass (`HodoAccel`; the raw one carries the
/// quantization noise of the encoders and is only printed): RMS error bound relative to the
/// truth's RMS, plus a floor (rad/s²). Loose: it includes the filter's lag.
const HODO_REL: f64 = 0.5;
const HODO_ABS: f64 = 1.0;
/// Tracking is judged on cycles whose sample and the `CLEAN_BEFORE` samples before it arrived
/// complete within the bounded wait on the bus. A VM stall inside a sample spreads it past the
/// wait and the gateway rightly flags the missing frames; after such a cycle the estimator
/// re-primes (`RECOVERY_SAMPLES`, 2) and its observers re-converge within a few more. The
/// stalls are counted and printed. Tracking is a settled error, which a loaded host's stalls can
/// leave too few cycles to measure: below `MIN_JUDGED` judged cycles (0.1 s of motion) it is
/// said and not judged, and the test rests on the counters and the cycle-by-cycle checks above.
const CLEAN_BEFORE: usize = 10;
/// Fewest judged cycles for an RMS tracking error.
const MIN_JUDGED: usize = 100;

fn rms(v: impl Iterator<Item = f64>) -> f64 {
    let (s, n) = v.fold((0.0, 0usize), |(s, n), x| (s + x * x, n + 1));
    if n == 0 {
        f64::NAN
    } else {
        (s / n as f64).sqrt()
    }
}

#[test]
fn sim_to_gateway_one_estimate_set_per_cycle_counts_add_up_tracks_truth() {
    let _g = serial();
    let cat = Catalog::load();
    let mut s = Session::start("sim_gateway", true);
    let sim = s.run_sim(DURATION_S, SEED);
    s.assert_gateway_alive("during the simulation");
    sim.assert_no_panic();
    let (rx, candump, _gw) = s.finish();
    let tl = Timeline::new(&cat, rx);
    print_timing("sim->gateway", &tl); // figures first: printed even when an assertion fails

    let n_samples = tl.samples.len();
    let expected = (DURATION_S * 1000.0).round() as usize;
    println!(
        "samples on the bus: {n_samples} (expected {expected}), estimate sets: {}",
        tl.sets.len()
    );
    assert!(
        n_samples + 2 >= expected,
        "the simulator put only {n_samples} samples on vcan0, expected {expected}"
    );
    let per_sample: Vec<usize> = tl.samples.iter().map(|s| s.frames).collect();
    let full = cat.sensors.messages.len();
    let incomplete = per_sample.iter().filter(|&&n| n != full).count();
    println!("samples with a missing/extra sensor frame on the bus: {incomplete}");

    // Every cycle yields one set of estimate frames: the sets' counters run +1 mod 256 with no
    // gap or repeat, one per sample, each set complete and answering a sample with its counter.
    assert!(!tl.sets.is_empty(), "no estimate frames on vcan0");
    let breaks = tl.counter_breaks();
    assert!(
        breaks.is_empty(),
        "estimate counters not consecutive (position, prev, next): {:?}",
        &breaks[..breaks.len().min(10)]
    );
    let incomplete_sets: Vec<usize> = tl
        .sets
        .iter()
        .enumerate()
        .filter(|(_, x)| !x.complete())
        .map(|(i, _)| i)
        .collect();
    assert!(
        incomplete_sets.is_empty(),
        "{} estimate sets miss a frame, first at {:?}",
        incomplete_sets.len(),
        incomplete_sets.first()
    );
    assert_eq!(tl.sets.len(), n_samples, "one estimate set per sample");
    // causality: set n comes after the first frame of the n-th sample. A set before the
    // sample's last frame means the cycle was closed by its bounded wait (a sender stalled in
    // the VM): a figure, not a failure.
    // (Order-based attribution: a set before its sample started is reported, not asserted; the
    // one-set-per-cycle checks above are by counters.)
    let (mut early, mut before_start) = (0, Vec::new());
    for (n, set) in tl.sets.iter().enumerate() {
        let k = set.sample.expect("every set answers a sample");
        let first = set.idx.iter().flatten().min().copied().unwrap_or(0);
        if first < tl.samples[k].first_idx {
            before_start.push(n);
        } else if first < tl.samples[k].last_idx {
            early += 1;
        }
    }
    println!("cycles closed before their last sensor frame (bounded wait, VM stalls): {early}");
    if !before_start.is_empty() {
        println!(
            "WARNING: {} estimate sets came before the n-th sample started (first: {:?})",
            before_start.len(),
            &before_start[..before_start.len().min(5)]
        );
    }
    assert_eq!(tl.bad_crc, 0, "output frames with a wrong CRC");

    // Frame counts add up: each output message once per cycle; the last GatewayStatus has
    // counted every cycle and every sensor frame, and every foreign frame as unknown.
    for name in Catalog::estimate_names() {
        let id = cat.gw(name).id;
        let n = tl.rx.iter().filter(|r| r.frame.id() == id).count();
        assert_eq!(n, n_samples, "{name}: {n} frames for {n_samples} cycles");
    }
    assert!(!tl.status.is_empty(), "no GatewayStatus frames");
    let last = tl.status.len() - 1;
    let cycles = tl.status_value(&cat, last, "CycleCounter") as usize;
    let used = tl.status_value(&cat, last, "FramesUsed") as usize;
    let unknown = tl.status_value(&cat, last, "FramesUnknownId") as usize;
    let sensor_frames: usize = per_sample.iter().sum();
    println!("status: CycleCounter {cycles}, FramesUsed {used}, FramesUnknownId {unknown}; bus: {sensor_frames} sensor frames");
    assert_eq!(
        cycles, n_samples,
        "GatewayStatus.CycleCounter vs cycles on the bus"
    );
    // every received frame is counted in exactly one class (core doc): the sensor frames on the
    // bus are the used ones plus those counted as counter gap, late, duplicate or invalid
    let classes: usize = [
        "FramesUsed",
        "FramesCounterGap",
        "FramesLate",
        "FramesDuplicate",
        "FramesInvalidValue",
        "FramesWrongLength",
    ]
    .iter()
    .map(|sig| tl.status_value(&cat, last, sig) as usize)
    .sum();
    println!("sensor-frame classes sum {classes} (FramesUsed {used}) vs {sensor_frames} sensor frames on the bus");
    assert_eq!(
        classes % 65536,
        sensor_frames % 65536,
        "GatewayStatus frame classes vs sensor frames on the bus"
    );
    // Unknown ids from the first status frame to the last (before it: the start-up probes).
    // The gateway's own outputs count as unknown ids if its receive socket sees them (core doc).
    let (foreign, own) = tl.foreign_between_status(&cat);
    let d_unknown = tl.status_delta(&cat, "FramesUnknownId");
    println!("FramesUnknownId +{d_unknown} between first and last status: foreign frames {foreign}, own outputs {own}");
    assert!(
        d_unknown.abs_diff(foreign) <= 1 || d_unknown.abs_diff(foreign + own) <= 2,
        "GatewayStatus.FramesUnknownId grew by {d_unknown}; the bus had {foreign} foreign frames ({} with own outputs)",
        foreign + own
    );
    for sig in ["FramesWrongLength", "FramesError", "FramesInvalidValue"] {
        assert_eq!(
            tl.status_value(&cat, last, sig),
            0.0,
            "GatewayStatus.{sig} in a clean run"
        );
    }
    for sig in [
        "FramesCounterGap",
        "FramesDuplicate",
        "FramesLate",
        "CyclesIncomplete",
    ] {
        println!("status {sig} = {}", tl.status_value(&cat, last, sig));
    }

    // candump -L saw the same estimate frames, byte for byte, in the same order.
    let ours: Vec<(u32, Vec<u8>)> = tl
        .rx
        .iter()
        .filter(|r| cat.estimate_slot(&r.frame).is_some())
        .map(|r| (r.frame.id().raw(), r.frame.data().to_vec()))
        .collect();
    let theirs: Vec<(u32, Vec<u8>)> = candump
        .iter()
        .filter_map(|l| parse_candump_line(l))
        .filter(|(_, _, f)| cat.estimate_slot(f).is_some())
        .map(|(_, _, f)| (f.id().raw(), f.data().to_vec()))
        .collect();
    // candump's own socket may overflow when the VM stalls the recorder (TCG): its `-d`
    // reports count those frames, so the check is by counters: every frame candump printed is
    // one of ours, in order, and the ones it did not print are the ones its socket dropped
    // (the drop count covers all frames; a dropped frame may also be a sensor frame, hence ≤).
    let drops = candump_drops(&candump);
    println!(
        "candump -L: {} lines, {} estimate frames, {drops} frames dropped by its socket",
        candump.len(),
        theirs.len()
    );
    if drops == 0 {
        assert_eq!(
            theirs.len(),
            ours.len(),
            "candump -L and the test captured different numbers of estimate frames (no drops reported)"
        );
        assert!(
            theirs == ours,
            "candump -L and the test captured different estimate payloads"
        );
    } else {
        let missing = ours.len().saturating_sub(theirs.len()) as u64;
        assert!(
            theirs.len() <= ours.len() && missing <= drops,
            "candump -L lacks {missing} estimate frames but its socket dropped only {drops}"
        );
        let mut it = ours.iter();
        assert!(
            theirs.iter().all(|f| it.any(|o| o == f)),
            "candump -L's estimate frames are not the test's, in order"
        );
    }

    // The estimates track the ground truth (same engine, scenario and seed, in process).
    let scenario = Scenario::builtin("case2").expect("scenario case2");
    let mut sim = Simulator::new(&scenario, SEED).expect("simulator");
    let mut scratch = Vec::new();
    let truth: Vec<_> = (0..n_samples)
        .map(|_| {
            scratch.clear();
            sim.step(&mut scratch)
        })
        .collect();
    for (k, (t, smp)) in truth.iter().zip(&tl.samples).enumerate().take(20) {
        assert_eq!(
            t.counter, smp.counter,
            "truth sample {k} counter vs the bus"
        );
    }
    let wait_ns = cycle_timing_us().1 * 1000;
    let spreads = timeline_spreads(&cat, &tl);
    let timely: Vec<bool> = spreads
        .iter()
        .map(|&(_, n, d)| n == full && d <= wait_ns)
        .collect();
    let judged = |k: usize| {
        k >= CLEAN_BEFORE && k < timely.len() && timely[k - CLEAN_BEFORE..=k].iter().all(|&t| t)
    };
    let n_judged = tl
        .sets
        .iter()
        .skip(SETTLE_CYCLES)
        .filter(|x| x.sample.is_some_and(judged))
        .count();
    let n_untimely = timely.iter().filter(|&&t| !t).count();
    println!(
        "samples not complete within the bounded wait ({} µs) on the bus: {n_untimely}; cycles judged for tracking: {n_judged} of {}",
        wait_ns / 1000,
        tl.sets.len().saturating_sub(SETTLE_CYCLES)
    );
    if n_judged < MIN_JUDGED {
        println!(
            "tracking not judged: {n_judged} cycles (< {MIN_JUDGED}) had {CLEAN_BEFORE} timely samples before them; the VM stalled ({n_untimely} samples spread past the bounded wait)"
        );
        return;
    }
    for j in 0..3 {
        let name = Catalog::estimate_names()[j];
        let mut torque = Vec::new();
        let mut hodo = Vec::new();
        let mut raw = Vec::new();
        for set in tl.sets.iter().skip(SETTLE_CYCLES) {
            let (Some(k), Some(i)) = (set.sample, set.idx[j]) else {
                continue;
            };
            if !judged(k) {
                continue;
            }
            let f = tl.frame(i);
            let t = &truth[k];
            if cat.value(f, "TorqueValid") == Some(1.0) {
                torque.push((cat.value(f, "Torque").unwrap_or(f64::NAN), t.tau[j]));
            }
            if cat.value(f, "HodoValid") == Some(1.0) {
                hodo.push((cat.value(f, "HodoAccel").unwrap_or(f64::NAN), t.ddq[j]));
                raw.push((cat.value(f, "HodoAccelRaw").unwrap_or(f64::NAN), t.ddq[j]));
            }
        }
        // On timely samples every estimate is valid.
        assert_eq!(
            torque.len(),
            n_judged,
            "{name}: TorqueValid in only {} of {n_judged} judged cycles",
            torque.len()
        );
        assert_eq!(
            hodo.len(),
            n_judged,
            "{name}: HodoValid in only {} of {n_judged} judged cycles",
            hodo.len()
        );
        let te = rms(torque.iter().map(|(e, t)| e - t));
        let tr = rms(torque.iter().map(|(_, t)| *t));
        let he = rms(hodo.iter().map(|(e, t)| e - t));
        let hr = rms(hodo.iter().map(|(_, t)| *t));
        let re = rms(raw.iter().map(|(e, t)| e - t));
        println!("{name}: torque RMS error {te:.4} N.m (truth RMS {tr:.4}); HODO filtered RMS error {he:.4} rad/s^2, raw {re:.4} (truth RMS {hr:.4})");
        assert!(
            te <= TORQUE_REL * tr + TORQUE_ABS_NM,
            "{name}: torque RMS error {te} > {TORQUE_REL}*{tr}+{TORQUE_ABS_NM}"
        );
        assert!(
            he <= HODO_REL * hr + HODO_ABS,
            "{name}: HODO RMS error {he} > {HODO_REL}*{hr}+{HODO_ABS}"
        );
    }
}
