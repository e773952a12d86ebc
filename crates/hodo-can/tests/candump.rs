//! candump log lines: every variant real logs contain, round trips, malformed lines, fuzz.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use hodo_can::candump::{parse_line, write_line, LogReader, ReadError};
use hodo_can::frame::{CanId, FdFlags, Frame, FrameKind, IfaceName, TimedFrame, Timestamp};
use rand::{RngExt, SeedableRng};
use std::io::Write as _;

fn parse(line: &str) -> TimedFrame {
    match parse_line(line, 1) {
        Ok(Some(f)) => f,
        other => panic!("`{line}` did not parse: {other:?}"),
    }
}

fn write(f: &TimedFrame) -> String {
    let mut out = Vec::new();
    write_line(&mut out, f).expect("write to Vec");
    String::from_utf8(out).expect("ascii")
}

/// parse → write → parse gives the same frame; the written line is `canonical`.
fn round_trip(line: &str, canonical: &str) -> TimedFrame {
    let f = parse(line);
    let w = write(&f);
    assert_eq!(w, format!("{canonical}\n"), "writing `{line}`");
    let g = parse(&w);
    assert_eq!(f, g, "re-parsing `{w}`");
    f
}

fn malformed(line: &str, line_no: u64, needle: &str) {
    match parse_line(line, line_no) {
        Err(e) => {
            assert_eq!(e.line, line_no);
            let msg = e.to_string();
            assert!(msg.starts_with(&format!("line {line_no}: ")), "{msg}");
            assert!(
                msg.contains(needle),
                "`{line}`: expected `{needle}` in `{msg}`"
            );
        }
        Ok(f) => panic!("`{line}` should be malformed, got {f:?}"),
    }
}

#[test]
fn classic_standard() {
    let f = round_trip(
        "(1436509052.249713) can0 123#DEADBEEF",
        "(1436509052.249713) can0 123#DEADBEEF",
    );
    assert_eq!(f.time, Timestamp(1_436_509_052_249_713_000));
    assert_eq!(f.iface.as_str(), "can0");
    assert_eq!(f.frame.id(), CanId::Standard(0x123));
    assert_eq!(f.frame.kind(), FrameKind::Data);
    assert!(!f.frame.is_fd());
    assert_eq!(f.frame.data(), &[0xDE, 0xAD, 0xBE, 0xEF]);
    // Lower-case hex is accepted, written upper-case; empty payload.
    round_trip(
        "(1.000001) vcan1 7ff#0a0b",
        "(0000000001.000001) vcan1 7FF#0A0B",
    );
    let e = round_trip(
        "(0000000001.000000) can0 000#",
        "(0000000001.000000) can0 000#",
    );
    assert!(e.frame.is_empty());
    // `cansend`-style dots between bytes.
    assert_eq!(
        parse("(1.0) can0 123#11.22.33").frame.data(),
        &[0x11, 0x22, 0x33]
    );
}

#[test]
fn classic_extended() {
    let f = round_trip(
        "(1436509052.249713) can0 18FF0001#0102030405060708",
        "(1436509052.249713) can0 18FF0001#0102030405060708",
    );
    assert_eq!(f.frame.id(), CanId::Extended(0x18FF_0001));
    // Extended 0x123 is not standard 0x123.
    let g = round_trip(
        "(1.000000) can0 00000123#01",
        "(0000000001.000000) can0 00000123#01",
    );
    assert_eq!(g.frame.id(), CanId::Extended(0x123));
    assert_ne!(g.frame.id(), parse("(1.0) can0 123#01").frame.id());
}

#[test]
fn timestamps_with_6_and_9_decimals() {
    assert_eq!(
        parse("(1436509052.249713) can0 123#").time,
        Timestamp(1_436_509_052_249_713_000)
    );
    assert_eq!(
        parse("(1436509052.249713123) can0 123#").time,
        Timestamp(1_436_509_052_249_713_123)
    );
    assert_eq!(parse("(0.5) can0 123#").time, Timestamp(500_000_000));
    // Written with 6 decimals (truncated, as a kernel timeval), 10-digit seconds as candump -l.
    let f = parse("(12.345678999) can0 123#");
    assert_eq!(write(&f), "(0000000012.345678) can0 123#\n");
}

