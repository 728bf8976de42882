//! Telemetry and telecommands: round trips through SLIP, the CCSDS header checked
//! bit by bit against CCSDS 133.0-B, the CRC against an independent CRC-16/CCITT-FALSE,
//! and every malformed command refused with its reason.

use flight::link::{
    APID_ATTITUDE, APID_GATE, APID_GYRO_CAL, APID_MAG_CAL, APID_MOUNTING, APID_SET_TIME,
    APID_STATE_VECTOR, APID_TRACKER_MOUNTING, AttitudeTm, Command, Deframer, MAX_FRAME, Mode,
    Reject, frame_attitude, frame_command, frame_packet, frame_verdict, parse_command,
    parse_sensors, parse_telemetry, sensors_payload,
};
use proptest::prelude::*;
use spacepackets::PacketType;

/// CRC-16/CCITT-FALSE bit by bit: poly 0x1021, init 0xFFFF, no reflection, no XOR out.
fn crc16(data: &[u8]) -> u16 {
    let mut c = 0xFFFFu16;
    for &b in data {
        c ^= u16::from(b) << 8;
        for _ in 0..8 {
            c = if c & 0x8000 != 0 {
                (c << 1) ^ 0x1021
            } else {
                c << 1
            };
        }
    }
    c
}

fn deframe(frame: &[u8]) -> Vec<Vec<u8>> {
    let mut d = Deframer::new();
    frame
        .iter()
        .filter_map(|&b| d.push(b).map(|r| r.map(<[u8]>::to_vec)))
        .collect::<Result<Vec<_>, _>>()
        .unwrap()
}

fn command_packet(cmd: &Command, seq: u16) -> Vec<u8> {
    let mut f = [0u8; MAX_FRAME];
    let n = frame_command(cmd, seq, &mut f).unwrap();
    let mut p = deframe(&f[..n]);
    assert_eq!(p.len(), 1);
    p.remove(0)
}

#[test]
fn crc_reference_is_ccitt_false() {
    // The catalogue check value of CRC-16/CCITT-FALSE.
    assert_eq!(crc16(b"123456789"), 0x29B1);
}

#[test]
fn attitude_telemetry_round_trips_with_a_ccsds_header() {
    let tm = AttitudeTm {
        t_us: 1_234_567_890_123,
        q: [0.1, -0.2, 0.3, 0.927_361_8],
        rate_rad_s: [1e-3, -1.1e-3, 2e-4],
        bias_rad_s: [0.01, -0.02, 0.005],
        sigma: [1e-4, 1.1e-4, 1.2e-4, 1e-6, 2e-6, 3e-6],
        rate_sigma_rad_s: [1e-6, 2e-6, 3e-6],
        bdot_t_s: [3e-8, -1e-9, 2.5e-7],
        mode: Mode::GyroLess,
        flags: 0b1_1101,
    };
    let mut f = [0u8; MAX_FRAME];
    let n = frame_attitude(&tm, 0x3FFF + 2, &mut f).unwrap();
    assert_eq!((f[0], f[n - 1]), (0xC0, 0xC0));
    let p = deframe(&f[..n]).remove(0);
    // CCSDS primary header: version 000, type 0 (TM), no secondary header, APID 0x100;
    // sequence flags 11 (unsegmented), count modulo 2¹⁴; data length = octets − 1.
    assert_eq!(u16::from_be_bytes([p[0], p[1]]), APID_ATTITUDE);
    let psc = u16::from_be_bytes([p[2], p[3]]);
    assert_eq!(psc >> 14, 0b11);
    assert_eq!(psc & 0x3FFF, 1);
    let data_len = usize::from(u16::from_be_bytes([p[4], p[5]]));
    assert_eq!(data_len + 1, p.len() - 6);
    assert_eq!(p.len(), 6 + 98 + 2);
    // Packet error control: the CRC over the whole packet leaves zero.
    assert_eq!(crc16(&p), 0);
    // The first payload field is the time, big-endian.
    assert_eq!(u64::from_be_bytes(p[6..14].try_into().unwrap()), tm.t_us);
    assert_eq!(AttitudeTm::parse(&p[6..p.len() - 2]), Some(tm));
}

#[test]
fn sensor_counters_round_trip() {
    let mut h = ekf_core::Health::default();
    h.star.fused = 5666;
    h.star.gated = 11;
    h.vector[2].invalid = 3;
    h.vector[2].last_test_ratio = 0.25;
    let s = parse_sensors(&sensors_payload(&h)).unwrap();
    assert_eq!((s[0].fused, s[0].gated), (5666, 11));
    assert_eq!((s[3].invalid, s[3].last_test_ratio), (3, 0.25));
}

