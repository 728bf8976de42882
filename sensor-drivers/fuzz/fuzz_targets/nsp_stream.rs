//! NSP stream decoding: any byte stream, fed one byte at a time, never panics, and every
//! frame it yields re-encodes to a CRC-good frame.
#![no_main]

use libfuzzer_sys::fuzz_target;
use sensor_drivers::nsp::{FrameDecoder, MAX_BODY, crc, encode_frame};

fuzz_target!(|data: &[u8]| {
    let mut d = FrameDecoder::new();
    for &b in data {
        if let Ok(Some(f)) = d.push(b) {
            assert!(f.data.len() <= MAX_BODY - 5);
            let mut out = [0u8; 2 * MAX_BODY + 2];
            let n = encode_frame(f.dest, f.src, f.mcf, f.data, &mut out).expect("fits");
            // Unescape and check: the CRC over the whole body is zero.
            let mut body = [0u8; MAX_BODY];
            let mut len = 0;
            let mut esc = false;
            for &x in &out[1..n - 1] {
                let v = match (esc, x) {
                    (false, 0xDB) => {
                        esc = true;
                        continue;
                    }
                    (true, 0xDC) => 0xC0,
                    (true, 0xDD) => 0xDB,
                    (true, _) => panic!("encoder wrote a bad escape"),
                    (false, v) => v,
                };
                esc = false;
                body[len] = v;
                len += 1;
            }
            assert_eq!(crc::crc16(&body[..len]), 0);
        }
    }
});
