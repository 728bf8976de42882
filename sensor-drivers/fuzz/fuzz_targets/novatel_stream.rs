//! NovAtel stream decoding: any byte stream, fed one byte at a time, never panics, never
//! holds more than one frame's bytes, and every log it yields passed its CRC-32.
#![no_main]

use libfuzzer_sys::fuzz_target;
use sensor_drivers::novatel::{Decoder, HEADER_LEN, Log, MAX_BODY};

fuzz_target!(|data: &[u8]| {
    let mut d = Decoder::new();
    for &b in data {
        if let Some(Ok(log)) = d.push(b) {
            let h = match log {
                Log::BestXyz(s) => {
                    assert!(s.pos_ecef_m.iter().all(|c| c.is_finite()));
                    s.header
                }
                Log::Other(h) => h,
            };
            assert!(usize::from(h.body_len) <= MAX_BODY);
        }
        assert!(d.pending() <= HEADER_LEN + MAX_BODY + 4);
    }
    while d.poll().is_some() {}
});