#[test]
fn remote_frames() {
    let r = round_trip("(1.000000) can0 123#R", "(0000000001.000000) can0 123#R");
    assert_eq!(r.frame.kind(), FrameKind::Remote);
    assert_eq!(r.frame.len(), 0);
    let r4 = round_trip("(1.000000) can0 123#R4", "(0000000001.000000) can0 123#R4");
    assert_eq!(
        (r4.frame.kind(), r4.frame.len(), r4.frame.data().len()),
        (FrameKind::Remote, 4, 0)
    );
    let r8 = round_trip(
        "(1.000000) can0 12345678#R8_C",
        "(0000000001.000000) can0 12345678#R8_C",
    );
    assert_eq!((r8.frame.len(), r8.frame.raw_dlc()), (8, Some(0xC)));
    // `R0` means length 0 and is written as plain `R`.
    assert_eq!(
        write(&parse("(1.0) can0 123#R0")),
        "(0000000001.000000) can0 123#R\n"
    );
}

#[test]
fn raw_dlc_suffix() {
    let f = round_trip(
        "(1.000000) can0 123#1122334455667788_B",
        "(0000000001.000000) can0 123#1122334455667788_B",
    );
    assert_eq!(f.frame.raw_dlc(), Some(0xB));
    assert_eq!(f.frame.len(), 8);
    round_trip(
        "(1.000000) can0 123#1122334455667788_f",
        "(0000000001.000000) can0 123#1122334455667788_F",
    );
}

#[test]
fn can_fd_with_every_flags_nibble() {
    let data64 = "00112233445566778899AABBCCDDEEFF".repeat(4);
    for flags in 0..16u8 {
        let nib = format!("{flags:X}");
        let line = format!("(1613656104.501098) can2 14C##{nib}{data64}");
        let f = round_trip(&line, &line);
        assert!(f.frame.is_fd());
        assert_eq!(f.frame.flags(), FdFlags(flags));
        assert_eq!(f.frame.len(), 64);
    }
    // Every FD length.
    for len in [0usize, 1, 7, 8, 12, 16, 20, 24, 32, 48, 64] {
        let line = format!("(0000000001.000000) can0 201##1{}", "AB".repeat(len));
        let f = round_trip(&line, &line);
        assert_eq!(f.frame.len(), len);
        assert!(f.frame.flags().brs());
    }
    // Extended FD.
    let e = round_trip(
        "(1.000000) can0 18FF0001##5000102030405060708090A0B",
        "(0000000001.000000) can0 18FF0001##5000102030405060708090A0B",
    );
    assert_eq!(e.frame.id(), CanId::Extended(0x18FF_0001));
    assert_eq!(e.frame.len(), 12);
}

#[test]
fn error_frames() {
    let f = round_trip(
        "(1.000000) can0 20000004#0004000000000000",
        "(0000000001.000000) can0 20000004#0004000000000000",
    );
    assert_eq!(f.frame.kind(), FrameKind::Error);
    assert_eq!(f.frame.id().raw(), 0x4);
    assert_eq!(f.frame.data(), &[0, 4, 0, 0, 0, 0, 0, 0]);
    round_trip(
        "(1.000000) can0 20000100#",
        "(0000000001.000000) can0 20000100#",
    );
}

#[test]
fn direction_suffix_blank_lines_and_crlf() {
    let a = parse("(1.000000) can0 123#11 R");
    let b = parse("(1.000000) can0 123#11 T");
    let c = parse("(1.000000) can0 123#11\r\n");
    let d = parse("  (1.000000)\tcan0   123#11  \r");
    assert_eq!(a, b);
    assert_eq!(a, c);
    assert_eq!(a, d);
    assert_eq!(parse_line("", 1), Ok(None));
    assert_eq!(parse_line("   \t\r\n", 1), Ok(None));
    assert_eq!(parse_line("\r\n", 1), Ok(None));
}

