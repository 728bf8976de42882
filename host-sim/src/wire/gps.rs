//! A simulated NovAtel OEMV-1G: its COM1 configuration ([`Receiver`]) and the
//! BESTXYZB log it sends once a second when told to: the 28-byte binary header, the
//! 112-byte body and the CRC-32 (NovAtel's reflected 0xEDB88320, initial value 0, no
//! final XOR), all little-endian, laid out from the OEMV firmware reference
//! (firmware reference manual). Written here from that layout with its own table-driven CRC; it
//! never calls the decoder's code.
//!
//! From the factory COM1 runs at 9 600 baud and schedules no logs. The receiver takes
//! NovAtel ASCII commands ended by CR LF, on COM1 at its own baud: bytes sent at
//! another baud are garbage to it (dropped), and its logs reach a board UART set to
//! another baud as framing errors (the board drops those too). It understands the two
//! commands the flight bring-up sends, `COM COM1 <baud> N 8 1 N OFF ON` and
//! `LOG COM1 BESTXYZB ONTIME 1`; anything else it answers with an error the board does
//! not read, and changes nothing.

use std::cell::RefCell;
use std::rc::Rc;

use sensor_drivers::paced_tx::{PacedTx, TxConfig, TxError, WholeWrite};

use super::uart::{SimTime, StrictTx};

/// COM1's configuration and what the receiver has been told.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Receiver {
    /// COM1's baud.
    pub baud: u32,
    /// BESTXYZB is scheduled once a second.
    pub logging: bool,
    /// Commands understood and applied.
    pub commands: u32,
    /// Command lines refused (unknown, or garbled by a baud mismatch).
    pub refused: u32,
    line: Vec<u8>,
}

impl Receiver {
    /// As it leaves the factory: 9 600 baud, no logs.
    #[must_use]
    pub fn factory() -> Receiver {
        Receiver {
            baud: 9_600,
            logging: false,
            commands: 0,
            refused: 0,
            line: Vec::new(),
        }
    }

    /// Configured before (its settings saved): 115 200 baud, BESTXYZB on.
    #[must_use]
    pub fn configured() -> Receiver {
        Receiver {
            baud: 115_200,
            logging: true,
            ..Receiver::factory()
        }
    }

    /// Bytes the board sent at `baud`.
    pub fn receive(&mut self, bytes: &[u8], baud: u32) {
        if baud != self.baud {
            return;
        }
        for &b in bytes {
            if b == b'\n' {
                let line = std::mem::take(&mut self.line);
                self.command(&line);
            } else if self.line.len() < 256 {
                self.line.push(b);
            }
        }
    }

    fn command(&mut self, line: &[u8]) {
        let text = String::from_utf8_lossy(line);
        let words: Vec<&str> = text.trim_end_matches('\r').split_whitespace().collect();
        match words.as_slice() {
            ["COM", "COM1", baud, "N", "8", "1", "N", "OFF", "ON"] => match baud.parse() {
                Ok(b) if [9_600, 19_200, 38_400, 57_600, 115_200, 230_400].contains(&b) => {
                    self.baud = b;
                    self.commands += 1;
                }
                _ => self.refused += 1,
            },
            ["LOG", "COM1", "BESTXYZB", "ONTIME", "1"] => {
                self.logging = true;
                self.commands += 1;
            }
            [] => {}
            _ => self.refused += 1,
        }
    }
}

/// The board's end of the receiver's COM1: the flight application's GPS port on the
/// simulator, through the same pacing adapter as the board's.
#[derive(Debug)]
pub struct SimGpsPort {
    tx: PacedTx<StrictTx<Line>, SimTime, SimTime>,
}

/// The wire from the board's USART to the receiver.
#[derive(Debug)]
pub struct Line {
    receiver: Rc<RefCell<Receiver>>,
    baud: u32,
}

impl embedded_io::ErrorType for Line {
    type Error = std::convert::Infallible;
}

impl embedded_io::Write for Line {
    fn write(&mut self, buf: &[u8]) -> Result<usize, Self::Error> {
        self.receiver.borrow_mut().receive(buf, self.baud);
        Ok(buf.len())
    }

    fn flush(&mut self) -> Result<(), Self::Error> {
        Ok(())
    }
}

impl SimGpsPort {
    /// The board's UART at its boot baud (the receiver's factory 9 600), on `time`.
    pub fn new(receiver: Rc<RefCell<Receiver>>, time: &SimTime) -> SimGpsPort {
        let baud = flight::gps_setup::FACTORY_BAUD;
        let line = Line { receiver, baud };
        SimGpsPort {
            tx: PacedTx::new(
                StrictTx::new(line, time.clone(), baud),
                time.clone(),
                time.clone(),
                TxConfig::for_baud(baud),
            ),
        }
    }

    /// Whether bytes the receiver sends now reach the board intact (the two ends agree
    /// on the baud).
    #[must_use]
    pub fn hears(&self) -> bool {
        let line = &self.tx.inner_ref().line;
        line.receiver.borrow().baud == line.baud
    }
}

impl embedded_io::ErrorType for SimGpsPort {
    type Error = TxError<std::convert::Infallible>;
}

impl embedded_io::Write for SimGpsPort {
    fn write(&mut self, buf: &[u8]) -> Result<usize, Self::Error> {
        self.tx.write(buf)
    }

    fn flush(&mut self) -> Result<(), Self::Error> {
        self.tx.flush()
    }
}

impl WholeWrite for SimGpsPort {}

