//! The production IMU port and NSP drivers against the simulated devices' faults, one
//! fault at a time: what each read returns, and that the device models refuse what a
//! correct driver never sends.

use std::cell::RefCell;
use std::rc::Rc;

use embedded_hal::spi::{Operation, SpiDevice};
use flight::ports::{AdisImu, AdisSetup, Fault, GYRO_JUMP_REBASE, Imu};
use host_sim::noise::{Stream, rng_for};
use host_sim::wire::NoDelay;
use host_sim::wire::ProtocolLog;
use host_sim::wire::adis::{AdisDevice, AdisFeed, AdisInputs};
use sensor_drivers::adis16405::{Calibration, GyroRange, Timing};

const RATE: [f64; 3] = [0.01, -0.02, 0.03];
const FIELD: [f64; 3] = [2e-5, -1e-5, 3e-5];

fn setup() -> AdisSetup {
    AdisSetup {
        filter_taps_log2: 4,
        range: GyroRange::Dps75,
        gyro_cal: Calibration::default(),
        mag_cal: Calibration::default(),
        self_test: true,
        sample_period: None,
        data_ready: None,
    }
}

/// A started IMU port on a device model, the device's feed and its protocol log.
fn imu() -> (
    AdisImu<AdisDevice, NoDelay>,
    Rc<RefCell<AdisFeed>>,
    ProtocolLog,
) {
    let feed = Rc::new(RefCell::new(AdisFeed::default()));
    let log = ProtocolLog::default();
    let dev = AdisDevice::new(feed.clone(), log.clone(), rng_for(1, Stream::ImuDevice));
    let mut imu = AdisImu::new(dev, NoDelay, Timing::default(), setup());
    imu.start().expect("start");
    (imu, feed, log)
}

fn sample(feed: &Rc<RefCell<AdisFeed>>, rate: [f64; 3]) {
    let mut f = feed.borrow_mut();
    f.inputs = AdisInputs {
        gyro_rad_s: rate,
        mag_t: FIELD,
        accel_m_s2: [0.0; 3],
        temperature_c: 25.0,
    };
    f.fresh = true;
}

/// The ±75 °/s scale: 0.0125 °/s per LSB.
fn lsb() -> f64 {
    0.0125f64.to_radians()
}

fn close(got: [f32; 3], want: [f64; 3]) -> bool {
    got.iter()
        .zip(want)
        .all(|(g, w)| (f64::from(*g) - w).abs() <= 0.51 * lsb())
}

#[test]
fn a_missed_sample_is_stale_not_a_repeat() {
    let (mut imu, feed, log) = imu();
    sample(&feed, RATE);
    assert!(close(imu.read().expect("fresh").gyro.expect("gyro"), RATE));
    // No new sample: the burst's ND bits are clear.
    assert_eq!(imu.read(), Err(Fault::Stale));
    sample(&feed, RATE);
    assert!(imu.read().is_ok());
    assert!(log.is_empty(), "{:?}", log.first());
}

#[test]
fn a_reset_is_seen_and_the_configuration_written_again() {
    let (mut imu, feed, log) = imu();
    sample(&feed, RATE);
    imu.read().expect("before the reset");
    // The device resets and stays silent for a while: every word reads 0.
    feed.borrow_mut().reset = true;
    feed.borrow_mut().silent = true;
    for _ in 0..3 {
        sample(&feed, RATE);
        let r = imu.read();
        assert!(
            matches!(r, Err(Fault::Stale | Fault::WrongProductId(0))),
            "{r:?}"
        );
    }
    // Back, with the power-on range (±300 °/s) and DIAG_STAT reporting the brown-out:
    // the port reads PROD_ID and SENS_AVG back, finds the range lost, writes it again.
    feed.borrow_mut().silent = false;
    sample(&feed, RATE);
    assert_eq!(imu.read(), Err(Fault::ConfigLost));
    // The next samples are scaled right again (at ±300 °/s they would be 4 × off); the
    // supply-low flag the reset left is read and cleared on the way.
    let mut good = 0;
    for _ in 0..3 {
        sample(&feed, RATE);
        match imu.read() {
            Ok(r) => {
                assert!(close(r.gyro.expect("gyro"), RATE), "{r:?}");
                good += 1;
            }
            Err(Fault::Alarm(d)) => assert_eq!(d & 1, 1, "supply low {d:#06x}"),
            Err(e) => panic!("{e:?}"),
        }
    }
    assert!(good >= 2);
    assert!(log.is_empty(), "{:?}", log.first());
}