#[test]
fn malformed_lines_name_line_and_fault() {
    malformed("1436509052.249713 can0 123#00", 7, "bad timestamp");
    malformed("(1436509052.2497x3) can0 123#00", 7, "bad timestamp");
    malformed("(1436509052.2497131234) can0 123#00", 7, "bad timestamp"); // 10 decimals
    malformed("(1436509052) can0 123#00", 2, "bad timestamp");
    malformed("(99999999999999999999.0) can0 123#00", 2, "bad timestamp"); // overflow
    malformed(
        "(1.0) a_very_long_interface_name 123#00",
        3,
        "bad interface",
    );
    malformed("(1.0) can0", 4, "missing frame");
    malformed("(1.0)", 4, "missing interface");
    malformed("(1.0) can0 12#00", 5, "bad id");
    malformed("(1.0) can0 1234#00", 5, "bad id");
    malformed("(1.0) can0 800#00", 5, "bad id");
    malformed("(1.0) can0 12G#00", 5, "bad id");
    malformed("(1.0) can0 C0000001#00", 5, "bad id");
    malformed("(1.0) can0 12300", 6, "no `#`");
    malformed("(1.0) can0 123#123", 8, "odd number of hex digits");
    malformed("(1.0) can0 123#1G", 8, "bad hex digit");
    malformed("(1.0) can0 123#112233445566778899", 9, "too long");
    malformed(
        "(1.0) can0 123##1112233445566778899",
        10,
        "bad CAN FD length",
    );
    malformed(
        &format!("(1.0) can0 123##1{}", "00".repeat(65)),
        10,
        "too long",
    );
    malformed("(1.0) can0 123##", 10, "missing flags");
    malformed("(1.0) can0 123##G00", 10, "bad CAN FD flags");
    malformed("(1.0) can0 123#112233_B", 11, "bad raw DLC");
    malformed("(1.0) can0 123#1122334455667788_8", 11, "bad raw DLC");
    malformed("(1.0) can0 123#1122334455667788_BB", 11, "bad raw DLC");
    malformed("(1.0) can0 123#R9", 12, "bad remote frame length");
    malformed("(1.0) can0 123#R4_B", 12, "bad raw DLC");
    malformed("(1.0) can0 123#RX1", 12, "bad remote frame");
    malformed("(1.0) can0 123#00 X", 13, "trailing text");
    malformed("(1.0) can0 123#00 R junk", 13, "trailing text");
    malformed(
        "(1.0) can0 20000004##100",
        14,
        "error frame cannot be CAN FD",
    );
}

#[test]
fn reader_numbers_lines_and_skips_bad_ones() {
    let log = "(1.000000) can0 101#01\r\n\n(1.000001) can0 10#01\n(1.000002) can0 102#0203\n";
    // Not skipping: the error names line 3.
    let mut r = LogReader::new(log.as_bytes(), false);
    assert!(matches!(r.next(), Some(Ok(_))));
    match r.next() {
        Some(Err(ReadError::Malformed(e))) => {
            assert_eq!(e.line, 3);
            assert!(e.to_string().starts_with("line 3: bad id"), "{e}");
        }
        other => panic!("expected a malformed line 3, got {other:?}"),
    }
    // Skipping: two frames, one skipped, four lines.
    let mut r = LogReader::new(log.as_bytes(), true);
    let frames: Vec<_> = r.by_ref().collect::<Result<_, _>>().expect("skipping");
    assert_eq!(frames.len(), 2);
    assert_eq!(frames[1].frame.data(), &[2, 3]);
    assert_eq!((r.skipped, r.line_no), (1, 4));
}

#[test]
fn reader_rejects_overlong_lines_and_continues() {
    let mut log = format!("(1.0) can0 123#{}\n", "0".repeat(10_000));
    log.push_str("(2.0) can0 124#01\n");
    let mut r = LogReader::new(log.as_bytes(), true);
    let frames: Vec<_> = r.by_ref().collect::<Result<_, _>>().expect("skipping");
    assert_eq!(frames.len(), 1);
    assert_eq!(frames[0].frame.id(), CanId::Standard(0x124));
    assert_eq!((r.skipped, r.line_no), (1, 2));
    let mut r = LogReader::new(log.as_bytes(), false);
    match r.next() {
        Some(Err(ReadError::Malformed(e))) => {
            assert!(e.to_string().contains("line 1: line too long"), "{e}")
        }
        other => panic!("{other:?}"),
    }
}

