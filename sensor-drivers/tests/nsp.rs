//! NSP framing: byte-exact vectors, resynchronisation, bounds, and properties against
//! a reference decoder written here.

mod common;

use common::{crc_ref, frame_ref, slip_ref};
use proptest::prelude::*;
use sensor_drivers::nsp::{FrameDecoder, FrameError, MAX_BODY, Mcf, crc, encode_frame};

/// A frame as `(dest, src, mcf, data)`.
type Owned = (u8, u8, u8, Vec<u8>);

/// Everything a decoder yields from `bytes`: frames and errors.
fn decode_all(bytes: &[u8]) -> (Vec<Owned>, Vec<FrameError>) {
    let mut d = FrameDecoder::new();
    let (mut frames, mut errors) = (Vec::new(), Vec::new());
    for &b in bytes {
        match d.push(b) {
            Ok(Some(f)) => frames.push((f.dest, f.src, f.mcf.0, f.data.to_vec())),
            Ok(None) => {}
            Err(e) => errors.push(e),
        }
    }
    (frames, errors)
}

#[test]
fn crc_check_values() {
    assert_eq!(crc::crc16(b"123456789"), 0x6F91);
    assert_eq!(crc_ref(b"123456789"), 0x6F91);
    assert_eq!(crc::crc16(&[0x39, 0x11, 0x80]), 0x2BC2);
}

#[test]
fn ping_frame_is_byte_exact() {
    let mut out = [0u8; 16];
    let n = encode_frame(0x39, 0x11, Mcf(0x80), &[], &mut out).unwrap();
    assert_eq!(&out[..n], &[0xC0, 0x39, 0x11, 0x80, 0xC2, 0x2B, 0xC0]);
}

#[test]
fn escapes_round_trip() {
    let data = [0xC0, 0xDB, 0x00, 0xDC, 0xDD, 0xC0, 0xC0, 0xDB];
    let mut out = [0u8; 64];
    let n = encode_frame(0x0E, 0x11, Mcf(0xA0 | 0x0D), &data, &mut out).unwrap();
    assert_eq!(&out[..n], frame_ref(0x0E, 0x11, 0xAD, &data).as_slice());
    // No raw FEND inside.
    assert!(out[1..n - 1].iter().all(|&b| b != 0xC0));
    let (frames, errors) = decode_all(&out[..n]);
    assert!(errors.is_empty());
    assert_eq!(frames, vec![(0x0E, 0x11, 0xAD, data.to_vec())]);
}

#[test]
fn garbage_and_split_frames() {
    let a = frame_ref(0x11, 0x39, 0x27, &[6, 1, 2, 3]);
    let b = frame_ref(0x11, 0x0E, 0x2D, &[0xC0]);
    let mut stream = vec![0x55, 0xAA, 0xDB, 0x01]; // line noise before any FEND
    stream.extend(&a);
    stream.extend([0x00, 0x13]); // noise between frames: becomes a short body
    stream.extend(&b);
    // Feed in odd-sized pieces through one decoder.
    let mut d = FrameDecoder::new();
    let mut got = Vec::new();
    let mut errs = Vec::new();
    for piece in stream.chunks(3) {
        for &x in piece {
            match d.push(x) {
                Ok(Some(f)) => got.push((f.src, f.data.to_vec())),
                Ok(None) => {}
                Err(e) => errs.push(e),
            }
        }
    }
    assert_eq!(got, vec![(0x39, vec![6, 1, 2, 3]), (0x0E, vec![0xC0])]);
    assert_eq!(errs, vec![FrameError::TooShort]);
    assert_eq!(d.discarded(), 4);
}

#[test]
fn bad_crc_bad_escape_and_overlong_are_errors() {
    let mut f = frame_ref(0x11, 0x39, 0x20, &[1, 2, 3]);
    f[4] ^= 0x01;
    assert_eq!(decode_all(&f).1, vec![FrameError::Crc]);
    assert_eq!(
        decode_all(&[0xC0, 0x11, 0xDB, 0x42, 0x00, 0xC0]).1,
        vec![FrameError::BadEscape]
    );
    let mut long = vec![0xC0];
    long.extend(std::iter::repeat_n(0x01, MAX_BODY + 1));
    long.push(0xC0);
    let (frames, errors) = decode_all(&long);
    assert!(frames.is_empty());
    assert_eq!(errors, vec![FrameError::Overlong]);
    // The decoder recovers for the next frame.
    let mut d = FrameDecoder::new();
    for &b in &long {
        let _ = d.push(b);
    }
    let good = frame_ref(0x11, 0x39, 0x20, &[9]);
    let mut ok = None;
    for &b in &good {
        if let Ok(Some(fr)) = d.push(b) {
            ok = Some(fr.data.to_vec());
        }
    }
    assert_eq!(ok, Some(vec![9]));
}

