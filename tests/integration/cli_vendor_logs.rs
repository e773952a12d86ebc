//! `dump`, `replay` and `report` on Vector ASC/BLF and PEAK TRC logs via the built binary: the
//! committed fixtures of `tests/data/logs/vendor/` (`scripts/gen_vendor_logs.py`), copies of
//! a committed candump log in ASC and TRC, and malformed files.

use hodo_can::candump::LogReader;
use hodo_can::frame::{FrameKind, TimedFrame};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use support::{hodo_gateway as bin, TempDir};

use crate::support;

fn vendor(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/data/logs/vendor")
        .join(name)
}

const CANDUMP: &str = "tests/data/runtime/case2_faults_300ms.log";
const REPORT_LOG: &str = "tests/data/report/disturbance.log";

fn frames_of(path: &Path) -> Vec<TimedFrame> {
    let f = std::fs::File::open(path).unwrap();
    LogReader::new(std::io::BufReader::new(f), false)
        .map(Result::unwrap)
        .collect()
}

fn candump_frames() -> Vec<TimedFrame> {
    frames_of(&Path::new(env!("CARGO_MANIFEST_DIR")).join(CANDUMP))
}

/// Civil date of a day count since 1970-01-01 (proleptic Gregorian).
fn civil(days: i64) -> (i64, u32, u32) {
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z - era * 146_097;
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = (doy - (153 * mp + 2) / 5 + 1) as u32;
    let m = if mp < 10 { mp + 3 } else { mp - 9 } as u32;
    (yoe + era * 400 + i64::from(m <= 2), m, d)
}

/// The channel (1-based) of a frame's interface: the interfaces numbered as first seen.
fn channel(names: &mut Vec<hodo_can::frame::IfaceName>, f: &TimedFrame) -> usize {
    if !names.contains(&f.iface) {
        names.push(f.iface);
    }
    names.iter().position(|n| *n == f.iface).unwrap() + 1
}

fn hex(d: &[u8]) -> String {
    d.iter().map(|b| format!("{b:02X} ")).collect()
}

/// The frames as an ASC file (CAN FD lines with their flags), the start on the whole
/// millisecond before the first frame, offsets to the microsecond.
fn to_asc(frames: &[TimedFrame]) -> String {
    const MONTHS: [&str; 12] = [
        "Jan", "Feb", "Mar", "Apr", "May", "Jun", "Jul", "Aug", "Sep", "Oct", "Nov", "Dec",
    ];
    let t0 = frames[0].time.as_nanos() / 1_000_000 * 1_000_000;
    let secs = (t0 / 1_000_000_000) as i64;
    let (y, m, d) = civil(secs.div_euclid(86_400));
    let s = secs.rem_euclid(86_400);
    let date = format!(
        "Mon {} {d:02} {:02}:{:02}:{:02}.{:03} {y}",
        MONTHS[m as usize - 1],
        s / 3600,
        s / 60 % 60,
        s % 60,
        t0 / 1_000_000 % 1000
    );
    let mut out = format!(
        "date {date}\nbase hex  timestamps absolute\ninternal events logged\n// version 13.0.0\nBegin Triggerblock {date}\n   0.000000 Start of measurement\n"
    );
    let mut names = Vec::new();
    for f in frames {
        let dt = f.time.as_nanos() - t0;
        let t = format!("{}.{:06}", dt / 1_000_000_000, dt % 1_000_000_000 / 1000);
        let ch = channel(&mut names, f);
        let fr = &f.frame;
        let id = format!(
            "{:X}{}",
            fr.id().raw(),
            if fr.id().is_extended() { "x" } else { "" }
        );
        assert_eq!(fr.kind(), FrameKind::Data);
        if fr.is_fd() {
            let len = fr.len();
            let dlc = hodo_can::frame::FD_LENGTHS
                .iter()
                .position(|&l| usize::from(l) == len)
                .unwrap();
            let flags = 0x1000
                | if fr.flags().brs() { 0x2000 } else { 0 }
                | if fr.flags().esi() { 0x4000 } else { 0 };
            writeln!(
                out,
                "{t:>11} CANFD {ch:>3} Rx {id:>8} {:>32} {} {} {dlc:x} {len:>2} {}  0  0 {flags:>8X} 0 0 0 0 0",
                "",
                u8::from(fr.flags().brs()),
                u8::from(fr.flags().esi()),
                hex(fr.data())
            )
            .unwrap();
        } else {
            writeln!(
                out,
                "{t:>11} {ch}  {id:<15} Rx   d {:x} {}",
                fr.len(),
                hex(fr.data())
            )
            .unwrap();
        }
    }
    out.push_str("End TriggerBlock\n");
    out
}

