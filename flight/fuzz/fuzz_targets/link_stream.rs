//! The downlink and uplink decoders: any byte stream through the SLIP deframer, byte by
//! byte and by slices (the two must agree), each frame through the telemetry and the
//! command parsers. Nothing may panic; a parsed attitude packet re-frames to the same
//! packet.
#![no_main]

use flight::link::{Deframer, Telemetry, frame_attitude, parse_command, parse_telemetry};
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let mut one = Deframer::new();
    let mut by_byte = Vec::new();
    for &b in data {
        if let Some(r) = one.push(b) {
            by_byte.push(r.map(<[u8]>::to_vec));
        }
    }
    let mut all = Deframer::new();
    let mut by_slice = Vec::new();
    let mut rest = data;
    while let Some(r) = all.feed(&mut rest) {
        by_slice.push(r.map(<[u8]>::to_vec));
    }
    assert_eq!(by_byte, by_slice);
    for packet in by_byte.iter().flatten() {
        let _ = parse_command(packet);
        if let Ok((seq, Telemetry::Attitude(tm))) = parse_telemetry(packet) {
            let mut out = [0u8; 1024];
            let n = frame_attitude(&tm, seq, &mut out).expect("an attitude packet fits");
            let mut d = Deframer::new();
            let mut again = None;
            for &b in &out[..n] {
                if let Some(r) = d.push(b) {
                    again = Some(r.expect("valid").to_vec());
                    break;
                }
            }
            assert_eq!(again.as_deref(), Some(packet.as_slice()));
        }
    }
});
