//! The ASC, BLF and TRC readers against python-can's readers: the fixtures of
//! `tests/data/logs/vendor/` (written by python-can's writers, or by hand after the vendors'
//! examples, by `scripts/gen_vendor_logs.py`) and, beside each, what python-can 4.6.1 reads
//! from it (`<file>.expected.csv`), compared field by field.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use hodo_can::candump::{LogUnit, ReadError};
use hodo_can::frame::{FrameKind, TimedFrame};
use hodo_can::logs::{detect, LogFormat, LogInput};
use std::path::PathBuf;

fn dir() -> PathBuf {
    hodo_testkit::repo_path("tests/data/logs/vendor")
}

fn read_all(bytes: &[u8]) -> Result<Vec<TimedFrame>, ReadError> {
    let r = LogInput::open(bytes, false)?;
    r.collect()
}

/// One row of an expectation file.
struct Expected {
    time_s: f64,
    channel: u32,
    id: u32,
    extended: bool,
    remote: bool,
    error: bool,
    fd: bool,
    brs: bool,
    esi: bool,
    dlc: usize,
    data: Vec<u8>,
    line: usize,
}

fn expected(name: &str) -> Vec<Expected> {
    let text = std::fs::read_to_string(dir().join(format!("{name}.expected.csv")))
        .unwrap_or_else(|e| panic!("{name}.expected.csv: {e}"));
    let mut lines = text.lines();
    assert_eq!(
        lines.next(),
        Some("time,channel,id,extended,remote,error,fd,brs,esi,dlc,data")
    );
    lines
        .enumerate()
        .map(|(k, l)| {
            let f: Vec<&str> = l.split(',').collect();
            assert_eq!(f.len(), 11, "{name}.expected.csv line {}", k + 2);
            let b = |s: &str| s == "1";
            Expected {
                time_s: f[0].parse().unwrap(),
                channel: f[1].parse().unwrap(),
                id: u32::from_str_radix(f[2], 16).unwrap(),
                extended: b(f[3]),
                remote: b(f[4]),
                error: b(f[5]),
                fd: b(f[6]),
                brs: b(f[7]),
                esi: b(f[8]),
                dlc: f[9].parse().unwrap(),
                data: (0..f[10].len() / 2)
                    .map(|i| u8::from_str_radix(&f[10][2 * i..2 * i + 2], 16).unwrap())
                    .collect(),
                line: k + 2,
            }
        })
        .collect()
}

/// Compare the frames read from `name` with python-can's; `channel_base`: python-can's
/// number of the file's first channel (0 for ASC and BLF, 1 for TRC). `tol_ns`: the time
/// tolerance (the file's resolution, plus python-can's float rounding).
fn check(name: &str, format: LogFormat, channel_base: u32, tol_ns: f64) -> Vec<TimedFrame> {
    let bytes = std::fs::read(dir().join(name)).unwrap();
    assert_eq!(detect(&bytes[..bytes.len().min(512)]), format, "{name}");
    let ours = read_all(&bytes).unwrap_or_else(|e| panic!("{name}: {e}"));
    // python-can's TRCReader passes over `ER` (error) lines; ours reads them.
    let ours_cmp: Vec<_> = ours
        .iter()
        .filter(|f| format != LogFormat::Trc || f.frame.kind() != FrameKind::Error)
        .copied()
        .collect();
    let exp = expected(name);
    assert_eq!(ours_cmp.len(), exp.len(), "{name}: frames read");
    for (o, e) in ours_cmp.iter().zip(&exp) {
        let at = format!("{name}, expectation line {}", e.line);
        let dt = o.time.as_nanos() as f64 - e.time_s * 1e9;
        assert!(
            dt.abs() <= tol_ns,
            "{at}: time {} ns, python-can {} s",
            o.time.as_nanos(),
            e.time_s
        );
        assert_eq!(
            o.iface.as_str(),
            format!("can{}", e.channel - channel_base),
            "{at}: channel"
        );
        let f = &o.frame;
        assert_eq!(f.kind() == FrameKind::Error, e.error, "{at}: error frame");
        if e.error {
            assert!(f.data().is_empty(), "{at}");
            continue;
        }
        assert_eq!(f.id().raw(), e.id, "{at}: id");
        assert_eq!(f.id().is_extended(), e.extended, "{at}: extended");
        assert_eq!(f.kind() == FrameKind::Remote, e.remote, "{at}: remote");
        assert_eq!(f.is_fd(), e.fd, "{at}: FD");
        // python-can's TRCReader reads `FE` as BRS and ESI and `BI` as ESI alone; PEAK's
        // format description has `FE` for ESI alone and `BI` for both, as ours reads them.
        let (brs, esi) = match (format, e.fd, e.brs, e.esi) {
            (LogFormat::Trc, true, true, true) => (false, true),
            (LogFormat::Trc, true, false, true) => (true, true),
            _ => (e.brs, e.esi),
        };
        assert_eq!(f.flags().brs(), brs, "{at}: BRS");
        assert_eq!(f.flags().esi(), esi, "{at}: ESI");
        assert_eq!(f.data(), &e.data[..], "{at}: data");
        if e.remote {
            assert_eq!(f.len(), e.dlc, "{at}: requested length");
        } else if !e.fd {
            assert_eq!(f.raw_dlc().map_or(f.len(), usize::from), e.dlc, "{at}: DLC");
        }
    }
    ours
}

