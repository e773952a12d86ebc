//! Shared helpers: binaries, processes with timeouts, the test config, the DBC catalogue,
//! frame capture, and the analysis of a captured bus (samples, estimate sets, status frames).
//!
//! Every wait has a timeout; every spawned process is killed when its guard drops.

#![allow(dead_code)]

use crate::can::{CanSocket, Rx};
use hodo_can::dbc::{crc::crc8_j1850, Database, Message};
use hodo_can::frame::{CanId, Frame, FrameKind};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Stdio};
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::{Arc, Mutex, MutexGuard};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

/// The interface every test uses (both buses map to it, as in the default config).
pub const IFACE: &str = "vcan0";

/// Tests share vcan0: one at a time even if libtest runs threads.
pub fn serial() -> MutexGuard<'static, ()> {
    static LOCK: Mutex<()> = Mutex::new(());
    LOCK.lock().unwrap_or_else(|e| e.into_inner())
}

/// Simulator slow-down (`--speed`): the VM cannot carry 1 kHz × 9 frames reliably.
pub fn speed() -> f64 {
    std::env::var("VCAN_SPEED")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(0.1)
}

/// The gateway binary.
pub fn gateway_bin() -> PathBuf {
    PathBuf::from(env!("CARGO_BIN_EXE_hodo-gateway"))
}

/// The simulator binary, next to the gateway's (`cargo build -p vcan-sim`).
pub fn sim_bin() -> PathBuf {
    let p = gateway_bin().with_file_name("vcan-sim");
    assert!(
        p.exists(),
        "{} is missing: build it first with `cargo build -p vcan-sim`",
        p.display()
    );
    p
}

/// A fresh scratch directory for one test.
pub fn workdir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join("hodo-vcan").join(name);
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).expect("create workdir");
    d
}

/// The gateway config the tests use: both buses on vcan0, a large receive buffer, and the
/// cycle timing of the bus as it runs here: the simulator slowed to `speed()` sends a sample
/// every 1/speed ms, so `cycle.sample_period_us` (wall-clock cycle assembly and watchdog; the
/// estimators' own dt comes from `[estimator]`, unchanged) is scaled by 1/speed, the bounded
/// wait is 1.5 periods (the VM can stall a sender for milliseconds inside a sample; the core
/// accepts up to 2 periods) and the stale timeout 20 periods.
pub fn write_config(dir: &Path) -> PathBuf {
    let (period_us, wait_us) = cycle_timing_us();
    let text = format!(
        "# written by tests/vcan (simulator speed {})\n[interfaces]\nsensors = \"{IFACE}\"\ngateway = \"{IFACE}\"\n\n\
         [cycle]\nsample_period_us = {period_us}\nbounded_wait_us = {}\nstale_timeout_ms = {}\nspeed = {}\n\n\
         [realtime]\nrcvbuf_bytes = 8388608\n",
        speed(),
        wait_us,
        (period_us * 20 / 1000).max(5),
        1000.0 / period_us as f64,
    );
    let p = dir.join("gateway.toml");
    std::fs::write(&p, text).expect("write config");
    p
}

/// `(cycle.sample_period_us, cycle.bounded_wait_us)` of the test config ([`write_config`]).
pub fn cycle_timing_us() -> (u64, u64) {
    let period_us = ((1000.0 / speed()).round() as u64).clamp(1000, 100_000);
    (period_us, period_us * 3 / 2)
}

/// Per sample on the bus, in bus order: (counter, sensor frames, spread from its first to its
/// last frame in ns, by kernel receive time). A frame joins the most recent of the last 4
/// samples with its counter (as [`Timeline`] does), so a straggler after the next sample
/// started still counts for its own; an older one starts no sample.
pub fn sample_spreads(
    cat: &Catalog,
    frames: impl IntoIterator<Item = (u64, Frame)>,
) -> Vec<(u8, usize, u64)> {
    let mut v: Vec<(u8, usize, u64, u64)> = Vec::new();
    for (t, f) in frames {
        if !cat.is_sensor(&f)
            || cat
                .sensors
                .message_by_id(f.id())
                .is_some_and(|m| m.len != f.len())
        {
            continue;
        }
        let Some(c) = cat.counter(&f) else { continue };
        let n = v.len();
        match (n.saturating_sub(4)..n).rev().find(|&k| v[k].0 == c) {
            Some(k) => {
                v[k].1 += 1;
                v[k].3 = v[k].3.max(t);
            }
            None if v.last().is_some_and(|l| (c.wrapping_sub(l.0) as i8) <= 0) => {}
            None => v.push((c, 1, t, t)),
        }
    }
    v.into_iter()
        .map(|(c, n, a, b)| (c, n, b.saturating_sub(a)))
        .collect()
}

