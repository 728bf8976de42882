//! SS-411: any reply bytes through the whole driver (link, frame decoder, payload) give
//! a reading or a typed error; a reading judged valid is a unit vector inside ±70°.
#![no_main]

mod uart;

use libfuzzer_sys::fuzz_target;
use sensor_drivers::ss411::{Ss411, Ss411Config, decode_sun_vector};

fuzz_target!(|data: &[u8]| {
    let cfg = Ss411Config::default();
    if let Ok(r) = decode_sun_vector::<()>(data, &cfg) {
        if r.is_valid() {
            let n: f32 = r.sun_s.iter().map(|c| c * c).sum();
            assert!((n - 1.0).abs() < 1e-4);
            assert!(r.sun_s[2] >= 70f32.to_radians().cos() - 1e-6);
        }
    }
    let chunk = data.first().map_or(1, |b| usize::from(*b % 16) + 1);
    let uart = uart::FuzzUart {
        rx: data,
        chunk,
        armed: false,
    };
    let mut s = Ss411::new(uart, uart::NoDelay, cfg);
    let _ = s.read_sun_vector();
});
