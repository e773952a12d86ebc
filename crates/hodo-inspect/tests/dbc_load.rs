//! Every DBC in `dbc/` loads; catalogue facts the rest of the gateway relies on; error reporting
//! of malformed and inconsistent DBC text; decode/encode edge cases (no panics on untrusted frames).
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use hodo_can::dbc::{
    Catalogue, Database, DbcError, DecodeError, EncodeError, SignalFilter, BUILTIN_DBC,
};
use hodo_can::frame::{CanId, FdFlags, Frame, FrameKind};
use std::path::Path;

#[test]
fn every_dbc_file_loads() {
    let dir = hodo_testkit::repo_path("dbc");
    let mut n = 0;
    for e in std::fs::read_dir(&dir).unwrap() {
        let p = e.unwrap().path();
        if p.extension().is_some_and(|x| x == "dbc") {
            let db = Database::load(&p).unwrap_or_else(|e| panic!("{}: {e}", p.display()));
            assert!(!db.messages.is_empty(), "{}", p.display());
            n += 1;
        }
    }
    assert_eq!(
        n,
        BUILTIN_DBC.len(),
        "every file in dbc/ is embedded in BUILTIN_DBC"
    );
    let dbs = Database::builtin().unwrap();
    assert_eq!(dbs.len(), 3);
}

fn exotic() -> Database {
    Database::load(&hodo_testkit::repo_path("tests/data/dbc/exotic.dbc")).unwrap()
}

const HEAD: &str = "VERSION \"\"\n\nNS_ :\n\nBS_:\n\nBU_: N\n\n";

/// The attributes that make message 16 CAN FD (`VFrameFormat` = `StandardCAN_FD`).
const FD_16: &str = "BA_DEF_ BO_ \"VFrameFormat\" ENUM \"StandardCAN\",\"ExtendedCAN\",\"r\",\"J1939PG\",\"r\",\"r\",\"r\",\"r\",\"r\",\"r\",\"r\",\"r\",\"r\",\"r\",\"StandardCAN_FD\",\"ExtendedCAN_FD\";\nBA_DEF_DEF_ \"VFrameFormat\" \"StandardCAN\";\nBA_ \"VFrameFormat\" BO_ 16 14;\n";

/// `body` after [`HEAD`], parsed; it must be valid.
fn parse_ok(body: &str) -> Database {
    Database::parse(&format!("{HEAD}{body}"), "test.dbc").expect("valid DBC")
}

fn parse_err(body: &str) -> DbcError {
    Database::parse(&format!("{HEAD}{body}"), "test.dbc").unwrap_err()
}

#[test]
fn syntax_errors_name_file_line_and_column() {
    let e = parse_err("BO_ 16 M: 8 N\n SG_ A : 0|8@1+ (1,0) [0|0 \"\" N\n");
    let s = e.to_string();
    assert!(matches!(e, DbcError::Syntax { .. }), "{e:?}");
    assert!(
        s.starts_with("test.dbc: DBC syntax error: line 10, column "),
        "{s}"
    );
    // A character outside ASCII: its own line and 1-based column (the 'é' is the 7th).
    let e = parse_err("BO_ 16 M: 2 N\n SG_ Xé : 0|8@1+ (1,0) [0|0] \"\" N\n").to_string();
    assert!(e.contains("line 10, column 7: character 'é'"), "{e}");
    // Inside double quotes (a unit) any character is allowed: the error on that line is the
    // parser's own, not the 'µ' (cargo-mutants: the quote toggle `quoted = !quoted` as
    // `quoted = quoted` passed).
    let e = parse_err("BO_ 16 M: 2 N\n SG_ X : 0|8@1+ (1,0) [0|0 \"µm\" N\n").to_string();
    assert!(
        e.contains("line 10, column ") && !e.contains("character 'µ'"),
        "{e}"
    );
    // Two signals of one name: both lines (10 and 11 after the 9-line head).
    let e = parse_err(
        "BO_ 16 M: 2 N\n SG_ X : 0|4@1+ (1,0) [0|0] \"\" N\n SG_ X : 4|4@1+ (1,0) [0|0] \"\" N\n",
    )
    .to_string();
    assert!(
        e.contains("lines 10 and 11: message M: two signals are named X"),
        "{e}"
    );
}

