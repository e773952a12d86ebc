//! `export -o OUT.mcap`: every frame as a JSON message, one channel per DBC message (topic
//! `/Message`), for Foxglove and PlotJuggler.
//!
//! A message of a decoded frame (schema encoding `jsonschema`, message encoding `json`):
//!
//! ```json
//! {"signals": {"HodoAccel": 0.125, "HodoValid": true, "Counter": 17, ...},
//!  "units": {"HodoAccel": "rad/s^2", ...},
//!  "frame": {"iface": "can1", "id": 513, "extended": false, "kind": "data", "fd": true,
//!            "brs": true, "esi": false, "len": 48, "data": "00a1…"}}
//! ```
//!
//! `signals` holds every selected signal present in the frame (an absent multiplexed signal is
//! left out), typed by [`Kind`]: flags as booleans, integers as integers, the rest as numbers
//! (a non-finite float as `null`). `units` holds the unit of each signal that has one (also in
//! the schema: each signal's `description` and `unit`). A frame of the message that cannot be
//! decoded (a length other than the DBC's, a remote request) has empty `signals` and an
//! `error`. Frames whose id no DBC defines, and error frames, go to the channel
//! `/unknown_frames` with their `frame` alone. The log time and publish time of each message
//! are the frame's time (ns). Chunks are LZ4-compressed.

use super::decode::{Decoded, Kind, Selection, Value};
use hodo_can::frame::{Frame, FrameKind, TimedFrame};
use mcap::records::MessageHeader;
use mcap::{Compression, WriteOptions, Writer};
use serde_json::{json, Map, Value as Json};
use std::collections::BTreeMap;
use std::io::{Seek, Write};

/// The topic of the frames no DBC defines.
pub const UNKNOWN_TOPIC: &str = "/unknown_frames";

/// The constant text of one channel's messages.
#[derive(Debug)]
struct Channel {
    id: u16,
    sequence: u32,
    /// `"Name":` of each signal, with the `,` before all but the first.
    keys: Vec<Vec<u8>>,
    /// `},"units":{…},` (closing `signals`), then `"frame":`.
    middle: Vec<u8>,
}

/// The MCAP file being written.
pub struct McapOut<'a, W: Write + Seek> {
    sel: &'a Selection<'a>,
    writer: Writer<W>,
    channels: Vec<Channel>,
    unknown: Channel,
    buf: Vec<u8>,
    /// Messages written.
    pub messages: u64,
}

/// The JSON Schema of the `frame` object.
fn frame_schema() -> Json {
    json!({
        "type": "object",
        "description": "The CAN frame as received.",
        "properties": {
            "iface": {"type": "string", "description": "Interface it was received on"},
            "id": {"type": "integer", "description": "Identifier"},
            "extended": {"type": "boolean", "description": "29-bit identifier"},
            "kind": {"type": "string", "enum": ["data", "remote", "error"]},
            "fd": {"type": "boolean", "description": "CAN FD frame"},
            "brs": {"type": "boolean", "description": "CAN FD bit rate switch"},
            "esi": {"type": "boolean", "description": "CAN FD error state indicator"},
            "len": {"type": "integer", "description": "Payload length (bytes; requested DLC of a remote frame)"},
            "data": {"type": "string", "description": "Payload, hexadecimal"}
        },
        "required": ["iface", "id", "extended", "kind", "fd", "len", "data"]
    })
}

/// The JSON Schema of a message's channel.
fn schema(m: &super::decode::Msg<'_>) -> Json {
    let mut props = Map::new();
    let mut units = Map::new();
    for s in &m.sigs {
        let sig = s.signal;
        let ty = match s.kind {
            Kind::Bool => json!("boolean"),
            Kind::Int => json!("integer"),
            Kind::Float32 | Kind::Float64 => json!(["number", "null"]),
        };
        let mut d = sig.comment.clone().unwrap_or_default();
        if !sig.unit.is_empty() {
            d = if d.is_empty() {
                format!("[{}]", sig.unit)
            } else {
                format!("{d} [{}]", sig.unit)
            };
            units.insert(sig.name.clone(), json!({"const": sig.unit}));
        }
        let mut p = json!({"type": ty, "description": d});
        if let Some(o) = p.as_object_mut() {
            if !sig.unit.is_empty() {
                o.insert("unit".into(), json!(sig.unit));
            }
            if !sig.choices.is_empty() {
                let names: Map<String, Json> = sig
                    .choices
                    .iter()
                    .map(|(v, n)| (v.to_string(), json!(n)))
                    .collect();
                o.insert("choices".into(), Json::Object(names));
            }
        }
        props.insert(sig.name.clone(), p);
    }
    json!({
        "title": m.message.name,
        "description": m.message.comment.clone().unwrap_or_default(),
        "type": "object",
        "properties": {
            "signals": {"type": "object", "properties": props},
            "units": {"type": "object", "properties": units},
            "error": {"type": "string", "description": "Why the frame was not decoded"},
            "frame": frame_schema()
        },
        "required": ["signals", "units", "frame"]
    })
}

