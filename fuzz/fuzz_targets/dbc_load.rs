//! DBC load from arbitrary text: `can-dbc`'s parser plus the codec's layout builder
//! (`Database::parse`).
//!
//! Properties, besides "no panic": a database that loads is usable as the codec documents it —
//! every message is found by its id and by its name; the encoder's frame has the message's
//! frame length (its declared length, or for a CAN FD message of a length between the CAN FD
//! lengths, e.g. 34, the next one, 48: no frame has 34 bytes); it, and an all-zero and an
//! all-ones frame of that length, decode without error (`decode_all`).
#![no_main]

use hodo_can::dbc::Database;
use hodo_can::frame::{FdFlags, Frame, FD_LENGTHS};
use libfuzzer_sys::fuzz_target;

fuzz_target!(|input: &[u8]| {
    let Ok(text) = std::str::from_utf8(input) else {
        return;
    };
    let Ok(db) = Database::parse(text, "fuzz.dbc") else {
        return;
    };
    let mut values = Vec::new();
    for m in &db.messages {
        let by_id = db.message_by_id(m.id).map(|x| x.name.as_str());
        assert_eq!(by_id, Some(m.name.as_str()), "lookup of {} by id", m.id);
        assert!(
            db.message_by_name(&m.name).is_some(),
            "lookup of {}",
            m.name
        );
        assert_eq!(m.display_order().len(), m.signals.len());
        values.clear();
        values.resize(m.signals.len(), 0.0);
        let frame_len = if m.fd {
            FD_LENGTHS
                .iter()
                .map(|&l| usize::from(l))
                .find(|&l| l >= m.len)
                .unwrap_or(m.len)
        } else {
            m.len
        };
        let encoded = m.encoder().frame();
        assert_eq!(encoded.len(), frame_len, "{}: encoder frame length", m.name);
        assert_eq!(m.decode_all(&encoded, &mut values), Ok(()), "{}", m.name);
        for byte in [0x00, 0xFF] {
            let data = [byte; 64];
            let frame = if m.fd {
                Frame::fd(m.id, &data[..frame_len], FdFlags(FdFlags::BRS))
            } else {
                Frame::classic(m.id, &data[..frame_len])
            };
            let frame = frame.unwrap_or_else(|e| panic!("{}: {} bytes: {e}", m.name, m.len));
            assert_eq!(m.decode_all(&frame, &mut values), Ok(()), "{}", m.name);
            let _ = m.invalid_multiplexer(&frame);
        }
    }
});
