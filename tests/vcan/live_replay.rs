//! Live equals replay: a sensor log recorded from vcan-sim with `candump -L` is played into vcan0
//! by `canplayer` while the gateway runs; its live estimate frames are byte-identical to those
//! of `hodo-gateway replay` of *the log of what the gateway received*.
//!
//! What "the same log" means. The core assembles cycles by the frames' receive timestamps: a
//! cycle closes incomplete when its bounded wait (`now + bounded_wait` from its first frame)
//! passes before its last frame. Live, those timestamps are the kernel's receive times of
//! canplayer's frames; canplayer reproduces the recorded gaps only to about its 1 ms `-g`
//! granularity, and in the slow VM it (or vcan-sim during the recording) is stalled now and
//! then for longer than a bounded wait. So the source log and the bus during playback differ
//! in which samples arrive spread wider than the bounded wait, and replay of the *source* log
//! legitimately closes other cycles incomplete than live did. That was the "divergence after
//! ≈70 cycles" (a test defect, not a gateway one: the gateway is deterministic in its input
//! frames and their timestamps, which is what the design card asks). The test therefore
//! records what was on vcan0 during the live run, from its own capture socket, which gets the
//! same kernel receive timestamps as the gateway's socket (one skb timestamp per frame), with
//! full nanoseconds (`candump -L` prints microseconds; a deadline compare can flip inside one
//! µs), leaves out the gateway's own outputs (its socket does not receive its own frames), and
//! replays that. The comparison with replay of the source log is still printed (not asserted),
//! with the samples whose spread exceeded the bounded wait on one side only.
//!
//! One race remains, and the gateway counts it: the kernel stamps a frame before it queues it
//! to the sockets, so a stall in between (a TCG vCPU on a loaded host) lets live handle a
//! deadline later than a frame's stamp before it can read the frame. Replay handles that frame
//! first. Live must equal replay byte for byte whenever the gateway's summary line says
//! `frames read after their deadline 0`; a difference is accepted only with a count above zero,
//! and the count must stay under 1 % of the frames.

use crate::can::{cansend_spec, parse_candump_line, Rx};
use crate::common::*;
use crate::session::{start_candump, strip_probes, Session};
use std::collections::BTreeMap;
use std::path::Path;
use std::process::Command;
use std::time::Duration;

const DURATION_S: f64 = 0.5;

type Est = (u32, Vec<u8>);

fn replay(log: &Path, out: &Path, cfg: &Path, cat: &Catalog) -> Vec<Est> {
    let mut c = Command::new(gateway_bin());
    c.arg("replay")
        .arg(log)
        .arg("-o")
        .arg(out)
        .arg("--config")
        .arg(cfg);
    let (st, _, err) = run_timeout(c, Duration::from_secs(180));
    assert!(
        st.is_some_and(|s| s.success()),
        "hodo-gateway replay {} failed: {st:?}\n{err}",
        log.display()
    );
    let text = std::fs::read_to_string(out).expect("replay output");
    text.lines()
        .filter_map(parse_candump_line)
        .filter(|(_, _, f)| cat.estimate_slot(f).is_some())
        .map(|(_, _, f)| (f.id().raw(), f.data().to_vec()))
        .collect()
}

/// Index of the first differing estimate frame (or the shorter length if one is a prefix).
fn first_diff(a: &[Est], b: &[Est]) -> Option<usize> {
    a.iter()
        .zip(b)
        .position(|(x, y)| x != y)
        .or((a.len() != b.len()).then(|| a.len().min(b.len())))
}

fn print_diff(what: &str, live: &[Est], other: &[Est]) -> Option<usize> {
    let hex = |d: &[u8]| d.iter().map(|b| format!("{b:02X}")).collect::<String>();
    let d = first_diff(live, other);
    let n_diff = live.iter().zip(other).filter(|(a, b)| a != b).count();
    match d {
        None => println!("live vs {what}: identical ({} estimate frames)", live.len()),
        Some(i) => {
            println!(
                "live vs {what}: {n_diff} of {} estimate frames differ (lengths {} / {}); first at frame {i} (cycle {}):",
                live.len().min(other.len()),
                live.len(),
                other.len(),
                i / 4
            );
            for k in i..(i + 4).min(live.len()).min(other.len()) {
                println!(
                    "  live   {:03X}##{}\n  {what:6} {:03X}##{}",
                    live[k].0,
                    hex(&live[k].1),
                    other[k].0,
                    hex(&other[k].1)
                );
            }
        }
    }
    d
}

