//! Fast candump log writer for the offline path (`--log FILE` as fast as possible).
//!
//! Produces exactly the bytes of [`hodo_gateway::candump::write_line`] (a test compares them
//! frame by frame, including every fall-back case), but appends whole lines into one large
//! buffer that is handed to the underlying writer in big chunks, with:
//! - the 10-digit seconds field formatted once per second of bus time (cached);
//! - the 6-digit microseconds from a 1000-entry, 3-digit table (two look-ups);
//! - the payload from a 256-entry, 2-character hex table.
//!
//! Frames the fast path does not cover (remote and error frames, frames with a raw DLC, very
//! long interface names) are formatted by `candump::format_line` itself into the same buffer.

use hodo_gateway::candump;
use hodo_gateway::frame::{CanId, FrameKind, TimedFrame};
use std::io::{self, Write};

const HEX: &[u8; 16] = b"0123456789ABCDEF";

/// `HEX2[b] = [hi, lo]`: the two upper-case hex digits of byte `b`.
const HEX2: [[u8; 2]; 256] = {
    let mut t = [[0u8; 2]; 256];
    let mut i = 0;
    while i < 256 {
        t[i] = [HEX[i >> 4], HEX[i & 0xF]];
        i += 1;
    }
    t
};

/// `DEC3[v] = three decimal digits of v`, v < 1000.
const DEC3: [[u8; 3]; 1000] = {
    let mut t = [[0u8; 3]; 1000];
    let mut i = 0;
    while i < 1000 {
        t[i] = [b'0' + (i / 100) as u8, b'0' + (i / 10 % 10) as u8, b'0' + (i % 10) as u8];
        i += 1;
    }
    t
};

/// Flush to the inner writer when the buffer holds this much.
const FLUSH_AT: usize = 1 << 20;
/// Longest line of the fast path: `(` 20-digit seconds `.` 6 `) ` 15-byte iface ` ` 8-digit id
/// `##F` 128 hex digits `\n`, rounded up.
const MAX_LINE: usize = 200;

/// A candump log writer with a large internal buffer (call [`LogWriter::flush`] at the end; it
/// is also flushed, ignoring errors, on drop).
#[derive(Debug)]
pub struct LogWriter<W: Write> {
    inner: W,
    buf: Vec<u8>,
    /// Seconds of the cached `(SSSSSSSSSS.` prefix, and the prefix.
    secs: u64,
    secs_text: Vec<u8>,
}

impl<W: Write> LogWriter<W> {
    /// Wrap `inner`.
    pub fn new(inner: W) -> Self {
        Self { inner, buf: Vec::with_capacity(FLUSH_AT + 4 * MAX_LINE), secs: u64::MAX, secs_text: Vec::with_capacity(24) }
    }

    /// Append the log line of `frame` (with its newline).
    #[inline]
    pub fn write_frame(&mut self, frame: &TimedFrame) -> io::Result<()> {
        let f = &frame.frame;
        let iface = frame.iface.as_str().as_bytes();
        if f.kind() != FrameKind::Data || f.raw_dlc().is_some() || iface.len() > 15 {
            candump::format_line(&mut self.buf, frame);
            self.buf.push(b'\n');
        } else {
            let ns = frame.time.as_nanos();
            let secs = ns / 1_000_000_000;
            let us = ((ns % 1_000_000_000) / 1_000) as usize;
            if secs != self.secs {
                self.secs = secs;
                self.secs_text.clear();
                self.secs_text.push(b'(');
                candump::push_decimal(&mut self.secs_text, secs, 10);
                self.secs_text.push(b'.');
            }
            let b = &mut self.buf;
            b.extend_from_slice(&self.secs_text);
            let (hi, lo) = (us / 1000, us % 1000);
            b.extend_from_slice(&DEC3[hi]);
            b.extend_from_slice(&DEC3[lo]);
            b.extend_from_slice(b") ");
            b.extend_from_slice(iface);
            b.push(b' ');
            match f.id() {
                CanId::Standard(raw) => {
                    let r = usize::from(raw);
                    b.extend_from_slice(&[HEX[(r >> 8) & 0xF], HEX[(r >> 4) & 0xF], HEX[r & 0xF]]);
                }
                CanId::Extended(raw) => {
                    let r = raw.to_be_bytes();
                    for x in r {
                        b.extend_from_slice(&HEX2[usize::from(x)]);
                    }
                }
            }
            b.push(b'#');
            if f.is_fd() {
                b.push(b'#');
                b.push(HEX[usize::from(f.flags().0 & 0xF)]);
            }
            for &x in f.data() {
                b.extend_from_slice(&HEX2[usize::from(x)]);
            }
            b.push(b'\n');
        }
        if self.buf.len() >= FLUSH_AT {
            self.drain()?;
        }
        Ok(())
    }

