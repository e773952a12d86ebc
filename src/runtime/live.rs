//! The live driver: a tokio loop over a [`Bus`] and the core.
//!
//! Per event: a received frame is fed with [`hodo_core::drive::feed_frame`] (deadlines up to its receive
//! timestamp first, at the deadline itself), exactly as replay does. When the core's deadline
//! passes with no frame, the driver first drains every frame already received (so frames stamped
//! before the deadline are handled before it), then handles each deadline `<= bus.now()` at the
//! deadline's own time. A frame whose receive timestamp is before a deadline already handled
//! (the kernel stamps a frame before it queues it to the socket, and a stalled machine can read
//! the clock in between) is still fed, and counted in [`LiveSummary::read_after_deadline`]:
//! replay of the same frames handles it before that deadline, so only a count above zero lets
//! live and replay differ. Output frames are written with a non-blocking send as soon as the core
//! yields them (a full socket buffer drops the frame and counts it). Interface down/up events
//! set/clear the core's `FaultInterfaceDown`. A [`Control`] channel carries shutdown (SIGINT /
//! SIGTERM) and print-stats (SIGUSR1) requests; counts also go to tracing every
//! `stats_interval`. On shutdown or when the bus closes, the cycles still open are closed at
//! their deadlines ([`hodo_core::drive::flush_cycles`]) and written.

use hodo_bus::{Bus, BusEvent};
use hodo_can::frame::{TimedFrame, Timestamp};
use hodo_core::drive::{feed_frame, flush_cycles, handle_deadlines_until};
use hodo_core::{CycleEstimator, Gateway, LatencyHistogram};
use std::time::Duration;
use tokio::sync::mpsc;

/// Requests to the running driver.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Control {
    /// Flush and stop (SIGINT, SIGTERM).
    Shutdown,
    /// Print the counters now (SIGUSR1).
    PrintStats,
}

/// Options of the live loop.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct LiveOptions {
    /// A deadline handled later than this (on a real clock) is reported as an overrun (ns).
    pub overrun_threshold_ns: u64,
    /// Period of the tracing counters line (`None`: never).
    pub stats_interval: Option<Duration>,
}

impl Default for LiveOptions {
    fn default() -> Self {
        Self {
            overrun_threshold_ns: 500_000,
            stats_interval: Some(Duration::from_secs(10)),
        }
    }
}

/// Why the loop ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum EndReason {
    /// [`Control::Shutdown`] or the control channel closed.
    Shutdown,
    /// The bus closed.
    BusClosed,
}

/// What the live loop did (in addition to the core's own stats).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct LiveSummary {
    /// Why it ended.
    pub ended: EndReason,
    /// From an output frame's core time to the return of its socket write (bus clock).
    pub write_latency: LatencyHistogram,
    /// Output frames the bus refused (interface down, buffer full).
    pub send_errors: u64,
    /// Interface-down events seen.
    pub down_events: u64,
    /// Deadlines handled late (real clock only).
    pub overruns: u64,
    /// Frames read after a deadline later than their receive timestamp was handled (module doc).
    pub read_after_deadline: u64,
}

/// What the loop counts besides the core, and the latest deadline it handled on its timer.
#[derive(Default)]
struct Tally {
    down_events: u64,
    read_after_deadline: u64,
    handled_at: Option<Timestamp>,
}

struct Sender<'b, B> {
    bus: &'b mut B,
    write_latency: LatencyHistogram,
    send_errors: u64,
    last_error_logged: bool,
}

impl<B: Bus> Sender<'_, B> {
    fn send(&mut self, o: TimedFrame) {
        match self.bus.send(&o) {
            Ok(()) => {
                self.last_error_logged = false;
                self.write_latency
                    .record(self.bus.now().saturating_sub(o.time));
            }
            Err(e) => {
                self.send_errors += 1;
                if !self.last_error_logged {
                    tracing::warn!("dropping output frames: {e}");
                    self.last_error_logged = true;
                }
            }
        }
    }
}

/// Print the counters (stderr) — SIGUSR1, periodic and at exit.
pub fn log_stats<E: CycleEstimator>(gw: &Gateway<E>, what: &str) {
    tracing::info!("{what}: {}; latency {}", gw.stats(), gw.latency());
}

