//! ADIS16405 against embedded-hal-mock SPI scripts. Register addresses, command bytes
//! and scale factors are typed out again from the datasheet (ADIS16400/16405 Rev. B),
//! not imported, so a wrong constant in the driver fails here.

use embedded_hal_mock::eh1::delay::{CheckedDelay, NoopDelay, Transaction as D};
use embedded_hal_mock::eh1::spi::{Mock, Transaction as T};
use sensor_drivers::Error;
use sensor_drivers::adis16405::{
    Adis16405, Calibration, DataReadyPin, GyroRange, Ready, TimeBase, Timing,
};

const PROD_ID: u8 = 0x56;
const SENS_AVG: u8 = 0x38;
const MSC_CTRL: u8 = 0x34;
const SMPL_PRD: u8 = 0x36;
const DIAG_STAT: u8 = 0x3C;
const GLOB_CMD: u8 = 0x3E;

/// A one-frame transaction writing `bytes`.
fn frame_w(bytes: [u8; 2]) -> Vec<T<u8>> {
    vec![
        T::transaction_start(),
        T::write_vec(bytes.to_vec()),
        T::transaction_end(),
    ]
}

/// A one-frame transaction reading `bytes` while sending 0x0000 (defined bytes on
/// MOSI, a harmless read of register 0x00).
fn frame_r(bytes: [u8; 2]) -> Vec<T<u8>> {
    vec![
        T::transaction_start(),
        T::transfer(vec![0x00, 0x00], bytes.to_vec()),
        T::transaction_end(),
    ]
}

/// Register read: `[addr, 0x00]`, then the value big-endian in the next frame.
fn read(addr: u8, value: u16) -> Vec<T<u8>> {
    let mut v = frame_w([addr, 0x00]);
    v.extend(frame_r(value.to_be_bytes()));
    v
}

/// Register write: `[0x80|addr, low]`, `[0x80|addr+1, high]`.
fn write(addr: u8, value: u16) -> Vec<T<u8>> {
    let mut v = frame_w([0x80 | addr, (value & 0xFF) as u8]);
    v.extend(frame_w([0x80 | (addr + 1), (value >> 8) as u8]));
    v
}

fn verified(mut script: Vec<T<u8>>) -> Adis16405<Mock<u8>, NoopDelay, Ready> {
    let mut all = read(SMPL_PRD, 0x0001); // power-on: 819.2 SPS, normal mode
    all.extend(read(PROD_ID, 0x4015));
    all.extend(read(SENS_AVG, 0x0402)); // default: ±300 °/s, 4 taps
    all.append(&mut script);
    let spi = Mock::new(&all);
    Adis16405::new(spi, NoopDelay::new(), Timing::default())
        .verify()
        .map_err(|(_, e)| e)
        .unwrap()
}

fn finish(dev: Adis16405<Mock<u8>, NoopDelay, Ready>) {
    let (mut spi, _) = dev.release();
    spi.done();
}

#[test]
fn verify_reads_product_id_and_range_with_stalls() {
    let mut script = read(SMPL_PRD, 0x0001);
    script.extend(read(PROD_ID, 0x4015));
    script.extend(read(SENS_AVG, 0x0402));
    let spi = Mock::new(&script);
    // SMPL_PRD with the low-power stall (75 µs: the mode is not known yet), then each
    // frame followed by the normal-mode 50 µs stall of the mode found.
    let delay = CheckedDelay::new(&[
        D::delay_us(75),
        D::delay_us(75),
        D::delay_us(50),
        D::delay_us(50),
        D::delay_us(50),
        D::delay_us(50),
    ]);
    let dev = Adis16405::new(spi, delay, Timing::default())
        .verify()
        .map_err(|(_, e)| e)
        .unwrap();
    assert_eq!(dev.gyro_range(), GyroRange::Dps300);
    let (mut spi, mut delay) = dev.release();
    spi.done();
    delay.done();
}

#[test]
fn wrong_product_id_hands_the_device_back() {
    let mut script = read(SMPL_PRD, 0x0001);
    script.extend(read(PROD_ID, 0x4010));
    let spi = Mock::new(&script);
    let Err((dev, e)) = Adis16405::new(spi, NoopDelay::new(), Timing::default()).verify() else {
        panic!("a wrong product ID must be refused");
    };
    assert_eq!(e, Error::WrongProductId { id: 0x4010 });
    let (mut spi, _) = dev.release();
    spi.done();
}

