//! Codec speed: ns per frame for decoding every signal of each sensor frame and encoding the
//! output frames, and the pieces of a `dump --log` line (candump parsing, Python number text;
//! the whole command is measured against cantools by `scripts/bench_dump.sh`).
//! Run: `cargo bench --bench codec -- --quick`.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use criterion::{criterion_group, criterion_main, Criterion};
use hodo_can::dbc::{crc::crc8_j1850, Database};
use hodo_can::frame::{FdFlags, Frame};
use hodo_inspect::cantools::Renderer;
use std::hint::black_box;

#[path = "support/cpu_time.rs"]
mod cpu_time;
use cpu_time::thread_cpu_s;

fn codec(c: &mut Criterion) {
    let dbs = Database::builtin().expect("builtin DBC");
    let (sensors, gateway) = (&dbs[0], &dbs[1]);

    let enc = sensors
        .message_by_name("Joint2_LinkEncoder")
        .expect("encoder message");
    let enc_frame = Frame::fd(
        enc.id,
        &[0x12, 0x34, 0x56, 0x01, 0x2A],
        FdFlags(FdFlags::BRS),
    )
    .expect("frame");
    let acc = sensors
        .message_by_name("Joint2_Accelerometer")
        .expect("accelerometer message");
    let acc_frame = Frame::fd(
        acc.id,
        &[0x10, 0x27, 0xF0, 0xD8, 0x88, 0x13, 0x05, 0x2A],
        FdFlags(FdFlags::BRS),
    )
    .expect("frame");
    let mut out = [0.0f64; 16];

    c.bench_function("decode_all Joint2_LinkEncoder (4 signals, 5 B)", |b| {
        b.iter(|| {
            enc.decode_all(black_box(&enc_frame), &mut out)
                .expect("decode");
            black_box(out[0])
        })
    });
    c.bench_function("decode_all Joint2_Accelerometer (8 signals, 8 B)", |b| {
        b.iter(|| {
            acc.decode_all(black_box(&acc_frame), &mut out)
                .expect("decode");
            black_box(out[0])
        })
    });
    c.bench_function("id lookup + decode_all accelerometer", |b| {
        b.iter(|| {
            let f = black_box(&acc_frame);
            let i = sensors.message_index_by_id(f.id()).expect("known id");
            sensors.messages[i].decode_all(f, &mut out).expect("decode");
            black_box(out[2])
        })
    });

    for name in ["Joint1_Estimates", "InteractionForce"] {
        let m = gateway.message_by_name(name).expect("estimates message");
        let counter = m.signal("Counter").expect("Counter");
        let crc = m.signal("Crc").expect("Crc");
        let n = m.signals.len();
        // One output frame as the core builds it: every value and flag, Counter, CRC, frame.
        let encode_one = |k: u8| {
            let mut e = m.encoder();
            for (s, sig) in m.signal_ids().zip(&m.signals) {
                if s == counter || s == crc {
                    continue;
                }
                let v = if sig.size == 1 {
                    1.0
                } else {
                    black_box(1.25) * f64::from(k)
                };
                e.set(s, v).expect("in range");
            }
            e.set_raw(counter, i64::from(k)).expect("counter");
            let sum = crc8_j1850(&e.payload()[..m.len - 1]);
            e.set_raw(crc, i64::from(sum)).expect("crc");
            e.frame()
        };
        let title = format!("encode {name} ({n} signals, {} B, + CRC)", m.len);
        // Headline in thread CPU time (robust to the shared machine), best of 5 × 200 000.
        let reps = 200_000u32;
        let best = (0..5)
            .map(|_| {
                let t = thread_cpu_s();
                for k in 0..reps {
                    black_box(encode_one(black_box(k as u8)));
                }
                thread_cpu_s() - t
            })
            .fold(f64::INFINITY, f64::min);
        println!(
            "{title}: {:.1} ns CPU time per frame (best of 5 x {reps})",
            best / f64::from(reps) * 1e9
        );
        c.bench_function(&title, |b| {
            let mut k = 0u8;
            b.iter(|| {
                k = k.wrapping_add(1);
                black_box(encode_one(k))
            })
        });
    }

    let est = gateway
        .message_by_name("Joint1_Estimates")
        .expect("estimates");
    let est_frame = est.encoder().frame();
    let mut text = String::with_capacity(1024);
    let gateway_text = Renderer::for_database(gateway);
    c.bench_function("fmt_cantools Joint1_Estimates (dump line)", |b| {
        b.iter(|| {
            text.clear();
            gateway_text
                .fmt_cantools(black_box(&est_frame), false, &mut text)
                .expect("fmt");
            black_box(text.len())
        })
    });
}

/// The pieces of a `dump --log` line: parsing a candump line, Python float/int text.
fn dump_pieces(c: &mut Criterion) {
    use hodo_can::candump::parse_bytes;
    use hodo_inspect::pyfmt::{PyFloatBuf, PyIntBuf};
    let line = b"(1765686000.000300) can1 201##1B8F94DC0DC419FC0E3943240B749994095F9BC3F9B2B00C001C26040370000BE";
    c.bench_function("candump parse_bytes (canonical FD line, 32 B)", |b| {
        b.iter(|| {
            parse_bytes(black_box(line), 1)
                .ok()
                .flatten()
                .map(|f| f.frame.len())
        })
    });
    let odd = b"(1765686000.000300)  can1\t201##1B8F94DC0DC419FC0E3943240B749994095F9BC3F9B2B00C001C26040370000BE ";
    c.bench_function("candump parse_bytes (same frame, general path)", |b| {
        b.iter(|| {
            parse_bytes(black_box(odd), 1)
                .ok()
                .flatten()
                .map(|f| f.frame.len())
        })
    });
    let xs: Vec<f64> = (0..64)
        .map(|i| f64::from((i as f32 - 31.5) * 0.123_456_7))
        .collect();
    c.bench_function("pyfmt repr of 64 widened f32 values", |b| {
        b.iter(|| {
            let mut n = 0;
            for &x in black_box(&xs) {
                n += PyFloatBuf::new().format(x).len();
            }
            n
        })
    });
    c.bench_function("pyfmt str of 64 ints", |b| {
        b.iter(|| {
            let mut n = 0;
            for i in 0..64i128 {
                n += PyIntBuf::new().format_bytes(black_box(i * 4099)).len();
            }
            n
        })
    });
}

criterion_group!(benches, codec, dump_pieces);
criterion_main!(benches);