#[test]
fn every_command_round_trips() {
    let cmds = [
        Command::SetTime {
            gps_s: 1_458_000_000.25,
            leap_s: 18,
        },
        Command::StateVector {
            epoch_gps_s: 1_458_000_000.0,
            r_m: [6_878_137.0, 0.0, 0.0],
            v_m_s: [0.0, -982.0, 7_544.0],
        },
        Command::ResetFilter,
        Command::SetMode(Mode::Coarse),
        Command::GateProbability(0.999),
        Command::MagCalibration {
            matrix: [[1.01, 0.002, 0.0], [0.0, 0.99, -0.003], [0.001, 0.0, 1.0]],
            bias_t: [2.5e-7, -1.0e-6, 4.0e-7],
        },
        Command::VectorMounting {
            slot: 1,
            dcm: [[0.0, 0.0, -1.0], [0.0, 1.0, 0.0], [1.0, 0.0, 0.0]],
        },
        Command::GyroCalibration {
            terms: [
                0.0099, -0.0081, 0.0079, 5e-4, -4e-4, -3e-4, 5e-4, 4e-4, -5e-4,
            ],
        },
        Command::TrackerMounting {
            dcm: [
                [1.0, 0.0, 0.0],
                [0.0, 0.866_025_4, 0.5],
                [0.0, -0.5, 0.866_025_4],
            ],
        },
    ];
    for (i, c) in cmds.iter().enumerate() {
        let p = command_packet(c, 40 + i as u16);
        assert_eq!(p[0] & 0x10, 0x10, "type bit must say TC");
        let r = parse_command(&p);
        assert_eq!(r.command, Ok(*c));
        assert_eq!(r.seq, 40 + i as u16);
    }
}

/// A TC packet with a raw payload (for malformed commands), CRC correct.
fn raw_tc(apid: u16, payload: &[u8]) -> Vec<u8> {
    let mut f = [0u8; MAX_FRAME];
    let n = frame_packet(PacketType::Tc, apid, 1, payload, &mut f).unwrap();
    deframe(&f[..n]).remove(0)
}