impl flight::gps_setup::GpsPort for SimGpsPort {
    fn set_baud(&mut self, baud: u32) -> bool {
        let strict = self.tx.inner_mut();
        strict.set_baud(baud);
        strict.line.baud = baud;
        self.tx.set_config(TxConfig::for_baud(baud));
        true
    }
}

/// BESTXYZ message ID.
const BESTXYZ_ID: u16 = 241;
/// Seconds in a GPS week.
const WEEK_S: f64 = 604_800.0;

const fn crc_table() -> [u32; 256] {
    let mut t = [0u32; 256];
    let mut i = 0;
    while i < 256 {
        let mut c = i as u32;
        let mut k = 0;
        while k < 8 {
            c = if c & 1 != 0 {
                (c >> 1) ^ 0xEDB8_8320
            } else {
                c >> 1
            };
            k += 1;
        }
        t[i] = c;
        i += 1;
    }
    t
}

static CRC_TABLE: [u32; 256] = crc_table();

fn crc32(data: &[u8]) -> u32 {
    data.iter().fold(0, |c, &b| {
        (c >> 8) ^ CRC_TABLE[((c ^ u32::from(b)) & 0xFF) as usize]
    })
}

/// One BESTXYZB frame: ECEF position (m) and velocity (m/s) with their 1σ, at GPS
/// time `gps_s` (rounded to the millisecond, as the receiver's header carries it).
pub fn bestxyz_frame(
    pos_m: [f64; 3],
    vel_m_s: [f64; 3],
    sigma_pos_m: f32,
    sigma_vel_m_s: f32,
    gps_s: f64,
) -> Vec<u8> {
    let week = (gps_s / WEEK_S).floor();
    let ms = ((gps_s - week * WEEK_S) * 1e3).round() as u32;
    let mut f = Vec::with_capacity(144);
    f.extend_from_slice(&[0xAA, 0x44, 0x12, 28]);
    f.extend_from_slice(&BESTXYZ_ID.to_le_bytes());
    f.push(0); // binary, original message
    f.push(0x20); // COM1
    f.extend_from_slice(&112u16.to_le_bytes());
    f.extend_from_slice(&0u16.to_le_bytes()); // sequence
    f.push(0); // idle time
    f.push(180); // time status: FINESTEERING
    f.extend_from_slice(&(week as u16).to_le_bytes());
    f.extend_from_slice(&ms.to_le_bytes());
    f.extend_from_slice(&0u32.to_le_bytes()); // receiver status
    f.extend_from_slice(&0u16.to_le_bytes()); // reserved
    f.extend_from_slice(&0u16.to_le_bytes()); // software build
    f.extend_from_slice(&0u32.to_le_bytes()); // position solution status: computed
    f.extend_from_slice(&16u32.to_le_bytes()); // position type: single point
    for p in pos_m {
        f.extend_from_slice(&p.to_le_bytes());
    }
    for _ in 0..3 {
        f.extend_from_slice(&sigma_pos_m.to_le_bytes());
    }
    f.extend_from_slice(&0u32.to_le_bytes()); // velocity solution status: computed
    f.extend_from_slice(&8u32.to_le_bytes()); // velocity type: Doppler
    for v in vel_m_s {
        f.extend_from_slice(&v.to_le_bytes());
    }
    for _ in 0..3 {
        f.extend_from_slice(&sigma_vel_m_s.to_le_bytes());
    }
    f.extend_from_slice(b"0\0\0\0"); // base station ID
    f.extend_from_slice(&0.0f32.to_le_bytes()); // velocity latency
    f.extend_from_slice(&0.0f32.to_le_bytes()); // differential age
    f.extend_from_slice(&0.0f32.to_le_bytes()); // solution age
    f.extend_from_slice(&[9, 9, 9, 0, 0, 0, 0, 0]); // satellites tracked / used, masks
    let crc = crc32(&f);
    f.extend_from_slice(&crc.to_le_bytes());
    f
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_receiver_takes_the_bring_up_only_at_its_own_baud() {
        let mut r = Receiver::factory();
        r.receive(flight::gps_setup::LOG_COMMAND, 115_200);
        assert!(!r.logging, "a command at the wrong baud is garbage");
        r.receive(flight::gps_setup::COM_COMMAND, 9_600);
        assert_eq!(r.baud, 115_200);
        r.receive(b"LOG COM1 BESTXYZB ONTIME 1\r\nSAVECONFIG\r\n", 115_200);
        assert!(r.logging);
        assert_eq!((r.commands, r.refused), (2, 1));
    }

    #[test]
    fn the_frame_decodes_with_the_flight_decoder() {
        let f = bestxyz_frame(
            [7e6, 1.0, -2.5],
            [0.5, 7.5e3, 1.0],
            1.8,
            0.03,
            1_400_000_123.25,
        );
        assert_eq!(f.len(), 28 + 112 + 4);
        let mut d = sensor_drivers::novatel::Decoder::new();
        let logs: Vec<_> = f.iter().filter_map(|&b| d.push(b)).collect();
        let Some(Ok(sensor_drivers::novatel::Log::BestXyz(x))) = logs.first() else {
            panic!("{logs:?}");
        };
        assert_eq!(x.pos_ecef_m, [7e6, 1.0, -2.5]);
        assert_eq!(x.vel_ecef_m_s, [0.5, 7.5e3, 1.0]);
        assert!((x.header.gps_time_s() - 1_400_000_123.25).abs() < 1e-6);
        assert!(x.is_valid());
    }
}
