//! Sinclair Interplanetary's NSP ("Nanosatellite Protocol") over RS-485: SLIP-framed
//! bodies `[dest][src][MCF][data …][CRC lo][CRC hi]`, CRC-16/MCRF4XX over `dest … data`.
//!
//! - [`encode_frame`] builds a request; [`FrameDecoder`] takes received bytes one at a
//!   time, resynchronises after garbage and never holds more than its fixed buffer.
//! - [`Link`] runs a poll/reply exchange over `embedded_io` with a time-out budget.

pub mod crc;
pub mod link;
pub mod slip;

pub use link::{Link, LinkConfig};

use heapless::Vec;

/// Largest frame body (dest … CRC) accepted, bytes. Sinclair's devices send at most ~260.
pub const MAX_BODY: usize = 272;

/// Conventional host address.
pub const HOST_ADDRESS: u8 = 0x11;

/// NSP command codes (MCF bits 4:0).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[repr(u8)]
pub enum Command {
    /// PING.
    Ping = 0x00,
    /// INIT.
    Init = 0x01,
    /// PEEK.
    Peek = 0x02,
    /// POKE.
    Poke = 0x03,
    /// TELEMETRY.
    Telemetry = 0x04,
    /// CRC.
    Crc = 0x06,
    /// APP-TELEMETRY.
    AppTelemetry = 0x07,
    /// APP-COMMAND.
    AppCommand = 0x08,
    /// READ_EDAC (star tracker).
    ReadEdac = 0x09,
    /// WRITE_EDAC (star tracker).
    WriteEdac = 0x0A,
    /// GO (star tracker).
    Go = 0x0B,
    /// READ_RESULT (star tracker).
    ReadResult = 0x0D,
    /// READ_IMAGE (star tracker).
    ReadImage = 0x10,
    /// COMBINATION (star tracker).
    Combination = 0x12,
}

/// Message control field: bit 7 Poll, bit 6 B (meaning unconfirmed, kept as is), bit 5
/// ACK (in replies; clear is NACK), bits 4:0 command.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct Mcf(pub u8);

impl Mcf {
    /// Poll bit: a reply is wanted.
    pub const POLL: u8 = 0x80;
    /// B bit (uncertain meaning).
    pub const B: u8 = 0x40;
    /// ACK bit in replies.
    pub const ACK: u8 = 0x20;

    /// A request for `cmd` with the poll bit set.
    #[must_use]
    pub fn poll(cmd: Command) -> Mcf {
        Mcf(Self::POLL | cmd as u8)
    }

    /// Command code, bits 4:0.
    #[must_use]
    pub fn command(self) -> u8 {
        self.0 & 0x1F
    }

    /// Poll bit.
    #[must_use]
    pub fn is_poll(self) -> bool {
        self.0 & Self::POLL != 0
    }

    /// ACK bit.
    #[must_use]
    pub fn is_ack(self) -> bool {
        self.0 & Self::ACK != 0
    }
}

/// A decoded, CRC-checked frame borrowed from the decoder's buffer.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct Frame<'a> {
    /// Destination address.
    pub dest: u8,
    /// Source address.
    pub src: u8,
    /// Message control field.
    pub mcf: Mcf,
    /// Data bytes (CRC removed).
    pub data: &'a [u8],
}

/// Why a received frame was dropped.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[non_exhaustive]
pub enum FrameError {
    /// The CRC over the body did not check.
    Crc,
    /// Fewer than five body bytes (dest, src, MCF, CRC).
    TooShort,
    /// The body exceeded [`MAX_BODY`] bytes before its closing FEND.
    Overlong,
    /// FESC followed by something other than TFEND or TFESC.
    BadEscape,
}