#[test]
fn every_malformed_command_is_refused_with_its_reason() {
    let mut t = 1e9f64.to_be_bytes().to_vec();
    t.push(18);
    assert!(parse_command(&raw_tc(APID_SET_TIME, &t)).command.is_ok());
    let cases: Vec<(Vec<u8>, Reject)> = vec![
        (
            raw_tc(APID_SET_TIME, &t[..8]),
            Reject::WrongLength {
                expected: 9,
                got: 8,
            },
        ),
        (
            raw_tc(
                APID_SET_TIME,
                &[&f64::NAN.to_be_bytes()[..], &[18]].concat(),
            ),
            Reject::NonFinite,
        ),
        (
            raw_tc(
                APID_SET_TIME,
                &[&(-1.0f64).to_be_bytes()[..], &[18]].concat(),
            ),
            Reject::OutOfRange,
        ),
        (
            raw_tc(APID_SET_TIME, &[&1e9f64.to_be_bytes()[..], &[61]].concat()),
            Reject::OutOfRange,
        ),
        (raw_tc(0x18F, &[1]), Reject::UnknownApid(0x18F)),
        (raw_tc(0x183, &[9]), Reject::OutOfRange),
        (raw_tc(0x182, &[0x5B]), Reject::OutOfRange),
        (
            raw_tc(0x182, &[0x5A, 0]),
            Reject::WrongLength {
                expected: 1,
                got: 2,
            },
        ),
        (raw_tc(APID_GATE, &0.0f32.to_be_bytes()), Reject::OutOfRange),
        (raw_tc(APID_GATE, &1.5f32.to_be_bytes()), Reject::OutOfRange),
        (
            raw_tc(APID_GATE, &f32::INFINITY.to_be_bytes()),
            Reject::NonFinite,
        ),
        (vec![0x11, 0x80, 0xC0], Reject::Truncated),
    ];
    for (p, want) in cases {
        assert_eq!(parse_command(&p).command, Err(want), "{p:02X?}");
    }
    // State vector: inside the Earth, too fast, NaN.
    let sv = |r: f64, v: f64| {
        let mut p = 1e9f64.to_be_bytes().to_vec();
        for x in [r, 0.0, 0.0, 0.0, v, 0.0] {
            p.extend_from_slice(&x.to_be_bytes());
        }
        raw_tc(APID_STATE_VECTOR, &p)
    };
    assert!(parse_command(&sv(6.9e6, 7.6e3)).command.is_ok());
    assert_eq!(
        parse_command(&sv(6.0e6, 7.6e3)).command,
        Err(Reject::OutOfRange)
    );
    assert_eq!(
        parse_command(&sv(6.9e6, 13e3)).command,
        Err(Reject::OutOfRange)
    );
    assert_eq!(
        parse_command(&sv(f64::NAN, 7.6e3)).command,
        Err(Reject::NonFinite)
    );
    // Magnetometer calibration: singular, absurd bias, NaN, short.
    let cal = |m: [f32; 9], b: [f32; 3]| {
        let p: Vec<u8> = m
            .iter()
            .chain(b.iter())
            .flat_map(|x| x.to_be_bytes())
            .collect();
        raw_tc(APID_MAG_CAL, &p)
    };
    let eye = [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0];
    assert!(parse_command(&cal(eye, [1e-6; 3])).command.is_ok());
    let flat = [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.1];
    assert_eq!(
        parse_command(&cal(flat, [0.0; 3])).command,
        Err(Reject::OutOfRange)
    );
    assert_eq!(
        parse_command(&cal(eye, [0.0, 2e-3, 0.0])).command,
        Err(Reject::OutOfRange)
    );
    let mut nan = eye;
    nan[4] = f32::NAN;
    assert_eq!(
        parse_command(&cal(nan, [0.0; 3])).command,
        Err(Reject::NonFinite)
    );
    assert_eq!(
        parse_command(&raw_tc(APID_MAG_CAL, &[0; 47])).command,
        Err(Reject::WrongLength {
            expected: 48,
            got: 47
        })
    );
    // Mounting: slot out of range, a reflection, not orthonormal.
    let mount = |slot: u8, m: [f32; 9]| {
        let mut p = vec![slot];
        p.extend(m.iter().flat_map(|x| x.to_be_bytes()));
        raw_tc(APID_MOUNTING, &p)
    };
    assert!(parse_command(&mount(2, eye)).command.is_ok());
    assert_eq!(
        parse_command(&mount(4, eye)).command,
        Err(Reject::OutOfRange)
    );
    let mirror = [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, -1.0];
    assert_eq!(
        parse_command(&mount(0, mirror)).command,
        Err(Reject::OutOfRange)
    );
    let skew = [1.0, 0.01, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0];
    assert_eq!(
        parse_command(&mount(0, skew)).command,
        Err(Reject::OutOfRange)
    );
    // Gyro calibration: a scale factor past 5 %, a misalignment past 0.01 rad, NaN,
    // short.
    let gyro = |t: [f32; 9]| {
        raw_tc(
            APID_GYRO_CAL,
            &t.iter().flat_map(|x| x.to_be_bytes()).collect::<Vec<u8>>(),
        )
    };
    let good_terms = [0.01, -0.01, 0.0, 1e-3, 0.0, 0.0, 0.0, 0.0, -1e-3];
    assert!(parse_command(&gyro(good_terms)).command.is_ok());
    for (j, bad) in [(0, 0.051), (2, -0.06), (3, 0.011), (8, -0.02)] {
        let mut t = good_terms;
        t[j] = bad;
        assert_eq!(
            parse_command(&gyro(t)).command,
            Err(Reject::OutOfRange),
            "term {j}"
        );
    }
    let mut inf = good_terms;
    inf[5] = f32::INFINITY;
    assert_eq!(parse_command(&gyro(inf)).command, Err(Reject::NonFinite));
    assert_eq!(
        parse_command(&raw_tc(APID_GYRO_CAL, &[0; 35])).command,
        Err(Reject::WrongLength {
            expected: 36,
            got: 35
        })
    );
    // Tracker mounting: a proper rotation only.
    let tracker = |m: [f32; 9]| {
        raw_tc(
            APID_TRACKER_MOUNTING,
            &m.iter().flat_map(|x| x.to_be_bytes()).collect::<Vec<u8>>(),
        )
    };
    assert!(parse_command(&tracker(eye)).command.is_ok());
    assert_eq!(
        parse_command(&tracker(mirror)).command,
        Err(Reject::OutOfRange)
    );
    assert_eq!(
        parse_command(&tracker(skew)).command,
        Err(Reject::OutOfRange)
    );
    // A flipped bit fails the CRC; telemetry is not a command; a short packet is cut.
    let mut p = command_packet(&Command::ResetFilter, 3);
    let last = p.len() - 1;
    p[last] ^= 0x01;
    assert_eq!(parse_command(&p).command, Err(Reject::Crc));
    let mut f = [0u8; MAX_FRAME];
    let n = frame_packet(PacketType::Tm, APID_SET_TIME, 1, &t, &mut f).unwrap();
    let tm = deframe(&f[..n]).remove(0);
    assert_eq!(parse_command(&tm).command, Err(Reject::NotTelecommand));
    let good = command_packet(&Command::SetMode(Mode::Fine), 1);
    assert_eq!(
        parse_command(&good[..good.len() - 1]).command,
        Err(Reject::Truncated)
    );
}