#[test]
fn random_frames_round_trip() {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(0x0C4D);
    let iface = IfaceName::new("can1").expect("iface");
    for _ in 0..5000 {
        let id = if rng.random::<bool>() {
            CanId::Standard(rng.random_range(0..=0x7FFu16))
        } else {
            CanId::Extended(rng.random_range(0..=0x1FFF_FFFFu32))
        };
        let mut data = [0u8; 64];
        rng.fill(&mut data[..]);
        let frame = match rng.random_range(0..5u8) {
            0 => Frame::classic(id, &data[..rng.random_range(0..=8usize)]),
            1 => Frame::fd(
                id,
                &data[..usize::from(hodo_can::frame::FD_LENGTHS[rng.random_range(0..16usize)])],
                FdFlags(rng.random_range(0..16u8)),
            ),
            2 => Frame::remote(id, rng.random_range(0..=8u8)),
            3 => Frame::classic(id, &data[..8])
                .and_then(|f| f.with_raw_dlc(rng.random_range(9..=15u8))),
            _ => Frame::error(
                rng.random_range(0..=0x1FFF_FFFFu32),
                &data[..rng.random_range(0..=8usize)],
            ),
        }
        .expect("valid frame");
        let tf = TimedFrame {
            time: Timestamp::from_micros(rng.random_range(0..4_000_000_000_000_000u64)),
            iface,
            frame,
        };
        let line = write(&tf);
        assert_eq!(parse(&line), tf, "{line}");
    }
}

#[test]
fn random_bytes_never_panic() {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(42);
    // Alphabet biased towards the characters that matter to the parser.
    let alphabet = b"()0123456789.#_RTabcdefABCDEF xXzZ\t\r\n\xff\x00";
    let valid = b"(1436509052.249713) can0 123##1DEADBEEF";
    let mut ok = 0;
    for i in 0..20_000 {
        let mut line: Vec<u8> = if i % 2 == 0 {
            (0..rng.random_range(0..80usize))
                .map(|_| alphabet[rng.random_range(0..alphabet.len())])
                .collect()
        } else {
            // Mutate a valid line.
            let mut l = valid.to_vec();
            for _ in 0..rng.random_range(1..4) {
                let p = rng.random_range(0..l.len());
                match rng.random_range(0..3) {
                    0 => l[p] = rng.random(),
                    1 => {
                        l.remove(p);
                    }
                    _ => l.insert(p, alphabet[rng.random_range(0..alphabet.len())]),
                }
            }
            l
        };
        if let Ok(Some(_)) = hodo_can::candump::parse_bytes(&line, i) {
            ok += 1;
        }
        // The reader too, on many lines at once.
        line.push(b'\n');
        let _ = LogReader::new(&line[..], true).count();
    }
    assert!(ok > 0, "some mutations stay valid");
}

/// The fixture log (written by `scripts/gen_dump_fixtures.py` in candump `-l` format and decoded
/// by cantools) is reproduced byte for byte by reading and writing it.
#[test]
fn writer_reproduces_a_candump_l_log() {
    let path = hodo_testkit::repo_path("tests/data/logs/robot_5ms.log");
    let text = std::fs::read_to_string(path).expect("fixture");
    let mut out = Vec::new();
    let mut n = 0;
    for f in LogReader::new(text.as_bytes(), false) {
        write_line(&mut out, &f.expect("valid fixture")).expect("write");
        n += 1;
    }
    assert_eq!(n, 96);
    assert_eq!(String::from_utf8(out).expect("ascii"), text);
}

