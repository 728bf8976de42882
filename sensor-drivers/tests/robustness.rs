//! No byte sequence panics a driver: payload decoders and whole drivers fed arbitrary
//! replies return a value or a typed error.

mod common;

use common::{CountingDelay, MockUart, frame_ref};
use proptest::prelude::*;
use sensor_drivers::adis16405::{GyroRange, decode_burst};
use sensor_drivers::ss411::{Ss411, Ss411Config, decode_sun_vector, decode_temperature};
use sensor_drivers::star_tracker::{StarTracker, StarTrackerConfig, decode_result};

proptest! {
    #![proptest_config(ProptestConfig::with_cases(3000))]

    #[test]
    fn burst_words_decode_to_bounded_values(words in proptest::array::uniform12(any::<u16>())) {
        for range in [GyroRange::Dps75, GyroRange::Dps150, GyroRange::Dps300] {
            let s = decode_burst(&words, range);
            // 14-bit codes span ±8192 LSB: at most ±409.6 °/s at 0.05 °/s/LSB.
            for g in s.gyro_rad_s {
                prop_assert!(g.is_finite() && g.abs() <= 8192.0 * 0.05f32.to_radians() * 1.0001);
            }
            for m in s.mag_t {
                prop_assert!(m.abs() <= 8192.0 * 0.5e-3 * 1e-4 * 1.0001);
            }
            prop_assert!(s.temperature_c >= 25.0 - 2048.0 * 0.14 - 1e-3 && s.temperature_c <= 25.0 + 2047.0 * 0.14 + 1e-3);
            prop_assert!(s.supply_v >= 0.0 && s.supply_v <= 16383.0 * 2.418e-3 + 1e-3);
        }
    }

    #[test]
    fn payload_decoders_never_panic(data in proptest::collection::vec(any::<u8>(), 0..100)) {
        let _ = decode_sun_vector::<()>(&data, &Ss411Config::default());
        let _ = decode_temperature::<()>(&data);
        if let Ok(r) = decode_result::<()>(&data, &StarTrackerConfig::default())
            && let Some(a) = r.attitude
        {
            let n: f32 = a.q_eci_to_body.iter().map(|c| c * c).sum();
            prop_assert!((n - 1.0).abs() < 1e-5 && a.q_eci_to_body[3] >= 0.0);
        }
    }

    #[test]
    fn drivers_survive_any_reply(reply in proptest::collection::vec(any::<u8>(), 0..200), framed: bool, chunk in 1usize..40) {
        // Either raw line noise or a well-formed frame around arbitrary data.
        let bytes = if framed { frame_ref(0x11, 0x39, 0x27, &reply) } else { reply.clone() };
        let mut s = Ss411::new(MockUart::new(vec![bytes.clone(); 4], chunk), CountingDelay::default(), Ss411Config::default());
        let _ = s.measure();
        let bytes = if framed { frame_ref(0x11, 0x0E, 0x2D, &reply) } else { reply };
        let mut t = StarTracker::new(MockUart::new(vec![bytes], chunk), CountingDelay::default(), StarTrackerConfig::default());
        let _ = t.read_result();
    }
}
