//! PEAK TRC logs from arbitrary bytes: `hodo_can::logs::trc::TrcReader`, and the format
//! sniffer and `LogInput` on the same bytes.
//!
//! Properties, besides "no panic":
//! - every frame read can be written as a candump line and parsed back to the same frame
//!   (time truncated to µs), with a payload length its kind allows;
//! - with `--skip-bad` the frames before the first error are the same, and a log without an
//!   error reads the same; error line numbers are within the lines read.
#![no_main]

use hodo_can::logs::trc::TrcReader;
use hodo_can::logs::{detect, LogFormat, LogInput};
use libfuzzer_sys::fuzz_target;

#[path = "common/vendor.rs"]
mod vendor;

fuzz_target!(|data: &[u8]| {
    let format = detect(data);
    if let Ok(mut r) = LogInput::open(data, true) {
        let (f, _) = vendor::read_all(|| r.next_frame());
        vendor::check_frames(&f, format != LogFormat::Candump);
    }
    let mut r = TrcReader::new(data, false);
    let strict = vendor::read_all(|| r.next_frame());
    let lines = r.lines.line_no;
    let mut s = TrcReader::new(data, true);
    let (all, end) = vendor::read_all(|| s.next_frame());
    vendor::check_skip(
        strict,
        lines,
        (
            all,
            end.map(|e| e.0),
            s.lines.line_no,
            s.lines.skipped,
            s.lines.first_bad.iter().map(ToString::to_string).collect(),
        ),
    );
});