    fn drain(&mut self) -> io::Result<()> {
        self.inner.write_all(&self.buf)?;
        self.buf.clear();
        Ok(())
    }

    /// Write out everything buffered and flush the inner writer.
    pub fn flush(&mut self) -> io::Result<()> {
        self.drain()?;
        self.inner.flush()
    }
}

impl<W: Write> Drop for LogWriter<W> {
    fn drop(&mut self) {
        let _ = self.drain();
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use hodo_gateway::frame::{FdFlags, Frame, IfaceName, Timestamp};
    use rand::{RngExt, SeedableRng};

    fn reference(frames: &[TimedFrame]) -> Vec<u8> {
        let mut v = Vec::new();
        for f in frames {
            candump::write_line(&mut v, f).expect("vec");
        }
        v
    }

    fn ours(frames: &[TimedFrame]) -> Vec<u8> {
        let mut v = Vec::new();
        {
            let mut w = LogWriter::new(&mut v);
            for f in frames {
                w.write_frame(f).expect("vec");
            }
            w.flush().expect("vec");
        }
        v
    }

    #[test]
    fn byte_identical_to_candump_write_line() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(4);
        let ifaces = ["can0", "vcan9", "x", "abcdefghijklmno"].map(|s| IfaceName::new(s).expect("iface"));
        let mut frames = Vec::new();
        let mut t: u64 = 1_699_999_999_990_000_000;
        for k in 0..20_000 {
            t += rng.random_range(0..3_000_000u64);
            let len = usize::from(hodo_gateway::frame::FD_LENGTHS[rng.random_range(0..16usize)]);
            let data: Vec<u8> = (0..len).map(|_| rng.random::<u8>()).collect();
            let ext = rng.random::<bool>();
            let id = if ext { CanId::extended(rng.random_range(0..(1u32 << 29))) } else { CanId::standard(rng.random_range(0..0x800u16)) };
            let Some(id) = id else { continue };
            let frame = match k % 5 {
                0 | 1 => Frame::fd(id, &data, FdFlags(rng.random_range(0..16u8))).ok(),
                2 => Frame::classic(id, &data[..len.min(8)]).ok(),
                3 => Frame::remote(id, (len % 9) as u8).ok(),
                _ if k % 2 == 0 => Frame::classic(id, &[0x5A; 8]).ok().and_then(|f| f.with_raw_dlc(9 + (k % 7) as u8).ok()),
                _ => Frame::error(id.raw() & 0x1FFF_FFFF, &data[..len.min(8)]).ok(),
            };
            let Some(frame) = frame else { continue };
            // Also times far from the default epoch (short and long second fields).
            let time = match k % 97 {
                0 => Timestamp::from_nanos(rng.random_range(0..5_000_000_000u64)),
                1 => Timestamp::from_nanos(u64::MAX - rng.random_range(0..1_000_000_000u64)),
                _ => Timestamp::from_nanos(t),
            };
            frames.push(TimedFrame { time, iface: ifaces[k % 4], frame });
        }
        assert!(frames.len() > 15_000);
        assert_eq!(String::from_utf8(ours(&frames)).expect("utf8"), String::from_utf8(reference(&frames)).expect("utf8"));
    }

    #[test]
    fn simulator_log_is_byte_identical() {
        let s = hodo_gateway::sim::Scenario::builtin("case2-faults").expect("s");
        let opts = hodo_gateway::sim::SimOptions { truth_iface: IfaceName::new("vcan9"), operator_enable: true, ..Default::default() };
        let mut sim = hodo_gateway::sim::Simulator::with_options(&s, 3, opts).expect("sim");
        let mut frames = Vec::new();
        for _ in 0..3000 {
            sim.step(&mut frames);
        }
        assert_eq!(ours(&frames), reference(&frames));
    }
}
