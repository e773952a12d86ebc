//! The sensor faults' state and the frame corruption (the fault draws themselves are made in
//! [`crate::Simulator::step`], in a fixed order on the faults stream, so that a seed gives the
//! same faults).
//!
//! - Stuck: a sensor repeats the value it had when the episode started, for 10–100 samples,
//!   while its counter runs on.
//! - Corrupted: one random payload bit flipped, or one time in four the frame is one byte
//!   short (the DBC length check of the receiver catches it).

use crate::sensors::Stream;
use hodo_can::frame::{Frame, MAX_DATA_LEN};

/// Sensor frame slots: 2 encoders per joint + 1 accelerometer per link (3 joints).
pub(crate) const SLOTS: usize = 9;

/// The stuck state of one sensor slot.
#[derive(Debug, Clone, Copy, Default)]
pub(crate) struct Stuck {
    /// Samples the episode still lasts (0: not stuck).
    pub remaining: u32,
    /// The frozen encoder count.
    pub count: u32,
    /// The frozen accelerometer voltages.
    pub volts: [f64; 3],
}

/// Length of a stuck episode (samples), drawn from `rng`: 10..=100.
pub(crate) fn stuck_samples(rng: &mut Stream) -> u32 {
    10 + rng.below(91)
}

/// `frame` with one payload bit flipped or, one time in four, its last byte cut (draws from
/// `rng`); an empty frame is returned as it is.
pub(crate) fn corrupt(rng: &mut Stream, frame: Frame) -> Frame {
    let data = frame.data();
    let mut bytes = [0u8; MAX_DATA_LEN];
    bytes[..data.len()].copy_from_slice(data);
    let len = data.len();
    if len == 0 {
        return frame;
    }
    let truncate = rng.below(4) == 0;
    let new_len = if truncate { len - 1 } else { len };
    if !truncate {
        let bit = rng.below((len * 8) as u32) as usize;
        bytes[bit / 8] ^= 1 << (bit % 8);
    }
    let rebuilt = if frame.is_fd() {
        Frame::fd(frame.id(), &bytes[..new_len], frame.flags())
    } else {
        Frame::classic(frame.id(), &bytes[..new_len])
    };
    rebuilt.unwrap_or(frame)
}

#[cfg(test)]
#[allow(clippy::expect_used)]
mod tests {
    use super::*;
    use hodo_can::frame::CanId;

    #[test]
    fn corruption_flips_one_bit_or_cuts_one_byte() {
        let mut rng = Stream::new(1, 99);
        let f = Frame::classic(CanId::standard(0x101).expect("id"), &[0; 8]).expect("frame");
        let (mut flipped, mut cut) = (0, 0);
        for _ in 0..400 {
            let c = corrupt(&mut rng, f);
            if c.len() == 7 {
                cut += 1;
                assert!(c.data().iter().all(|&b| b == 0));
            } else {
                assert_eq!(c.data().iter().map(|b| b.count_ones()).sum::<u32>(), 1);
                flipped += 1;
            }
        }
        assert!(cut > 50 && flipped > 200, "cut {cut}, flipped {flipped}");
    }
}
