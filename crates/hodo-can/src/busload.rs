//! Worst-case bus load of a DBC catalogue, one DBC file per bus.
//!
//! Periods come from each message's `GenMsgCycleTime` (ms); messages without one are listed
//! and excluded from the load. Bitrates come from the DBC's `Baudrate` (nominal) and, when
//! `BusType` is CAN FD, `BaudrateCANFD` (data phase).
//!
//! # Bits per frame (worst-case bit stuffing)
//! `n` = payload bytes.
//!
//! **Classic CAN** (canbusload's worst case), at the nominal bitrate:
//! - standard id: `55 + 10·n` bits,
//! - extended id: `80 + 10·n` bits.
//!
//! **CAN FD**, two phases at their own bitrates:
//! - arbitration phase (nominal bitrate): the dynamically stuffed header
//!   SOF + 11-bit id + RRS + IDE + FDF + res + BRS = 17 bits (extended: + SRR and 18 more id
//!   bits = 36), times 5/4 for worst-case stuff bits, rounded up (22, resp. 45), plus the
//!   unstuffed tail CRC delimiter + ACK slot + ACK delimiter + EOF (7) + IFS (3) = 13 bits;
//!   so 35 bits (standard) or 58 bits (extended);
//! - data phase (data bitrate when the frame has BRS, else nominal): ESI + DLC (4) + 8·n,
//!   times 5/4 rounded up, plus the stuff count (4) and the CRC (17 bits for n ≤ 16, 21
//!   above) with their fixed stuff bits `ceil((4 + CRC)/4)`: `ceil(5/4·(5 + 8n)) + 27` for
//!   n ≤ 16, `+ 32` above.
//!
//! Time per frame = arbitration bits / nominal + data bits / (data or nominal bitrate);
//! load = Σ over periodic messages of time per frame × frames per second. An FD message on a
//! bus without a data bitrate runs its data phase at the nominal bitrate.
//!
//! Worked example (sensor bus, 1 Mbit/s / 5 Mbit/s): an 8-byte FD frame with BRS and a
//! standard id has 35 arbitration bits (35 µs) and `ceil(1.25·69) + 27 = 114` data bits
//! (22.8 µs): 57.8 µs per frame, 5.78 % of the bus at 1 kHz.

use crate::dbc::{Database, Message};
use crate::frame::CanId;

/// Bits of one frame, split by phase.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct FrameBits {
    /// Bits sent at the nominal bitrate (the whole frame for classic CAN).
    pub nominal_bits: u32,
    /// Bits sent in the CAN FD data phase (0 for classic CAN).
    pub data_bits: u32,
}

impl FrameBits {
    /// Total bits on the wire.
    pub const fn total(&self) -> u32 {
        self.nominal_bits + self.data_bits
    }
}

/// Worst-case bits of a classic frame with `n` data bytes: `55 + 10n` (standard) or
/// `80 + 10n` (extended).
pub const fn classic_frame_bits(extended: bool, n: u32) -> u32 {
    if extended {
        80 + 10 * n
    } else {
        55 + 10 * n
    }
}

/// Worst-case bits of a CAN FD frame with `n` data bytes (see the module doc).
pub const fn fd_frame_bits(extended: bool, n: u32) -> FrameBits {
    let header: u32 = if extended { 36 } else { 17 };
    let nominal_bits = (header * 5).div_ceil(4) + 13;
    let crc: u32 = if n <= 16 { 17 } else { 21 };
    let data_bits = ((5 + 8 * n) * 5).div_ceil(4) + 4 + crc + (4 + crc).div_ceil(4);
    FrameBits {
        nominal_bits,
        data_bits,
    }
}

/// One message's share of its bus.
#[derive(Debug, Clone, PartialEq)]
pub struct MessageLoad {
    /// Message name.
    pub name: String,
    /// Identifier.
    pub id: CanId,
    /// Payload bytes.
    pub len: usize,
    /// CAN FD frame.
    pub fd: bool,
    /// Bit-rate switch in the data phase (FD only).
    pub brs: bool,
    /// `GenMsgCycleTime` in ms; `None`: not periodic, excluded from the load.
    pub period_ms: Option<u32>,
    /// Worst-case bits of one frame.
    pub bits: FrameBits,
    /// Time of one frame on the wire, in µs.
    pub frame_time_us: f64,
    /// Bits per second (0 when not periodic).
    pub bits_per_s: f64,
    /// Bus time per second, in µs/s (0 when not periodic).
    pub busy_us_per_s: f64,
}