#[test]
fn inconsistent_dbc_is_invalid_naming_message_and_signal() {
    let cases: &[(&str, &[&str])] = &[
        ("BO_ 16 M: 2 N\n SG_ Late : 10|8@1+ (1,0) [0|0] \"\" N\n", &["message M", "signal Late", "beyond"]),
        ("BO_ 16 M: 2 N\n SG_ Moto : 7|17@0+ (1,0) [0|0] \"\" N\n", &["signal Moto", "Motorola"]),
        ("BO_ 16 A: 1 N\n SG_ X : 0|8@1+ (1,0) [0|0] \"\" N\n\nBO_ 16 B: 1 N\n SG_ Y : 0|8@1+ (1,0) [0|0] \"\" N\n", &["A", "B", "same id 010"]),
        ("BO_ 16 M: 2 N\n SG_ X : 0|8@1+ (1,0) [0|0] \"\" N\n SG_ Y : 4|8@1+ (1,0) [0|0] \"\" N\n", &["X and Y overlap"]),
        ("BO_ 16 M: 8 N\n SG_ F : 0|16@1- (1,0) [0|0] \"\" N\n\nSIG_VALTYPE_ 16 F : 1;\n", &["signal F", "float32"]),
        ("BO_ 16 M: 8 N\n SG_ Z : 0|8@1+ (0,0) [0|0] \"\" N\n", &["signal Z", "factor"]),
        // A size outside 1..=64 and a page selected by a signal that is no multiplexor are
        // refused, each by its own check (cargo-mutants: `size == 0 || size > 64` as `&&` and
        // `!is_multiplexor || switch == self` as `&&` passed, the layout or nothing refusing
        // them instead).
        ("BO_ 16 M: 8 N\n SG_ Z : 0|0@1+ (1,0) [0|0] \"\" N\n", &["signal Z", "is not 1..=64"]),
        // (With two multiplexors, `SG_MUL_VAL_` alone says which one selects a signal.)
        ("BO_ 16 M: 2 N\n SG_ K M : 0|4@1+ (1,0) [0|0] \"\" N\n SG_ S : 4|4@1+ (1,0) [0|0] \"\" N\n SG_ A m0 : 8|4@1+ (1,0) [0|0] \"\" N\n SG_ K2 M : 12|4@1+ (1,0) [0|0] \"\" N\n\nSG_MUL_VAL_ 16 A S 0-0;\n", &["signal A", "its multiplexor S is not a multiplexor signal"]),
        ("BO_ 16 M: 2 N\n SG_ K M : 0|4@1+ (1,0) [0|0] \"\" N\n SG_ A m0 : 8|4@1+ (1,0) [0|0] \"\" N\n SG_ K2 M : 12|4@1+ (1,0) [0|0] \"\" N\n\nSG_MUL_VAL_ 16 A Nope 0-0;\n", &["signal A", "unknown multiplexor Nope"]),
        // Two signals of the same page of one multiplexor coexist (cargo-mutants: the
        // same-switch test `==` as `!=` passed, no case had an overlap within a page).
        ("BO_ 16 M: 3 N\n SG_ S M : 0|4@1+ (1,0) [0|0] \"\" N\n SG_ A m0 : 8|8@1+ (1,0) [0|0] \"\" N\n SG_ B m0 : 12|8@1+ (1,0) [0|0] \"\" N\n", &["message M", "A and B overlap"]),
        ("BO_ 16 M: 2 N\n SG_ A m0M : 0|4@1+ (1,0) [0|0] \"\" N\n SG_ B m0M : 4|4@1+ (1,0) [0|0] \"\" N\n\nSG_MUL_VAL_ 16 A B 0-0;\nSG_MUL_VAL_ 16 B A 0-0;\n", &["message M", "multiplexor cycle"]),
    ];
    for (body, needles) in cases {
        let e = parse_err(body);
        let s = e.to_string();
        assert!(matches!(e, DbcError::Invalid { .. }), "{body}: {e:?}");
        assert!(s.starts_with("test.dbc: "), "{s}");
        for n in *needles {
            assert!(s.contains(n), "{s:?} lacks {n:?}");
        }
    }
    // As cantools reads them: a message over 8 bytes is CAN FD without `VFrameFormat`; an
    // `mN` signal without a multiplexor, or with several and no `SG_MUL_VAL_` line for it, is
    // unconditional; with one multiplexor, an `SG_MUL_VAL_` line naming another signal is
    // ignored.
    let big = parse_ok("BO_ 16 Big: 12 N\n SG_ X : 0|8@1+ (1,0) [0|0] \"\" N\n");
    assert!(big.messages[0].fd && big.messages[0].len == 12);
    for body in [
        "BO_ 16 M: 2 N\n SG_ P m1 : 0|8@1+ (1,0) [0|0] \"\" N\n",
        "BO_ 16 M: 2 N\n SG_ K M : 0|4@1+ (1,0) [0|0] \"\" N\n SG_ P m1 : 4|4@1+ (1,0) [0|0] \"\" N\n SG_ K2 M : 8|4@1+ (1,0) [0|0] \"\" N\n",
    ] {
        let db = parse_ok(body);
        let m = &db.messages[0];
        assert!(m.signals.iter().all(|s| s.multiplexed_by.is_none()), "{body}");
    }
    let one = parse_ok("BO_ 16 M: 2 N\n SG_ K M : 0|4@1+ (1,0) [0|0] \"\" N\n SG_ S : 4|4@1+ (1,0) [0|0] \"\" N\n SG_ A m0 : 8|8@1+ (1,0) [0|0] \"\" N\n\nSG_MUL_VAL_ 16 A S 0-0;\n");
    let m = &one.messages[0];
    assert_eq!(
        m.signals[2].multiplexed_by,
        Some(hodo_can::dbc::MuxCondition {
            switch: m.signal("K").unwrap(),
            ranges: vec![(0, 0)]
        })
    );
    // Pages of one multiplexor may share bits.
    let ok = "BO_ 16 M: 2 N\n SG_ S M : 0|4@1+ (1,0) [0|0] \"\" N\n SG_ A m0 : 8|8@1+ (1,0) [0|0] \"\" N\n SG_ B m1 : 8|8@1+ (1,0) [0|0] \"\" N\n";
    assert!(Database::parse(&format!("{HEAD}{ok}"), "t").is_ok());
    // A length between the CAN FD lengths loads (as in cantools); its frames are of the next
    // length. Over 64 bytes is no CAN frame.
    let fd18 = parse_ok(&format!(
        "BO_ 16 M: 18 N\n SG_ X : 0|8@1+ (1,0) [0|0] \"\" N\n\n{FD_16}"
    ));
    let m = &fd18.messages[0];
    assert_eq!((m.len, m.encoder().frame().len()), (18, 20));
    let e = parse_err("BO_ 16 M: 65 N\n SG_ X : 0|8@1+ (1,0) [0|0] \"\" N\n").to_string();
    assert!(e.contains("65 bytes is longer than any CAN frame"), "{e}");
}

