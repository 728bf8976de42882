//! NovAtel OEM4/OEMV binary logs (the thesis's GPS receiver, an OEMV-1G, Table 10): the
//! long binary header, the CRC-32 and the `BESTXYZB` log (ECEF position, velocity and
//! GPS time), decoded from a byte stream by a bounded, resynchronising [`Decoder`].
//!
//! Layout (docs/sensors.md, "NovAtel OEMV-1G GPS"; tagged **[S]**: several independent
//! decoders agree, not checked against NovAtel's manual here), little-endian:
//!
//! | offset | type | field |
//! |---|---|---|
//! | 0 | u8 ×3 | sync `AA 44 12` |
//! | 3 | u8 | header length (28) |
//! | 4 | u16 | message ID (241 = BESTXYZ) |
//! | 6 | u8 | message type (bit 7 response; bits 5–6 format, 00 = binary) |
//! | 7 | u8 | port address |
//! | 8 | u16 | body length (without header and CRC) |
//! | 10 | u16 | sequence |
//! | 12 | u8 | idle time (×0.5 %) |
//! | 13 | u8 | time status |
//! | 14 | u16 | GPS week |
//! | 16 | u32 | milliseconds of the GPS week |
//! | 20 | u32 | receiver status |
//! | 24 | u16 | reserved |
//! | 26 | u16 | receiver software build |
//! | 28 | body | |
//! | 28 + len | u32 | CRC-32 of header and body |
//!
//! The CRC is reflected polynomial `0xEDB88320` with initial value **0** and no final
//! XOR (NovAtel's `CalculateBlockCRC32`; not zlib's CRC-32, which starts from
//! `0xFFFFFFFF`). GPS time is not UTC: UTC = GPS − leap seconds (18 s since 2017).

/// The three sync bytes of a long binary header.
pub const SYNC: [u8; 3] = [0xAA, 0x44, 0x12];
/// Length of the long binary header, bytes.
pub const HEADER_LEN: usize = 28;
/// Message ID of BESTXYZ.
pub const BESTXYZ_ID: u16 = 241;
/// Body length of BESTXYZB, bytes.
pub const BESTXYZ_LEN: usize = 112;
/// The longest body the decoder buffers; longer logs are refused as
/// [`GpsError::BodyTooLong`] and skipped. 256 B covers BESTXYZB and the other
/// position/velocity logs.
pub const MAX_BODY: usize = 256;
/// Seconds in a GPS week.
pub const WEEK_S: f64 = 604_800.0;

/// Why a frame was refused. The decoder resynchronises after each.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[non_exhaustive]
pub enum GpsError {
    /// The CRC-32 over header and body does not match the one received.
    Crc {
        /// CRC computed over the bytes received.
        computed: u32,
        /// CRC carried by the frame.
        received: u32,
    },
    /// The header-length byte is not 28 (a short header or a corrupted sync).
    HeaderLength(u8),
    /// The body length exceeds [`MAX_BODY`].
    BodyTooLong(u16),
    /// A BESTXYZ log whose body is not [`BESTXYZ_LEN`] bytes.
    BestXyzLength(u16),
    /// The message is not in binary format (message-type bits 5–6).
    NotBinary(u8),
    /// A position or velocity component is NaN or infinite.
    NonFinite,
}

/// The long binary header.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct Header {
    /// Message ID.
    pub message_id: u16,
    /// Message type byte.
    pub message_type: u8,
    /// Port address.
    pub port: u8,
    /// Body length, bytes.
    pub body_len: u16,
    /// Sequence number.
    pub sequence: u16,
    /// Receiver idle time, units of 0.5 %.
    pub idle_time: u8,
    /// Time status (e.g. 180 = FINESTEERING).
    pub time_status: u8,
    /// GPS week number.
    pub week: u16,
    /// Milliseconds into the GPS week.
    pub ms_of_week: u32,
    /// Receiver status word.
    pub receiver_status: u32,
    /// Receiver software build.
    pub sw_build: u16,
}

