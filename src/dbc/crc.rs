//! CRC-8 SAE J1850 (poly 0x1D, init 0xFF, xorout 0xFF), used by every output frame's `Crc`
//! signal over all payload bytes before it. Check value: `crc8_j1850(b"123456789") == 0x4B`.

/// Byte-wise lookup table of the polynomial 0x1D, built at compile time.
const TABLE: [u8; 256] = {
    let mut t = [0u8; 256];
    let mut i = 0;
    while i < 256 {
        let mut crc = i as u8;
        let mut b = 0;
        while b < 8 {
            crc = if crc & 0x80 != 0 { (crc << 1) ^ 0x1D } else { crc << 1 };
            b += 1;
        }
        t[i] = crc;
        i += 1;
    }
    t
};

/// CRC-8 SAE J1850 of `bytes` (table-driven, one lookup per byte).
pub const fn crc8_j1850(bytes: &[u8]) -> u8 {
    let mut crc: u8 = 0xFF;
    let mut i = 0;
    while i < bytes.len() {
        crc = TABLE[(crc ^ bytes[i]) as usize];
        i += 1;
    }
    crc ^ 0xFF
}

/// Bit-wise reference implementation (for the test of the table).
#[cfg(test)]
const fn crc8_bitwise(bytes: &[u8]) -> u8 {
    let mut crc: u8 = 0xFF;
    let mut i = 0;
    while i < bytes.len() {
        crc ^= bytes[i];
        let mut b = 0;
        while b < 8 {
            crc = if crc & 0x80 != 0 { (crc << 1) ^ 0x1D } else { crc << 1 };
            b += 1;
        }
        i += 1;
    }
    crc ^ 0xFF
}

#[cfg(test)]
mod tests {
    #[test]
    fn check_value() {
        // The catalogue check value of CRC-8/SAE-J1850.
        assert_eq!(super::crc8_j1850(b"123456789"), 0x4B);
    }

    #[test]
    fn table_matches_bitwise() {
        let data: Vec<u8> = (0..=255u8).chain((0..=255u8).rev()).collect();
        for n in 0..data.len() {
            assert_eq!(super::crc8_j1850(&data[..n]), super::crc8_bitwise(&data[..n]));
        }
    }
}
