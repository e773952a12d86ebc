//! A running gateway on vcan0 with the test's capture and a `candump -L` recorder.

#![allow(dead_code)]

use crate::common::*;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Duration;

/// Id of the frames that probe whether the gateway is up (an unknown id to it).
pub const PROBE_ID: u16 = 0x7FE;

/// Gateway + capture (+ optional candump) on vcan0.
#[derive(Debug)]
pub struct Session {
    /// Scratch directory.
    pub dir: PathBuf,
    /// The capture (started first, so it sees everything).
    pub capture: Option<Capture>,
    /// `candump -L vcan0` into `dir/candump.log`.
    pub candump: Option<Proc>,
    /// `hodo-gateway run`.
    pub gateway: Option<Proc>,
}

/// Socket receive buffer of the `candump` recorder (bytes, `candump -r`; as root it may exceed
/// `rmem_max`): about 10,000 frames at ≈ 800 B of kernel memory each, some 0.7 s of the test
/// bus (≈ 15 frames per ms), so a TCG stall of the recorder does not overflow it.
const CANDUMP_RCVBUF_BYTES: &str = "8388608";

/// Start `candump -L -d vcan0 > file` and wait until it really listens (probe frames 0x7FF,
/// removed from the file by [`strip_probes`]): exec is slow in the VM. `-d` reports the frames
/// its socket dropped as `DROPCOUNT` lines ([`candump_drops`]), so a test can tell a stall of
/// the recorder from a frame the gateway did not send.
pub fn start_candump(dir: &Path, file: &str) -> Proc {
    let mut c = Command::new("timeout");
    c.args([
        "300",
        "candump",
        "-L",
        "-d",
        "-r",
        CANDUMP_RCVBUF_BYTES,
        IFACE,
    ]);
    let p = Proc::spawn(file, dir, c);
    let ok = wait_until(Duration::from_secs(30), || {
        cansend("7FF#00");
        std::thread::sleep(Duration::from_millis(100));
        p.stdout().contains(" 7FF#00")
    });
    assert!(
        ok,
        "candump -L {IFACE} did not start within 30 s: {}",
        p.stderr_tail()
    );
    p
}

/// candump -L lines without the probe frames (`DROPCOUNT` reports kept: see
/// [`candump_drops`]; [`parse_candump_line`](crate::can::parse_candump_line) skips them).
pub fn strip_probes(text: &str) -> Vec<String> {
    text.lines()
        .filter(|l| !l.ends_with(" 7FF#00") && !l.trim().is_empty())
        .map(String::from)
        .collect()
}

/// Frames the recorder's socket dropped: the largest `(total drops N)` of candump's `-d`
/// reports (`DROPCOUNT: dropped 2 CAN frames on 'vcan0' socket (total drops 5)`), 0 without.
pub fn candump_drops(lines: &[String]) -> u64 {
    lines
        .iter()
        .filter(|l| l.starts_with("DROPCOUNT"))
        .filter_map(|l| {
            let n = l.rsplit_once("(total drops ")?.1.strip_suffix(')')?;
            n.trim().parse::<u64>().ok()
        })
        .max()
        .unwrap_or(0)
}

impl Session {
    /// Capture, optionally candump, then the gateway with the test config; waits until the
    /// gateway is up (its first GatewayStatus frame) or fails with its stderr.
    pub fn start(name: &str, with_candump: bool) -> Self {
        Self::start_with(name, with_candump, write_config)
    }

    /// [`Session::start`] with the config file written by `config(dir)`.
    pub fn start_with(
        name: &str,
        with_candump: bool,
        config: impl FnOnce(&Path) -> PathBuf,
    ) -> Self {
        let dir = workdir(name);
        let capture = Capture::start(IFACE);
        let candump = with_candump.then(|| start_candump(&dir, "candump"));
        let cfg = config(&dir);
        let mut c = Command::new(gateway_bin());
        c.arg("run")
            .arg("--config")
            .arg(&cfg)
            .env("RUST_BACKTRACE", "1");
        let gateway = Proc::spawn("gateway", &dir, c);
        let mut s = Self {
            dir,
            capture: Some(capture),
            candump,
            gateway: Some(gateway),
        };
        s.wait_gateway_up();
        s
    }

