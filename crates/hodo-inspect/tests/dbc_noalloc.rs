//! The per-frame decode, encode and format paths do not allocate (counting global allocator).
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use hodo_can::dbc::{Database, SignalId};
use hodo_inspect::cantools::Renderer;

#[global_allocator]
static A: hodo_testkit::alloc::Counting = hodo_testkit::alloc::Counting;
use counting_alloc::ARMED;
use hodo_testkit::alloc as counting_alloc;

#[test]
fn decode_and_encode_do_not_allocate() {
    let dbs = Database::builtin().unwrap();
    let sensors = &dbs[0];
    let gateway = &dbs[1];
    let enc = sensors.message_by_name("Joint1_MotorEncoder").unwrap();
    let acc = sensors.message_by_name("Joint1_Accelerometer").unwrap();
    let est = gateway.message_by_name("Joint3_Estimates").unwrap();
    let enc_frame = enc.encoder().frame();
    let acc_frame = acc.encoder().frame();
    let mut out = [0.0; 16];
    let mut text = String::with_capacity(4096);
    let gateway_text = Renderer::for_database(gateway);
    let enc_ids: Vec<SignalId> = enc.signal_ids().collect();
    let est_ids: Vec<SignalId> = est.signal_ids().collect();
    ARMED.with(|a| a.set(true));
    let mut acc_sum = 0.0;
    for i in 0..1000 {
        let id = sensors.message_index_by_id(enc_frame.id()).unwrap();
        acc_sum += sensors.messages[id]
            .decode_signal(&enc_frame, enc_ids[0])
            .unwrap()
            .unwrap_or(0.0);
        acc.decode_all(&acc_frame, &mut out).unwrap();
        let mut e = est.encoder();
        for &s in &est_ids[..7] {
            e.set(s, f64::from(i) * 0.5).unwrap();
        }
        e.set_raw(est_ids[14], 3).unwrap();
        let f = e.frame();
        acc_sum += f.data()[0] as f64;
        // Formatting (cantools style, Python float repr incl. the exact tie check) into a
        // buffer with room does not allocate either.
        text.clear();
        gateway_text.fmt_cantools(&f, false, &mut text).unwrap();
    }
    ARMED.with(|a| a.set(false));
    assert_eq!(
        counting_alloc::count(),
        0,
        "allocations in the per-frame path"
    );
    assert!(acc_sum.is_finite());
}