/// The load of one bus (one DBC file).
#[derive(Debug, Clone, PartialEq)]
pub struct BusLoad {
    /// Bus name (`DBName`, else the file name).
    pub name: String,
    /// DBC origin.
    pub origin: String,
    /// Nominal bitrate, bit/s.
    pub bitrate: u32,
    /// Data-phase bitrate, bit/s, if the bus is CAN FD.
    pub data_bitrate: Option<u32>,
    /// Whether the nominal bitrate came from the DBC (else the default was assumed).
    pub bitrate_from_dbc: bool,
    /// Every message, in DBC order.
    pub messages: Vec<MessageLoad>,
    /// Worst-case load in percent of the bus time.
    pub load_percent: f64,
}

impl BusLoad {
    /// Messages without a period (listed, not counted).
    pub fn aperiodic(&self) -> impl Iterator<Item = &MessageLoad> {
        self.messages.iter().filter(|m| m.period_ms.is_none())
    }
}

/// Worst-case bits of one message's frame.
pub fn message_bits(m: &Message) -> FrameBits {
    let n = m.len as u32;
    if m.fd {
        fd_frame_bits(m.id.is_extended(), n)
    } else {
        FrameBits {
            nominal_bits: classic_frame_bits(m.id.is_extended(), n),
            data_bits: 0,
        }
    }
}

/// The worst-case load of the bus described by `db`.
pub fn bus_load(db: &Database) -> BusLoad {
    let nominal = f64::from(db.bus.bitrate.max(1));
    let data = db.bus.data_bitrate.map(f64::from);
    let mut busy_s = 0.0;
    let messages: Vec<MessageLoad> = db
        .messages
        .iter()
        .map(|m| {
            let bits = message_bits(m);
            let data_rate = if m.fd && m.brs {
                data.unwrap_or(nominal)
            } else {
                nominal
            };
            let t_s =
                f64::from(bits.nominal_bits) / nominal + f64::from(bits.data_bits) / data_rate;
            let per_s = m.period_ms.map_or(0.0, |p| 1000.0 / f64::from(p));
            busy_s += t_s * per_s;
            MessageLoad {
                name: m.name.clone(),
                id: m.id,
                len: m.len,
                fd: m.fd,
                brs: m.fd && m.brs,
                period_ms: m.period_ms,
                bits,
                frame_time_us: t_s * 1e6,
                bits_per_s: f64::from(bits.total()) * per_s,
                busy_us_per_s: t_s * per_s * 1e6,
            }
        })
        .collect();
    let name = if db.bus.name.is_empty() {
        db.origin.clone()
    } else {
        db.bus.name.clone()
    };
    BusLoad {
        name,
        origin: db.origin.clone(),
        bitrate: db.bus.bitrate,
        data_bitrate: db.bus.data_bitrate,
        bitrate_from_dbc: db.bus.bitrate_from_dbc,
        messages,
        load_percent: busy_s * 100.0,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hand_computed_frame_bits() {
        // Classic: canbusload's worst case.
        assert_eq!(classic_frame_bits(false, 8), 135);
        assert_eq!(classic_frame_bits(true, 8), 160);
        assert_eq!(classic_frame_bits(false, 0), 55);
        // FD standard id: ceil(17·5/4) = 22, + 13 = 35.
        // n = 5: ceil(1.25·45) = 57, + 4 + 17 + ceil(21/4) = 6 → 84.
        assert_eq!(
            fd_frame_bits(false, 5),
            FrameBits {
                nominal_bits: 35,
                data_bits: 84
            }
        );
        // n = 8: ceil(1.25·69) = 87 → 114.
        assert_eq!(
            fd_frame_bits(false, 8),
            FrameBits {
                nominal_bits: 35,
                data_bits: 114
            }
        );
        // n = 16: ceil(1.25·133) = 167 → 194 (CRC-17 still).
        assert_eq!(
            fd_frame_bits(false, 16),
            FrameBits {
                nominal_bits: 35,
                data_bits: 194
            }
        );
        // n = 20: CRC-21: ceil(1.25·165) = 207, + 4 + 21 + ceil(25/4) = 7 → 239.
        assert_eq!(
            fd_frame_bits(false, 20),
            FrameBits {
                nominal_bits: 35,
                data_bits: 239
            }
        );
        // n = 64: ceil(1.25·517) = 647 → 679.
        assert_eq!(
            fd_frame_bits(false, 64),
            FrameBits {
                nominal_bits: 35,
                data_bits: 679
            }
        );
        // Extended id: ceil(36·5/4) = 45, + 13 = 58.
        assert_eq!(fd_frame_bits(true, 24).nominal_bits, 58);
        assert_eq!(fd_frame_bits(true, 24).data_bits, 279);
    }
}