    /// The core's clock runs on received frames, so a silent bus gets no GatewayStatus: probe
    /// with unknown-id frames (0x7FE, counted by the gateway as unknown ids) every 200 ms until
    /// the first GatewayStatus appears.
    fn wait_gateway_up(&mut self) {
        let cat = Catalog::load();
        let status_id = cat.gw("GatewayStatus").id;
        let probe = hodo_can::frame::Frame::classic(
            hodo_can::frame::CanId::standard(PROBE_ID).expect("id"),
            &[0],
        )
        .expect("probe");
        let sock = crate::can::CanSocket::open(IFACE, 1 << 16).expect("probe socket");
        let cap = self.capture.as_ref().expect("capture");
        let gw = self.gateway.as_mut().expect("gateway");
        let up = wait_until(Duration::from_secs(60), || {
            if !gw.alive() {
                return true;
            }
            let _ = sock.send(&probe);
            std::thread::sleep(Duration::from_millis(200));
            cap.snapshot().iter().any(|r| r.frame.id() == status_id)
        });
        if !gw.alive() {
            panic!(
                "`hodo-gateway run` exited at start ({:?}); stderr:\n{}",
                gw.wait_timeout(Duration::ZERO),
                gw.stderr_tail()
            );
        }
        assert!(
            up,
            "`hodo-gateway run` sent no GatewayStatus within 60 s of probing; stderr:\n{}",
            gw.stderr_tail()
        );
    }

    /// Gateway still running (fails with its stderr if not).
    pub fn assert_gateway_alive(&mut self, when: &str) {
        let gw = self.gateway.as_mut().expect("gateway");
        assert!(
            gw.alive(),
            "the gateway died {when}: {:?}\n{}",
            gw.wait_timeout(Duration::ZERO),
            gw.stderr_tail()
        );
        gw.assert_no_panic();
    }

    /// Number of captured frames so far.
    pub fn captured(&self) -> usize {
        self.capture.as_ref().map_or(0, Capture::count)
    }

    /// Run vcan-sim case2 on vcan0 to completion (timeout scaled by the speed).
    pub fn run_sim(&self, duration_s: f64, seed: u64) -> Proc {
        let mut c = Command::new(sim_bin());
        c.args(["--scenario", "case2", "--iface", IFACE])
            .arg("--duration")
            .arg(format!("{duration_s}"))
            .arg("--seed")
            .arg(seed.to_string())
            .arg("--speed")
            .arg(format!("{}", speed()));
        let mut p = Proc::spawn("vcan-sim", &self.dir, c);
        let limit = Duration::from_secs_f64(duration_s / speed() + 60.0);
        let st = p.wait_timeout(limit);
        assert!(
            st.is_some(),
            "vcan-sim did not finish within {limit:?}: {}",
            p.stderr_tail()
        );
        assert!(
            st.is_some_and(|s| s.success()),
            "vcan-sim failed ({st:?}):\n{}",
            p.stderr_tail()
        );
        p
    }

    /// Stop the gateway (SIGINT) after a grace period for the last status frames; stop the
    /// capture and candump. Returns (timeline frames, candump lines).
    pub fn finish(mut self) -> (Vec<crate::can::Rx>, Vec<String>, Proc) {
        std::thread::sleep(Duration::from_millis(500));
        let mut gw = self.gateway.take().expect("gateway");
        assert!(
            gw.alive(),
            "the gateway died: {:?}\n{}",
            gw.wait_timeout(Duration::ZERO),
            gw.stderr_tail()
        );
        let st = gw.stop(Duration::from_secs(10));
        gw.assert_no_panic();
        assert!(
            st.is_some(),
            "the gateway did not stop within 10 s of SIGINT"
        );
        let rx = self.capture.take().expect("capture").finish();
        let lines = match self.candump.take() {
            Some(mut p) => {
                std::thread::sleep(Duration::from_millis(300));
                p.stop(Duration::from_secs(5));
                strip_probes(&p.stdout())
            }
            None => Vec::new(),
        };
        (rx, lines, gw)
    }
}
