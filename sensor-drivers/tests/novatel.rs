//! The NovAtel decoder against frames laid out here byte by byte from the published
//! OEM4/OEMV layout (docs/sensors.md) — never from the crate's own code — with the CRC from an
//! independent bit-by-bit implementation of NovAtel's `CalculateBlockCRC32`.

use proptest::prelude::*;
use sensor_drivers::novatel::{Decoder, GpsError, Log};

/// NovAtel's CRC32Value/CalculateBlockCRC32 written out bit by bit: reflected
/// 0xEDB88320, start 0, no final XOR.
fn crc_bitwise(data: &[u8]) -> u32 {
    let mut crc = 0u32;
    for &b in data {
        let mut t = (crc ^ u32::from(b)) & 0xFF;
        for _ in 0..8 {
            t = if t & 1 == 1 {
                (t >> 1) ^ 0xEDB8_8320
            } else {
                t >> 1
            };
        }
        crc = (crc >> 8) ^ t;
    }
    crc
}

/// Header fields in their documented order and offsets.
fn header(id: u16, body_len: u16, week: u16, ms: u32) -> Vec<u8> {
    let mut h = vec![0xAA, 0x44, 0x12, 28]; // sync ×3, header length
    h.extend_from_slice(&id.to_le_bytes()); // 4: message ID
    h.push(0x00); // 6: message type, binary, original message
    h.push(0x20); // 7: port address (COM1)
    h.extend_from_slice(&body_len.to_le_bytes()); // 8: body length
    h.extend_from_slice(&7u16.to_le_bytes()); // 10: sequence
    h.push(90); // 12: idle time
    h.push(180); // 13: time status FINESTEERING
    h.extend_from_slice(&week.to_le_bytes()); // 14: week
    h.extend_from_slice(&ms.to_le_bytes()); // 16: ms of week
    h.extend_from_slice(&0x0000_0040u32.to_le_bytes()); // 20: receiver status
    h.extend_from_slice(&0u16.to_le_bytes()); // 24: reserved
    h.extend_from_slice(&3_500u16.to_le_bytes()); // 26: software build
    assert_eq!(h.len(), 28);
    h
}

/// A BESTXYZB frame: the 112-byte body in its documented order.
fn bestxyz(pos: [f64; 3], vel: [f64; 3], week: u16, ms: u32) -> Vec<u8> {
    let mut b = Vec::new();
    b.extend_from_slice(&0u32.to_le_bytes()); // P-sol status: SOL_COMPUTED
    b.extend_from_slice(&16u32.to_le_bytes()); // pos type: SINGLE
    for p in pos {
        b.extend_from_slice(&p.to_le_bytes()); // P-X, P-Y, P-Z (f64, m)
    }
    for s in [1.2f32, 1.5, 2.1] {
        b.extend_from_slice(&s.to_le_bytes()); // σ P-X, P-Y, P-Z (f32, m)
    }
    b.extend_from_slice(&0u32.to_le_bytes()); // V-sol status
    b.extend_from_slice(&8u32.to_le_bytes()); // vel type: DOPPLER_VELOCITY
    for v in vel {
        b.extend_from_slice(&v.to_le_bytes()); // V-X, V-Y, V-Z (f64, m/s)
    }
    for s in [0.03f32, 0.04, 0.05] {
        b.extend_from_slice(&s.to_le_bytes()); // σ V
    }
    b.extend_from_slice(b"0\0\0\0"); // station ID
    b.extend_from_slice(&0.15f32.to_le_bytes()); // V-latency
    b.extend_from_slice(&0.0f32.to_le_bytes()); // diff age
    b.extend_from_slice(&0.0f32.to_le_bytes()); // sol age
    b.extend_from_slice(&[11, 9, 9, 0, 0, 0, 0, 0x03]); // #SVs, #solnSVs, …, masks
    assert_eq!(b.len(), 112);
    frame(241, &b, week, ms)
}

fn frame(id: u16, body: &[u8], week: u16, ms: u32) -> Vec<u8> {
    let mut f = header(id, body.len() as u16, week, ms);
    f.extend_from_slice(body);
    let crc = crc_bitwise(&f);
    f.extend_from_slice(&crc.to_le_bytes());
    f
}

fn decode_all(bytes: &[u8]) -> Vec<Result<Log, GpsError>> {
    let mut d = Decoder::new();
    let mut out: Vec<_> = bytes.iter().filter_map(|&b| d.push(b)).collect();
    while let Some(r) = d.poll() {
        out.push(r);
    }
    out
}

const POS: [f64; 3] = [-2_694_045.329, -4_293_642.148, 3_857_878.924];
const VEL: [f64; 3] = [-5_512.25, 2_103.5, 4_987.125];

#[test]
fn crc_matches_the_bitwise_reference_and_is_not_zlib() {
    let data = b"123456789";
    assert_eq!(sensor_drivers::novatel::crc32(data), crc_bitwise(data));
    // zlib's CRC-32 of the same string is 0xCBF43926 (init and xorout 0xFFFFFFFF).
    assert_ne!(sensor_drivers::novatel::crc32(data), 0xCBF4_3926);
    assert_eq!(sensor_drivers::novatel::crc32(&[]), 0);
}