#[test]
fn encoder_refuses_a_small_buffer() {
    let mut out = [0u8; 6];
    assert!(encode_frame(0x39, 0x11, Mcf(0x80), &[], &mut out).is_err());
}

/// Reference model: split on FEND, skip what precedes the first FEND and the
/// unterminated tail, unescape each piece, keep those that are ≥ 5 bytes, ≤ MAX_BODY and
/// whose CRC over the whole body is 0.
fn reference_frames(bytes: &[u8]) -> Vec<Owned> {
    let mut out = Vec::new();
    let Some(first) = bytes.iter().position(|&b| b == 0xC0) else {
        return out;
    };
    let rest = &bytes[first + 1..];
    let pieces: Vec<&[u8]> = rest.split(|&b| b == 0xC0).collect();
    for piece in &pieces[..pieces.len() - 1] {
        let mut body = Vec::new();
        let mut it = piece.iter();
        let mut ok = true;
        while let Some(&b) = it.next() {
            if b == 0xDB {
                match it.next() {
                    Some(0xDC) => body.push(0xC0),
                    Some(0xDD) => body.push(0xDB),
                    _ => {
                        ok = false;
                        break;
                    }
                }
            } else {
                body.push(b);
            }
            if body.len() > MAX_BODY {
                ok = false;
                break;
            }
        }
        if ok && body.len() >= 5 && crc_ref(&body) == 0 {
            out.push((body[0], body[1], body[2], body[3..body.len() - 2].to_vec()));
        }
    }
    out
}

fn stream() -> impl Strategy<Value = Vec<u8>> {
    // Bias towards the special bytes so escapes and delimiters are common, and mix in
    // well-formed frames so CRC-good frames appear.
    let byte = prop_oneof![
        any::<u8>(),
        Just(0xC0u8),
        Just(0xDBu8),
        Just(0xDCu8),
        Just(0xDDu8)
    ];
    let piece = prop_oneof![
        proptest::collection::vec(byte, 0..40),
        (
            any::<u8>(),
            any::<u8>(),
            any::<u8>(),
            proptest::collection::vec(any::<u8>(), 0..20)
        )
            .prop_map(|(d, s, m, data)| frame_ref(d, s, m, &data)),
    ];
    proptest::collection::vec(piece, 0..12).prop_map(|v| v.concat())
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(2000))]

    #[test]
    fn decoder_matches_reference_on_any_stream(bytes in stream()) {
        let (frames, _) = decode_all(&bytes);
        prop_assert_eq!(frames.clone(), reference_frames(&bytes));
        // Every frame yielded carries a CRC that checks.
        for (d, s, m, data) in frames {
            let mut body = vec![d, s, m];
            body.extend(&data);
            let c = crc_ref(&body);
            body.extend([(c & 0xFF) as u8, (c >> 8) as u8]);
            prop_assert_eq!(crc_ref(&body), 0);
            // And that frame occurs, encoded, in the input.
            let enc = slip_ref(&body);
            prop_assert!(bytes.windows(enc.len() - 1).any(|w| w == &enc[1..]));
        }
    }

    #[test]
    fn encode_decode_round_trips(dest: u8, src: u8, mcf: u8, data in proptest::collection::vec(any::<u8>(), 0..(MAX_BODY - 5))) {
        let mut out = vec![0u8; 2 * MAX_BODY + 2];
        let n = encode_frame(dest, src, Mcf(mcf), &data, &mut out).unwrap();
        let want = frame_ref(dest, src, mcf, &data);
        prop_assert_eq!(&out[..n], want.as_slice());
        let (frames, errors) = decode_all(&out[..n]);
        prop_assert!(errors.is_empty());
        prop_assert_eq!(frames, vec![(dest, src, mcf, data)]);
    }
}