/// A JSON string literal.
fn quoted(s: &str) -> Vec<u8> {
    serde_json::to_vec(s).unwrap_or_else(|_| b"\"\"".to_vec())
}

/// The lower-case hexadecimal digit of `n` (below 16).
#[inline]
fn hex_digit(n: u8) -> u8 {
    if n < 10 {
        b'0' + n
    } else {
        b'a' + (n - 10)
    }
}

/// Append `"frame":{…}}` (closing the message).
fn push_frame(out: &mut Vec<u8>, tf: &TimedFrame) {
    let f: &Frame = &tf.frame;
    out.extend_from_slice(b"\"frame\":{\"iface\":");
    out.extend_from_slice(&quoted(tf.iface.as_str()));
    out.extend_from_slice(b",\"id\":");
    out.extend_from_slice(itoa(f.id().raw() as i64).as_bytes());
    out.extend_from_slice(if f.id().is_extended() {
        b",\"extended\":true"
    } else {
        b",\"extended\":false"
    });
    out.extend_from_slice(match f.kind() {
        FrameKind::Data => b",\"kind\":\"data\"",
        FrameKind::Remote => b",\"kind\":\"remote\"",
        FrameKind::Error => b",\"kind\":\"error\"",
    });
    let flags = f.flags();
    push_bool(out, b",\"fd\":", f.is_fd());
    push_bool(out, b",\"brs\":", flags.brs());
    push_bool(out, b",\"esi\":", flags.esi());
    out.extend_from_slice(b",\"len\":");
    out.extend_from_slice(itoa(f.len() as i64).as_bytes());
    out.extend_from_slice(b",\"data\":\"");
    for &b in f.data() {
        out.push(hex_digit(b >> 4));
        out.push(hex_digit(b & 15));
    }
    out.extend_from_slice(b"\"}}");
}

fn push_bool(out: &mut Vec<u8>, key: &[u8], v: bool) {
    out.extend_from_slice(key);
    out.extend_from_slice(if v { b"true" } else { b"false" });
}

fn itoa(v: i64) -> String {
    v.to_string()
}

/// Append one value as JSON.
#[inline]
fn push_value(out: &mut Vec<u8>, v: Value, fbuf: &mut zmij::Buffer) {
    match v {
        Value::Bool(true) => out.extend_from_slice(b"true"),
        Value::Bool(false) => out.extend_from_slice(b"false"),
        Value::Int(i) => {
            let mut b = [0u8; 20];
            out.extend_from_slice(int_digits(i, &mut b));
        }
        Value::F32(x) if x.is_finite() => out.extend_from_slice(fbuf.format_finite(x).as_bytes()),
        Value::F64(x) if x.is_finite() => out.extend_from_slice(fbuf.format_finite(x).as_bytes()),
        _ => out.extend_from_slice(b"null"),
    }
}

/// `i` in decimal, in `b`.
#[inline]
fn int_digits(i: i64, b: &mut [u8; 20]) -> &[u8] {
    let mut n = i.unsigned_abs();
    let mut k = b.len();
    loop {
        k -= 1;
        b[k] = b'0' + (n % 10) as u8;
        n /= 10;
        if n == 0 {
            break;
        }
    }
    if i < 0 {
        k -= 1;
        b[k] = b'-';
    }
    &b[k..]
}