/// [`sample_spreads`] of a timeline's received frames (kernel timestamps), checked to cut the
/// samples as the timeline does.
pub fn timeline_spreads(cat: &Catalog, tl: &Timeline) -> Vec<(u8, usize, u64)> {
    let spreads = sample_spreads(cat, tl.rx.iter().map(|r| (r.ts_ns, r.frame)));
    assert_eq!(
        spreads.len(),
        tl.samples.len(),
        "sample cut differs from the timeline's"
    );
    spreads
}

/// A spawned process, killed on drop; stdout and stderr go to files.
#[derive(Debug)]
pub struct Proc {
    /// Display name.
    pub name: String,
    child: Option<Child>,
    /// Stdout file.
    pub out: PathBuf,
    /// Stderr file.
    pub err: PathBuf,
    status: Option<ExitStatus>,
}

impl Proc {
    /// Spawn `cmd` with output to `dir/<name>.out|.err`.
    pub fn spawn(name: &str, dir: &Path, mut cmd: Command) -> Self {
        let out = dir.join(format!("{name}.out"));
        let err = dir.join(format!("{name}.err"));
        cmd.stdin(Stdio::null())
            .stdout(std::fs::File::create(&out).expect("stdout file"))
            .stderr(std::fs::File::create(&err).expect("stderr file"));
        let child = cmd
            .spawn()
            .unwrap_or_else(|e| panic!("cannot start {name} ({cmd:?}): {e}"));
        Self {
            name: name.into(),
            child: Some(child),
            out,
            err,
            status: None,
        }
    }

    /// Still running?
    pub fn alive(&mut self) -> bool {
        self.try_status().is_none()
    }

    fn try_status(&mut self) -> Option<ExitStatus> {
        if self.status.is_none() {
            if let Some(c) = self.child.as_mut() {
                self.status = c.try_wait().ok().flatten();
            }
        }
        self.status
    }

    /// Wait up to `t` for exit.
    pub fn wait_timeout(&mut self, t: Duration) -> Option<ExitStatus> {
        let end = Instant::now() + t;
        loop {
            if let Some(s) = self.try_status() {
                return Some(s);
            }
            if Instant::now() >= end {
                return None;
            }
            std::thread::sleep(Duration::from_millis(20));
        }
    }

    /// SIGINT, wait up to `t`, then SIGKILL. Returns the exit status (None if it had to be killed).
    pub fn stop(&mut self, t: Duration) -> Option<ExitStatus> {
        if let Some(s) = self.try_status() {
            return Some(s);
        }
        if let Some(c) = self.child.as_ref() {
            // SAFETY: signalling our own child by pid.
            unsafe { libc::kill(c.id() as libc::pid_t, libc::SIGINT) };
        }
        if let Some(s) = self.wait_timeout(t) {
            return Some(s);
        }
        if let Some(c) = self.child.as_mut() {
            let _ = c.kill();
            let _ = c.wait();
        }
        None
    }

    /// Send a signal to the process (if it is still running).
    pub fn signal(&mut self, sig: libc::c_int) {
        if self.try_status().is_none() {
            if let Some(c) = self.child.as_ref() {
                // SAFETY: signalling our own child by pid.
                unsafe { libc::kill(c.id() as libc::pid_t, sig) };
            }
        }
    }

    /// Stdout so far.
    pub fn stdout(&self) -> String {
        std::fs::read_to_string(&self.out).unwrap_or_default()
    }
    /// Stderr so far.
    pub fn stderr(&self) -> String {
        std::fs::read_to_string(&self.err).unwrap_or_default()
    }
    /// Stderr's last lines, for messages.
    pub fn stderr_tail(&self) -> String {
        let s = self.stderr();
        let lines: Vec<&str> = s.lines().collect();
        lines[lines.len().saturating_sub(15)..].join("\n")
    }
    /// Fails the test if the process panicked (its stderr says so).
    pub fn assert_no_panic(&self) {
        let e = self.stderr();
        assert!(
            !e.contains("panicked"),
            "{} panicked:\n{}",
            self.name,
            self.stderr_tail()
        );
    }
}

