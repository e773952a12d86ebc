//! The kernel's receive-queue drops (`SO_RXQ_OVFL`, reported by the driver with
//! `Gateway::set_rx_overflow`) go into `GatewayStatus.FramesRxOverflow` (running total modulo
//! 2^16, decoded here with the DBC) and `GatewayStats::rx_overflow`, and never into the frame
//! classes.

use crate::support::default_validated;
use hodo_testkit::gateway as testkit;

use hodo_can::frame::{TimedFrame, Timestamp};
use hodo_core::drive::feed_frame;
use hodo_core::Gateway;

#[test]
fn rx_overflow_is_reported_in_the_status_frame() {
    let v = default_validated();
    let sf = crate::support::sensor_frames(&v);
    let mut gw = Gateway::new(&v.params);
    let status = testkit::gateway_message("GatewayStatus");
    let sig = status.signal("FramesRxOverflow").unwrap();
    let mut reported: Vec<i64> = Vec::new();
    let mut feed = |gw: &mut Gateway, k: u64| {
        let t0 = 1_000_000_000 + k * 1_000_000;
        for i in 0..sf.len() {
            let f: TimedFrame = sf.frame(i, k, Timestamp(t0 + i as u64 * 20_000));
            feed_frame(gw, &f, |o| {
                if o.frame.id() == status.id {
                    reported.push(status.decode_raw(&o.frame, sig).unwrap().unwrap());
                }
            });
        }
    };
    for k in 0..30 {
        feed(&mut gw, k);
    }
    // 70,000 drops: the 16-bit signal carries them modulo 65536; a smaller total (a driver
    // that counts again from a new socket) never lowers the count.
    gw.set_rx_overflow(70_000);
    gw.set_rx_overflow(5);
    for k in 30..60 {
        feed(&mut gw, k);
    }
    assert!(reported.len() >= 5, "{reported:?}");
    assert_eq!(reported[0], 0);
    assert_eq!(*reported.last().unwrap(), 70_000 - 65_536);
    assert_eq!(gw.stats().rx_overflow, 70_000);
    assert_eq!(gw.stats().frames.total(), 60 * sf.len() as u64);
}