/// Encode a frame `[dest][src][mcf][data][crc]` with SLIP into `out`; returns its length.
pub fn encode_frame(
    dest: u8,
    src: u8,
    mcf: Mcf,
    data: &[u8],
    out: &mut [u8],
) -> Result<usize, slip::BufferTooSmall> {
    let head = [dest, src, mcf.0];
    let crc = crc::update(crc::crc16(&head), data);
    let mut e = slip::Encoder::new(out)?;
    e.bytes(&head)?;
    e.bytes(data)?;
    e.bytes(&crc.to_le_bytes())?;
    e.finish()
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum State {
    /// Waiting for a FEND; everything else is discarded.
    Hunt,
    /// Inside a frame.
    Body,
    /// Inside a frame, after FESC.
    Escape,
}

/// Streaming NSP frame decoder with a fixed `MAX_BODY`-byte buffer.
///
/// Feed it bytes with [`FrameDecoder::push`]. Bytes before the first FEND, and the rest
/// of a frame that failed, are discarded until the next FEND. A FEND both closes one
/// frame and opens the next, so back-to-back frames need one FEND between them.
#[derive(Debug)]
pub struct FrameDecoder {
    state: State,
    buf: Vec<u8, MAX_BODY>,
    /// The buffer holds a frame already returned; clear it before the next byte.
    returned: bool,
    discarded: u32,
}

impl Default for FrameDecoder {
    fn default() -> Self {
        Self::new()
    }
}

impl FrameDecoder {
    /// A decoder hunting for the first FEND.
    #[must_use]
    pub fn new() -> FrameDecoder {
        FrameDecoder {
            state: State::Hunt,
            buf: Vec::new(),
            returned: false,
            discarded: 0,
        }
    }

    /// Bytes thrown away while hunting for a frame start.
    #[must_use]
    pub fn discarded(&self) -> u32 {
        self.discarded
    }

    /// Forget any partial frame and hunt for the next FEND.
    pub fn reset(&mut self) {
        self.state = State::Hunt;
        self.buf.clear();
        self.returned = false;
    }

    /// Take one received byte. Returns a complete frame when `b` closes one whose CRC
    /// checks, an error when `b` ends a bad one, and `Ok(None)` otherwise.
    pub fn push(&mut self, b: u8) -> Result<Option<Frame<'_>>, FrameError> {
        if self.returned {
            self.buf.clear();
            self.returned = false;
        }
        match (self.state, b) {
            (State::Hunt, slip::FEND) => {
                self.buf.clear();
                self.state = State::Body;
                Ok(None)
            }
            (State::Hunt, _) => {
                self.discarded = self.discarded.wrapping_add(1);
                Ok(None)
            }
            // Idle FENDs between frames.
            (State::Body, slip::FEND) if self.buf.is_empty() => Ok(None),
            // A complete body; this FEND also opens the next frame.
            (State::Body, slip::FEND) => self.finish(),
            (State::Body, slip::FESC) => {
                self.state = State::Escape;
                Ok(None)
            }
            (State::Body, _) => self.store(b),
            (State::Escape, slip::TFEND) => {
                self.state = State::Body;
                self.store(slip::FEND)
            }
            (State::Escape, slip::TFESC) => {
                self.state = State::Body;
                self.store(slip::FESC)
            }
            // A FEND is always a boundary: it ends the broken frame and opens the next.
            (State::Escape, slip::FEND) => {
                self.buf.clear();
                self.state = State::Body;
                Err(FrameError::BadEscape)
            }
            (State::Escape, _) => {
                self.reset();
                Err(FrameError::BadEscape)
            }
        }
    }

    fn finish(&mut self) -> Result<Option<Frame<'_>>, FrameError> {
        let len = self.buf.len();
        if len < 5 {
            self.buf.clear();
            return Err(FrameError::TooShort);
        }
        if crc::crc16(&self.buf) != 0 {
            self.buf.clear();
            return Err(FrameError::Crc);
        }
        self.returned = true;
        match self.buf.as_slice() {
            [dest, src, mcf, data @ .., _, _] => Ok(Some(Frame {
                dest: *dest,
                src: *src,
                mcf: Mcf(*mcf),
                data,
            })),
            _ => Err(FrameError::TooShort),
        }
    }

    fn store(&mut self, b: u8) -> Result<Option<Frame<'_>>, FrameError> {
        if self.buf.push(b).is_err() {
            self.reset();
            return Err(FrameError::Overlong);
        }
        Ok(None)
    }
}