/// Found by `cargo fuzz` (`flight/fuzz`, `link_stream`): a frame holding a good packet
/// and then more bytes was taken as the packet.
#[test]
fn bytes_after_the_packet_in_a_frame_are_a_framing_reject() {
    let mut packet = command_packet(&Command::ResetFilter, 3);
    assert!(parse_command(&packet).command.is_ok());
    packet.extend_from_slice(&[0x12, 0x34]);
    assert_eq!(parse_command(&packet).command, Err(Reject::Framing));
    assert_eq!(parse_telemetry(&packet).map(|_| ()), Err(Reject::Framing));
}

#[test]
fn slip_errors_are_framing_rejects() {
    let mut d = Deframer::new();
    let bad = [0xC0, 0x01, 0xDB, 0x05, 0x02, 0xC0];
    let out: Vec<_> = bad
        .iter()
        .filter_map(|&b| d.push(b).map(|r| r.map(<[u8]>::to_vec)))
        .collect();
    assert_eq!(out, vec![Err(Reject::Framing)]);
    let mut long = vec![0xC0];
    long.extend(std::iter::repeat_n(0x55, 300));
    long.push(0xC0);
    let out: Vec<_> = long
        .iter()
        .filter_map(|&b| d.push(b).map(|r| r.map(<[u8]>::to_vec)))
        .collect();
    assert_eq!(out, vec![Err(Reject::Framing)]);
    // After an error the next frame decodes.
    let mut f = [0u8; MAX_FRAME];
    let n = frame_command(&Command::ResetFilter, 9, &mut f).unwrap();
    let ok: Vec<_> = f[..n]
        .iter()
        .filter_map(|&b| d.push(b).map(|r| r.map(<[u8]>::to_vec)))
        .collect();
    assert_eq!(
        parse_command(ok[0].as_ref().unwrap()).command,
        Ok(Command::ResetFilter)
    );
}

#[test]
fn verdicts_quote_the_command() {
    let r = parse_command(&raw_tc(APID_GATE, &2.0f32.to_be_bytes()));
    let mut f = [0u8; MAX_FRAME];
    let n = frame_verdict(&r, 5, &mut f).unwrap();
    let p = deframe(&f[..n]).remove(0);
    assert_eq!(&p[6..11], &[0x01, 0x84, 0x00, 0x01, 7]);
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(2000))]

    #[test]
    fn any_bytes_never_panic(bytes in proptest::collection::vec(any::<u8>(), 0..400)) {
        let mut d = Deframer::new();
        for &b in &bytes {
            if let Some(Ok(p)) = d.push(b) {
                let r = parse_command(p);
                if r.command.is_ok() {
                    prop_assert_eq!(crc16(p), 0);
                }
            }
        }
        let _ = parse_command(&bytes);
    }
}

proptest! {
    #[test]
    fn feeding_a_slice_is_pushing_its_bytes(
        bytes in proptest::collection::vec(
            prop_oneof![
                1 => Just(0xC0u8),
                1 => Just(0xDBu8),
                1 => Just(0xDCu8),
                1 => Just(0xDDu8),
                // Long plain runs, so over-long frames come up too.
                80 => any::<u8>(),
            ],
            0..700,
        )
    ) {
        let mut one = Deframer::new();
        let by_byte: Vec<Result<Vec<u8>, Reject>> = bytes
            .iter()
            .filter_map(|&b| one.push(b).map(|r| r.map(<[u8]>::to_vec)))
            .collect();
        let mut many = Deframer::new();
        let mut input: &[u8] = &bytes;
        let mut by_slice = Vec::new();
        while !input.is_empty() {
            if let Some(r) = many.feed(&mut input) {
                by_slice.push(r.map(<[u8]>::to_vec));
            }
        }
        prop_assert_eq!(by_byte, by_slice);
    }
}
