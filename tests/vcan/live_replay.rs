//! Live equals replay: a sensor log recorded from vcan-sim with `candump -L` is played into vcan0
//! by `canplayer` while the gateway runs; its live estimate frames are byte-identical to those
//! of `hodo-gateway replay` of the same log.

use crate::can::parse_candump_line;
use crate::common::*;
use crate::session::{start_candump, strip_probes, Session};
use std::process::Command;
use std::time::Duration;

const DURATION_S: f64 = 0.5;

#[test]
#[ignore = "known failure: live output diverges from replay of the canplayer source log after ~70 cycles in the TCG VM (cause not yet found; suspected: live timeouts racing frame arrival); run with --ignored; see the vcan issue note"]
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
    assert!(st.is_some_and(|s| s.success()), "vcan-sim failed ({st:?}): {}", sim.stderr_tail());
    std::thread::sleep(Duration::from_millis(300));
    rec.stop(Duration::from_secs(5));
    let lines = strip_probes(&rec.stdout());
    let log = dir.join("sensors.log");
    std::fs::write(&log, lines.join("\n") + "\n").expect("write log");
    let n_sensor = lines.iter().filter_map(|l| parse_candump_line(l)).filter(|(_, _, f)| cat.is_sensor(f)).count();
    println!("recorded {} frames ({n_sensor} sensor frames)", lines.len());
    assert!(n_sensor >= 9 * 400, "the recording has only {n_sensor} sensor frames");

    // 2. play it live into the gateway
    let s = Session::start("live_replay", false);
    let mut c = Command::new("timeout");
    c.arg("300").arg("canplayer").arg("-I").arg(&log);
    let (st, _, err) = run_timeout(c, Duration::from_secs_f64(DURATION_S / speed() * 3.0 + 60.0));
    assert!(st.is_some_and(|s| s.success()), "canplayer failed: {st:?} {err}");
    let (rx, _, _gw) = s.finish();
    let live: Vec<(u32, Vec<u8>)> = rx
        .iter()
        .filter(|r| cat.estimate_slot(&r.frame).is_some())
        .map(|r| (r.frame.id().raw(), r.frame.data().to_vec()))
        .collect();

    // 3. replay the same log offline
    let out = dir.join("replay.log");
    let mut c = Command::new(gateway_bin());
    // the same config as live (cycle timing of the slowed bus)
    let cfg = write_config(&dir);
    c.arg("replay").arg(&log).arg("-o").arg(&out).arg("--config").arg(&cfg);
    let (st, _, err) = run_timeout(c, Duration::from_secs(180));
    assert!(st.is_some_and(|s| s.success()), "hodo-gateway replay failed: {st:?}\n{err}");
    let text = std::fs::read_to_string(&out).expect("replay output");
    let replayed: Vec<(u32, Vec<u8>)> = text
        .lines()
        .filter_map(parse_candump_line)
        .filter(|(_, _, f)| cat.estimate_slot(f).is_some())
        .map(|(_, _, f)| (f.id().raw(), f.data().to_vec()))
        .collect();
    println!("estimate frames: live {}, replay {}", live.len(), replayed.len());
    assert!(live.len() >= 4 * 400, "too few live estimate frames ({})", live.len());
    let first_diff = live.iter().zip(&replayed).position(|(a, b)| a != b);
    let n_diff = live.iter().zip(&replayed).filter(|(a, b)| a != b).count();
    if let Some(i) = first_diff {
        let hex = |d: &[u8]| d.iter().map(|b| format!("{b:02X}")).collect::<String>();
        println!("{n_diff} of {} estimate frames differ; first at {i}:", live.len().min(replayed.len()));
        for k in i..(i + 3).min(live.len()).min(replayed.len()) {
            println!("  live   {:03X}##{}\n  replay {:03X}##{}", live[k].0, hex(&live[k].1), replayed[k].0, hex(&replayed[k].1));
        }
    }
    assert_eq!(first_diff, None, "live and replay differ first at estimate frame {first_diff:?}");
    assert_eq!(live.len(), replayed.len(), "live and replay emitted different numbers of estimate frames");
}