#[test]
fn burst_read_decodes_to_si_units() {
    // 0x3E00 then 12 words with chip select held throughout.
    let words: [u16; 12] = [
        0x8000 | 2068,           // SUPPLY_OUT: 2068 × 2.418 mV = 5.000 V
        0x8000 | 200,            // XGYRO: +200 LSB × 0.05 °/s = 10 °/s
        0x8000 | (0x4000 - 100), // YGYRO: −100 LSB (14-bit two's complement) = −5 °/s
        0x8000 | 0x2000,         // ZGYRO: −8192 LSB, the most negative code
        0x8000 | 300,            // XACCL: 300 × 3.333 mg = 0.9999 g
        0x8000,                  // YACCL 0
        0x8000 | (0x4000 - 300), // ZACCL −0.9999 g
        0x8000 | 600,            // XMAGN: 600 × 0.5 mgauss = 0.3 gauss = 30 µT
        0x8000 | (0x4000 - 80),  // YMAGN: −40 mgauss = −4 µT
        0x8000 | 1,              // ZMAGN: 0.5 mgauss = 50 nT
        0x8000 | (0x1000 - 50),  // TEMP: −50 × 0.14 °C + 25 °C = 18 °C (12-bit)
        0x8000 | 1241,           // AUX_ADC: 1241 × 805.8 µV = 1.0000 V
    ];
    let rx: Vec<u8> = words.iter().flat_map(|w| w.to_be_bytes()).collect();
    let dev_script = vec![
        T::transaction_start(),
        T::write_vec(vec![0x3E, 0x00]),
        T::transfer(vec![0u8; 24], rx),
        T::transaction_end(),
    ];
    let mut dev = verified(dev_script);
    let s = dev.read_sample().unwrap();
    let deg = std::f32::consts::PI / 180.0;
    let close = |a: f32, b: f32, tol: f32| (a - b).abs() <= tol;
    assert!(close(s.supply_v, 5.000, 1e-3), "{}", s.supply_v);
    assert!(close(s.gyro_rad_s[0], 10.0 * deg, 1e-6));
    assert!(close(s.gyro_rad_s[1], -5.0 * deg, 1e-6));
    assert!(close(s.gyro_rad_s[2], -8192.0 * 0.05 * deg, 1e-5));
    assert!(close(s.accel_m_s2[0], 0.9999 * 9.80665, 1e-4));
    assert!(close(s.accel_m_s2[2], -0.9999 * 9.80665, 1e-4));
    assert!(close(s.mag_t[0], 30e-6, 1e-10));
    assert!(close(s.mag_t[1], -4e-6, 1e-10));
    assert!(close(s.mag_t[2], 50e-9, 1e-12));
    assert!(close(s.temperature_c, 18.0, 1e-4));
    assert!(close(s.aux_adc_v, 1.0, 1e-3));
    assert!(s.new_data);
    assert_eq!(s.diag, None);
    finish(dev);
}

#[test]
fn alarm_flag_triggers_a_diag_stat_read() {
    let mut words = [0x8000u16; 12];
    words[3] |= 0x4000; // EA on ZGYRO
    words[5] = 0x0000; // ND clear on one word
    let rx: Vec<u8> = words.iter().flat_map(|w| w.to_be_bytes()).collect();
    let mut script = vec![
        T::transaction_start(),
        T::write_vec(vec![0x3E, 0x00]),
        T::transfer(vec![0u8; 24], rx),
        T::transaction_end(),
    ];
    script.extend(read(DIAG_STAT, 0x0010)); // bit 4: over-range
    let mut dev = verified(script);
    let s = dev.read_sample().unwrap();
    let diag = s.diag.unwrap();
    assert!(diag.over_range());
    assert!(!s.new_data);
    finish(dev);
}

#[test]
fn range_change_rescales_the_gyro() {
    // SENS_AVG = ±75 °/s (bits 10:8 = 001) with 2^4 = 16 taps.
    let mut script = write(SENS_AVG, 0x0104);
    let mut words = [0x8000u16; 12];
    words[1] |= 800; // 800 LSB × 0.0125 °/s = 10 °/s
    let rx: Vec<u8> = words.iter().flat_map(|w| w.to_be_bytes()).collect();
    script.extend(vec![
        T::transaction_start(),
        T::write_vec(vec![0x3E, 0x00]),
        T::transfer(vec![0u8; 24], rx),
        T::transaction_end(),
    ]);
    let mut dev = verified(script);
    dev.set_filter_and_range(4, GyroRange::Dps75).unwrap();
    assert_eq!(dev.gyro_range(), GyroRange::Dps75);
    let s = dev.read_sample().unwrap();
    assert!((s.gyro_rad_s[0] - 10f32.to_radians()).abs() < 1e-6);
    // Too few taps for the narrow range, and more than 7, are refused without bus traffic.
    assert_eq!(
        dev.set_filter_and_range(1, GyroRange::Dps75),
        Err(Error::InvalidConfig)
    );
    assert_eq!(
        dev.set_filter_and_range(8, GyroRange::Dps300),
        Err(Error::InvalidConfig)
    );
    finish(dev);
}

