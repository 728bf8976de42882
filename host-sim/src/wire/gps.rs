//! A simulated NovAtel OEMV-1G sending BESTXYZB once a second: the 28-byte binary
//! header, the 112-byte body and the CRC-32 (NovAtel's reflected 0xEDB88320, initial
//! value 0, no final XOR), all little-endian, laid out from the OEMV firmware
//! reference (SENSORS.md). Written here from that layout with its own table-driven CRC;
//! it never calls the decoder's code.

/// BESTXYZ message ID.
const BESTXYZ_ID: u16 = 241;
/// Seconds in a GPS week.
const WEEK_S: f64 = 604_800.0;

const fn crc_table() -> [u32; 256] {
    let mut t = [0u32; 256];
    let mut i = 0;
    while i < 256 {
        let mut c = i as u32;
        let mut k = 0;
        while k < 8 {
            c = if c & 1 != 0 {
                (c >> 1) ^ 0xEDB8_8320
            } else {
                c >> 1
            };
            k += 1;
        }
        t[i] = c;
        i += 1;
    }
    t
}

static CRC_TABLE: [u32; 256] = crc_table();

fn crc32(data: &[u8]) -> u32 {
    data.iter().fold(0, |c, &b| {
        (c >> 8) ^ CRC_TABLE[((c ^ u32::from(b)) & 0xFF) as usize]
    })
}

/// One BESTXYZB frame: ECEF position (m) and velocity (m/s) with their 1σ, at GPS
/// time `gps_s` (rounded to the millisecond, as the receiver's header carries it).
pub fn bestxyz_frame(
    pos_m: [f64; 3],
    vel_m_s: [f64; 3],
    sigma_pos_m: f32,
    sigma_vel_m_s: f32,
    gps_s: f64,
) -> Vec<u8> {
    let week = (gps_s / WEEK_S).floor();
    let ms = ((gps_s - week * WEEK_S) * 1e3).round() as u32;
    let mut f = Vec::with_capacity(144);
    f.extend_from_slice(&[0xAA, 0x44, 0x12, 28]);
    f.extend_from_slice(&BESTXYZ_ID.to_le_bytes());
    f.push(0); // binary, original message
    f.push(0x20); // COM1
    f.extend_from_slice(&112u16.to_le_bytes());
    f.extend_from_slice(&0u16.to_le_bytes()); // sequence
    f.push(0); // idle time
    f.push(180); // time status: FINESTEERING
    f.extend_from_slice(&(week as u16).to_le_bytes());
    f.extend_from_slice(&ms.to_le_bytes());
    f.extend_from_slice(&0u32.to_le_bytes()); // receiver status
    f.extend_from_slice(&0u16.to_le_bytes()); // reserved
    f.extend_from_slice(&0u16.to_le_bytes()); // software build
    f.extend_from_slice(&0u32.to_le_bytes()); // position solution status: computed
    f.extend_from_slice(&16u32.to_le_bytes()); // position type: single point
    for p in pos_m {
        f.extend_from_slice(&p.to_le_bytes());
    }
    for _ in 0..3 {
        f.extend_from_slice(&sigma_pos_m.to_le_bytes());
    }
    f.extend_from_slice(&0u32.to_le_bytes()); // velocity solution status: computed
    f.extend_from_slice(&8u32.to_le_bytes()); // velocity type: Doppler
    for v in vel_m_s {
        f.extend_from_slice(&v.to_le_bytes());
    }
    for _ in 0..3 {
        f.extend_from_slice(&sigma_vel_m_s.to_le_bytes());
    }
    f.extend_from_slice(b"0\0\0\0"); // base station ID
    f.extend_from_slice(&0.0f32.to_le_bytes()); // velocity latency
    f.extend_from_slice(&0.0f32.to_le_bytes()); // differential age
    f.extend_from_slice(&0.0f32.to_le_bytes()); // solution age
    f.extend_from_slice(&[9, 9, 9, 0, 0, 0, 0, 0]); // satellites tracked / used, masks
    let crc = crc32(&f);
    f.extend_from_slice(&crc.to_le_bytes());
    f
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_frame_decodes_with_the_flight_decoder() {
        let f = bestxyz_frame(
            [7e6, 1.0, -2.5],
            [0.5, 7.5e3, 1.0],
            1.8,
            0.03,
            1_400_000_123.25,
        );
        assert_eq!(f.len(), 28 + 112 + 4);
        let mut d = sensor_drivers::novatel::Decoder::new();
        let logs: Vec<_> = f.iter().filter_map(|&b| d.push(b)).collect();
        let Some(Ok(sensor_drivers::novatel::Log::BestXyz(x))) = logs.first() else {
            panic!("{logs:?}");
        };
        assert_eq!(x.pos_ecef_m, [7e6, 1.0, -2.5]);
        assert_eq!(x.vel_ecef_m_s, [0.5, 7.5e3, 1.0]);
        assert!((x.header.gps_time_s() - 1_400_000_123.25).abs() < 1e-6);
        assert!(x.is_valid());
    }
}