/// The frames as a TRC 2.1 file, the start at the midnight before the first frame.
fn to_trc(frames: &[TimedFrame]) -> String {
    let day_ns = 86_400_000_000_000u64;
    let midnight = frames[0].time.as_nanos() / day_ns * day_ns;
    let mut out = format!(
        ";$FILEVERSION=2.1\r\n;$STARTTIME={}\r\n;$COLUMNS=N,O,T,B,I,d,R,L,D\r\n;\r\n;   Message   Time    Type\r\n",
        25_569 + midnight / day_ns
    );
    let mut names = Vec::new();
    for (k, f) in frames.iter().enumerate() {
        let dt = f.time.as_nanos() - midnight;
        let fr = &f.frame;
        let ty = match (fr.is_fd(), fr.flags().brs(), fr.flags().esi()) {
            (false, ..) => "DT",
            (true, false, false) => "FD",
            (true, true, false) => "FB",
            (true, false, true) => "FE",
            (true, true, true) => "BI",
        };
        let id = if fr.id().is_extended() {
            format!("{:08X}", fr.id().raw())
        } else {
            format!("{:04X}", fr.id().raw())
        };
        let dlc = hodo_can::frame::FD_LENGTHS
            .iter()
            .position(|&l| usize::from(l) == fr.len())
            .unwrap();
        let bus = channel(&mut names, f);
        write!(
            out,
            "{:>7} {:>13}.{:06} {ty} {bus:>2} {id:>8} Rx -  {dlc:<4} {}\r\n",
            k + 1,
            dt / 1_000_000,
            dt % 1_000_000,
            hex(fr.data()).trim_end()
        )
        .unwrap();
    }
    out
}

fn replay(input: &Path, out: &Path) -> std::process::Output {
    support::replay(input, out).output().expect("run")
}

#[test]
fn replay_of_asc_and_trc_copies_is_the_replay_of_the_candump_log() {
    let dir = TempDir::new("vendor-replay");
    let frames = candump_frames();
    let want = dir.join("want.log");
    let r = replay(&Path::new(env!("CARGO_MANIFEST_DIR")).join(CANDUMP), &want);
    assert_eq!(
        r.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&r.stderr)
    );
    let want = std::fs::read(&want).unwrap();
    assert!(!want.is_empty());
    // The names say nothing: the format is told by content.
    for (name, text) in [("copy.log", to_asc(&frames)), ("copy.txt", to_trc(&frames))] {
        let input = dir.write(name, &text);
        let out = dir.join(&format!("{name}.out"));
        let r = replay(&input, &out);
        let err = String::from_utf8_lossy(&r.stderr);
        assert_eq!(r.status.code(), Some(0), "{name}: {err}");
        assert!(err.contains("2701 input frames"), "{name}: {err}");
        assert!(
            std::fs::read(&out).unwrap() == want,
            "{name}: the replay differs"
        );
    }
}

#[test]
fn dump_shows_the_frames_of_each_format() {
    for (name, lines, first) in [
        (
            "frames.asc",
            24,
            "(1700000000.123000) can0 123#0001020304050607 ::",
        ),
        (
            "frames.blf",
            24,
            "(1700000000.123000) can0 123#0001020304050607 ::",
        ),
        ("hand.blf", 7, "(1709251198.262340) can1 3AB#1122334455 ::"),
        (
            "frames_v10.trc",
            16,
            "(0000000000.000000) can0 123#0001020304050607 ::",
        ),
        (
            "frames_v11.trc",
            5,
            "(1700000000.123296) can0 123#0001020304050607 ::",
        ),
        (
            "fd_v21.trc",
            9,
            "(1753941600.500121) can0 123#0011223344556677 ::",
        ),
    ] {
        let r = bin()
            .args(["dump", "--log"])
            .arg(vendor(name))
            .output()
            .expect("run");
        let out = String::from_utf8_lossy(&r.stdout);
        assert_eq!(
            r.status.code(),
            Some(0),
            "{name}: {}",
            String::from_utf8_lossy(&r.stderr)
        );
        assert_eq!(out.lines().count(), lines, "{name}: {out}");
        assert!(out.starts_with(first), "{name}: {out}");
    }
    // Standard input too, and error frames as SocketCAN's.
    let r = bin()
        .args(["dump", "--log", "-"])
        .stdin(std::fs::File::open(vendor("frames.blf")).unwrap())
        .output()
        .expect("run");
    let out = String::from_utf8_lossy(&r.stdout);
    assert_eq!(
        out.lines()
            .filter(|l| l.ends_with(" can0 20000000#"))
            .count(),
        1,
        "{out}"
    );
}