impl Drop for Proc {
    fn drop(&mut self) {
        if let Some(c) = self.child.as_mut() {
            if self.status.is_none() && c.try_wait().ok().flatten().is_none() {
                let _ = c.kill();
                let _ = c.wait();
            }
        }
    }
}

/// Run a command to completion within `t`; returns (status, stdout, stderr). Killed at timeout.
pub fn run_timeout(mut cmd: Command, t: Duration) -> (Option<ExitStatus>, String, String) {
    let dir = std::env::temp_dir().join("hodo-vcan");
    let _ = std::fs::create_dir_all(&dir);
    static N: AtomicUsize = AtomicUsize::new(0);
    let name = format!("cmd{}", N.fetch_add(1, Ordering::Relaxed));
    let prog = format!("{:?}", cmd.get_program());
    cmd.stdin(Stdio::null());
    let mut p = Proc::spawn(&name, &dir, cmd);
    p.name = prog;
    let st = p.wait_timeout(t);
    if st.is_none() {
        p.stop(Duration::from_secs(1));
    }
    (st, p.stdout(), p.stderr())
}

/// `cansend IFACE SPEC` (5 s timeout); panics if it fails.
pub fn cansend(spec: &str) {
    let mut c = Command::new("cansend");
    c.args([IFACE, spec]);
    let (st, _, err) = run_timeout(c, Duration::from_secs(10));
    assert!(
        st.is_some_and(|s| s.success()),
        "cansend {IFACE} {spec} failed: {st:?} {err}"
    );
}