/// An enum attribute's index is read against the file's own `BA_DEF_` names, not against the
/// usual order: here `VFrameFormat` lists `StandardCAN_FD` first, so value 0 is CAN FD and a
/// 12-byte message is valid (cargo-mutants: with the definition never found, index 0 fell back
/// to the usual `StandardCAN` and the message was refused as too long for classic CAN).
#[test]
fn enum_attribute_indices_use_the_files_own_names() {
    let body = "BO_ 16 M: 12 N\n SG_ X : 0|8@1+ (1,0) [0|0] \"\" N\n\nBA_DEF_ BO_ \"VFrameFormat\" ENUM \"StandardCAN_FD\",\"StandardCAN\";\nBA_DEF_DEF_ \"VFrameFormat\" \"StandardCAN\";\nBA_ \"VFrameFormat\" BO_ 16 0;\n";
    let db = Database::parse(&format!("{HEAD}{body}"), "t").expect("12 bytes of CAN FD");
    let m = db.message_by_name("M").expect("M");
    assert!(m.fd, "{m:?}");
}

/// Float signals with a scaling: a float32 field without a DBC range encodes up to ±`f32::MAX`
/// raw (so `factor · f32::MAX` physical, both signs), and a float64 value goes out as
/// `(value − offset)/factor` and decodes back (cargo-mutants: the float32 lower end without
/// its minus, and the float64 division as `%`, both survived).
#[test]
fn scaled_float_signals_encode_their_range_and_round_trip() {
    let body = "BO_ 16 M: 12 N\n SG_ F : 0|32@1- (2,0) [0|0] \"\" N\n SG_ D : 32|64@1- (0.5,1) [0|0] \"\" N\n\nSIG_VALTYPE_ 16 F : 1;\nSIG_VALTYPE_ 16 D : 2;\n";
    let db = parse_ok(&format!("{body}{FD_16}"));
    let m = db.message_by_name("M").expect("M");
    let (f, d) = (m.signal("F").unwrap(), m.signal("D").unwrap());
    let fmax = 2.0 * f64::from(f32::MAX);
    assert_eq!(m.signals[f.index()].encodable_range(), (-fmax, fmax));
    let mut e = m.encoder();
    e.set(d, 10.0).unwrap();
    let frame = e.frame();
    let raw = u64::from_le_bytes(frame.data()[4..12].try_into().unwrap());
    assert_eq!(f64::from_bits(raw), 18.0, "(10 − 1) / 0.5");
    assert_eq!(m.decode_signal(&frame, d).unwrap(), Some(10.0));
}

#[test]
fn missing_file_is_io_error() {
    let e = Database::load(Path::new("no/such.dbc")).unwrap_err();
    assert!(
        matches!(e, DbcError::Io { .. }) && e.to_string().starts_with("no/such.dbc: "),
        "{e}"
    );
}

#[test]
fn bus_info_and_message_attributes() {
    let dbs = Database::builtin().unwrap();
    let s = &dbs[0];
    assert_eq!(
        (
            s.bus.name.as_str(),
            s.bus.bitrate,
            s.bus.data_bitrate,
            s.bus.bus_type.as_str()
        ),
        ("SensorBus", 1_000_000, Some(5_000_000), "CAN FD")
    );
    let enc = s.message_by_name("Joint1_MotorEncoder").unwrap();
    assert_eq!(
        (
            enc.id,
            enc.len,
            enc.fd,
            enc.brs,
            enc.period_ms,
            enc.sender.as_str()
        ),
        (CanId::Standard(0x101), 5, true, true, Some(1), "JointNode1")
    );
    let g = &dbs[1];
    let en = g.message_by_name("AssistEnable").unwrap();
    assert!(!en.fd && !en.brs);
    assert_eq!(
        g.message_by_name("GatewayStatus").unwrap().period_ms,
        Some(10)
    );
    let t = &dbs[2];
    assert_eq!(
        t.message_by_name("Truth_Joint1").unwrap().id,
        CanId::Extended(0x18FF_0101)
    );
    let x = exotic();
    assert_eq!(
        (x.bus.bitrate, x.bus.data_bitrate),
        (500_000, Some(2_000_000))
    );
    let fd64 = x.message_by_name("Exotic_FD64").unwrap();
    assert!(fd64.fd && !fd64.brs);
    assert_eq!(x.message_by_name("Exotic_Choices").unwrap().period_ms, None);
    // A FLOAT-typed cycle time: an integral value is a period, a fractional one is refused.
    let float_period = |v: &str| {
        Database::parse(
            &format!("{HEAD}BO_ 16 M: 1 N\n SG_ X : 0|8@1+ (1,0) [0|0] \"\" N\n\nBA_DEF_ BO_ \"GenMsgCycleTime\" FLOAT 0 10000;\nBA_ \"GenMsgCycleTime\" BO_ 16 {v};\n"),
            "t.dbc",
        )
    };
    assert_eq!(
        float_period("10.0")
            .unwrap()
            .message_by_name("M")
            .unwrap()
            .period_ms,
        Some(10)
    );
    let e = float_period("10.5").unwrap_err().to_string();
    assert!(e.contains("GenMsgCycleTime"), "{e}");
    // A negative one is no period either, and is refused, not dropped (cargo-mutants: the
    // arm's guard `p > 0` as `true` passed, turning −10 into no period); 0 is no period.
    let e = float_period("-10.0").unwrap_err().to_string();
    assert!(e.contains("is not a period in ms"), "{e}");
    let zero = float_period("0.0").unwrap();
    assert_eq!(zero.message_by_name("M").unwrap().period_ms, None);
}