/// can-utils' own parser (`log2long`, the `parse_canframe` of `canplayer`) reads every line our
/// writer produces, with the same id, kind and length. Fails when can-utils is not installed
/// (`scripts/test-all` installs it before `cargo test`), so the reference cannot go missing
/// silently.
#[test]
fn can_utils_log2long_reads_what_we_write() {
    use std::process::{Command, Stdio};
    let mut child = match Command::new("log2long")
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .spawn()
    {
        Ok(c) => c,
        Err(e) => panic!(
            "log2long (Debian package can-utils) is needed as the reference parser: {e}; \
             `apt-get install can-utils`, or run scripts/test-all as root, which installs it"
        ),
    };
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
    let iface = IfaceName::new("can0").expect("iface");
    let mut frames = Vec::new();
    let mut log = Vec::new();
    for i in 0..400u64 {
        let id = if i % 2 == 0 {
            CanId::Standard(rng.random_range(0..=0x7FFu16))
        } else {
            CanId::Extended(rng.random_range(0..=0x1FFF_FFFFu32))
        };
        let mut data = [0u8; 64];
        rng.fill(&mut data[..]);
        let frame = match i % 5 {
            0 => Frame::classic(id, &data[..rng.random_range(0..=8usize)]),
            1 => Frame::fd(
                id,
                &data[..usize::from(hodo_can::frame::FD_LENGTHS[rng.random_range(0..16usize)])],
                FdFlags(rng.random_range(0..16u8)),
            ),
            2 => Frame::remote(id, rng.random_range(0..=8u8)),
            3 => Frame::classic(id, &data[..8])
                .and_then(|f| f.with_raw_dlc(rng.random_range(9..=15u8))),
            _ => Frame::error(rng.random_range(0..=0x1FFF_FFFFu32), &data[..8]),
        }
        .expect("valid frame");
        let tf = TimedFrame {
            time: Timestamp::from_micros(1_700_000_000_000_000 + i),
            iface,
            frame,
        };
        write_line(&mut log, &tf).expect("write");
        frames.push(tf);
    }
    let mut stdin = child.stdin.take().expect("stdin");
    let writer = std::thread::spawn(move || stdin.write_all(&log));
    let out = child.wait_with_output().expect("log2long");
    writer.join().expect("join").expect("write to log2long");
    let text = String::from_utf8_lossy(&out.stdout);
    let lines: Vec<&str> = text.lines().collect();
    assert_eq!(
        lines.len(),
        frames.len(),
        "log2long printed one line per frame"
    );
    for (l, f) in lines.iter().zip(&frames) {
        let fields: Vec<&str> = l.split_whitespace().collect();
        let id = match f.frame.kind() {
            FrameKind::Error => format!("{:08X}", f.frame.id().raw() | 0x2000_0000),
            _ => f.frame.id().to_string(),
        };
        assert_eq!(fields[2], id, "{l}");
        let len = if f.frame.is_fd() {
            format!("[{:02}]", f.frame.len())
        } else {
            format!("[{}]", f.frame.len())
        };
        assert_eq!(fields[3], len, "{l}");
        match f.frame.kind() {
            FrameKind::Remote => assert!(l.contains("remote request"), "{l}"),
            FrameKind::Error => assert!(l.contains("ERRORFRAME"), "{l}"),
            FrameKind::Data => {
                let hex: String = f
                    .frame
                    .data()
                    .iter()
                    .map(|b| format!("{b:02X}"))
                    .collect::<Vec<_>>()
                    .join(" ");
                assert!(l.contains(&hex), "{l} lacks {hex}");
            }
        }
    }
}

/// A reader that hands out at most a few bytes per `read` (line and chunk boundaries anywhere).
struct Trickle<'a> {
    data: &'a [u8],
    rng: rand_chacha::ChaCha8Rng,
}

impl std::io::Read for Trickle<'_> {
    fn read(&mut self, buf: &mut [u8]) -> std::io::Result<usize> {
        let n = self
            .rng
            .random_range(1..=300usize)
            .min(buf.len())
            .min(self.data.len());
        buf[..n].copy_from_slice(&self.data[..n]);
        self.data = &self.data[n..];
        Ok(n)
    }
}

