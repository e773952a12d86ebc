//! Encode → decode round trip of every signal of the catalogue (the project's `dbc/*.dbc`).
//!
//! Input: records of 17 bytes, `[sel, v0..v7, p0..p7]`: `sel` picks one (message, signal) of
//! the catalogue, `v` a value, `p` the payload bytes the encoder starts from (repeated over the
//! message's length), so that encoding is checked on top of arbitrary neighbouring signals.
//!
//! Properties (the codec's contract, `hodo_can::dbc` module doc and `MessageEncoder::set`):
//! - a finite value inside `Signal::encodable_range` encodes, and decodes back within one LSB:
//!   `|factor|` for integer signals (rounding is to nearest, so half an LSB plus the f64
//!   arithmetic of the scaling, with the margin of a whole LSB the property allows); for float
//!   signals one unit in the last place of the stored f32/f64 raw value, times `|factor|`;
//! - a value decoded from arbitrary bits, when it encodes (it may lie outside the DBC range),
//!   decodes back within one LSB too;
//! - `set_raw` of the raw value decoded from arbitrary bits stores it exactly;
//! - setting one signal leaves the raw value of every other signal of the message unchanged.
#![no_main]

use hodo_can::dbc::{Catalogue, Message, Signal, SignalId, ValueKind};
use libfuzzer_sys::fuzz_target;
use std::sync::OnceLock;

/// The catalogue and every (database, message, signal) of it.
type Signals = (Catalogue, Vec<(usize, usize, SignalId)>);

fn catalogue() -> &'static Signals {
    static C: OnceLock<Signals> = OnceLock::new();
    C.get_or_init(|| {
        let cat = Catalogue::builtin().unwrap_or_else(|e| panic!("builtin DBC: {e}"));
        let mut all = Vec::new();
        for (di, d) in cat.databases.iter().enumerate() {
            for (mi, m) in d.messages.iter().enumerate() {
                all.extend(m.signal_ids().map(|s| (di, mi, s)));
            }
        }
        (cat, all)
    })
}

/// One LSB of the signal at physical value `x`, in physical units.
fn lsb(s: &Signal, x: f64) -> f64 {
    let raw = if s.factor == 0.0 {
        0.0
    } else {
        ((x - s.offset) / s.factor).abs()
    };
    let ulp = match s.kind {
        ValueKind::Integer => 1.0,
        ValueKind::Float32 => (raw * f64::from(f32::EPSILON)).max(f64::from(f32::from_bits(1))),
        ValueKind::Float64 => (raw * f64::EPSILON).max(f64::from_bits(1)),
    };
    // The f64 arithmetic of scaling (a few roundings of x and offset) on top.
    s.factor.abs() * ulp + 8.0 * f64::EPSILON * (x.abs() + s.offset.abs())
}

fn raws(m: &Message, frame: &hodo_can::frame::Frame) -> Vec<Option<i64>> {
    m.signal_ids()
        .map(|s| m.decode_raw(frame, s).ok().flatten())
        .collect()
}

fn check_roundtrip(m: &Message, sig: SignalId, s: &Signal, payload: &[u8], x: f64, what: &str) {
    let mut e = m.encoder();
    e.payload_mut().copy_from_slice(payload);
    let before = raws(m, &e.frame());
    if let Err(err) = e.set(sig, x) {
        panic!("{}.{}: {what} {x:e} does not encode: {err}", m.name, s.name);
    }
    let f = e.frame();
    let y = m
        .decode_signal(&f, sig)
        .unwrap_or_else(|err| panic!("{}: {err}", m.name))
        .unwrap_or_else(|| panic!("{}.{}: not decoded", m.name, s.name));
    let tol = lsb(s, x);
    assert!(
        (y - x).abs() <= tol,
        "{}.{}: {what} {x:e} decodes as {y:e} (|d| = {:e} > one LSB {tol:e})",
        m.name,
        s.name,
        (y - x).abs()
    );
    let after = raws(m, &f);
    for (i, (a, b)) in before.iter().zip(&after).enumerate() {
        if i != sig.index() {
            assert_eq!(a, b, "{}.{} changed {}", m.name, s.name, m.signals[i].name);
        }
    }
}

fuzz_target!(|input: &[u8]| {
    let (cat, all) = catalogue();
    for rec in input.chunks_exact(17) {
        let (di, mi, sig) = all[usize::from(rec[0]) % all.len()];
        let m = &cat.databases[di].messages[mi];
        let s = &m.signals[sig.index()];
        let mut v = [0u8; 8];
        v.copy_from_slice(&rec[1..9]);
        let mut payload = [0u8; 64];
        for (i, b) in payload.iter_mut().enumerate().take(m.len) {
            *b = rec[9 + i % 8];
        }
        let payload = &payload[..m.len];

        // A value inside the encodable range, spread over it.
        let (lo, hi) = s.encodable_range();
        let u = u64::from_le_bytes(v) as f64 / 18_446_744_073_709_551_616.0;
        let x = if u < 0.01 {
            lo
        } else if u > 0.99 {
            hi
        } else {
            lo + (hi - lo) * u
        };
        if x.is_finite() && lo <= x && x <= hi {
            check_roundtrip(m, sig, s, payload, x, "in-range value");
        }

        // A value decoded from arbitrary bits.
        let mut e = m.encoder();
        e.payload_mut().copy_from_slice(payload);
        for (i, b) in e.payload_mut().iter_mut().enumerate() {
            *b ^= v[i % 8];
        }
        let f = e.frame();
        let raw = m.decode_raw(&f, sig).ok().flatten();
        let y = m.decode_signal(&f, sig).ok().flatten();
        let (Some(raw), Some(y)) = (raw, y) else {
            panic!(
                "{}.{}: a frame of the message does not decode",
                m.name, s.name
            );
        };
        if y.is_finite() && m.encoder().set(sig, y).is_ok() {
            check_roundtrip(m, sig, s, payload, y, "decoded value");
        }
        let mut e = m.encoder();
        assert!(
            e.set_raw(sig, raw).is_ok(),
            "{}.{}: set_raw({raw})",
            m.name,
            s.name
        );
        assert_eq!(
            m.decode_raw(&e.frame(), sig),
            Ok(Some(raw)),
            "{}.{}",
            m.name,
            s.name
        );
    }
});