#[test]
fn standard_and_extended_0x301_are_different_messages() {
    let x = exotic();
    assert_eq!(
        x.message_by_id(CanId::Standard(0x301)).unwrap().name,
        "Exotic_Float"
    );
    assert_eq!(
        x.message_by_id(CanId::Extended(0x301)).unwrap().name,
        "Exotic_Extended301"
    );
    assert!(x.message_by_id(CanId::Standard(0x302)).is_none());
    assert_eq!(
        x.message_index_by_id(CanId::Standard(0x7FF)),
        x.message_index_by_name("Exotic_Choices")
    );
}

#[test]
fn untrusted_frames_get_typed_errors() {
    let x = exotic();
    let m = x.message_by_name("Exotic_Motorola").unwrap();
    let sig = m.signal("MotoS12").unwrap();
    let rtr = Frame::remote(m.id, 8).unwrap();
    assert_eq!(m.decode_signal(&rtr, sig), Err(DecodeError::Remote));
    let err = Frame::error(0x4, &[0; 8]).unwrap();
    assert_eq!(m.decode_signal(&err, sig), Err(DecodeError::ErrorFrame));
    let short = Frame::classic(m.id, &[0; 7]).unwrap();
    assert_eq!(
        m.decode_signal(&short, sig),
        Err(DecodeError::WrongLength {
            got: 7,
            expected: 8
        })
    );
    // Longer than the DBC says: decoded from the declared bytes.
    let long = Frame::fd(m.id, &[0xFF; 12], FdFlags::default()).unwrap();
    assert_eq!(m.decode_raw(&long, sig), Ok(Some(-1)));
    // A signal id of a message with more signals: none of this message's.
    let foreign = x
        .messages
        .iter()
        .flat_map(|o| o.signal_ids())
        .find(|s| s.index() >= m.signals.len())
        .unwrap();
    assert!(m.decode_signal(&long, foreign).unwrap().is_none());
}

#[test]
fn multiplexed_signals_absent_on_other_pages() {
    let x = exotic();
    let m = x.message_by_name("Exotic_Mux").unwrap();
    let (page, temp, speed) = (
        m.signal("Page").unwrap(),
        m.signal("P0_Temp").unwrap(),
        m.signal("P1_Speed").unwrap(),
    );
    let mut e = m.encoder();
    e.set(page, 1.0).unwrap().set(speed, 12.345).unwrap();
    let f = e.frame();
    assert_eq!(m.decode_signal(&f, temp), Ok(None));
    assert_eq!(m.decode_signal(&f, speed), Ok(Some(12.345)));
    assert_eq!(m.signals[page.index()].choice_name(1), Some("Motion"));
    let mut s = String::new();
    hodo_inspect::cantools::MessageFormat::new(m)
        .fmt_decoded(&f, false, &mut s)
        .unwrap();
    assert_eq!(
        s,
        "Exotic_Mux(Page: Motion, Common: 0, P1_Speed: 12.345 m/s, Crc: 0)"
    );
    // A page the multiplexor selects is valid; a value no page has is reported with its
    // switch (cantools refuses to decode such a frame).
    assert_eq!(m.invalid_multiplexer(&f), None);
    e.set_raw(page, 5).unwrap();
    assert_eq!(m.invalid_multiplexer(&e.frame()), Some((page, 5)));
}