impl<'a, W: Write + Seek> McapOut<'a, W> {
    /// A file with one channel per selected message of `sel`, and the unknown-frame channel;
    /// `meta`: the export's own metadata record (`hodo-gateway export`).
    pub fn new(
        sel: &'a Selection<'a>,
        out: W,
        meta: &[(String, String)],
    ) -> mcap::McapResult<Self> {
        let mut writer = WriteOptions::new()
            .compression(Some(Compression::Lz4))
            .profile("")
            .library(format!("hodo-gateway {}", env!("CARGO_PKG_VERSION")))
            .create(out)?;
        let mut channels = Vec::with_capacity(sel.msgs.len());
        for m in &sel.msgs {
            let data = serde_json::to_vec(&schema(m)).unwrap_or_default();
            let schema_id = writer.add_schema(&m.message.name, "jsonschema", &data)?;
            let mut md = BTreeMap::new();
            md.insert("dbc".to_string(), m.origin.to_string());
            md.insert("id".to_string(), format!("0x{:x}", m.message.id.raw()));
            let id = writer.add_channel(schema_id, &format!("/{}", m.message.name), "json", &md)?;
            let keys = m
                .sigs
                .iter()
                .enumerate()
                .map(|(k, s)| {
                    let mut key = if k == 0 { Vec::new() } else { b",".to_vec() };
                    key.extend_from_slice(&quoted(&s.signal.name));
                    key.push(b':');
                    key
                })
                .collect();
            let mut units = Map::new();
            for s in m.sigs.iter().filter(|s| !s.signal.unit.is_empty()) {
                units.insert(s.signal.name.clone(), json!(s.signal.unit));
            }
            let mut middle = b"},\"units\":".to_vec();
            middle.extend_from_slice(&serde_json::to_vec(&Json::Object(units)).unwrap_or_default());
            middle.push(b',');
            channels.push(Channel {
                id,
                sequence: 0,
                keys,
                middle,
            });
        }
        let unknown_schema = json!({
            "title": "unknown_frames",
            "description": "Frames whose id no DBC file defines, and error frames.",
            "type": "object",
            "properties": {"frame": frame_schema()},
            "required": ["frame"]
        });
        let sid = writer.add_schema(
            "unknown_frames",
            "jsonschema",
            &serde_json::to_vec(&unknown_schema).unwrap_or_default(),
        )?;
        let uid = writer.add_channel(sid, UNKNOWN_TOPIC, "json", &BTreeMap::new())?;
        let md: BTreeMap<String, String> = meta.iter().cloned().collect();
        writer.write_metadata(&mcap::records::Metadata {
            name: "hodo-gateway export".into(),
            metadata: md,
        })?;
        Ok(Self {
            sel,
            writer,
            channels,
            unknown: Channel {
                id: uid,
                sequence: 0,
                keys: Vec::new(),
                middle: Vec::new(),
            },
            buf: Vec::with_capacity(4096),
            messages: 0,
        })
    }

    /// One frame: a message on its channel (none for a filtered-out message).
    pub fn frame(&mut self, tf: &TimedFrame) -> mcap::McapResult<()> {
        self.buf.clear();
        let out = &mut self.buf;
        let ch = match self.sel.decode(&tf.frame) {
            Decoded::Filtered => return Ok(()),
            Decoded::Unknown => {
                if !self.sel.unfiltered {
                    return Ok(());
                }
                out.push(b'{');
                &mut self.unknown
            }
            Decoded::Values(at, p) => {
                let (Some(ch), Some(m)) = (self.channels.get_mut(at), self.sel.msgs.get(at)) else {
                    return Ok(());
                };
                out.extend_from_slice(b"{\"signals\":{");
                let mut fbuf = zmij::Buffer::new();
                let mut first = true;
                for (s, key) in m.sigs.iter().zip(&ch.keys) {
                    let Some(v) = s.value(&p) else { continue };
                    // The first signal's key has no `,`; a later one after an absent first does.
                    let key = if first && key.first() == Some(&b',') {
                        &key[1..]
                    } else {
                        &key[..]
                    };
                    first = false;
                    out.extend_from_slice(key);
                    push_value(out, v, &mut fbuf);
                }
                out.extend_from_slice(&ch.middle);
                ch
            }
            Decoded::Undecodable(at, m) => {
                let Some(ch) = self.channels.get_mut(at) else {
                    return Ok(());
                };
                out.extend_from_slice(b"{\"signals\":{");
                out.extend_from_slice(&ch.middle);
                let data_len = if tf.frame.kind() == FrameKind::Remote {
                    0
                } else {
                    tf.frame.len()
                };
                let why = if tf.frame.kind() == FrameKind::Remote {
                    "remote request".to_string()
                } else if data_len != m.len {
                    format!("wrong data size: {data_len} instead of {} bytes", m.len)
                } else {
                    "raw DLC above 8".to_string()
                };
                out.extend_from_slice(b"\"error\":");
                out.extend_from_slice(&quoted(&why));
                out.push(b',');
                ch
            }
        };
        push_frame(out, tf);
        let t = tf.time.as_nanos();
        let header = MessageHeader {
            channel_id: ch.id,
            sequence: ch.sequence,
            log_time: t,
            publish_time: t,
        };
        ch.sequence = ch.sequence.wrapping_add(1);
        self.writer.write_to_known_channel(&header, &self.buf)?;
        self.messages += 1;
        Ok(())
    }

    /// `meta` as a second metadata record, the summary and footer; returns the messages written and the underlying writer (for
    /// the caller to flush: its errors are the caller's).
    pub fn finish(mut self, meta: &[(String, String)]) -> mcap::McapResult<(u64, W)> {
        self.writer.write_metadata(&mcap::records::Metadata {
            name: "hodo-gateway export result".into(),
            metadata: meta.iter().cloned().collect(),
        })?;
        self.writer.finish()?;
        Ok((self.messages, self.writer.into_inner()))
    }
}
