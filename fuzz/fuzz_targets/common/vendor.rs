#![allow(dead_code)] // each target uses a part of it
//! What the `asc`, `blf` and `trc` targets share: reading a whole log into events and the
//! properties every frame read must have.

use hodo_can::candump::{format_line, parse_bytes, ReadError};
use hodo_can::frame::{FrameKind, TimedFrame, Timestamp, FD_LENGTHS};

/// Frames read, then the error that ended the read (if any), the lines (objects) read, the
/// skipped lines and the first of them.
pub type Events = (Vec<TimedFrame>, Option<String>, u64, u64, Vec<String>);

/// Read with `next` until the end or an error; `pos`: the line (object) count afterwards.
pub fn read_all(
    mut next: impl FnMut() -> Result<Option<TimedFrame>, ReadError>,
) -> (Vec<TimedFrame>, Option<(String, u64)>) {
    let mut frames = Vec::new();
    loop {
        match next() {
            Ok(Some(f)) => frames.push(f),
            Ok(None) => return (frames, None),
            Err(ReadError::Malformed(e)) => return (frames, Some((e.to_string(), e.line))),
            Err(ReadError::Io(e)) => panic!("an in-memory source cannot fail: {e}"),
        }
    }
}

/// Every frame is one a candump log can carry: written with `format_line` and parsed back it
/// is the same frame on the same interface (time truncated to µs), and its payload length is
/// one its kind allows. `vendor`: read by a vendor reader, whose channels are named `can<N>`
/// and whose error frames carry no payload (a log `detect` takes for candump, as arbitrary
/// bytes can be, names its interfaces itself, and its error frames carry SocketCAN's error
/// class bytes, at most 8).
pub fn check_frames(frames: &[TimedFrame], vendor: bool) {
    for f in frames {
        assert!(f.time <= Timestamp::LATEST, "{f:?}");
        assert!(
            !vendor || f.iface.as_str().starts_with("can"),
            "{f:?}"
        );
        let fr = &f.frame;
        match fr.kind() {
            FrameKind::Error if vendor => assert!(fr.data().is_empty() && !fr.is_fd(), "{f:?}"),
            FrameKind::Error => assert!(fr.len() <= 8 && !fr.is_fd(), "{f:?}"),
            FrameKind::Remote => assert!(fr.len() <= 8 && !fr.is_fd(), "{f:?}"),
            FrameKind::Data if fr.is_fd() => {
                assert!(FD_LENGTHS.contains(&(fr.len() as u8)), "{f:?}")
            }
            FrameKind::Data => assert!(fr.len() <= 8, "{f:?}"),
        }
        let mut text = Vec::new();
        format_line(&mut text, f);
        let want = TimedFrame {
            time: Timestamp(f.time.0 / 1_000 * 1_000),
            ..*f
        };
        assert_eq!(
            parse_bytes(&text, 1),
            Ok(Some(want)),
            "{}",
            String::from_utf8_lossy(&text)
        );
    }
}

/// A text reader's runs without and with `skip_bad`: the frames before the first error are
/// the first frames of the skipping run; error line numbers are within the lines read and
/// the skipped ones are in order.
pub fn check_skip(strict: (Vec<TimedFrame>, Option<(String, u64)>), lines: u64, skipping: Events) {
    let (frames, err) = strict;
    check_frames(&frames, true);
    let (all, end, skip_lines, skipped, first_bad) = skipping;
    check_frames(&all, true);
    assert!(all.len() >= frames.len());
    assert_eq!(
        &all[..frames.len()],
        &frames[..],
        "skip_bad changes the frames before an error"
    );
    if let Some((_, line)) = err {
        assert!(
            line >= 1 && line <= lines,
            "error at line {line} of {lines}"
        );
    } else {
        assert!(
            end.is_none() && skipped == 0,
            "a clean read skips nothing: {end:?}"
        );
        assert_eq!(all.len(), frames.len());
        assert_eq!(skip_lines, lines);
    }
    assert!(first_bad.len() as u64 <= skipped.min(5));
}
