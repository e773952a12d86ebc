//! The output frames' CRC-8 SAE J1850 against references we did not compute with our own code:
//! the bitwise implementation of `scripts/gen_crc_fixtures.py` (written from the spec in
//! dbc/README.md) over every CRC-carrying frame of the committed log
//! `tests/data/logs/robot_5ms.log` (fixture `robot_5ms.crc.tsv`), and literal bytes.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use hodo_can::dbc::crc::crc8_j1850;

fn hex(s: &str) -> Vec<u8> {
    (0..s.len())
        .step_by(2)
        .map(|i| u8::from_str_radix(&s[i..i + 2], 16).expect("hex"))
        .collect()
}

#[test]
fn crc_matches_the_independent_reference_on_the_committed_log() {
    let tsv = std::fs::read_to_string(hodo_testkit::repo_path("tests/data/logs/robot_5ms.crc.tsv"))
        .unwrap();
    let log =
        std::fs::read_to_string(hodo_testkit::repo_path("tests/data/logs/robot_5ms.log")).unwrap();
    let lines: Vec<&str> = log.lines().collect();
    let mut n = 0;
    let mut lengths = std::collections::BTreeSet::new();
    for row in tsv.lines().filter(|l| !l.starts_with('#')) {
        let f: Vec<&str> = row.split('\t').collect();
        let (line, id, payload, crc) = (f[0], f[1], f[2], u8::from_str_radix(f[3], 16).unwrap());
        let at: usize = line.parse().unwrap();
        assert!(
            lines[at - 1].contains(&format!(" {id}##")) && lines[at - 1].ends_with(payload),
            "fixture row {row} is not log line {at}: {}",
            lines[at - 1]
        );
        let data = hex(payload);
        assert_eq!(
            crc8_j1850(&data[..data.len() - 1]),
            crc,
            "log line {at} ({id}, {} bytes)",
            data.len()
        );
        assert_eq!(data[data.len() - 1], crc, "the log's Crc byte, line {at}");
        lengths.insert(data.len());
        n += 1;
    }
    // Every output message kind of the log: 16 (AssistCommand), 32 (InteractionForce and
    // status) and 48 bytes (estimates), so the slicing-by-8 path and its tail are both
    // exercised.
    assert!(n >= 20, "{n} rows");
    assert_eq!(lengths.into_iter().collect::<Vec<_>>(), vec![16, 32, 48]);
}

#[test]
fn crc_literal_bytes() {
    // The spec's check value and the AUTOSAR CRC library's test vectors for CRC-8 SAE J1850.
    assert_eq!(crc8_j1850(b"123456789"), 0x4B);
    assert_eq!(crc8_j1850(&[0x00, 0x00, 0x00, 0x00]), 0x59);
    assert_eq!(crc8_j1850(&[0xF2, 0x01, 0x83]), 0x37);
    assert_eq!(crc8_j1850(&[0x0F, 0xAA, 0x00, 0x55]), 0x79);
    // The first Joint1_Estimates frame of the committed log (line 15): 47 bytes, Crc 0x1A.
    let d = hex("0000C07FAFD6DDBF0870733FF4634C3FF2343CC0E58360400DC9A23D18000000259015C000000000000000000000FA1A");
    assert_eq!(crc8_j1850(&d[..47]), 0x1A);
    // A 32-byte frame of the earlier layout (31 bytes covered), Crc 0xD8.
    let d = hex("0000C07FAFD6DDBF0870733FF4634C3FF2343CC0E58360400DC9A23D1800FAD8");
    assert_eq!(crc8_j1850(&d[..31]), 0xD8);
}