/// Poll `cond` every 20 ms until true or `t` passed.
pub fn wait_until(t: Duration, mut cond: impl FnMut() -> bool) -> bool {
    let end = Instant::now() + t;
    while Instant::now() < end {
        if cond() {
            return true;
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    cond()
}

/// Everything received on an interface by a background thread.
#[derive(Debug)]
pub struct Capture {
    stop: Arc<AtomicBool>,
    count: Arc<AtomicUsize>,
    frames: Arc<Mutex<Vec<Rx>>>,
    handle: Option<JoinHandle<Result<(), String>>>,
}

impl Capture {
    /// Start capturing on `iface` (the socket is bound before this returns).
    pub fn start(iface: &str) -> Self {
        let open = |iface: &str| {
            let sock = CanSocket::open(iface, 16 << 20)?;
            sock.set_read_timeout(Some(Duration::from_millis(50)))?;
            Ok::<_, std::io::Error>(sock)
        };
        let mut sock = open(iface).unwrap_or_else(|e| panic!("open {iface}: {e}"));
        let name = iface.to_string();
        let stop = Arc::new(AtomicBool::new(false));
        let count = Arc::new(AtomicUsize::new(0));
        let frames = Arc::new(Mutex::new(Vec::with_capacity(100_000)));
        let (s, c, f) = (stop.clone(), count.clone(), frames.clone());
        let handle = std::thread::spawn(move || {
            while !s.load(Ordering::Relaxed) {
                match sock.recv() {
                    Ok(Some(rx)) => {
                        f.lock().unwrap_or_else(|e| e.into_inner()).push(rx);
                        c.fetch_add(1, Ordering::Relaxed);
                    }
                    Ok(None) => {}
                    // the interface went down (ENETDOWN): keep listening
                    Err(e) if e.raw_os_error() == Some(libc::ENETDOWN) => {
                        std::thread::sleep(Duration::from_millis(20))
                    }
                    // the interface was deleted (ENODEV): reopen by name once it is back
                    Err(e) if e.raw_os_error() == Some(libc::ENODEV) => {
                        while !s.load(Ordering::Relaxed) {
                            std::thread::sleep(Duration::from_millis(2));
                            if let Ok(n) = open(&name) {
                                sock = n;
                                break;
                            }
                        }
                    }
                    Err(e) => return Err(e.to_string()),
                }
            }
            Ok(())
        });
        Self {
            stop,
            count,
            frames,
            handle: Some(handle),
        }
    }
    /// Frames so far.
    pub fn count(&self) -> usize {
        self.count.load(Ordering::Relaxed)
    }
    /// A copy of the frames so far.
    pub fn snapshot(&self) -> Vec<Rx> {
        self.frames
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .clone()
    }
    /// Stop and return everything.
    pub fn finish(mut self) -> Vec<Rx> {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(h) = self.handle.take() {
            match h.join() {
                Ok(Ok(())) => {}
                Ok(Err(e)) => panic!("capture failed: {e}"),
                Err(_) => panic!("capture thread panicked"),
            }
        }
        std::mem::take(&mut *self.frames.lock().unwrap_or_else(|e| e.into_inner()))
    }
}

impl Drop for Capture {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
    }
}

/// The catalogue, resolved by name from the project's DBC files.
#[derive(Debug)]
pub struct Catalog {
    /// sensors.dbc
    pub sensors: Database,
    /// gateway.dbc
    pub gateway: Database,
    /// truth.dbc
    pub truth: Database,
}

impl Catalog {
    /// Load the builtin DBC files.
    pub fn load() -> Self {
        let mut dbs = Database::builtin().expect("builtin DBC files parse");
        let mut take = |needle: &str| {
            let i = dbs
                .iter()
                .position(|d| d.origin.contains(needle))
                .unwrap_or_else(|| panic!("no {needle} DBC"));
            dbs.remove(i)
        };
        let sensors = take("sensors");
        let gateway = take("gateway");
        let truth = take("truth");
        Self {
            sensors,
            gateway,
            truth,
        }
    }
    /// Gateway-bus message by name.
    pub fn gw(&self, name: &str) -> &Message {
        self.gateway
            .message_by_name(name)
            .unwrap_or_else(|| panic!("gateway.dbc has no {name}"))
    }
    /// Sensor-bus message by name.
    pub fn sensor(&self, name: &str) -> &Message {
        self.sensors
            .message_by_name(name)
            .unwrap_or_else(|| panic!("sensors.dbc has no {name}"))
    }
    /// Is this a sensor frame (known id, data)?
    pub fn is_sensor(&self, f: &Frame) -> bool {
        f.kind() == FrameKind::Data && self.sensors.message_by_id(f.id()).is_some()
    }
    /// The output messages of one cycle, in a fixed order: Joint1..3_Estimates, InteractionForce.
    pub fn estimate_names() -> [&'static str; 4] {
        [
            "Joint1_Estimates",
            "Joint2_Estimates",
            "Joint3_Estimates",
            "InteractionForce",
        ]
    }
    /// Index 0..4 in [`Catalog::estimate_names`] of an estimate frame.
    pub fn estimate_slot(&self, f: &Frame) -> Option<usize> {
        if f.kind() != FrameKind::Data {
            return None;
        }
        Self::estimate_names()
            .iter()
            .position(|n| self.gw(n).id == f.id())
    }
    /// Is this a GatewayStatus frame?
    pub fn is_status(&self, f: &Frame) -> bool {
        f.kind() == FrameKind::Data && self.gw("GatewayStatus").id == f.id()
    }
    /// Sent by the gateway (estimates, force, status, assist command)?
    pub fn is_gateway_output(&self, f: &Frame) -> bool {
        f.kind() == FrameKind::Data
            && self
                .gateway
                .message_by_id(f.id())
                .is_some_and(|m| m.sender == "Gateway")
    }
    /// A signal of a frame by name (message found by id in any catalogue).
    pub fn value(&self, f: &Frame, signal: &str) -> Option<f64> {
        let m = self
            .sensors
            .message_by_id(f.id())
            .or_else(|| self.gateway.message_by_id(f.id()))
            .or_else(|| self.truth.message_by_id(f.id()))?;
        let s = m.signal(signal)?;
        m.decode_signal(f, s).ok().flatten()
    }
    /// Sample counter of a sensor frame.
    pub fn counter(&self, f: &Frame) -> Option<u8> {
        self.value(f, "Counter").map(|v| v as u8)
    }
    /// CRC-8 check of an output frame (last byte over all bytes before it).
    pub fn crc_ok(f: &Frame) -> bool {
        let d = f.data();
        !d.is_empty() && crc8_j1850(&d[..d.len() - 1]) == d[d.len() - 1]
    }
}

/// The id of a message, for building frames.
pub fn id_of(m: &Message) -> CanId {
    m.id
}

/// One 1 kHz sample as seen on the bus.
#[derive(Debug, Clone)]
pub struct Sample {
    /// Its Counter.
    pub counter: u8,
    /// Sensor frames seen.
    pub frames: usize,
    /// Kernel time of its last sensor frame.
    pub last_ts_ns: u64,
    /// Index (in the capture) of its first frame.
    pub first_idx: usize,
    /// Index (in the capture) of its last frame.
    pub last_idx: usize,
}

/// One set of estimate frames (one per cycle).
#[derive(Debug, Clone)]
pub struct EstSet {
    /// The frames' Counter.
    pub counter: u8,
    /// Capture index per slot (Joint1..3_Estimates, InteractionForce).
    pub idx: [Option<usize>; 4],
    /// Sample it answers: the gateway closes one cycle per sample, in order, and its output
    /// Counter is its own cycle index, so set n answers the n-th sample that arrived after the
    /// gateway was up (its first GatewayStatus frame). None if there is no such sample.
    pub sample: Option<usize>,
    /// Kernel time of its first frame.
    pub ts_ns: u64,
}

impl EstSet {
    /// All four frames present?
    pub fn complete(&self) -> bool {
        self.idx.iter().all(Option::is_some)
    }
}

/// The capture, cut into samples, estimate sets and status frames.
#[derive(Debug)]
pub struct Timeline {
    /// All frames.
    pub rx: Vec<Rx>,
    /// Samples in bus order.
    pub samples: Vec<Sample>,
    /// Estimate sets in bus order.
    pub sets: Vec<EstSet>,
    /// Indices of GatewayStatus frames.
    pub status: Vec<usize>,
    /// Sample index current when each status frame arrived.
    pub status_sample: Vec<Option<usize>>,
    /// Output frames whose CRC is wrong.
    pub bad_crc: usize,
}

impl Timeline {
    /// Cut a capture.
    pub fn new(cat: &Catalog, rx: Vec<Rx>) -> Self {
        let mut samples: Vec<Sample> = Vec::new();
        let mut sets: Vec<EstSet> = Vec::new();
        let mut status = Vec::new();
        let mut status_sample = Vec::new();
        let mut bad_crc = 0;
        for (i, r) in rx.iter().enumerate() {
            let f = &r.frame;
            if cat.is_sensor(f) {
                // wrong-length frames cannot be decoded: not part of any sample
                if cat
                    .sensors
                    .message_by_id(f.id())
                    .is_some_and(|m| m.len != f.len())
                {
                    continue;
                }
                let Some(c) = cat.counter(f) else { continue };
                // a late or duplicate frame joins the recent sample with its counter
                let n = samples.len();
                match (n.saturating_sub(4)..n)
                    .rev()
                    .find(|&k| samples[k].counter == c)
                {
                    Some(k) => {
                        let s = &mut samples[k];
                        s.frames += 1;
                        if k + 1 == n {
                            s.last_ts_ns = r.ts_ns;
                            s.last_idx = i;
                        }
                    }
                    // a straggler of an older sample (e.g. a re-sent frame) starts no sample:
                    // the gateway counts it late and opens no cycle for it
                    None if samples
                        .last()
                        .is_some_and(|l| (c.wrapping_sub(l.counter) as i8) <= 0) => {}
                    None => samples.push(Sample {
                        counter: c,
                        frames: 1,
                        last_ts_ns: r.ts_ns,
                        first_idx: i,
                        last_idx: i,
                    }),
                }
            } else if let Some(slot) = cat.estimate_slot(f) {
                if !Catalog::crc_ok(f) {
                    bad_crc += 1;
                }
                let Some(c) = cat.value(f, "Counter").map(|v| v as u8) else {
                    continue;
                };
                let open = sets
                    .last_mut()
                    .filter(|s| s.counter == c && s.idx[slot].is_none());
                match open {
                    Some(s) => s.idx[slot] = Some(i),
                    None => {
                        let mut idx = [None; 4];
                        idx[slot] = Some(i);
                        sets.push(EstSet {
                            counter: c,
                            idx,
                            sample: None,
                            ts_ns: r.ts_ns,
                        });
                    }
                }
            } else if cat.is_status(f) {
                if !Catalog::crc_ok(f) {
                    bad_crc += 1;
                }
                status.push(i);
                status_sample.push(samples.len().checked_sub(1));
            }
        }
        let up = status.first().copied().unwrap_or(usize::MAX);
        let base = samples
            .iter()
            .position(|s| s.first_idx > up)
            .unwrap_or(samples.len());
        for (n, set) in sets.iter_mut().enumerate() {
            set.sample = Some(base + n).filter(|&k| k < samples.len());
        }
        Self {
            rx,
            samples,
            sets,
            status,
            status_sample,
            bad_crc,
        }
    }

    /// A frame by capture index.
    pub fn frame(&self, i: usize) -> &Frame {
        &self.rx[i].frame
    }

    /// Status value of the status frame `k` (index into `status`).
    pub fn status_value(&self, cat: &Catalog, k: usize, sig: &str) -> f64 {
        cat.value(self.frame(self.status[k]), sig)
            .unwrap_or_else(|| panic!("GatewayStatus.{sig} missing"))
    }

    /// Change of a GatewayStatus total from the first status frame to the last.
    pub fn status_delta(&self, cat: &Catalog, sig: &str) -> usize {
        let last = self.status.len() - 1;
        (self.status_value(cat, last, sig) as usize)
            .wrapping_sub(self.status_value(cat, 0, sig) as usize)
            % 65536
    }

    /// Frames on the bus between the first and the last status frame that are neither sensor
    /// frames nor the gateway's outputs (what the gateway counts as unknown ids), and the
    /// gateway's own outputs in that window (counted too if its socket sees them).
    pub fn foreign_between_status(&self, cat: &Catalog) -> (usize, usize) {
        let (a, b) = (self.status[0], self.status[self.status.len() - 1]);
        let w = &self.rx[a + 1..b];
        let data = |r: &&Rx| r.frame.kind() == FrameKind::Data;
        let foreign = w
            .iter()
            .filter(data)
            .filter(|r| !cat.is_sensor(&r.frame) && !cat.is_gateway_output(&r.frame))
            .count();
        let own = w
            .iter()
            .filter(data)
            .filter(|r| cat.is_gateway_output(&r.frame))
            .count();
        (foreign, own)
    }

    /// Estimate-set counters consecutive mod 256? Returns the list of (position, prev, next) breaks.
    pub fn counter_breaks(&self) -> Vec<(usize, u8, u8)> {
        self.sets
            .windows(2)
            .enumerate()
            .filter(|(_, w)| w[1].counter != w[0].counter.wrapping_add(1))
            .map(|(i, w)| (i + 1, w[0].counter, w[1].counter))
            .collect()
    }

    /// Latency (µs) of each set from the last sensor frame of its sample to its first frame.
    pub fn latencies_us(&self) -> Vec<f64> {
        self.sets
            .iter()
            .filter_map(|s| {
                let smp = &self.samples[s.sample?];
                Some((s.ts_ns as f64 - smp.last_ts_ns as f64) / 1e3)
            })
            .collect()
    }
}

/// Percentile of a sample (nearest rank), NaN if empty.
pub fn percentile(v: &[f64], p: f64) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    let mut s = v.to_vec();
    s.sort_by(f64::total_cmp);
    let k = ((p / 100.0) * (s.len() - 1) as f64).round() as usize;
    s[k.min(s.len() - 1)]
}