#[test]
fn encoding_rounds_half_to_even_and_never_wraps() {
    let x = exotic();
    let m = x.message_by_name("Exotic_Choices").unwrap();
    let (mode, level, big) = (
        m.signal("Mode").unwrap(),
        m.signal("Level").unwrap(),
        m.signal("Big").unwrap(),
    );
    let mut e = m.encoder();
    // Python's round (cantools): ties to even.
    for (v, raw) in [(2.5, 2u8), (3.5, 4), (0.5, 0), (199.5, 200), (7.49, 7)] {
        e.set(big, v).unwrap();
        assert_eq!(e.payload()[1], raw, "{v}");
    }
    assert!(matches!(
        e.set(big, 200.5),
        Err(EncodeError::OutOfRange {
            min: 0.0,
            max: 200.0,
            ..
        })
    ));
    assert!(matches!(
        e.set(big, -1.0),
        Err(EncodeError::OutOfRange { .. })
    ));
    assert_eq!(e.set(big, f64::NAN).err(), Some(EncodeError::NotFinite));
    // Value-table entry outside [min|max]: accepted, as cantools does.
    e.set(mode, 7.0).unwrap();
    assert!(e.set(mode, 6.0).is_err());
    // No DBC range ([0|0]): the raw field range applies, -16..=15 for 5 signed bits.
    e.set(level, -16.0).unwrap();
    assert!(e.set(level, 16.0).is_err() && e.set(level, -17.0).is_err());
    // The mutable payload is the message's bytes, the ones `payload` reads (cargo-mutants:
    // `payload_mut` as an empty slice passed).
    let len = e.payload().len();
    assert_eq!(e.payload_mut().len(), len);
    e.payload_mut()[len - 1] ^= 0xA5;
    let last = e.payload()[len - 1];
    e.payload_mut()[len - 1] ^= 0xA5;
    assert_eq!(last ^ 0xA5, e.payload()[len - 1]);
    // A value-table entry by name, and no entry for a name the table lacks (cargo-mutants:
    // `choice_value` as `Some(0)` and as `None` passed).
    let sm = &m.signals[mode.index()];
    assert_eq!(
        (
            sm.choice_value("Auto"),
            sm.choice_value("Invalid"),
            sm.choice_value("auto")
        ),
        (Some(2), Some(7), None)
    );
    // `clear` zeroes the payload for reuse (cargo-mutants: `clear` as a no-op passed).
    let before = e.payload().to_vec();
    assert!(before.iter().any(|&b| b != 0), "{before:?}");
    e.clear();
    assert!(e.payload().iter().all(|&b| b == 0), "{:?}", e.payload());
    // The raw range's lower end too (cargo-mutants: `−2^(size−1)` as `−2^(size+1)` passed).
    assert!(e.set_raw(level, -16).is_ok() && e.set_raw(level, -17).is_err());
    // And its upper end, 2^(size−1) − 1 (cargo-mutants: `1 << (size − 1)` as `>>` passed).
    assert!(e.set_raw(level, 15).is_ok());
    assert_eq!(m.signals[level.index()].encodable_range(), (-16.0, 15.0));
    assert!(e.set_raw(level, 16).is_err());
    // The raw error names the field's range: signed -16..=15 here, unsigned 0..=255 for Big.
    assert_eq!(
        e.set_raw(level, 16).err(),
        Some(EncodeError::OutOfRange {
            value: 16.0,
            min: -16.0,
            max: 15.0
        })
    );
    assert_eq!(
        e.set_raw(big, 256).err(),
        Some(EncodeError::OutOfRange {
            value: 256.0,
            min: 0.0,
            max: 255.0
        })
    );
    e.set_raw(level, -1).unwrap();
    assert_eq!(e.payload()[0] >> 3, 0x1F);
    let foreign = x
        .messages
        .iter()
        .flat_map(|o| o.signal_ids())
        .find(|s| s.index() >= m.signals.len())
        .unwrap();
    assert_eq!(e.set(foreign, 0.0).err(), Some(EncodeError::NoSuchSignal));
}

#[test]
fn estimates_frame_round_trip_with_crc() {
    let g = &Database::builtin().unwrap()[1];
    let m = g.message_by_name("Joint2_Estimates").unwrap();
    let (hodo, valid, counter, crc) = (
        m.signal("HodoAccel").unwrap(),
        m.signal("HodoValid").unwrap(),
        m.signal("Counter").unwrap(),
        m.signal("Crc").unwrap(),
    );
    let mut e = m.encoder();
    e.set(hodo, -12.75)
        .unwrap()
        .set(valid, 1.0)
        .unwrap()
        .set(counter, 17.0)
        .unwrap();
    let sum = hodo_can::dbc::crc::crc8_j1850(&e.payload()[..47]);
    e.set_raw(crc, i64::from(sum)).unwrap();
    let f = e.frame();
    assert!(f.is_fd() && f.flags().brs() && f.len() == 48 && f.id() == CanId::Standard(0x202));
    assert_eq!(m.decode_signal(&f, hodo), Ok(Some(-12.75)));
    assert_eq!(m.decode_raw(&f, crc), Ok(Some(i64::from(sum))));
    // f64 → f32: rounded to the nearest float32; beyond the DBC range rejected.
    e.set(hodo, 0.1).unwrap();
    assert_eq!(
        m.decode_signal(&e.frame(), hodo),
        Ok(Some(f64::from(0.1f32)))
    );
    assert!(e.set(hodo, 1e39).is_err());
    let classic = g.message_by_name("AssistEnable").unwrap().encoder().frame();
    assert!(!classic.is_fd() && classic.len() == 2);
}

