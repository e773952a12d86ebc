//! The live driver over the in-process bus produces byte-identical output to the replay of the
//! same frames; interface down/up is reported in the status; a junk flood is absorbed with
//! every frame counted. Frames come from the simulator's `case2-faults` (missing, duplicated,
//! late frames) so the paths are exercised off the happy path too.

use crate::support::default_validated;
use hodo_bus::mem::{mem_bus, MemPeer};
use hodo_bus::BusEvent;
use hodo_can::candump::{parse_line, write_line};
use hodo_can::frame::{CanId, Frame, TimedFrame};
use hodo_core::{Gateway, GatewayParams};
use hodo_gateway::runtime::live::{self, Control, EndReason, LiveOptions};
use hodo_gateway::runtime::replay::{replay, ReplayOptions};
use vcan_sim::{Scenario, Simulator};

fn sim_log(scenario: &str, samples: usize, seed: u64) -> String {
    let sc = Scenario::builtin(scenario).expect("scenario");
    let mut sim = Simulator::new(&sc, seed).expect("sim");
    String::from_utf8(crate::support::candump_log(&mut sim, samples)).expect("utf8")
}

fn parse_log(text: &str) -> Vec<TimedFrame> {
    text.lines()
        .enumerate()
        .filter_map(|(i, l)| parse_line(l, i as u64 + 1).expect("valid line"))
        .collect()
}

fn replay_bytes(params: &GatewayParams, log: &str) -> (Vec<u8>, hodo_core::GatewayStats) {
    let mut gw = Gateway::new(params);
    let mut out = Vec::new();
    replay(
        &mut gw,
        log.as_bytes(),
        "mem.log",
        &mut out,
        ReplayOptions::default(),
        |_| {},
    )
    .expect("replay");
    (out, *gw.stats())
}

/// Run the live loop over the in-memory bus while `script` drives its peer (frames, events,
/// bus time); the script ends by closing the bus (`peer.close()`), which ends the loop (it
/// then flushes the open cycles). Returns what the gateway wrote, its counters and summary.
fn live_with<F>(
    params: &GatewayParams,
    script: impl FnOnce(MemPeer) -> F,
) -> (Vec<TimedFrame>, hodo_core::GatewayStats, live::LiveSummary)
where
    F: std::future::Future<Output = tokio::sync::mpsc::UnboundedReceiver<TimedFrame>>
        + Send
        + 'static,
{
    let rt = tokio::runtime::Builder::new_current_thread()
        .enable_time()
        .build()
        .expect("runtime");
    rt.block_on(async move {
        let (mut bus, peer) = mem_bus(256);
        let (_ctl_tx, mut ctl_rx) = tokio::sync::mpsc::channel::<Control>(4);
        let mut gw = Gateway::new(params);
        let sender = tokio::spawn(script(peer));
        let opts = LiveOptions {
            stats_interval: None,
            ..LiveOptions::default()
        };
        let summary = live::run(&mut gw, &mut bus, &opts, &mut ctl_rx).await;
        let mut rx = sender.await.expect("sender");
        drop(bus);
        let mut got = Vec::new();
        while let Some(f) = rx.recv().await {
            got.push(f);
        }
        (got, *gw.stats(), summary)
    })
}

/// Drive the live loop over the in-memory bus; `inject` may add events between frames.
fn live_frames(
    params: &GatewayParams,
    frames: Vec<TimedFrame>,
    inject: impl Fn(usize) -> Option<BusEvent> + Send + 'static,
) -> (Vec<TimedFrame>, hodo_core::GatewayStats, live::LiveSummary) {
    live_with(params, |peer| async move {
        for (i, f) in frames.into_iter().enumerate() {
            if let Some(ev) = inject(i) {
                peer.event(ev).await;
            }
            peer.send(f).await;
            if i % 64 == 0 {
                tokio::task::yield_now().await;
            }
        }
        peer.close()
    })
}

#[test]
fn live_over_in_process_bus_equals_replay_byte_for_byte() {
    let v = default_validated();
    let params = v.params.clone();
    let log = sim_log("case2-faults", 1500, 7);
    let frames = parse_log(&log);
    let (replayed, rs) = replay_bytes(&params, &log);
    let (live_out, ls, summary) = live_frames(&params, frames.clone(), |_| None);
    assert_eq!(summary.ended, EndReason::BusClosed);
    let mut live_bytes = Vec::new();
    for f in &live_out {
        write_line(&mut live_bytes, f).expect("write");
    }
    assert_eq!(rs, ls, "same counters");
    assert_eq!(summary.read_after_deadline, 0);
    assert!(rs.cycles > 1400, "{rs}");
    assert_eq!(rs.frames.total(), frames.len() as u64);
    assert!(!replayed.is_empty());
    assert_eq!(replayed.len(), live_bytes.len());
    assert!(replayed == live_bytes, "live output differs from replay");
    println!(
        "{} input frames, {} output bytes identical; {rs}",
        frames.len(),
        replayed.len()
    );
}

