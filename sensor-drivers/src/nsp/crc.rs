//! CRC-16/MCRF4XX: the CCITT polynomial reflected (0x8408, shifting right), initial
//! value 0xFFFF, no final XOR. NSP frames carry it over `dest … end of data`, low byte
//! first; the CRC over a whole received body including its CRC is 0.

/// Initial register value.
pub const INIT: u16 = 0xFFFF;

/// Feed `data` into a running CRC `crc` (start from [`INIT`]).
#[must_use]
pub fn update(mut crc: u16, data: &[u8]) -> u16 {
    for &byte in data {
        crc ^= u16::from(byte);
        for _ in 0..8 {
            crc = if crc & 1 != 0 {
                (crc >> 1) ^ 0x8408
            } else {
                crc >> 1
            };
        }
    }
    crc
}

/// CRC-16/MCRF4XX of `data`.
#[must_use]
pub fn crc16(data: &[u8]) -> u16 {
    update(INIT, data)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn check_value() {
        // The catalogue check value of CRC-16/MCRF4XX.
        assert_eq!(crc16(b"123456789"), 0x6F91);
    }

    #[test]
    fn nsp_ping_example() {
        // docs/sensors.md: body [0x39, 0x11, 0x80] → CRC 0x2BC2, sent C2 2B.
        assert_eq!(crc16(&[0x39, 0x11, 0x80]), 0x2BC2);
        assert_eq!(crc16(&[0x39, 0x11, 0x80, 0xC2, 0x2B]), 0);
    }
}