#[test]
fn random_frames_never_panic() {
    // Seeded xorshift: any id, kind and length against every message of every database.
    let mut s: u64 = 0x9E37_79B9_7F4A_7C15;
    let mut next = move || {
        s ^= s << 13;
        s ^= s >> 7;
        s ^= s << 17;
        s
    };
    let mut dbs = Database::builtin().unwrap();
    dbs.push(exotic());
    let texts: Vec<hodo_inspect::cantools::Renderer<'_>> = dbs
        .iter()
        .map(hodo_inspect::cantools::Renderer::for_database)
        .collect();
    let mut out = [0.0f64; 64];
    let mut text = String::new();
    let (mut counts, mut round_trips) = ([0usize; 2], 0usize);
    for _ in 0..3000 {
        let r = next();
        let len = hodo_can::frame::FD_LENGTHS[(r % 16) as usize] as usize;
        let mut data = [0u8; 64];
        for b in data.iter_mut() {
            *b = next() as u8;
        }
        let id = if r & 0x100 != 0 {
            CanId::Extended((r >> 20) as u32 & 0x1FFF_FFFF)
        } else {
            CanId::Standard((r >> 20) as u16 & 0x7FF)
        };
        let frame = match (r >> 9) % 4 {
            0 => Frame::remote(id, (len % 9) as u8).unwrap(),
            1 => Frame::error((r >> 32) as u32, &data[..len.min(8)]).unwrap(),
            2 => Frame::classic(id, &data[..len.min(8)]).unwrap(),
            _ => Frame::fd(id, &data[..len], FdFlags::default()).unwrap(),
        };
        for (db, db_text) in dbs.iter().zip(&texts) {
            text.clear();
            let _ = db_text.fmt_cantools(&frame, r & 1 == 0, &mut text);
            for m in &db.messages {
                // The frame is judged by kind first, then by length, never by its content.
                let want = match frame.kind() {
                    FrameKind::Remote => Err(DecodeError::Remote),
                    FrameKind::Error => Err(DecodeError::ErrorFrame),
                    _ if frame.len() < m.len => Err(DecodeError::WrongLength {
                        got: frame.len(),
                        expected: m.len,
                    }),
                    _ => Ok(()),
                };
                assert_eq!(m.decode_all(&frame, &mut out), want, "{} {frame:?}", m.name);
                counts[usize::from(want.is_ok())] += 1;
                for s in m.signal_ids() {
                    let (raw, phys) = (m.decode_raw(&frame, s), m.decode_signal(&frame, s));
                    match want {
                        Err(e) => assert!(raw == Err(e) && phys == Err(e), "{}", m.name),
                        // decode_all, decode_signal and decode_raw agree (NaN = absent).
                        Ok(()) => match phys.unwrap() {
                            Some(v) => {
                                let o = out[s.index()];
                                assert!(o == v || (o.is_nan() && v.is_nan()), "{}", m.name);
                                assert!(raw.unwrap().is_some());
                            }
                            None => assert!(out[s.index()].is_nan() && raw == Ok(None)),
                        },
                    }
                }
                let mut e = m.encoder();
                for s in m.signal_ids() {
                    let v = f64::from_bits(next());
                    let _ = e.set(s, v);
                    let x = next() as i64;
                    // A raw value the encoder accepts reads back unchanged (when present).
                    if e.set_raw(s, x).is_ok() {
                        if let Ok(Some(y)) = m.decode_raw(&e.frame(), s) {
                            assert_eq!(y, x, "{}.{}", m.name, m.signals[s.index()].name);
                            round_trips += 1;
                        }
                    }
                }
                assert_eq!(e.frame().len(), m.len);
            }
        }
    }
    // Both outcomes and the raw round trip were exercised (not a vacuous loop).
    assert!(counts[0] > 1000 && counts[1] > 1000, "{counts:?}");
    assert!(round_trips > 1000, "{round_trips}");
}

#[test]
fn catalogue_lookup_and_filters() {
    let cat = Catalogue::builtin().unwrap();
    let (db, m) = cat.message_by_id(CanId::Standard(0x202)).unwrap();
    assert_eq!(
        (db.origin.as_str(), m.name.as_str()),
        ("dbc/gateway.dbc", "Joint2_Estimates")
    );
    assert!(cat.message_by_name("Truth_EndEffector").is_some());
    assert!(cat.ids_in_several_files().is_empty());
    let f = SignalFilter::new(["Joint2*"]);
    let names: Vec<&str> = cat
        .messages_matching(&f)
        .map(|(_, m)| m.name.as_str())
        .collect();
    assert_eq!(
        names,
        [
            "Joint2_MotorEncoder",
            "Joint2_LinkEncoder",
            "Joint2_Accelerometer",
            "Joint2_Estimates"
        ]
    );
    let f = SignalFilter::new(["*_Estimates.Hodo*"]);
    let m = cat.message_by_name("Joint1_Estimates").unwrap().1;
    let sel: Vec<&str> = m
        .signal_ids()
        .filter(|&s| f.signal_selected(m, s))
        .map(|s| m.signals[s.index()].name.as_str())
        .collect();
    assert_eq!(sel, ["HodoAccelRaw", "HodoAccel", "HodoValid"]);
    assert!(!f.message_selected(cat.message_by_name("GatewayStatus").unwrap().1));
    assert!(SignalFilter::new(Vec::<String>::new()).message_selected(m));
}

