//! An in-process sensor source: the library's simulation engine (`vcan_sim`, the
//! engine vcan-sim runs) paced at `speed()` onto vcan0 by a thread, with in-stream faults that
//! need a place inside a cycle (duplicate frame, dropped samples = counter jump, a replaced
//! frame with an invalid value). Faults that can come at any time are sent with cansend by the
//! tests themselves.

#![allow(dead_code)]

use crate::can::CanSocket;
use crate::common::*;
use hodo_can::dbc::Message;
use hodo_can::frame::Frame;
use std::collections::VecDeque;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};
use vcan_sim::{Scenario, Simulator};

/// A fault placed in the stream at the next sample.
#[derive(Debug, Clone)]
pub enum Fault {
    /// Send the first frame of the sample twice.
    Duplicate,
    /// Do not send the next `n` samples: the sample counter then jumps by n+1.
    Drop(usize),
    /// Replace the frame of message `msg` by one with `signal` set to the raw value.
    SetRaw {
        /// Message name (sensors.dbc).
        msg: String,
        /// Signal name.
        signal: String,
        /// Raw value.
        raw: i64,
    },
}

/// The running source.
#[derive(Debug)]
pub struct Source {
    stop: Arc<AtomicBool>,
    /// Samples generated so far (sent or dropped).
    pub k: Arc<AtomicUsize>,
    faults: Arc<Mutex<VecDeque<Fault>>>,
    /// Send errors (e.g. ENETDOWN while the link is down).
    pub send_errors: Arc<AtomicUsize>,
    handle: Option<JoinHandle<Vec<(usize, u8)>>>,
}

/// A copy of `f` (a message of `m`) with one signal set to a raw value, re-encoded through the
/// DBC (no layout in code).
pub fn with_raw(m: &Message, f: &Frame, signal: &str, raw: i64) -> Frame {
    let mut enc = m.encoder();
    for s in m.signal_ids() {
        let v = m.decode_raw(f, s).ok().flatten().unwrap_or(0);
        enc.set_raw(s, v).expect("re-encode");
    }
    let s = m
        .signal(signal)
        .unwrap_or_else(|| panic!("{} has no {signal}", m.name));
    enc.set_raw(s, raw).expect("set raw");
    enc.frame()
}

impl Source {
    /// Start streaming case2 from `seed`.
    pub fn start(seed: u64) -> Self {
        let mut sock = CanSocket::open(IFACE, 1 << 20).expect("source socket");
        let scenario = Scenario::builtin("case2").expect("scenario case2");
        let mut sim = Simulator::new(&scenario, seed).expect("simulator");
        let stop = Arc::new(AtomicBool::new(false));
        let k = Arc::new(AtomicUsize::new(0));
        let faults: Arc<Mutex<VecDeque<Fault>>> = Arc::new(Mutex::new(VecDeque::new()));
        let send_errors = Arc::new(AtomicUsize::new(0));
        let (s, kk, ff, se) = (stop.clone(), k.clone(), faults.clone(), send_errors.clone());
        let period = Duration::from_secs_f64(1e-3 / speed());
        let handle = std::thread::spawn(move || {
            let cat = Catalog::load();
            let mut out = Vec::new();
            let mut sent = Vec::new();
            let mut drop_left = 0usize;
            let t0 = Instant::now();
            let mut n = 0u32;
            while !s.load(Ordering::Relaxed) {
                out.clear();
                let truth = sim.step(&mut out);
                let idx = kk.fetch_add(1, Ordering::Relaxed);
                n += 1;
                let fault = if drop_left == 0 {
                    ff.lock().unwrap_or_else(|e| e.into_inner()).pop_front()
                } else {
                    None
                };
                if let Some(Fault::Drop(d)) = fault {
                    drop_left = d;
                }
                if drop_left > 0 {
                    drop_left -= 1;
                } else {
                    let mut frames: Vec<Frame> = out.iter().map(|tf| tf.frame).collect();
                    match &fault {
                        Some(Fault::Duplicate) => {
                            if let Some(f0) = frames.first().copied() {
                                frames.insert(1, f0);
                            }
                        }
                        Some(Fault::SetRaw { msg, signal, raw }) => {
                            let m = cat.sensor(msg);
                            for f in frames.iter_mut().filter(|f| f.id() == m.id) {
                                *f = with_raw(m, f, signal, *raw);
                            }
                        }
                        _ => {}
                    }
                    let mut gone = false;
                    for f in &frames {
                        if let Err(e) = sock.send(f) {
                            se.fetch_add(1, Ordering::Relaxed);
                            gone |= matches!(e.raw_os_error(), Some(libc::ENODEV | libc::ENXIO));
                        }
                    }
                    // the interface was deleted: reopen by name (once per sample) when it is back
                    if gone {
                        if let Ok(n) = CanSocket::open(IFACE, 1 << 20) {
                            sock = n;
                        }
                    }
                    sent.push((idx, truth.counter));
                }
                let next = t0 + period * n;
                if let Some(d) = next.checked_duration_since(Instant::now()) {
                    std::thread::sleep(d);
                }
            }
            sent
        });
        Self {
            stop,
            k,
            faults,
            send_errors,
            handle: Some(handle),
        }
    }

    /// Samples generated so far.
    pub fn samples(&self) -> usize {
        self.k.load(Ordering::Relaxed)
    }

    /// Wait until `n` more samples were generated (timeout scaled by the speed).
    pub fn advance(&self, n: usize) {
        let target = self.samples() + n;
        let t = Duration::from_secs_f64(n as f64 * 1e-3 / speed() * 5.0 + 10.0);
        assert!(
            wait_until(t, || self.samples() >= target),
            "the source stalled"
        );
    }

    /// Queue a fault for the next sample and wait until it has been applied.
    pub fn inject(&self, f: Fault) {
        let extra = if let Fault::Drop(d) = f { d } else { 0 };
        self.faults
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .push_back(f);
        self.advance(2 + extra);
    }

    /// Stop; returns (sample index, counter) of every sample sent.
    pub fn finish(mut self) -> Vec<(usize, u8)> {
        self.stop.store(true, Ordering::Relaxed);
        self.handle
            .take()
            .map(|h| h.join().expect("source thread"))
            .unwrap_or_default()
    }
}

impl Drop for Source {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
    }
}