#[test]
fn a_bestxyz_frame_decodes_to_its_fields() {
    let f = bestxyz(POS, VEL, 2_410, 313_215_000);
    let out = decode_all(&f);
    assert_eq!(out.len(), 1);
    let Ok(Log::BestXyz(s)) = out[0] else {
        panic!("{:?}", out[0])
    };
    assert_eq!(s.pos_ecef_m, POS);
    assert_eq!(s.vel_ecef_m_s, VEL);
    assert_eq!(s.pos_sigma_m, [1.2, 1.5, 2.1]);
    assert_eq!(s.vel_sigma_m_s, [0.03, 0.04, 0.05]);
    assert_eq!((s.pos_type, s.vel_type), (16, 8));
    assert_eq!((s.sats_tracked, s.sats_used), (11, 9));
    assert_eq!(s.vel_latency_s, 0.15);
    assert!(s.is_valid());
    assert_eq!(s.header.week, 2_410);
    assert_eq!(s.header.ms_of_week, 313_215_000);
    assert_eq!(s.header.time_status, 180);
    assert_eq!(s.header.sequence, 7);
    assert_eq!(s.header.gps_time_s(), 2_410.0 * 604_800.0 + 313_215.0);
}

#[test]
fn split_reads_garbage_and_other_logs_are_handled() {
    let a = bestxyz(POS, VEL, 2_410, 1_000);
    let other = frame(42, &[1, 2, 3, 4, 5, 6, 7, 8], 2_410, 1_050);
    let b = bestxyz(POS, VEL, 2_410, 2_000);
    let mut stream = vec![0x00, 0xAA, 0x44, 0x13, 0xAA]; // noise, a false sync start
    stream.extend_from_slice(&a);
    stream.extend_from_slice(b"$GPGGA,noise*00\r\n");
    stream.extend_from_slice(&other);
    stream.extend_from_slice(&b);
    let out = decode_all(&stream);
    let times: Vec<u32> = out
        .iter()
        .filter_map(|r| match r {
            Ok(Log::BestXyz(s)) => Some(s.header.ms_of_week),
            _ => None,
        })
        .collect();
    assert_eq!(times, vec![1_000, 2_000]);
    assert!(
        out.iter()
            .any(|r| matches!(r, Ok(Log::Other(h)) if h.message_id == 42 && h.body_len == 8))
    );
    // The same stream one byte at a time or in odd chunks gives the same logs.
    let mut d = Decoder::new();
    let mut chunked = Vec::new();
    for chunk in stream.chunks(7) {
        for &b in chunk {
            if let Some(r) = d.push(b) {
                chunked.push(r);
            }
        }
    }
    while let Some(r) = d.poll() {
        chunked.push(r);
    }
    assert_eq!(chunked, out);
}

#[test]
fn a_corrupted_frame_is_refused_and_the_next_one_found() {
    let mut bad = bestxyz(POS, VEL, 2_410, 1_000);
    bad[40] ^= 0x10; // a bit flip in P-X
    let good = bestxyz(POS, VEL, 2_410, 2_000);
    let mut stream = bad.clone();
    stream.extend_from_slice(&good);
    let out = decode_all(&stream);
    assert!(matches!(out[0], Err(GpsError::Crc { .. })), "{:?}", out[0]);
    assert!(
        out.iter()
            .any(|r| matches!(r, Ok(Log::BestXyz(s)) if s.header.ms_of_week == 2_000))
    );
    // A corrupted length that swallows the next frame's start: still found by rescanning.
    let mut long = bestxyz(POS, VEL, 2_410, 1_000);
    long[8] = 200; // body length 200 instead of 112 (CRC now fails)
    let mut stream = long;
    stream.extend_from_slice(&good);
    stream.extend_from_slice(&[0u8; 100]);
    let out = decode_all(&stream);
    assert!(
        out.iter()
            .any(|r| matches!(r, Ok(Log::BestXyz(s)) if s.header.ms_of_week == 2_000)),
        "{out:?}"
    );
}

#[test]
fn malformed_headers_and_bodies_are_typed_errors() {
    let mut h = bestxyz(POS, VEL, 1, 1);
    h[3] = 12; // a short header
    assert_eq!(decode_all(&h)[0], Err(GpsError::HeaderLength(12)));
    let mut big = header(241, 300, 1, 1);
    big.extend_from_slice(&[0u8; 20]);
    assert_eq!(decode_all(&big)[0], Err(GpsError::BodyTooLong(300)));
    let short = frame(241, &[0u8; 100], 1, 1);
    assert_eq!(decode_all(&short)[0], Err(GpsError::BestXyzLength(100)));
    let nan = bestxyz([f64::NAN, 0.0, 0.0], VEL, 1, 1);
    assert_eq!(decode_all(&nan)[0], Err(GpsError::NonFinite));
    let mut ascii = bestxyz(POS, VEL, 1, 1);
    ascii[6] = 0x20; // format bits 01: ASCII
    let crc = crc_bitwise(&ascii[..ascii.len() - 4]);
    let n = ascii.len();
    ascii[n - 4..].copy_from_slice(&crc.to_le_bytes());
    assert_eq!(decode_all(&ascii)[0], Err(GpsError::NotBinary(0x20)));
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(1000))]

    #[test]
    fn any_bytes_never_panic_and_good_frames_survive_noise(
        noise in proptest::collection::vec(any::<u8>(), 0..600),
        cut in 0usize..600,
        ms in any::<u32>(),
    ) {
        let good = bestxyz(POS, VEL, 2_000, ms);
        let cut = cut.min(noise.len());
        let mut stream = noise[..cut].to_vec();
        stream.extend_from_slice(&good);
        stream.extend_from_slice(&noise[cut..]);
        let out = decode_all(&stream);
        let found = out.iter().any(|r| matches!(r, Ok(Log::BestXyz(s)) if s.header.ms_of_week == ms));
        prop_assert!(found, "the good frame was lost in {} bytes of noise", noise.len());
        // Every Ok came from a frame whose CRC holds; the decoder never holds more
        // than one frame's worth of bytes.
        let mut d = Decoder::new();
        for &b in &noise {
            let _ = d.push(b);
            prop_assert!(d.pending() <= 28 + 256 + 4);
        }
    }
}