/// Without a DBC range the encodable range is the raw field's range through the scaling:
/// `raw · factor + offset` at both ends, 0 and 255 → 10 and 137.5 for `(0.5, 10)`, and
/// reversed by a negative factor (cargo-mutants: the upper end's `+ offset` as `− offset`
/// passed, the other tests' unranged signals having no offset).
#[test]
fn an_unranged_signal_encodes_its_raw_range_through_factor_and_offset() {
    let db = parse_ok(
        "BO_ 16 M: 2 N\n SG_ Up : 0|8@1+ (0.5,10) [0|0] \"\" N\n SG_ Down : 8|8@1+ (-2,3) [0|0] \"\" N\n",
    );
    let m = db.message_by_name("M").unwrap();
    let range = |n: &str| m.signals[m.signal(n).unwrap().index()].encodable_range();
    assert_eq!(range("Up"), (10.0, 137.5));
    assert_eq!(range("Down"), (-507.0, 3.0));
}

/// A bitrate attribute must be a positive number of bit/s: 0 is refused naming the attribute
/// (cargo-mutants: `r > 0` as `r >= 0` took it).
#[test]
fn a_zero_bitrate_is_refused() {
    let text = |rate: u32| {
        format!(
            "{HEAD}BO_ 16 M: 1 N\n SG_ X : 0|8@1+ (1,0) [0|0] \"\" N\n\nBA_DEF_  \"Baudrate\" INT 0 1000000;\nBA_DEF_DEF_  \"Baudrate\" {rate};\n"
        )
    };
    assert_eq!(
        Database::parse(&text(250_000), "t.dbc")
            .unwrap()
            .bus
            .bitrate,
        250_000
    );
    let e = Database::parse(&text(0), "t.dbc").unwrap_err().to_string();
    assert!(
        e.contains("Baudrate") && e.contains("positive bitrate"),
        "{e}"
    );
}

/// The display order is cantools' `sort_signals_by_start_bit` (cantools 40 gives
/// `A C E B D G F` for this message): Motorola start bits renumbered `8·(sb/8) + 7 − sb%8`,
/// Intel as they are, so the Motorola `F` (start 41, key 46) follows the Intel `G` (44)
/// (cargo-mutants: `7 − sb%8` as `7 / sb % 8` passed, the dump's tests being outside the
/// codec's scope).
#[test]
fn display_order_is_cantools_sort_by_start_bit() {
    let sg = |name: &str, at: &str| format!(" SG_ {name} : {at} (1,0) [0|0] \"\" N\n");
    let text = [
        ("B", "8|4@1+"),
        ("F", "41|2@0+"),
        ("D", "16|8@0+"),
        ("A", "7|4@0+"),
        ("G", "44|2@1+"),
        ("E", "0|1@0+"),
        ("C", "3|3@0+"),
    ]
    .iter()
    .fold(format!("{HEAD}BO_ 100 T: 8 N\n"), |t, (n, at)| {
        t + &sg(n, at)
    });
    let db = Database::parse(&text, "t.dbc").unwrap();
    let m = db.message_by_name("T").unwrap();
    let names: Vec<&str> = m
        .display_order()
        .iter()
        .map(|&s| m.signals[s.index()].name.as_str())
        .collect();
    assert_eq!(names, ["A", "C", "E", "B", "D", "G", "F"]);
}

#[test]
fn ids_are_never_truncated() {
    for (id, ok) in [
        ("2047", true),
        ("2048", false),
        ("65537", false),
        ("2147483648", true),
        ("2684354559", true),
        ("2684354560", false),
        // Bit 31 set and the low 29 bits a valid extended id, but above 32 bits
        // (cargo-mutants: `raw > 0xFFFF_FFFF` as `==` took 0x1_8000_0000).
        ("6442450944", false),
    ] {
        let r = Database::parse(
            &format!("{HEAD}BO_ {id} M: 1 N\n SG_ X : 0|8@1+ (1,0) [0|0] \"\" N\n"),
            "t.dbc",
        );
        assert_eq!(r.is_ok(), ok, "{id}: {r:?}");
        if let Err(e) = r {
            assert!(e.to_string().contains("line 9: message M"), "{e}");
        }
    }
    let pseudo = "BO_ 3221225472 VECTOR__INDEPENDENT_SIG_MSG: 0 Vector__XXX\n SG_ Orphan : 0|8@1+ (1,0) [0|0] \"\" N\n";
    assert!(Database::parse(&format!("{HEAD}{pseudo}"), "t")
        .unwrap()
        .messages
        .is_empty());
}

/// dbc/README.md documents every message and signal of the catalogue and the busload figures.
#[test]
fn readme_documents_the_catalogue() {
    let readme = std::fs::read_to_string(hodo_testkit::repo_path("dbc/README.md")).unwrap();
    for db in Database::builtin().unwrap() {
        assert!(
            readme.contains(&format!("`{}`", db.origin)),
            "{}",
            db.origin
        );
        for m in &db.messages {
            assert!(
                readme.contains(&format!("| {} |", m.name)),
                "README lacks message {}",
                m.name
            );
            for s in &m.signals {
                assert!(
                    readme.contains(&format!("| {} |", s.name)),
                    "README lacks signal {}.{}",
                    m.name,
                    s.name
                );
            }
        }
        let load = hodo_can::busload::bus_load(&db);
        let fig = format!("**{:.2} %**", load.load_percent);
        assert!(
            readme.contains(&fig),
            "README lacks the load figure {fig} of {}",
            load.name
        );
    }
}

