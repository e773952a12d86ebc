//! The one rule by which every driver (live, replay, demo, tests) feeds the [`Gateway`]: before a
//! frame received at `t`, every deadline `d = poll_timeout() <= t` is handled with
//! `handle_timeout(d)`; at the end of the input, [`flush_cycles`] closes the cycles still open at
//! their own deadlines. So for the same frames with the same timestamps, live and replay emit the
//! same output frames, byte for byte.
//!
//! # Silences and time that jumps
//! When `t` is more than `cycle.max_silence_ms` after the latest time the core was called with
//! ([`crate::TimeStep::Silence`]: a jump in a log's time, or a driver that stalled), the session
//! ends instead: the open cycles close at their own deadlines, one stale status covers the dead
//! time ([`Gateway::end_session`]) and the frame at `t` starts the status clock anew. Time that
//! goes backward is counted by the core ([`crate::GatewayStats::time_backward`]); its deadlines
//! simply do not come. The live driver handles the deadlines as they pass, so it meets a silence
//! only when it stalls or its clock jumps; replay meets one in a log with a gap or a jump.
//!
//! # Output bound
//! One input frame causes at most [`MAX_OUTPUTS_PER_INPUT`] output frames: at most
//! [`MAX_STATUS_PER_INPUT`] status frames (the configuration keeps `cycle.max_silence_ms` within
//! that many status periods) plus one stale status, and the frames of at most
//! [`OPEN_CYCLES`] + 1 closed cycles (estimates of every joint, the force, the assist command).

use crate::{CycleEstimator, Gateway, TimeStep, OPEN_CYCLES};
use hodo_can::frame::{TimedFrame, Timestamp};
use hodo_model::MAX_JOINTS;

/// Most status frames one input can cause within a session: `cycle.max_silence_ms` is at most
/// this many `cycle.status_period_ms`.
pub const MAX_STATUS_PER_INPUT: usize = 1000;

/// Most output frames one input frame can cause (see the module doc).
pub const MAX_OUTPUTS_PER_INPUT: usize =
    MAX_STATUS_PER_INPUT + 1 + (OPEN_CYCLES + 1) * (MAX_JOINTS + 2);

/// Handle every deadline `d = poll_timeout() <= t`, at `d` itself; `sink` gets the outputs. After
/// a silence longer than `cycle.max_silence_ms` ([`Gateway::time_step`]), end the session
/// instead (module doc).
///
/// Returns the time of the latest event it handled: the last deadline, or `t` itself for a
/// silence; `None` when nothing was due. A frame stamped before that time and fed afterwards is
/// handled in another order than its timestamp says (the live driver counts those).
pub fn handle_deadlines_until<E: CycleEstimator>(
    gw: &mut Gateway<E>,
    t: Timestamp,
    sink: &mut impl FnMut(TimedFrame),
) -> Option<Timestamp> {
    if let TimeStep::Silence { .. } = gw.time_step(t) {
        close_cycles(gw, sink);
        gw.end_session();
        drain(gw, sink);
        return Some(t);
    }
    let mut handled = None;
    while let Some(d) = gw.poll_timeout() {
        if d > t {
            break;
        }
        gw.handle_timeout(d);
        handled = Some(d);
        drain(gw, sink);
    }
    handled
}

fn drain<E: CycleEstimator>(gw: &mut Gateway<E>, sink: &mut impl FnMut(TimedFrame)) {
    while let Some(o) = gw.poll_transmit() {
        sink(o);
    }
}

/// Close every open cycle at its own deadline (emitting any status due before it).
fn close_cycles<E: CycleEstimator>(gw: &mut Gateway<E>, sink: &mut impl FnMut(TimedFrame)) {
    while let Some(d) = gw.next_cycle_deadline() {
        gw.handle_timeout(d);
        drain(gw, sink);
    }
}

/// Feed one received frame to the core: first every deadline `<= frame.time`
/// ([`handle_deadlines_until`]), then the frame. `sink` receives the output frames in order.
pub fn feed_frame<E: CycleEstimator>(
    gw: &mut Gateway<E>,
    tf: &TimedFrame,
    mut sink: impl FnMut(TimedFrame),
) {
    handle_deadlines_until(gw, tf.time, &mut sink);
    gw.handle_frame(tf.time, tf);
    drain(gw, &mut sink);
}

/// End of input: close every open cycle at its own deadline (emitting any status due before it).
pub fn flush_cycles<E: CycleEstimator>(gw: &mut Gateway<E>, mut sink: impl FnMut(TimedFrame)) {
    close_cycles(gw, &mut sink);
}
