//! ADIS16405 burst words: any 24 bytes decode, for every range, to finite values inside
//! the 14-bit code span, and calibration keeps them finite.
#![no_main]

use libfuzzer_sys::fuzz_target;
use sensor_drivers::adis16405::{Calibration, GyroRange, decode_burst};

fuzz_target!(|data: &[u8]| {
    let mut words = [0u16; 12];
    for (w, b) in words.iter_mut().zip(data.chunks_exact(2)) {
        *w = u16::from_be_bytes([b[0], b[1]]);
    }
    for range in [GyroRange::Dps75, GyroRange::Dps150, GyroRange::Dps300] {
        let s = decode_burst(&words, range);
        let limit = 8192.0 * 0.05f32.to_radians() * 1.001;
        assert!(
            s.gyro_rad_s
                .iter()
                .all(|g| g.is_finite() && g.abs() <= limit)
        );
        assert!(
            s.accel_m_s2
                .iter()
                .chain(s.mag_t.iter())
                .all(|x| x.is_finite())
        );
        assert!(s.temperature_c.is_finite() && s.supply_v.is_finite() && s.aux_adc_v.is_finite());
        let c = Calibration::default().apply(s.gyro_rad_s);
        assert_eq!(c, s.gyro_rad_s);
    }
});
