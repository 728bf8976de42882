//! SS-411 and star tracker against a scripted UART: request bytes checked exactly,
//! replies built by this test's own encoder (`common::frame_ref`).

mod common;

use common::{CountingDelay, MockUart, frame_ref};
use sensor_drivers::Error;
use sensor_drivers::nsp::FrameError;
use sensor_drivers::ss411::{AxisMap, Ss411, Ss411Config, SunValidity};
use sensor_drivers::star_tracker::{QuaternionOrder, StarTracker, StarTrackerConfig};

const HOST: u8 = 0x11;
const SS: u8 = 0x39;
const ST: u8 = 0x0E;
// MCF: poll 0x80, ACK 0x20; APP-TELEMETRY 0x07, APP-COMMAND 0x08, READ_RESULT 0x0D.
const ACK: u8 = 0x20;

fn sun_payload(v: [f32; 3], fit: i8, geo: i8) -> Vec<u8> {
    let mut d = vec![6u8];
    for c in v {
        d.extend(c.to_le_bytes());
    }
    d.push(fit as u8);
    d.push(geo as u8);
    d
}

fn ss411(replies: Vec<Vec<u8>>, cfg: Ss411Config) -> Ss411<MockUart, CountingDelay> {
    Ss411::new(MockUart::new(replies, 3), CountingDelay::default(), cfg)
}

#[test]
fn ss411_measurement_sequence_is_byte_exact() {
    let v = [0.2f32, -0.1, 0.9747];
    let replies = vec![
        frame_ref(HOST, SS, ACK | 0x08, &[]),     // APP-COMMAND ack
        frame_ref(HOST, SS, ACK | 0x07, &[0, 1]), // busy
        frame_ref(HOST, SS, ACK | 0x07, &[0, 0]), // done
        frame_ref(HOST, SS, ACK | 0x07, &sun_payload(v, 90, 80)),
    ];
    let mut s = ss411(replies, Ss411Config::default());
    let r = s.measure().unwrap();
    assert_eq!(r.validity, SunValidity::Valid);
    let n = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
    for i in 0..3 {
        assert!((r.sun_s[i] - v[i] / n).abs() < 1e-6);
    }
    assert_eq!((r.fit_quality, r.geometry_quality), (90, 80));
    let (uart, delay) = s.release();
    let mut want = frame_ref(SS, HOST, 0x80 | 0x08, &[0x00, 0x4F]);
    want.extend(frame_ref(SS, HOST, 0x80 | 0x07, &[0]));
    want.extend(frame_ref(SS, HOST, 0x80 | 0x07, &[0]));
    want.extend(frame_ref(SS, HOST, 0x80 | 0x07, &[6]));
    assert_eq!(uart.written, want);
    // One 5 ms pause between the two status polls.
    assert_eq!(delay.ns, 5_000_000);
}

#[test]
fn ss411_validity_verdicts() {
    let cases: Vec<([f32; 3], i8, i8, SunValidity)> = vec![
        ([0.0, 0.0, 1.0], 10, 10, SunValidity::Valid),
        // 75° off boresight: outside ±70°.
        (
            [75f32.to_radians().sin(), 0.0, 75f32.to_radians().cos()],
            10,
            10,
            SunValidity::OutsideFieldOfView,
        ),
        ([0.0, 0.0, -1.0], 10, 10, SunValidity::OutsideFieldOfView),
        ([0.0, 0.0, 1.2], 10, 10, SunValidity::NotUnitLength),
        ([0.0, 0.0, 0.0], 10, 10, SunValidity::NotUnitLength),
        ([f32::NAN, 0.0, 1.0], 10, 10, SunValidity::NonFinite),
        ([0.0, 0.0, 1.0], 2, 10, SunValidity::LowFitQuality),
        ([0.0, 0.0, 1.0], 10, -3, SunValidity::LowGeometryQuality),
    ];
    let cfg = Ss411Config {
        min_fit_quality: 5,
        min_geometry_quality: 0,
        ..Ss411Config::default()
    };
    for (v, fit, geo, want) in cases {
        let mut s = ss411(
            vec![frame_ref(HOST, SS, ACK | 0x07, &sun_payload(v, fit, geo))],
            cfg,
        );
        assert_eq!(
            s.read_sun_vector().unwrap().validity,
            want,
            "{v:?} {fit} {geo}"
        );
    }
}