/// Print timing figures of a run, marked as not representative under TCG.
pub fn print_timing(label: &str, tl: &Timeline) {
    let lat = tl.latencies_us();
    let rate = match (tl.sets.first(), tl.sets.last()) {
        (Some(a), Some(b)) if b.ts_ns > a.ts_ns => {
            (tl.sets.len() - 1) as f64 / ((b.ts_ns - a.ts_ns) as f64 / 1e9)
        }
        _ => f64::NAN,
    };
    let in_vm = std::path::Path::new("/sys/class/dmi/id/sys_vendor").exists()
        && std::fs::read_to_string("/sys/class/dmi/id/sys_vendor")
            .unwrap_or_default()
            .contains("QEMU");
    println!(
        "TIMING {label}: cycle rate {rate:.1} Hz (simulator at speed {} = nominal {:.0} Hz); \
         end-to-end latency last sensor frame -> estimate frame over {} cycles: median {:.0} us, \
         p90 {:.0} us, p99 {:.0} us, max {:.0} us",
        speed(),
        1000.0 * speed(),
        lat.len(),
        percentile(&lat, 50.0),
        percentile(&lat, 90.0),
        percentile(&lat, 99.0),
        percentile(&lat, 100.0),
    );
    if in_vm {
        println!("TIMING {label}: measured inside a qemu TCG VM (emulated CPU, no KVM): NOT representative of the robot PC");
    }
}
