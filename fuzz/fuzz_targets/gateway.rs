//! The sans-IO `Gateway` with the project's DBC and the embedded default config, fed an
//! arbitrary sequence of `(timestamp, frame)` pairs through the one driving rule
//! (`hodo_core::drive::feed_frame`, then `flush_cycles` at the end), as replay and live do.
//!
//! Input: records of `[op, sel, t0, t1, t2, t3, payload…]`.
//! - `op & 7` is the time step: 0–2 forward by `t0..t1` (µs), 3 forward by `t0..t3` (ms, jumps
//!   past `cycle.max_silence_ms`), 4 backward by `t0..t1` (µs), 5 backward by `t0..t3` (ms),
//!   6 the same time again, 7 an absolute time `t0..t3` seconds (the log parser's range ends at
//!   `Timestamp::LATEST`, so that is where times are clamped).
//! - `op & 8`: the frame is made valid for the assembler: its `Counter` set to the running sample
//!   index, its error and fault flags cleared; `op & 16` advances that index first.
//! - `sel` picks one of the catalogue's messages (sensor and gateway DBC, payload of its declared
//!   length taken from the input), or, past them, an unknown id, an error frame, a remote frame
//!   or a message of the wrong length.
//!
//! Asserts:
//! - no panic (debug assertions and overflow checks are on in fuzz builds);
//! - frames in = the sum of the frame classes (`FrameStats::total`);
//! - one input causes at most `drive::MAX_OUTPUTS_PER_INPUT` output frames, and at most
//!   `(OPEN_CYCLES + 1) · (joints + 2)` cycle frames (estimates of every joint, the force,
//!   the assist command of each closed cycle);
//! - output per elapsed time: the status frames one input causes are at most
//!   `elapsed / status_period + 2`, where `elapsed` is how far the input moves the latest time
//!   forward, capped at `max_silence + bounded_wait` (a longer silence ends the session with
//!   one stale status: `drive` module doc); the `+ 2` are the status due at the start of the
//!   elapsed span and the stale one;
//! - every output frame is a message of the gateway DBC, of its declared length and kind, and
//!   decodes without error; its `Crc` (CRC-8 SAE J1850 over the bytes before it) checks.
#![no_main]

use hodo_can::dbc::{crc, Message};
use hodo_can::frame::{CanId, FdFlags, Frame, FrameKind, TimedFrame, Timestamp};
use hodo_core::drive::{feed_frame, flush_cycles, MAX_OUTPUTS_PER_INPUT};
use hodo_core::{Gateway, OPEN_CYCLES};
use hodo_gateway::config::{GatewayConfig, ValidatedConfig, DEFAULT_CONFIG_ORIGIN};
use libfuzzer_sys::fuzz_target;
use std::sync::OnceLock;

struct Setup {
    v: ValidatedConfig,
    /// The messages an input may carry: sensor DBC, then gateway DBC.
    msgs: Vec<Message>,
    status_id: CanId,
}

fn setup() -> &'static Setup {
    static S: OnceLock<Setup> = OnceLock::new();
    S.get_or_init(|| {
        let v = GatewayConfig::embedded_default()
            .and_then(|c| c.validate(DEFAULT_CONFIG_ORIGIN))
            .unwrap_or_else(|e| panic!("embedded default config: {e}"));
        let msgs = v
            .sensors_db
            .messages
            .iter()
            .chain(&v.gateway_db.messages)
            .cloned()
            .collect();
        let status_id = v
            .gateway_db
            .message_by_name("GatewayStatus")
            .map(|m| m.id)
            .unwrap_or_else(|| panic!("GatewayStatus in gateway.dbc"));
        Setup { v, msgs, status_id }
    })
}

fn data_frame(m: &Message, data: &[u8]) -> Frame {
    let r = if m.fd {
        Frame::fd(m.id, data, FdFlags(FdFlags::BRS))
    } else {
        Frame::classic(m.id, data)
    };
    r.unwrap_or_else(|e| panic!("{}: {e}", m.name))
}

