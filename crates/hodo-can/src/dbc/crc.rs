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
            crc = if crc & 0x80 != 0 {
                (crc << 1) ^ 0x1D
            } else {
                crc << 1
            };
            b += 1;
        }
        t[i] = crc;
        i += 1;
    }
    t
};

/// Slicing-by-8 tables: `SLICES[k][x]` is the CRC register after feeding byte `x` followed by
/// `k` zero bytes into a zero register (`SLICES[0] == TABLE`). The register update is linear
/// over GF(2), so 8 bytes `b0..b7` move the register `r` to
/// `SLICES[7][r ^ b0] ^ SLICES[6][b1] ^ … ^ SLICES[0][b7]`: eight independent lookups instead
/// of a chain of eight dependent ones.
const SLICES: [[u8; 256]; 8] = {
    let mut t = [[0u8; 256]; 8];
    t[0] = TABLE;
    let mut k = 1;
    while k < 8 {
        let mut i = 0;
        while i < 256 {
            t[k][i] = TABLE[t[k - 1][i] as usize];
            i += 1;
        }
        k += 1;
    }
    t
};

/// CRC-8 SAE J1850 of `bytes` (table-driven: slicing by 8, then one lookup per byte).
pub const fn crc8_j1850(bytes: &[u8]) -> u8 {
    let mut crc: u8 = 0xFF;
    let mut i = 0;
    while i + 8 <= bytes.len() {
        crc = SLICES[7][(crc ^ bytes[i]) as usize]
            ^ SLICES[6][bytes[i + 1] as usize]
            ^ SLICES[5][bytes[i + 2] as usize]
            ^ SLICES[4][bytes[i + 3] as usize]
            ^ SLICES[3][bytes[i + 4] as usize]
            ^ SLICES[2][bytes[i + 5] as usize]
            ^ SLICES[1][bytes[i + 6] as usize]
            ^ SLICES[0][bytes[i + 7] as usize];
        i += 8;
    }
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
            crc = if crc & 0x80 != 0 {
                (crc << 1) ^ 0x1D
            } else {
                crc << 1
            };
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
            assert_eq!(
                super::crc8_j1850(&data[..n]),
                super::crc8_bitwise(&data[..n])
            );
        }
    }
}