#[test]
fn interface_down_is_reported_and_cleared() {
    let v = default_validated();
    let params = v.params.clone();
    let log = sim_log("case2", 120, 3);
    let frames = parse_log(&log);
    let n = frames.len();
    let iface = v.sensors_iface;
    let (out, _, summary) = live_frames(&params, frames, move |i| {
        if i == n / 4 {
            Some(BusEvent::Down(iface))
        } else if i == n / 2 {
            Some(BusEvent::Up(iface))
        } else {
            None
        }
    });
    assert_eq!(summary.down_events, 1);
    let m = v
        .gateway_db
        .message_by_name("GatewayStatus")
        .expect("status");
    let sig = m.signal("FaultInterfaceDown").expect("sig");
    let bits: Vec<f64> = out
        .iter()
        .filter(|o| o.frame.id() == m.id)
        .map(|o| m.decode_signal(&o.frame, sig).unwrap().unwrap())
        .collect();
    // the status frames due while down are refused by the bus (lost, as on SocketCAN)
    assert!(bits.len() >= 6, "{bits:?}");
    assert_eq!(bits[0], 0.0);
    assert!(bits.contains(&1.0), "{bits:?}");
    assert_eq!(
        *bits.last().unwrap(),
        0.0,
        "cleared after the interface returned: {bits:?}"
    );
}

#[test]
fn junk_flood_is_absorbed_and_counted() {
    let v = default_validated();
    let params = v.params.clone();
    let log = sim_log("case2", 300, 5);
    let good = parse_log(&log);
    // 20 junk frames per sensor frame: unknown ids, wrong lengths, error frames.
    let mut frames = Vec::new();
    for (i, f) in good.iter().enumerate() {
        for j in 0..20u32 {
            let id = CanId::Standard(0x400 + ((i as u32 * 20 + j) % 0x300) as u16);
            let frame = match j % 4 {
                0 => Frame::error(0x20, &[0; 8]).unwrap(),
                1 => Frame::classic(f.frame.id(), &[0xAA; 3]).unwrap(),
                _ => Frame::classic(id, &[j as u8; 8]).unwrap(),
            };
            frames.push(TimedFrame {
                time: f.time,
                iface: f.iface,
                frame,
            });
        }
        frames.push(*f);
    }
    let total = frames.len() as u64;
    let (out, stats, _) = live_frames(&params, frames, |_| None);
    let s = stats.frames;
    assert_eq!(s.total(), total);
    assert_eq!(s.error_frame, good.len() as u64 * 5);
    assert_eq!(s.wrong_length, good.len() as u64 * 5);
    assert_eq!(
        stats.cycles_incomplete, 0,
        "junk never displaces good frames"
    );
    assert!(stats.cycles >= 299, "{stats}");
    assert_eq!(out.len() as u64, stats.frames_out);
}