impl Header {
    /// GPS time of the log, s since the GPS epoch (1980-01-06T00:00:00 GPS).
    #[must_use]
    pub fn gps_time_s(&self) -> f64 {
        f64::from(self.week) * WEEK_S + f64::from(self.ms_of_week) * 1e-3
    }
}

/// A BESTXYZ solution.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct BestXyz {
    /// The log's header (GPS week and milliseconds: the solution's time).
    pub header: Header,
    /// Position solution status (0 = solution computed).
    pub pos_status: u32,
    /// Position type (e.g. 16 = single point).
    pub pos_type: u32,
    /// Position, ECEF (WGS84), m.
    pub pos_ecef_m: [f64; 3],
    /// Position 1σ per axis, m.
    pub pos_sigma_m: [f32; 3],
    /// Velocity solution status.
    pub vel_status: u32,
    /// Velocity type.
    pub vel_type: u32,
    /// Velocity, ECEF, m/s.
    pub vel_ecef_m_s: [f64; 3],
    /// Velocity 1σ per axis, m/s.
    pub vel_sigma_m_s: [f32; 3],
    /// Base-station ID (ASCII, for differential solutions).
    pub station_id: [u8; 4],
    /// Latency of the velocity, s.
    pub vel_latency_s: f32,
    /// Differential age, s.
    pub diff_age_s: f32,
    /// Solution age, s.
    pub sol_age_s: f32,
    /// Satellites tracked.
    pub sats_tracked: u8,
    /// Satellites used in the solution.
    pub sats_used: u8,
}

impl BestXyz {
    /// True when both position and velocity report "solution computed" (status 0).
    #[must_use]
    pub fn is_valid(&self) -> bool {
        self.pos_status == 0 && self.vel_status == 0
    }
}

/// A decoded log.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum Log {
    /// BESTXYZB.
    BestXyz(BestXyz),
    /// A log with a good CRC that this decoder does not interpret.
    Other(Header),
}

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

/// NovAtel's CRC-32: reflected `0xEDB88320`, initial value 0, no final XOR.
#[must_use]
pub fn crc32(data: &[u8]) -> u32 {
    data.iter().fold(0u32, |c, &b| {
        (c >> 8) ^ CRC_TABLE[((c ^ u32::from(b)) & 0xFF) as usize]
    })
}

fn u16_at(b: &[u8], o: usize) -> u16 {
    u16::from_le_bytes([b[o], b[o + 1]])
}

fn u32_at(b: &[u8], o: usize) -> u32 {
    u32::from_le_bytes([b[o], b[o + 1], b[o + 2], b[o + 3]])
}

fn f32_at(b: &[u8], o: usize) -> f32 {
    f32::from_bits(u32_at(b, o))
}

fn f64_at(b: &[u8], o: usize) -> f64 {
    let mut w = [0u8; 8];
    w.copy_from_slice(&b[o..o + 8]);
    f64::from_le_bytes(w)
}

/// The header of a frame whose first [`HEADER_LEN`] bytes are `b` (sync and length
/// already checked).
fn header(b: &[u8]) -> Header {
    Header {
        message_id: u16_at(b, 4),
        message_type: b[6],
        port: b[7],
        body_len: u16_at(b, 8),
        sequence: u16_at(b, 10),
        idle_time: b[12],
        time_status: b[13],
        week: u16_at(b, 14),
        ms_of_week: u32_at(b, 16),
        receiver_status: u32_at(b, 20),
        sw_build: u16_at(b, 26),
    }
}