/// One line as the reader gave it: (line number, frame, the line's bytes), or the error.
type ReadLine = Result<(u64, TimedFrame, Vec<u8>), String>;

/// Every line or error the reader gives, to the end or the first error.
fn read_all_lines(
    mut next: impl FnMut() -> Result<Option<(TimedFrame, Vec<u8>)>, ReadError>,
    line_no: impl Fn() -> u64,
) -> Vec<ReadLine> {
    let mut v = Vec::new();
    loop {
        match next() {
            Ok(Some((f, l))) => v.push(Ok((line_no(), f, l))),
            Ok(None) => return v,
            Err(e) => {
                v.push(Err(e.to_string()));
                return v;
            }
        }
    }
}

/// `LogScanner` (the fast reader of `dump --log`) gives exactly what `LogReader` gives: the
/// same frames, lines (without line ending), line numbers, errors, skipped counts, on input
/// with CRLF, blank lines, over-long lines (at, around and far beyond MAX_LINE_LEN), a last
/// line without newline, read a few bytes at a time.
#[test]
fn log_scanner_reads_like_log_reader() {
    use hodo_can::candump::{LogScanner, MAX_LINE_LEN};
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(0x5CA7);
    let good = [
        "(1.000000) can0 123#DEADBEEF",
        "(2.5) vcan1 18FF0001##1001122334455667788990011223344",
        "(3.000000) can0 101#R",
        "(4.0) can0 20000004#0004000000000000",
        "(5.0) can1 090#0105000000000000_B",
        "(6.000000) can1 090#0107 T",
        "(7.000000) can0 123#00 R\r\r",
    ];
    let mut text = Vec::new();
    for i in 0..400 {
        match rng.random_range(0..10u8) {
            0 => text.extend_from_slice(b"\r\n"),
            1 => text.extend_from_slice(b"not a frame\n"),
            2 => {
                let len = [
                    MAX_LINE_LEN - 1,
                    MAX_LINE_LEN,
                    MAX_LINE_LEN + 1,
                    3 * MAX_LINE_LEN,
                ][rng.random_range(0..4usize)];
                // A valid frame padded with blanks (trimmed by the parser) to `len` bytes:
                // only the length decides between a frame and "line too long".
                text.extend_from_slice(good[0].as_bytes());
                text.extend(std::iter::repeat_n(b' ', len - good[0].len()));
                text.push(b'\n');
            }
            _ => {
                text.extend_from_slice(good[i % good.len()].as_bytes());
                text.extend_from_slice(if rng.random::<bool>() { b"\r\n" } else { b"\n" });
            }
        }
    }
    text.extend_from_slice(good[0].as_bytes()); // no final newline
    for skip in [true, false] {
        let mut r = LogReader::new(std::io::BufReader::with_capacity(64, &text[..]), skip);
        let mut want = Vec::new();
        loop {
            match r.next_frame() {
                Ok(Some(f)) => want.push(Ok((r.line_no, f, r.last_line().to_vec()))),
                Ok(None) => break,
                Err(e) => {
                    want.push(Err(e.to_string()));
                    break;
                }
            }
        }
        let scanner = std::cell::RefCell::new(LogScanner::new(
            Trickle {
                data: &text,
                rng: rand_chacha::ChaCha8Rng::seed_from_u64(9),
            },
            skip,
        ));
        let got = read_all_lines(
            || {
                scanner
                    .borrow_mut()
                    .next_frame()
                    .map(|o| o.map(|(f, l)| (f, l.to_vec())))
            },
            || scanner.borrow().line_no,
        );
        assert_eq!(got.len(), want.len(), "skip {skip}");
        assert_eq!(got, want, "skip {skip}");
        if skip {
            let s = scanner.borrow();
            assert_eq!((s.skipped, s.line_no), (r.skipped, r.line_no));
            assert!(
                s.skipped > 50 && got.len() > 200,
                "{} skipped, {} frames",
                s.skipped,
                got.len()
            );
        } else {
            assert!(
                matches!(got.last(), Some(Err(_))),
                "stops at the first bad line"
            );
        }
    }
}