#[test]
fn canplayer_live_output_equals_replay() {
    let _g = serial();
    let cat = Catalog::load();
    let dir = workdir("live_replay_rec");
    // 1. record the simulator's frames (no gateway running)
    let mut rec = start_candump(&dir, "record");
    let mut c = Command::new(sim_bin());
    c.args(["--scenario", "case2", "--iface", IFACE, "--seed", "3"])
        .arg("--duration")
        .arg(format!("{DURATION_S}"))
        .arg("--speed")
        .arg(format!("{}", speed()));
    let mut sim = Proc::spawn("vcan-sim", &dir, c);
    let st = sim.wait_timeout(Duration::from_secs_f64(DURATION_S / speed() + 60.0));
    assert!(
        st.is_some_and(|s| s.success()),
        "vcan-sim failed ({st:?}): {}",
        sim.stderr_tail()
    );
    std::thread::sleep(Duration::from_millis(300));
    rec.stop(Duration::from_secs(5));
    // Frame lines only: candump's `-d`/`-r` reports (DROPCOUNT, buffer messages) are not log
    // lines for canplayer.
    let lines: Vec<String> = strip_probes(&rec.stdout())
        .into_iter()
        .filter(|l| parse_candump_line(l).is_some())
        .collect();
    let log = dir.join("sensors.log");
    std::fs::write(&log, lines.join("\n") + "\n").expect("write log");
    let src_frames: Vec<(u64, hodo_can::frame::Frame)> = lines
        .iter()
        .filter_map(|l| parse_candump_line(l))
        .map(|(t, _, f)| ((t * 1e9).round() as u64, f))
        .collect();
    let n_sensor = src_frames.iter().filter(|(_, f)| cat.is_sensor(f)).count();
    println!("recorded {} frames ({n_sensor} sensor frames)", lines.len());
    assert!(
        n_sensor >= 9 * 400,
        "the recording has only {n_sensor} sensor frames"
    );

    // 2. play it live into the gateway
    let s = Session::start("live_replay", false);
    let mut c = Command::new("timeout");
    c.arg("300").arg("canplayer").arg("-I").arg(&log);
    let (st, _, err) = run_timeout(
        c,
        Duration::from_secs_f64(DURATION_S / speed() * 3.0 + 60.0),
    );
    assert!(
        st.is_some_and(|s| s.success()),
        "canplayer failed: {st:?} {err}"
    );
    let (rx, _, gw) = s.finish();
    let live: Vec<Est> = rx
        .iter()
        .filter(|r| cat.estimate_slot(&r.frame).is_some())
        .map(|r| (r.frame.id().raw(), r.frame.data().to_vec()))
        .collect();
    let final_counters = gw
        .stderr()
        .lines()
        .filter(|l| l.contains("final counters") || l.contains("send errors"))
        .collect::<Vec<_>>()
        .join("\n");
    println!("{final_counters}");

    // 3. the log of what the gateway received: the capture minus the gateway's own outputs,
    //    kernel timestamps with nanoseconds
    let received: Vec<&Rx> = rx
        .iter()
        .filter(|r| !cat.is_gateway_output(&r.frame))
        .collect();
    let rx_log = dir.join("received.log");
    let text: String = received
        .iter()
        .map(|r| {
            format!(
                "({}.{:09}) {IFACE} {}\n",
                r.ts_ns / 1_000_000_000,
                r.ts_ns % 1_000_000_000,
                cansend_spec(&r.frame)
            )
        })
        .collect();
    std::fs::write(&rx_log, text).expect("write received log");
    let rx_frames: Vec<(u64, hodo_can::frame::Frame)> =
        received.iter().map(|r| (r.ts_ns, r.frame)).collect();
    let n_rx_sensor = rx_frames.iter().filter(|(_, f)| cat.is_sensor(f)).count();
    println!(
        "received during the live run: {} frames ({n_rx_sensor} sensor frames)",
        received.len()
    );
    assert_eq!(
        n_rx_sensor, n_sensor,
        "canplayer or the capture lost sensor frames"
    );

    // 4. replay both offline with the live config
    let cfg = write_config(&dir);
    let of_received = replay(&rx_log, &dir.join("replay_received.log"), &cfg, &cat);
    let of_source = replay(&log, &dir.join("replay_source.log"), &cfg, &cat);
    println!(
        "estimate frames: live {}, replay of the received log {}, replay of the source log {}",
        live.len(),
        of_received.len(),
        of_source.len()
    );

    // Diagnosis (printed): where the source log and the bus during playback disagree about
    // which samples were spread wider than the bounded wait.
    let wait_ns = cycle_timing_us().1 * 1000;
    let (sa, sb) = (
        sample_spreads(&cat, src_frames.iter().copied()),
        sample_spreads(&cat, rx_frames.iter().copied()),
    );
    let slow = |v: &[(u8, usize, u64)]| {
        v.iter()
            .enumerate()
            .filter(|(_, s)| s.2 > wait_ns || s.1 != 9)
            .map(|(i, s)| (i, (s.0, s.1, s.2 / 1000)))
            .collect::<BTreeMap<_, _>>()
    };
    let (xa, xb) = (slow(&sa), slow(&sb));
    println!("samples (index, counter, frames, spread µs) wider than the bounded wait ({} µs) or not 9 frames:", wait_ns / 1000);
    println!(
        "  in the source log:   {:?}",
        xa.iter()
            .take(12)
            .map(|(i, v)| (*i, v.0, v.1, v.2))
            .collect::<Vec<_>>()
    );
    println!(
        "  on the bus (played): {:?}",
        xb.iter()
            .take(12)
            .map(|(i, v)| (*i, v.0, v.1, v.2))
            .collect::<Vec<_>>()
    );
    let d_src = print_diff("source", &live, &of_source);
    let d_rx = print_diff("recv", &live, &of_received);
    if let Some(d) = d_src {
        println!("first divergence from the source replay at cycle {}; spreads there: source {:?}, bus {:?}", d / 4, sa.get(d / 4), sb.get(d / 4));
    }

    assert!(
        live.len() >= 4 * 400,
        "too few live estimate frames ({})",
        live.len()
    );
    // The one way live may differ from replay of what it received: a frame the kernel stamped
    // before a deadline that live handled before it could read the frame (a stall between the
    // stamp and the socket queue). The gateway counts those; with none, live equals replay.
    let read_after = final_counters
        .split("frames read after their deadline ")
        .nth(1)
        .and_then(|r| r.split(|c: char| !c.is_ascii_digit()).next())
        .and_then(|n| n.parse::<usize>().ok())
        .expect("the gateway's summary line counts the frames read after their deadline");
    println!("frames read after their deadline: {read_after}");
    assert!(
        d_rx.is_none() || read_after > 0,
        "live and replay of the received log differ first at estimate frame {d_rx:?}, and no frame was read after its deadline"
    );
    assert!(
        read_after * 100 <= n_rx_sensor,
        "{read_after} of {n_rx_sensor} frames read after their deadline (more than 1 %)"
    );
}