/// Interpret a complete, CRC-checked frame.
fn interpret(frame: &[u8]) -> Result<Log, GpsError> {
    let h = header(frame);
    if h.message_type & 0x60 != 0 {
        return Err(GpsError::NotBinary(h.message_type));
    }
    if h.message_id != BESTXYZ_ID {
        return Ok(Log::Other(h));
    }
    if usize::from(h.body_len) != BESTXYZ_LEN {
        return Err(GpsError::BestXyzLength(h.body_len));
    }
    let b = &frame[HEADER_LEN..HEADER_LEN + BESTXYZ_LEN];
    let v3 = |o: usize| [f64_at(b, o), f64_at(b, o + 8), f64_at(b, o + 16)];
    let s3 = |o: usize| [f32_at(b, o), f32_at(b, o + 4), f32_at(b, o + 8)];
    let pos = v3(8);
    let vel = v3(52);
    if !pos.iter().chain(vel.iter()).all(|c| c.is_finite()) {
        return Err(GpsError::NonFinite);
    }
    Ok(Log::BestXyz(BestXyz {
        header: h,
        pos_status: u32_at(b, 0),
        pos_type: u32_at(b, 4),
        pos_ecef_m: pos,
        pos_sigma_m: s3(32),
        vel_status: u32_at(b, 44),
        vel_type: u32_at(b, 48),
        vel_ecef_m_s: vel,
        vel_sigma_m_s: s3(76),
        station_id: [b[88], b[89], b[90], b[91]],
        vel_latency_s: f32_at(b, 92),
        diff_age_s: f32_at(b, 96),
        sol_age_s: f32_at(b, 100),
        sats_tracked: b[104],
        sats_used: b[105],
    }))
}

const BUF: usize = HEADER_LEN + MAX_BODY + 4;

/// A streaming decoder: feed it the UART's bytes; it returns each complete log, or an
/// error for each refused frame, and resynchronises by rescanning from the byte after
/// the refused frame's sync, so a corrupted frame never hides the next good one.
/// Fixed memory (`HEADER_LEN + MAX_BODY + 4` bytes), no panic on any input.
#[derive(Clone, Debug)]
pub struct Decoder {
    buf: [u8; BUF],
    len: usize,
}

impl Default for Decoder {
    fn default() -> Self {
        Decoder::new()
    }
}

impl Decoder {
    /// An empty decoder.
    #[must_use]
    pub fn new() -> Decoder {
        Decoder {
            buf: [0; BUF],
            len: 0,
        }
    }

    /// Bytes held while a frame is incomplete.
    #[must_use]
    pub fn pending(&self) -> usize {
        self.len
    }

    /// Drop the first `n` buffered bytes.
    fn consume(&mut self, n: usize) {
        let n = n.min(self.len);
        self.buf.copy_within(n..self.len, 0);
        self.len -= n;
    }

    /// Look at the buffer again without a new byte: after a refused frame the bytes that
    /// followed its sync may already hold a complete frame. Call until `None` at the end
    /// of a stream.
    pub fn poll(&mut self) -> Option<Result<Log, GpsError>> {
        self.scan()
    }

    /// Take one byte; a finished frame (good or refused) comes back at once.
    pub fn push(&mut self, byte: u8) -> Option<Result<Log, GpsError>> {
        if self.len == BUF {
            // Cannot happen (a frame is complete at BUF bytes at the latest); kept so
            // that no state can overflow the buffer.
            self.consume(1);
        }
        self.buf[self.len] = byte;
        self.len += 1;
        self.scan()
    }

    /// Examine the buffer after a byte arrived: align it on a sync, check the header,
    /// and finish a complete frame.
    fn scan(&mut self) -> Option<Result<Log, GpsError>> {
        loop {
            let n = self.len.min(3);
            if n == 0 {
                return None;
            }
            if self.buf[..n] != SYNC[..n] {
                self.consume(1);
                continue;
            }
            if self.len < 4 {
                return None;
            }
            if usize::from(self.buf[3]) != HEADER_LEN {
                let got = self.buf[3];
                self.consume(1);
                return Some(Err(GpsError::HeaderLength(got)));
            }
            if self.len < 10 {
                return None;
            }
            let body = u16_at(&self.buf, 8);
            if usize::from(body) > MAX_BODY {
                self.consume(1);
                return Some(Err(GpsError::BodyTooLong(body)));
            }
            let end = HEADER_LEN + usize::from(body);
            let total = end + 4;
            if self.len < total {
                return None;
            }
            let computed = crc32(&self.buf[..end]);
            let received = u32_at(&self.buf, end);
            if computed != received {
                self.consume(1);
                return Some(Err(GpsError::Crc { computed, received }));
            }
            let out = interpret(&self.buf[..total]);
            self.consume(total);
            return Some(out);
        }
    }
}