/// The frame of one record (and how many payload bytes it took).
fn make_frame(s: &Setup, sel: u8, valid: bool, k: u64, rest: &[u8]) -> (Frame, usize) {
    let n = s.msgs.len();
    let mut data = [0u8; 64];
    let sel = usize::from(sel);
    if sel < 4 * n {
        let m = &s.msgs[sel % n];
        let take = m.len.min(rest.len());
        data[..take].copy_from_slice(&rest[..take]);
        let mut e = m.encoder();
        e.payload_mut().copy_from_slice(&data[..m.len]);
        if valid {
            for (name, v) in [
                ("Counter", (k % 256) as i64),
                ("Error", 0),
                ("OverloadX", 0),
                ("OverloadY", 0),
                ("OverloadZ", 0),
                ("SensorFault", 0),
            ] {
                if let Some(sig) = m.signal(name) {
                    let _ = e.set_raw(sig, v);
                }
            }
        }
        return (e.frame(), take);
    }
    let m = &s.msgs[sel % n];
    let len = rest.first().map_or(0, |&b| usize::from(b % 9));
    let body = rest.get(1..).unwrap_or(&[]);
    let take = len.min(body.len());
    data[..take].copy_from_slice(&body[..take]);
    let frame = match sel % 4 {
        // An id the catalogue may or may not have: standard or extended.
        0 => {
            let raw = rest
                .iter()
                .take(4)
                .fold(0u32, |a, &b| a << 8 | u32::from(b));
            let id = if raw & 1 == 0 {
                CanId::standard((raw >> 1) as u16 & 0x7FF)
            } else {
                CanId::extended((raw >> 1) & 0x1FFF_FFFF)
            };
            id.and_then(|id| Frame::classic(id, &data[..len]).ok())
        }
        1 => Frame::error(u32::from(data[0]) << 8 | u32::from(data[1]), &data[..8]).ok(),
        2 => Frame::remote(m.id, (len % 9) as u8).ok(),
        // A known id with a length other than its own.
        _ => Frame::classic(m.id, &data[..len]).ok(),
    };
    let frame = frame.unwrap_or_else(|| data_frame(m, &data[..m.len]));
    (frame, 1 + take)
}

fn check_output(s: &Setup, o: &TimedFrame) {
    let f = &o.frame;
    let m =
        s.v.gateway_db
            .message_by_id(f.id())
            .unwrap_or_else(|| panic!("output id {} is not in gateway.dbc", f.id()));
    assert_eq!(f.kind(), FrameKind::Data, "{}", m.name);
    assert_eq!(f.len(), m.len, "{}: length", m.name);
    assert_eq!(f.is_fd(), m.fd, "{}: FD", m.name);
    let mut values = [0.0f64; 64];
    assert!(m.signals.len() <= values.len());
    assert_eq!(
        m.decode_all(f, &mut values[..m.signals.len()]),
        Ok(()),
        "{}",
        m.name
    );
    if let Some(c) = m.signal("Crc") {
        let got = m.decode_raw(f, c).ok().flatten();
        let data = f.data();
        let want = i64::from(crc::crc8_j1850(&data[..data.len() - 1]));
        assert_eq!(got, Some(want), "{}: Crc", m.name);
    }
}

fuzz_target!(|input: &[u8]| {
    let s = setup();
    let core = s.v.params.core();
    let mut gw = Gateway::new(&s.v.params);
    let joints = core.joints;
    let per_cycle = joints + 2;
    let cycle_cap = (OPEN_CYCLES + 1) * per_cycle;
    let mut t: u64 = 1_765_686_000_000_000_000;
    let mut latest: Option<u64> = None;
    let mut k: u64 = 0;
    let mut fed: u64 = 0;
    let mut rest = input;
    while rest.len() >= 6 {
        let (op, sel) = (rest[0], rest[1]);
        let a = u64::from(u16::from_le_bytes([rest[2], rest[3]]));
        let b = u64::from(u32::from_le_bytes([rest[2], rest[3], rest[4], rest[5]]));
        rest = &rest[6..];
        t = match op & 7 {
            0..=2 => t.saturating_add(a * 1_000),
            3 => t.saturating_add(b * 1_000_000),
            4 => t.saturating_sub(a * 1_000),
            5 => t.saturating_sub(b * 1_000_000),
            6 => t,
            _ => b.saturating_mul(1_000_000_000),
        }
        .min(Timestamp::LATEST.0);
        if op & 16 != 0 {
            k += 1;
        }
        let (frame, used) = make_frame(s, sel, op & 8 != 0, k, rest);
        rest = &rest[used.min(rest.len())..];
        let tf = TimedFrame {
            time: Timestamp(t),
            iface: s.v.sensors_iface,
            frame,
        };
        let mut outs = 0usize;
        let mut status = 0u64;
        feed_frame(&mut gw, &tf, |o| {
            outs += 1;
            if o.frame.id() == s.status_id {
                status += 1;
            }
            check_output(s, &o);
        });
        fed += 1;
        assert!(
            outs <= MAX_OUTPUTS_PER_INPUT,
            "{outs} outputs for one input"
        );
        let cycle_frames = outs - status as usize;
        assert!(
            cycle_frames <= cycle_cap,
            "{cycle_frames} cycle frames for one input"
        );
        let elapsed = latest.map_or(0, |l| t.saturating_sub(l));
        let span = elapsed.min(core.max_silence_ns + core.bounded_wait_ns);
        let status_cap = span / core.status_period_ns + 2;
        assert!(
            status <= status_cap,
            "{status} status frames for {elapsed} ns forward (cap {status_cap})"
        );
        latest = Some(latest.map_or(t, |l| l.max(t)));
        assert_eq!(
            gw.stats().frames.total(),
            fed,
            "frames in = sum of the classes"
        );
    }
    let mut outs = 0usize;
    flush_cycles(&mut gw, |o| {
        outs += 1;
        check_output(s, &o);
    });
    assert!(outs <= MAX_OUTPUTS_PER_INPUT, "{outs} outputs at the end");
    assert_eq!(gw.stats().frames.total(), fed);
});