#[test]
fn asc_matches_python_can() {
    let f = check("frames.asc", LogFormat::Asc, 0, 1_500.0);
    // The start is the file's date: 2023-11-14 22:13:20.123 UTC.
    assert_eq!(f[0].time.as_nanos(), 1_700_000_000_123_000_000);
    // CANoe's output: 2022-07-07 03:34:21.620 pm UTC + 2.501 s.
    let f = check("canoe.asc", LogFormat::Asc, 0, 1_500.0);
    assert_eq!(f[0].time.as_nanos(), 1_657_208_064_121_000_000);
}

#[test]
fn blf_matches_python_can() {
    let f = check("frames.blf", LogFormat::Blf, 0, 1_000.0);
    assert_eq!(f[0].time.as_nanos(), 1_700_000_000_123_000_000);
    let h = check("hand.blf", LogFormat::Blf, 0, 1_000.0);
    // 2024-02-29 23:59:58.250 UTC + 5.000000001 s, to the nanosecond.
    assert_eq!(
        h.last().map(|f| f.time.as_nanos()),
        Some(1_709_251_203_250_000_001)
    );
}

#[test]
fn trc_matches_python_can() {
    // Version 1.0 has no start time: times stay offsets from 0.
    let f = check("frames_v10.trc", LogFormat::Trc, 1, 1_000.0);
    assert_eq!(f[0].time.as_nanos(), 0);
    check("frames_v11.trc", LogFormat::Trc, 1, 2_000.0);
    check("frames_v13.trc", LogFormat::Trc, 1, 2_000.0);
    check("frames_v21.trc", LogFormat::Trc, 1, 2_000.0);
    let f = check("fd_v21.trc", LogFormat::Trc, 1, 2_000.0);
    // The `ER` line: an error frame on bus 1 at 10.010 ms, 9.885 ms after the first frame.
    let errors: Vec<_> = f
        .iter()
        .filter(|f| f.frame.kind() == FrameKind::Error)
        .collect();
    assert_eq!(errors.len(), 1);
    assert_eq!(errors[0].iface.as_str(), "can0");
    assert_eq!(errors[0].time.as_nanos() - f[0].time.as_nanos(), 9_885_000);
}

#[test]
fn a_cut_blf_names_the_object() {
    let bytes = std::fs::read(dir().join("hand.blf")).unwrap();
    // Into the second (compressed) container.
    let cut = &bytes[..bytes.len() - 10];
    match read_all(cut) {
        Err(ReadError::Malformed(e)) => {
            assert_eq!(e.unit, LogUnit::Object);
            assert!(e.to_string().starts_with("object "), "{e}");
            assert!(e.what.contains("ends inside"), "{e}");
        }
        other => panic!("{other:?}"),
    }
    // A damaged signature in the first container (uncompressed, right after the header).
    let mut bad = bytes.clone();
    bad[144 + 32] = b'X';
    match read_all(&bad) {
        Err(ReadError::Malformed(e)) => {
            assert_eq!((e.unit, e.line), (LogUnit::Object, 1), "{e}");
        }
        other => panic!("{other:?}"),
    }
}

#[test]
fn a_bad_line_is_named_and_can_be_skipped() {
    let text = std::fs::read_to_string(dir().join("frames.asc")).unwrap();
    let bad = text.replacen(" DE AD BE", " DE AD", 1);
    let line = bad
        .lines()
        .position(|l| l.contains(" DE AD"))
        .map(|k| k as u64 + 1)
        .unwrap();
    match read_all(bad.as_bytes()) {
        Err(ReadError::Malformed(e)) => {
            assert_eq!(e.line, line);
            assert_eq!(
                e.to_string(),
                format!("line {line}: 3 data bytes expected, the line has 2")
            );
        }
        other => panic!("{other:?}"),
    }
    let mut r = LogInput::open(bad.as_bytes(), true).unwrap();
    let n = r.by_ref().count();
    assert_eq!((n, r.skipped()), (expected("frames.asc").len() - 1, 1));
    assert_eq!(r.first_bad()[0].line, line);
}
