//! The one rule by which every driver (live, replay, demo, tests) feeds the [`Gateway`]: before a
//! frame received at `t`, every deadline `d = poll_timeout() <= t` is handled with
//! `handle_timeout(d)`; at the end of the input, [`flush_cycles`] closes the cycles still open at
//! their own deadlines. So for the same frames with the same timestamps, live and replay emit the
//! same output frames, byte for byte.

use crate::{CycleEstimator, Gateway};
use hodo_can::frame::{TimedFrame, Timestamp};

/// Handle every deadline `d = poll_timeout() <= t`, at `d` itself; `sink` gets the outputs.
pub fn handle_deadlines_until<E: CycleEstimator>(gw: &mut Gateway<E>, t: Timestamp, sink: &mut impl FnMut(TimedFrame)) {
    while let Some(d) = gw.poll_timeout() {
        if d > t {
            break;
        }
        gw.handle_timeout(d);
        while let Some(o) = gw.poll_transmit() {
            sink(o);
        }
    }
}

/// Feed one received frame to the core: first every deadline `<= frame.time`
/// ([`handle_deadlines_until`]), then the frame. `sink` receives the output frames in order.
pub fn feed_frame<E: CycleEstimator>(gw: &mut Gateway<E>, tf: &TimedFrame, mut sink: impl FnMut(TimedFrame)) {
    handle_deadlines_until(gw, tf.time, &mut sink);
    gw.handle_frame(tf.time, tf);
    while let Some(o) = gw.poll_transmit() {
        sink(o);
    }
}

/// End of input: close every open cycle at its own deadline (emitting any status due before it).
pub fn flush_cycles<E: CycleEstimator>(gw: &mut Gateway<E>, mut sink: impl FnMut(TimedFrame)) {
    while let Some(d) = gw.next_cycle_deadline() {
        gw.handle_timeout(d);
        while let Some(o) = gw.poll_transmit() {
            sink(o);
        }
    }
}