/// The status frames the core emits while the interface is down cannot be sent (the bus refuses
/// them), so the fault must still be in the first status frame after the interface returns
/// (the VM test `iface` checks the same on vcan0): the lost frames must not clear the window's
/// latched fault. The gateway also resumes one set per cycle after up.
#[test]
fn interface_down_flag_reaches_the_bus_after_up_and_cycles_resume() {
    let v = default_validated();
    let params = v.params.clone();
    let frames = parse_log(&sim_log("case2", 300, 3));
    let iface = v.sensors_iface;
    let period_ns = 1_000_000u64;
    let t0 = frames[0].time.as_nanos();
    // samples 0..100 before, then 200 ms silent and down (200 status periods of 10 ms
    // have passed when it returns), then the rest
    let (before, after): (Vec<_>, Vec<_>) = frames
        .into_iter()
        .partition(|f| f.time.as_nanos() < t0 + 100 * period_ns);
    let down_at = t0 + 100 * period_ns;
    let up_at = down_at + 200 * period_ns;
    let after: Vec<TimedFrame> = after
        .into_iter()
        .map(|mut f| {
            f.time = hodo_can::frame::Timestamp::from_nanos(f.time.as_nanos() + 200 * period_ns);
            f
        })
        .collect();
    let (out, _, summary) = live_with(&params, |peer| async move {
        for f in before {
            peer.send(f).await;
            tokio::task::yield_now().await;
        }
        peer.event(BusEvent::Down(iface)).await;
        // time passes on the silent, down bus; the gateway handles its status deadlines
        for k in 1..=200u64 {
            peer.advance_to(hodo_can::frame::Timestamp::from_nanos(
                down_at + k * period_ns,
            ));
            tokio::time::sleep(std::time::Duration::from_millis(1)).await;
        }
        peer.advance_to(hodo_can::frame::Timestamp::from_nanos(up_at));
        tokio::time::sleep(std::time::Duration::from_millis(20)).await;
        peer.event(BusEvent::Up(iface)).await;
        for f in after {
            peer.send(f).await;
            tokio::task::yield_now().await;
        }
        peer.close()
    });
    assert_eq!(summary.down_events, 1);
    let m = v
        .gateway_db
        .message_by_name("GatewayStatus")
        .expect("status");
    let sig = m.signal("FaultInterfaceDown").expect("sig");
    let status: Vec<(u64, f64)> = out
        .iter()
        .filter(|o| o.frame.id() == m.id)
        .map(|o| {
            (
                o.time.as_nanos(),
                m.decode_signal(&o.frame, sig).unwrap().unwrap(),
            )
        })
        .collect();
    // status frames were emitted (and refused) while down: none on the bus from that window
    assert!(
        summary.send_errors >= 15,
        "status frames while down were not refused: {} send errors",
        summary.send_errors
    );
    assert!(
        status.iter().all(|&(t, _)| t <= down_at || t >= up_at),
        "a status frame got out while down"
    );
    let first_after = status
        .iter()
        .find(|&&(t, _)| t >= up_at)
        .expect("a status frame after up");
    assert_eq!(
        first_after.1, 1.0,
        "the first status frame after the interface returned does not report it: {status:?}"
    );
    assert!(
        status
            .iter()
            .filter(|&&(t, _)| t < down_at)
            .all(|&(_, b)| b == 0.0),
        "fault before the interface went down"
    );
    assert_eq!(
        status.last().expect("status").1,
        0.0,
        "fault not cleared after the interface returned"
    );
    // cycles resume: an estimate set for (almost) every sample after up
    let est = v
        .gateway_db
        .message_by_name("Joint1_Estimates")
        .expect("est")
        .id;
    let n_after = out
        .iter()
        .filter(|o| o.frame.id() == est && o.time.as_nanos() >= up_at)
        .count();
    assert!(
        n_after >= 195,
        "only {n_after} estimate sets after up (200 samples sent)"
    );
}

/// The one way live may differ from replay: a frame stamped before a deadline reaches the
/// gateway only after the clock passed that deadline (on SocketCAN, a stall between the kernel's
/// receive timestamp and its socket queue). Live closes the cycle without it and counts it in
/// `read_after_deadline`; replay of the same frames puts it before the deadline.
#[test]
fn a_frame_read_after_its_deadline_is_counted() {
    let v = default_validated();
    let params = v.params.clone();
    let log = sim_log("case2", 50, 3);
    let frames = parse_log(&log);
    let (_, rs) = replay_bytes(&params, &log);
    assert_eq!(rs.cycles_incomplete, 0, "{rs}");
    assert_eq!(rs.frames.late, 0, "{rs}");
    // The first sample's last frame is held back until the clock has passed the sample's
    // deadline (its bounded wait), but not the next sample's first frame.
    let held = frames[8];
    let deadline = frames[0].time.as_nanos() + v.cycle.bounded_wait_us * 1000;
    let next = frames[9].time.as_nanos();
    assert!(held.time.as_nanos() < deadline && deadline < next);
    let (_, ls, summary) = live_with(&params, |peer| async move {
        for f in &frames[..8] {
            peer.send(*f).await;
        }
        tokio::task::yield_now().await;
        peer.advance_to(hodo_can::frame::Timestamp::from_nanos(
            (deadline + next) / 2,
        ));
        tokio::time::sleep(std::time::Duration::from_millis(30)).await;
        peer.send(held).await;
        for f in &frames[9..] {
            peer.send(*f).await;
            tokio::task::yield_now().await;
        }
        peer.close()
    });
    assert_eq!(summary.read_after_deadline, 1, "{ls}");
    assert_eq!(ls.frames.late, 1, "{ls}");
    assert!(ls.cycles_incomplete >= 1, "{ls}");
}