#[test]
fn ss411_axis_map_and_temperature() {
    // Native (x, y, z) → output (y, −x, z).
    let axes = AxisMap {
        index: [1, 0, 2],
        negate: [false, true, false],
    };
    let cfg = Ss411Config {
        axes,
        ..Ss411Config::default()
    };
    let mut t = vec![14u8];
    t.extend(21.5f32.to_le_bytes());
    let mut s = ss411(
        vec![
            frame_ref(HOST, SS, ACK | 0x07, &sun_payload([0.6, 0.0, 0.8], 1, 1)),
            frame_ref(HOST, SS, ACK | 0x07, &t),
        ],
        cfg,
    );
    let r = s.read_sun_vector().unwrap();
    assert!(
        (r.sun_s[0] - 0.0).abs() < 1e-6
            && (r.sun_s[1] + 0.6).abs() < 1e-6
            && (r.sun_s[2] - 0.8).abs() < 1e-6
    );
    assert_eq!(s.read_temperature().unwrap(), 21.5);
}

#[test]
fn ss411_errors_are_distinct() {
    let cfg = Ss411Config::default();
    // NACK (ACK bit clear).
    let mut s = ss411(vec![frame_ref(HOST, SS, 0x08, &[])], cfg);
    assert_eq!(s.start_measurement(), Err(Error::Nack { command: 0x08 }));
    // CRC error.
    let mut bad = frame_ref(HOST, SS, ACK | 0x08, &[]);
    bad[3] ^= 0x40;
    let mut s = ss411(vec![bad], cfg);
    assert_eq!(s.start_measurement(), Err(Error::Frame(FrameError::Crc)));
    // Reply from another device.
    let mut s = ss411(vec![frame_ref(HOST, 0x3A, ACK | 0x08, &[])], cfg);
    assert_eq!(
        s.start_measurement(),
        Err(Error::WrongAddress {
            expected: SS,
            got: 0x3A
        })
    );
    // Wrong length.
    let mut s = ss411(vec![frame_ref(HOST, SS, ACK | 0x07, &[6, 1, 2])], cfg);
    assert_eq!(
        s.read_sun_vector(),
        Err(Error::WrongLength {
            expected: 15,
            got: 3
        })
    );
    // Wrong channel.
    let mut s = ss411(vec![frame_ref(HOST, SS, ACK | 0x07, &[0, 0])], cfg);
    assert_eq!(
        s.read_temperature(),
        Err(Error::WrongLength {
            expected: 5,
            got: 2
        })
    );
    let mut t = vec![13u8];
    t.extend(1f32.to_le_bytes());
    let mut s = ss411(vec![frame_ref(HOST, SS, ACK | 0x07, &t)], cfg);
    assert_eq!(
        s.read_temperature(),
        Err(Error::WrongChannel {
            expected: 14,
            got: 13
        })
    );
    // Silence: time-out after the 50 ms budget, not a hang.
    let mut s = ss411(vec![], cfg);
    assert_eq!(s.start_measurement(), Err(Error::Timeout));
    let (_, delay) = s.release();
    assert_eq!(delay.ns, 50_000_000);
    // Never finishing: measurement time-out.
    let busy: Vec<Vec<u8>> = (0..100)
        .map(|_| frame_ref(HOST, SS, ACK | 0x07, &[0, 1]))
        .collect();
    let mut s = ss411(busy, cfg);
    assert_eq!(s.wait_measurement(), Err(Error::MeasurementTimeout));
}

#[test]
fn ss411_skips_frames_for_other_hosts() {
    let mut replies = frame_ref(0x12, SS, ACK | 0x08, &[]);
    replies.extend(frame_ref(HOST, SS, ACK | 0x08, &[]));
    let mut s = ss411(vec![replies], Ss411Config::default());
    assert_eq!(s.start_measurement(), Ok(()));
}

fn star_payload(seq: u32, code: u32, quat_wire: [f64; 4], rate: [f64; 3], epoch: f64) -> Vec<u8> {
    let mut d = Vec::new();
    d.extend(seq.to_le_bytes());
    d.extend(code.to_le_bytes());
    for c in quat_wire {
        d.extend(c.to_le_bytes());
    }
    for c in rate {
        d.extend(c.to_le_bytes());
    }
    d.extend(epoch.to_le_bytes());
    assert_eq!(d.len(), 0x48);
    d
}