/// `Catalogue::load` reads the files it is given, in order, and refuses a frame id defined
/// in two of them, naming both files and lines (cargo-mutants: `load` as an empty catalogue
/// passed, its error being tested only through the CLI's `dump --dbc`).
#[test]
fn catalogue_load_reads_its_files_and_refuses_an_id_in_two() {
    let (gateway, sensors) = (
        hodo_testkit::repo_path("dbc/gateway.dbc")
            .display()
            .to_string(),
        hodo_testkit::repo_path("dbc/sensors.dbc")
            .display()
            .to_string(),
    );
    let (gateway, sensors) = (gateway.as_str(), sensors.as_str());
    let cat = Catalogue::load(&[sensors, gateway]).unwrap();
    let (db, m) = cat.message_by_id(CanId::Standard(0x202)).unwrap();
    assert_eq!(
        (db.origin.as_str(), m.name.as_str()),
        (gateway, "Joint2_Estimates")
    );
    assert!(cat.ids_in_several_files().is_empty());
    let e = Catalogue::load(&[gateway, gateway])
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("is defined in two DBC files") && e.matches(&format!("{gateway}:")).count() >= 2,
        "{e}"
    );
}

/// The DBC range check is cantools': out of range only beyond `min − |factor|·1e-6` or
/// `max + |factor|·1e-6`, so a value exactly at either tolerance bound encodes (cargo-mutants:
/// `value < lo` as `<=` passed, no test sitting on the bound).
#[test]
fn the_dbc_range_tolerance_bounds_are_inclusive() {
    let db = parse_ok("BO_ 16 M: 1 N\n SG_ X : 0|8@1+ (1,0) [0|100] \"\" N\n");
    let m = db.message_by_name("M").unwrap();
    let x = m.signal("X").unwrap();
    let mut e = m.encoder();
    let (lo, hi) = (0.0 - 1.0 * 1e-6, 100.0 + 1.0 * 1e-6);
    assert!(e.set(x, lo).is_ok() && e.set(x, hi).is_ok());
    assert!(e.set(x, -2e-6).is_err() && e.set(x, 100.000002).is_err());
}

/// Only a multiplexor that is present is checked: a sub-multiplexor on a page its own
/// multiplexor does not select holds arbitrary bits, which select nothing and are no error
/// (cargo-mutants: the skip `!is_multiplexor || !present` as `&&` passed, checking absent
/// multiplexors too).
#[test]
fn an_absent_sub_multiplexor_is_not_an_invalid_multiplexer() {
    let body = "BO_ 16 M: 2 N\n SG_ K M : 0|4@1+ (1,0) [0|0] \"\" N\n SG_ S m1M : 4|4@1+ (1,0) [0|0] \"\" N\n SG_ A m3 : 8|8@1+ (1,0) [0|0] \"\" N\n SG_ B m0 : 8|8@1+ (1,0) [0|0] \"\" N\n\nSG_MUL_VAL_ 16 S K 1-1;\nSG_MUL_VAL_ 16 A S 3-3;\nSG_MUL_VAL_ 16 B K 0-0;\n";
    let db = parse_ok(body);
    let m = db.message_by_name("M").unwrap();
    let (k, s) = (m.signal("K").unwrap(), m.signal("S").unwrap());
    // K = 0 selects B; S (page 1 of K) is absent, its bits 5.
    let frame = |kv: i64, sv: i64| {
        let mut e = m.encoder();
        e.set_raw(k, kv).unwrap().set_raw(s, sv).unwrap();
        e.frame()
    };
    assert_eq!(m.invalid_multiplexer(&frame(0, 5)), None);
    // Present (K = 1) with a value no page has, it is reported; with page 3, not.
    assert_eq!(m.invalid_multiplexer(&frame(1, 5)), Some((s, 5)));
    assert_eq!(m.invalid_multiplexer(&frame(1, 3)), None);
}

/// Unsigned fields of 63 and 64 bits take every non-negative `i64` raw value through
/// `set_raw` (cargo-mutants: the arm for them, guard `size >= 63`, as `false` passed: the
/// shift `1 << size` then overflows at load).
#[test]
fn wide_unsigned_fields_take_every_non_negative_raw_i64() {
    let body = "BO_ 16 M: 16 N\n SG_ U : 0|64@1+ (1,0) [0|0] \"\" N\n SG_ V : 64|63@1+ (1,0) [0|0] \"\" N\n\n";
    let db = parse_ok(&format!("{body}{FD_16}"));
    let m = db.message_by_name("M").unwrap();
    let mut e = m.encoder();
    for name in ["U", "V"] {
        let sig = m.signal(name).unwrap();
        assert!(
            e.set_raw(sig, i64::MAX).is_ok() && e.set_raw(sig, -1).is_err(),
            "{name}"
        );
    }
}
