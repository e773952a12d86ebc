//! Vector BLF logs from arbitrary bytes: `hodo_can::logs::blf::BlfReader`, over the whole
//! slice and over a reader that hands out the bytes in short reads of fuzzed sizes.
//!
//! Input: the first byte says how many of the next bytes (0..=7) are read sizes; the rest is
//! the file. Properties, besides "no panic":
//! - every frame read can be written as a candump line and parsed back to the same frame
//!   (time truncated to µs), with a payload length its kind allows;
//! - short reads give the same frames, error and object count as one read of the whole file;
//! - an error names an object no later than the objects read.
#![no_main]

use hodo_can::logs::blf::BlfReader;
use libfuzzer_sys::fuzz_target;
use std::io::Read;

#[path = "common/vendor.rs"]
mod vendor;

/// A `Read` that hands out at most `step` bytes per call (cycling through `steps`).
struct Dribble<'a> {
    data: &'a [u8],
    steps: &'a [u8],
    i: usize,
}

impl Read for Dribble<'_> {
    fn read(&mut self, buf: &mut [u8]) -> std::io::Result<usize> {
        let step = match self.steps {
            [] => usize::MAX,
            s => 1 + usize::from(s[self.i % s.len()]) * 7,
        };
        self.i += 1;
        let n = step.min(buf.len()).min(self.data.len());
        buf[..n].copy_from_slice(&self.data[..n]);
        self.data = &self.data[n..];
        Ok(n)
    }
}

fuzz_target!(|input: &[u8]| {
    let (steps, data) = match input.split_first() {
        Some((&n, rest)) => rest.split_at(usize::from(n % 8).min(rest.len())),
        None => (&[][..], input),
    };
    let mut whole = BlfReader::new(data);
    let a = vendor::read_all(|| whole.next_frame());
    vendor::check_frames(&a.0, true);
    if let Some((_, n)) = &a.1 {
        assert!(
            *n <= whole.object_no + 1,
            "error at object {n} after {}",
            whole.object_no
        );
    }
    let mut parts = BlfReader::new(Dribble { data, steps, i: 0 });
    let b = vendor::read_all(|| parts.next_frame());
    assert_eq!(a, b, "short reads change what is read");
    assert_eq!(whole.object_no, parts.object_no);
});