#[test]
fn a_reset_between_two_reads_is_found_by_the_periodic_check() {
    let (mut imu, feed, _) = imu();
    sample(&feed, RATE);
    imu.read().expect("first");
    // A reset too short to be seen in any burst: only the read-back finds it.
    feed.borrow_mut().reset = true;
    let mut lost = None;
    for i in 0..40 {
        sample(&feed, RATE);
        match imu.read() {
            Ok(r) => assert!(i < 25 || r.gyro.is_ok_and(|g| close(g, RATE))),
            Err(Fault::ConfigLost) => {
                lost = Some(i);
                break;
            }
            Err(Fault::Alarm(_)) => {}
            Err(e) => panic!("{e:?}"),
        }
    }
    assert!(lost.is_some_and(|i| i <= 20), "{lost:?}");
}

#[test]
fn saturation_is_an_alarm_not_a_rate() {
    let (mut imu, feed, _) = imu();
    feed.borrow_mut().saturate_deg_s = Some(20.0);
    let fast = [30f64.to_radians(), 0.0, 0.0];
    sample(&feed, fast);
    // DIAG_STAT bit 4 (over-range) with EA in the words.
    match imu.read() {
        Err(Fault::Alarm(d)) => assert_ne!(d & (1 << 4), 0, "{d:#06x}"),
        r => panic!("{r:?}"),
    }
}

#[test]
fn a_flipped_high_bit_is_refused_and_a_real_change_is_taken() {
    let (mut imu, feed, _) = imu();
    sample(&feed, RATE);
    imu.read().expect("first");
    // Bit 12 of the x-gyro word: 4096 LSB = 51 °/s, what one flip there does.
    let flipped = [RATE[0] + 4096.0 * lsb(), RATE[1], RATE[2]];
    sample(&feed, flipped);
    assert_eq!(imu.read(), Err(Fault::Implausible));
    sample(&feed, RATE);
    assert!(imu.read().is_ok());
    // A change that persists is believed after GYRO_JUMP_REBASE samples.
    let new = [RATE[0] + 3f64.to_radians(), RATE[1], RATE[2]];
    for k in 1..=GYRO_JUMP_REBASE {
        sample(&feed, new);
        let r = imu.read();
        if k < GYRO_JUMP_REBASE {
            assert_eq!(r, Err(Fault::Implausible));
        } else {
            assert!(close(r.expect("rebased").gyro.expect("gyro"), new));
        }
    }
}

#[test]
fn miso_bit_errors_never_pass_a_gross_value() {
    let (mut imu, feed, _) = imu();
    feed.borrow_mut().spi_ber = 1e-3;
    let (mut ok, mut refused) = (0, 0);
    for _ in 0..4000 {
        sample(&feed, RATE);
        match imu.read() {
            Ok(r) => {
                ok += 1;
                // Whatever got through is within the jump limit of the truth.
                for (g, w) in r.gyro.expect("gyro").iter().zip(RATE) {
                    assert!(
                        (f64::from(*g) - w).abs() < 2f64.to_radians() + lsb(),
                        "{r:?}"
                    );
                }
            }
            Err(_) => refused += 1,
        }
    }
    // 24 bytes a burst at 10⁻³: about 17 % of bursts have a flip somewhere.
    assert!(ok > 3000 && refused > 100, "{ok} {refused}");
}

#[test]
fn the_adis_model_refuses_what_the_datasheet_has_no_frame_for() {
    let feed = Rc::new(RefCell::new(AdisFeed::default()));
    let log = ProtocolLog::default();
    let mut dev = AdisDevice::new(feed, log.clone(), rng_for(1, Stream::ImuDevice));
    // A correct register read: two frames.
    dev.write(&[0x56, 0x00]).expect("read frame");
    let mut rx = [0u8; 2];
    dev.transfer(&mut rx, &[0, 0]).expect("read back");
    assert_eq!(u16::from_be_bytes(rx), 0x4015);
    assert!(log.is_empty());
    // A three-byte frame, a burst read past its 24 bytes, a write to PROD_ID.
    assert!(dev.write(&[0x56, 0x00, 0x00]).is_err());
    let mut long = [0u8; 26];
    assert!(
        dev.transaction(&mut [
            Operation::Write(&[0x3E, 0x00]),
            Operation::Transfer(&mut long, &[0u8; 26]),
        ])
        .is_err()
    );
    dev.write(&[0x80 | 0x56, 0x12])
        .expect("the frame itself is fine");
    assert_eq!(log.len(), 3, "{:?}", log.first());
}