fn tracker(reply: Vec<u8>, cfg: StarTrackerConfig) -> StarTracker<MockUart, CountingDelay> {
    StarTracker::new(
        MockUart::new(vec![frame_ref(HOST, ST, ACK | 0x0D, &reply)], 7),
        CountingDelay::default(),
        cfg,
    )
}

#[test]
fn star_tracker_quaternion_order_both_ways() {
    // q = 30° about z, scalar last: [0, 0, sin 15°, cos 15°].
    let (s, c) = (15f64.to_radians().sin(), 15f64.to_radians().cos());
    let want = [0.0, 0.0, s as f32, c as f32];
    for (order, wire) in [
        (QuaternionOrder::ScalarFirst, [c, 0.0, 0.0, s]),
        (QuaternionOrder::ScalarLast, [0.0, 0.0, s, c]),
    ] {
        let cfg = StarTrackerConfig {
            order,
            ..StarTrackerConfig::default()
        };
        let mut t = tracker(star_payload(7, 0x5C, wire, [1e-3, 0.0, 0.0], 1234.5), cfg);
        let r = t.read_result().unwrap();
        assert_eq!((r.sequence, r.return_code, r.epoch_s), (7, 0x5C, 1234.5));
        let a = r.attitude.unwrap();
        for i in 0..4 {
            assert!(
                (a.q_eci_to_body[i] - want[i]).abs() < 1e-7,
                "{order:?}: {:?}",
                a.q_eci_to_body
            );
        }
        let (uart, _) = t.release();
        assert_eq!(uart.written, frame_ref(ST, HOST, 0x80 | 0x0D, &[]));
    }
}

#[test]
fn star_tracker_validity_mounting_and_sign() {
    let (s, c) = (15f64.to_radians().sin(), 15f64.to_radians().cos());
    // Return code without the consistent-solution bit: no attitude.
    let mut t = tracker(
        star_payload(1, 0x1C, [c, 0.0, 0.0, s], [0.0; 3], 0.0),
        StarTrackerConfig::default(),
    );
    assert_eq!(t.read_result().unwrap().attitude, None);
    // Not a unit quaternion: no attitude.
    let mut t = tracker(
        star_payload(1, 0x5C, [2.0, 0.0, 0.0, 0.0], [0.0; 3], 0.0),
        StarTrackerConfig::default(),
    );
    assert_eq!(t.read_result().unwrap().attitude, None);
    // NaN on the wire: no attitude, no panic.
    let mut t = tracker(
        star_payload(1, 0x5C, [f64::NAN, 0.0, 0.0, 1.0], [0.0; 3], 0.0),
        StarTrackerConfig::default(),
    );
    assert_eq!(t.read_result().unwrap().attitude, None);
    // Tracker mounted 30° about body z and reporting ECI → tracker = 30° about z with
    // the body at identity: the body attitude comes out as identity, rate rotated back.
    let mount = [0.0, 0.0, s, c];
    let cfg = StarTrackerConfig {
        body_to_tracker: mount,
        order: QuaternionOrder::ScalarLast,
        ..StarTrackerConfig::default()
    };
    let mut t = tracker(
        star_payload(2, 0x5C, [0.0, 0.0, -s, -c], [1.0, 0.0, 0.0], 0.0),
        cfg,
    );
    let a = t.read_result().unwrap().attitude.unwrap();
    assert!(
        (a.q_eci_to_body[3] - 1.0).abs() < 1e-7
            && a.q_eci_to_body[..3].iter().all(|x| x.abs() < 1e-7)
    );
    // A(m) = [[cos 30°, sin 30°, 0], [−sin 30°, cos 30°, 0], [0, 0, 1]] maps body to
    // tracker, so a tracker-frame rate x̂ is A(m)ᵀ x̂ = (cos 30°, sin 30°, 0) in the body.
    let r = a.rate_rad_s;
    assert!((r[0] - 30f32.to_radians().cos()).abs() < 1e-6);
    assert!((r[1] - 0.5).abs() < 1e-6);
    assert!(r[2].abs() < 1e-7);
    // Too short a reply.
    let mut t = tracker(vec![0u8; 0x40], StarTrackerConfig::default());
    assert_eq!(
        t.read_result(),
        Err(Error::WrongLength {
            expected: 0x48,
            got: 0x40
        })
    );
}