#[test]
fn report_of_an_asc_copy_is_the_report_of_the_candump_log() {
    let dir = TempDir::new("vendor-report");
    let log = Path::new(env!("CARGO_MANIFEST_DIR")).join(REPORT_LOG);
    let asc = dir.write("copy.asc", to_asc(&frames_of(&log)));
    let run = |input: &Path, out: &str| {
        let r = bin()
            .arg("report")
            .arg(input)
            .args(["--margin", "0.1", "-o"])
            .arg(dir.join(out))
            .output()
            .expect("run");
        let err = String::from_utf8_lossy(&r.stderr).replace(&input.display().to_string(), "LOG");
        assert_eq!(r.status.code(), Some(0), "{err}");
        let mut v: serde_json::Value = serde_json::from_str(
            &std::fs::read_to_string(dir.join(out).join("report.json")).unwrap(),
        )
        .unwrap();
        v["input"].as_object_mut().unwrap().remove("logs");
        (v, err)
    };
    let (a, _) = run(&log, "a");
    let (b, b_err) = run(&asc, "b");
    // The interfaces differ (can0 and vcan0 become channels 1 and 2, can0 and can1), and so
    // does the warning about them; the numbers do not.
    assert!(
        b_err.contains("the log's interfaces (can0, can1) match none"),
        "{b_err}"
    );
    for (k, v) in a.as_object().unwrap() {
        assert!(b.get(k) == Some(v), "report.json: `{k}` differs");
    }
    assert_eq!(a.as_object().unwrap().len(), b.as_object().unwrap().len());
}

#[test]
fn malformed_vendor_logs_are_exit_3_with_file_and_line() {
    let dir = TempDir::new("vendor-bad");
    let text = std::fs::read_to_string(vendor("frames.asc")).unwrap();
    let asc = dir.write("bad.asc", text.replacen(" DE AD BE", " DE AD", 1));
    let r = bin()
        .args(["dump", "--log"])
        .arg(&asc)
        .output()
        .expect("run");
    let err = String::from_utf8_lossy(&r.stderr);
    assert_eq!(r.status.code(), Some(3), "{err}");
    assert!(
        err.contains("bad.asc: line 7: 3 data bytes expected, the line has 2"),
        "{err}"
    );

    let trc = dir.write(
        "bad.trc",
        ";$FILEVERSION=2.1\n;$COLUMNS=N,O,T,B,I,d,R,L,D\n 1 0.5 DT 1 0800 Rx - 0\n",
    );
    let r = replay(&trc, &dir.join("out.log"));
    let err = String::from_utf8_lossy(&r.stderr);
    assert_eq!(r.status.code(), Some(3), "{err}");
    assert!(
        err.contains("bad.trc: line 3: standard id 800 is more than 11 bits"),
        "{err}"
    );

    let blf = std::fs::read(vendor("hand.blf")).unwrap();
    let cut = dir.join("cut.blf");
    std::fs::write(&cut, &blf[..blf.len() - 10]).unwrap();
    let r = bin()
        .arg("report")
        .arg(&cut)
        .arg("-o")
        .arg(dir.join("rep"))
        .output()
        .expect("run");
    let err = String::from_utf8_lossy(&r.stderr);
    assert_eq!(r.status.code(), Some(3), "{err}");
    assert!(err.contains("cut.blf: object "), "{err}");
    assert!(err.contains("the file ends inside"), "{err}");
}