#[test]
fn sample_period_and_data_ready() {
    // SMPL_PRD = 0x01: short base, Ns = 1 → 819.2 SPS.
    let mut script = write(SMPL_PRD, 0x0001);
    // MSC_CTRL read-modify-write: default 0x0006 → enable, active low, DIO2 = 0x0005.
    script.extend(read(MSC_CTRL, 0x0006));
    script.extend(write(MSC_CTRL, 0x0005));
    let mut dev = verified(script);
    dev.set_sample_period(TimeBase::Short, 1).unwrap();
    assert!(
        (Adis16405::<Mock<u8>, NoopDelay, Ready>::sample_rate_hz(TimeBase::Short, 1) - 819.2).abs()
            < 0.1
    );
    dev.configure_data_ready(true, false, DataReadyPin::Dio2)
        .unwrap();
    assert_eq!(
        dev.set_sample_period(TimeBase::Long, 0x80),
        Err(Error::InvalidConfig)
    );
    finish(dev);
}

#[test]
fn software_reset_waits_and_rereads_the_range() {
    let mut script = read(SMPL_PRD, 0x0001);
    script.extend(read(PROD_ID, 0x4015));
    script.extend(read(SENS_AVG, 0x0104));
    script.extend(write(GLOB_CMD, 0x0080));
    script.extend(read(SENS_AVG, 0x0402));
    let spi = Mock::new(&script);
    let stall = |n: usize| vec![D::delay_us(50); n];
    let mut expect = vec![D::delay_us(75); 2];
    expect.extend(stall(4 + 2));
    expect.push(D::delay_ms(170));
    expect.extend(stall(2));
    let delay = CheckedDelay::new(&expect);
    let mut dev = Adis16405::new(spi, delay, Timing::default())
        .verify()
        .map_err(|(_, e)| e)
        .unwrap();
    assert_eq!(dev.gyro_range(), GyroRange::Dps75);
    dev.software_reset().unwrap();
    assert_eq!(dev.gyro_range(), GyroRange::Dps300);
    let (mut spi, mut delay) = dev.release();
    spi.done();
    delay.done();
}

#[test]
fn self_test_reports_failing_bits() {
    // Pass: MSC_CTRL |= bit 10, DIAG_STAT clean.
    let mut script = read(MSC_CTRL, 0x0006);
    script.extend(write(MSC_CTRL, 0x0406));
    script.extend(read(DIAG_STAT, 0x0000));
    // Fail: Y gyro (bit 11) and the self-test error bit 5.
    script.extend(read(MSC_CTRL, 0x0006));
    script.extend(write(MSC_CTRL, 0x0406));
    script.extend(read(DIAG_STAT, 0x0820));
    let mut dev = verified(script);
    assert!(!dev.self_test().unwrap().any());
    match dev.self_test() {
        Err(Error::SelfTestFailed { diag }) => {
            assert_eq!(diag, 0x0820);
            assert_eq!(
                sensor_drivers::adis16405::DiagStat(diag).gyro_self_test_failed(),
                [false, true, false]
            );
        }
        other => panic!("expected a self-test failure, got {other:?}"),
    }
    finish(dev);
}

#[test]
fn calibration_is_applied_to_gyro_and_magnetometer() {
    let mut words = [0x8000u16; 12];
    words[1] |= 200; // 10 °/s on x
    words[7] |= 600; // 30 µT on x
    let rx: Vec<u8> = words.iter().flat_map(|w| w.to_be_bytes()).collect();
    let mut dev = verified(vec![
        T::transaction_start(),
        T::write_vec(vec![0x3E, 0x00]),
        T::transfer(vec![0u8; 24], rx),
        T::transaction_end(),
    ]);
    // Swap x into y with a 1 % scale error corrected, and remove a 1 µT hard-iron bias.
    let gyro = Calibration {
        matrix: [[0.0, 0.0, 0.0], [1.01, 0.0, 0.0], [0.0, 0.0, 1.0]],
        bias: [0.0; 3],
    };
    let mag = Calibration {
        bias: [1e-6, 0.0, 0.0],
        ..Calibration::default()
    };
    dev.set_calibration(gyro, mag);
    let s = dev.read_sample().unwrap();
    assert!((s.gyro_rad_s[1] - 1.01 * 10f32.to_radians()).abs() < 1e-6);
    assert_eq!(s.gyro_rad_s[0], 0.0);
    assert!((s.mag_t[0] - 29e-6).abs() < 1e-10);
    finish(dev);
}

#[test]
fn a_device_left_in_low_power_mode_is_read_with_its_stall() {
    // An MCU-only reset leaves SMPL_PRD = 0x81 (18.921 ms base, Ns = 1): low-power
    // mode, 75 µs between frames from the first access on.
    let mut script = read(SMPL_PRD, 0x0081);
    script.extend(read(PROD_ID, 0x4015));
    script.extend(read(SENS_AVG, 0x0402));
    let delay = CheckedDelay::new(&vec![D::delay_us(75); 6]);
    let dev = Adis16405::new(Mock::new(&script), delay, Timing::default())
        .verify()
        .map_err(|(_, e)| e)
        .unwrap();
    assert_eq!(dev.stall_us(), 75);
    assert_eq!(dev.max_sclk_hz(), 300_000);
    let (mut spi, mut delay) = dev.release();
    spi.done();
    delay.done();
}