/// Run the live loop until shutdown or until the bus closes.
pub async fn run<E: CycleEstimator, B: Bus>(
    gw: &mut Gateway<E>,
    bus: &mut B,
    opts: &LiveOptions,
    ctrl: &mut mpsc::Receiver<Control>,
) -> LiveSummary {
    let mut tx = Sender {
        bus,
        write_latency: LatencyHistogram::default(),
        send_errors: 0,
        last_error_logged: false,
    };
    let mut tally = Tally::default();
    let mut overruns = 0u64;
    let mut ctrl_open = true;
    let mut ticker = opts.stats_interval.map(|p| {
        let mut i = tokio::time::interval_at(tokio::time::Instant::now() + p, p);
        i.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Delay);
        i
    });
    let ended = 'outer: loop {
        let deadline = gw.poll_timeout();
        let wait = deadline.map(|d| Duration::from_nanos(d.saturating_sub(tx.bus.now())));
        let tick = async {
            match ticker.as_mut() {
                Some(t) => {
                    t.tick().await;
                }
                None => std::future::pending::<()>().await,
            }
        };
        tokio::select! {
            biased;
            c = ctrl.recv(), if ctrl_open => match c {
                Some(Control::PrintStats) => log_stats(gw, "counters"),
                Some(Control::Shutdown) => break 'outer EndReason::Shutdown,
                None => ctrl_open = false,
            },
            ev = tx.bus.recv() => {
                let mut ev = Some(ev);
                while let Some(e) = ev {
                    if on_event(gw, &mut tx, &mut tally, e) {
                        break 'outer EndReason::BusClosed;
                    }
                    ev = tx.bus.try_recv();
                }
            }
            _ = sleep_opt(wait) => {
                // The clock first, then the frames already received, which come before the
                // deadlines: every frame stamped at or before `now` is in the socket by then, so
                // none stamped before a deadline handled here can be read after it (reading
                // the clock after the drain left a window in which one arrived unread, and
                // live then closed a cycle that replay of the same frames did not).
                let now = tx.bus.now();
                while let Some(e) = tx.bus.try_recv() {
                    if on_event(gw, &mut tx, &mut tally, e) {
                        break 'outer EndReason::BusClosed;
                    }
                }
                if let Some(d) = gw.poll_timeout() {
                    if tx.bus.real_time() && now.saturating_sub(d) > opts.overrun_threshold_ns {
                        overruns += 1;
                        gw.note_overrun();
                    }
                }
                // Frames the kernel dropped go into the next status frame.
                gw.set_rx_overflow(tx.bus.rx_dropped());
                if let Some(h) = handle_deadlines_until(gw, now, &mut |o| tx.send(o)) {
                    tally.handled_at = Some(h);
                }
            }
            _ = tick => log_stats(gw, "counters"),
        }
    };
    flush_cycles(gw, |o| tx.send(o));
    LiveSummary {
        ended,
        write_latency: tx.write_latency,
        send_errors: tx.send_errors,
        down_events: tally.down_events,
        overruns,
        read_after_deadline: tally.read_after_deadline,
    }
}

/// One bus event; returns true when the bus closed.
fn on_event<E: CycleEstimator, B: Bus>(
    gw: &mut Gateway<E>,
    tx: &mut Sender<'_, B>,
    tally: &mut Tally,
    e: BusEvent,
) -> bool {
    match e {
        BusEvent::Frame(tf) => {
            if tally.handled_at.is_some_and(|h| tf.time < h) {
                tally.read_after_deadline += 1;
            }
            feed_frame(gw, &tf, |o| tx.send(o));
        }
        BusEvent::Down(i) => {
            tally.down_events += 1;
            tracing::warn!("interface {i} is down or gone; waiting for it to return");
            gw.set_interface_down(true);
        }
        BusEvent::Up(i) => {
            tracing::info!("interface {i} is back");
            gw.set_interface_down(false);
        }
        BusEvent::Closed => return true,
    }
    false
}

async fn sleep_opt(d: Option<Duration>) {
    match d {
        Some(d) => tokio::time::sleep(d).await,
        None => std::future::pending().await,
    }
}
