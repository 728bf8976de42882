//! Telemetry and telecommands: CCSDS space packets (CCSDS 133.0-B, through the
//! `spacepackets` crate) with the CRC-16/CCITT-FALSE packet error control field, each
//! sent in a SLIP frame (RFC 1055: `C0` … `C0`, `C0`→`DB DC`, `DB`→`DB DD`).
//!
//! Payload fields are big-endian (network order, as the CCSDS header). Frames are the
//! ECI-to-body attitude convention of docs/conventions.md: quaternions scalar last.
//!
//! The telemetry and telecommand tables (APIDs, fields, types, units, ranges, verdict
//! codes) are in the crate's README, "Packet layout"; telecommands travel inside the
//! security layer of [`crate::sdls`].

use arbitrary_int::{u11, u14};
use spacepackets::{CcsdsPacketCreator, CcsdsPacketReader, ChecksumType, PacketType, SpHeader};

// SLIP (RFC 1055) frames the NSP bus too: one encoder and one set of bytes.
use sensor_drivers::nsp::slip::{self, FEND, FESC, TFEND, TFESC};

use crate::health::{BoardInfo, Counters};
use crate::refs::service::OrbitSource;

/// Attitude telemetry APID.
pub const APID_ATTITUDE: u16 = 0x100;
/// Sensor-counter telemetry APID.
pub const APID_SENSORS: u16 = 0x101;
/// Health telemetry APID.
pub const APID_HEALTH: u16 = 0x102;
/// Application-status telemetry APID.
pub const APID_APP: u16 = 0x103;
/// Command-verdict telemetry APID.
pub const APID_VERDICT: u16 = 0x1F0;
/// Set-time command APID.
pub const APID_SET_TIME: u16 = 0x180;
/// State-vector command APID.
pub const APID_STATE_VECTOR: u16 = 0x181;
/// Reset-filter command APID.
pub const APID_RESET_FILTER: u16 = 0x182;
/// Set-mode command APID.
pub const APID_SET_MODE: u16 = 0x183;
/// Gate-probability command APID.
pub const APID_GATE: u16 = 0x184;

/// Magnetometer-calibration command APID.
pub const APID_MAG_CAL: u16 = 0x185;
/// Vector-sensor-mounting command APID.
pub const APID_MOUNTING: u16 = 0x186;
/// Gyro-calibration command APID.
pub const APID_GYRO_CAL: u16 = 0x187;
/// Star-tracker-mounting command APID.
pub const APID_TRACKER_MOUNTING: u16 = 0x188;
/// Two-line-element-set command APID.
pub const APID_TLE: u16 = 0x189;

/// Key-load command APID.
pub const APID_KEY_LOAD: u16 = 0x190;
/// Key-activate command APID.
pub const APID_KEY_ACTIVATE: u16 = 0x191;
/// Key-retire command APID.
pub const APID_KEY_RETIRE: u16 = 0x192;
/// Key-destroy command APID.
pub const APID_KEY_DESTROY: u16 = 0x193;
/// Bind-the-operational-association command APID.
pub const APID_KEY_BIND: u16 = 0x194;

/// The reset-filter command's key byte.
pub const RESET_KEY: u8 = 0x5A;

/// The longest packet this link carries, bytes.
pub const MAX_PACKET: usize = 192;
/// The longest SLIP frame: every byte escaped, plus two delimiters.
pub const MAX_FRAME: usize = 2 * MAX_PACKET + 2;

/// Attitude-determination mode.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum Mode {
    /// Starting up.
    Boot = 0,
    /// Waiting for the IMU (product ID, self-test).
    WaitImu = 1,
    /// Sun sensors and magnetometer (or waiting for a first fix).
    Coarse = 2,
    /// Star tracker fused.
    Fine = 3,
    /// The gyro gives no samples: attitude from each set of directions, rate from
    /// successive attitudes or the field ([`crate::gyroless`]). Entered by the
    /// application only; a set-mode command naming it is refused.
    GyroLess = 4,
}

impl Mode {
    /// From its telemetry code.
    #[must_use]
    pub fn from_code(c: u8) -> Option<Mode> {
        match c {
            0 => Some(Mode::Boot),
            1 => Some(Mode::WaitImu),
            2 => Some(Mode::Coarse),
            3 => Some(Mode::Fine),
            4 => Some(Mode::GyroLess),
            _ => None,
        }
    }
}

/// Why a telecommand was refused (the verdict code in brackets).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum Reject {
    /// The packet is shorter than its header says, or than a CCSDS header (1).
    Truncated,
    /// The CRC-16 does not match (2).
    Crc,
    /// Not a telecommand packet (3).
    NotTelecommand,
    /// No command has this APID (4).
    UnknownApid(u16),
    /// The payload has the wrong length for its command (5).
    WrongLength {
        /// Bytes the command takes.
        expected: u8,
        /// Bytes received.
        got: u16,
    },
    /// A number is NaN or infinite (6).
    NonFinite,
    /// A value is outside its documented range (7).
    OutOfRange,
    /// The frame was malformed (bad SLIP escape, over-long, bytes after the packet)
    /// (8).
    Framing,
    /// The MAC does not match (9).
    BadMac,
    /// The sequence number was accepted before, or is older than the window (10).
    Replay,
    /// No security association has this SPI (11).
    UnknownAssociation,
    /// The association's key is retired or was never bound (12).
    KeyNotActive,
    /// The data field is too short for a security header, a payload and a MAC (13).
    SecurityHeader,
    /// A key load whose wrapped key failed its integrity check (14).
    KeyUnwrap,
    /// A key command the key's state does not allow (15).
    KeyState,
    /// The security record could not be saved, so nothing was done (16).
    Store,
}

impl Reject {
    /// The verdict code sent in telemetry.
    #[must_use]
    pub fn code(&self) -> u8 {
        match self {
            Reject::Truncated => 1,
            Reject::Crc => 2,
            Reject::NotTelecommand => 3,
            Reject::UnknownApid(_) => 4,
            Reject::WrongLength { .. } => 5,
            Reject::NonFinite => 6,
            Reject::OutOfRange => 7,
            Reject::Framing => 8,
            Reject::BadMac => 9,
            Reject::Replay => 10,
            Reject::UnknownAssociation => 11,
            Reject::KeyNotActive => 12,
            Reject::SecurityHeader => 13,
            Reject::KeyUnwrap => 14,
            Reject::KeyState => 15,
            Reject::Store => 16,
        }
    }
}

/// A validated telecommand.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum Command {
    /// Set on-board time.
    SetTime {
        /// GPS time, s since 1980-01-06T00:00:00.
        gps_s: f64,
        /// GPS − UTC, s.
        leap_s: u8,
    },
    /// Uplinked orbit state for GPS outages.
    StateVector {
        /// Epoch, GPS s.
        epoch_gps_s: f64,
        /// ECI position, m.
        r_m: [f64; 3],
        /// ECI velocity, m/s.
        v_m_s: [f64; 3],
    },
    /// Reset the filter (re-initialise from the next fix).
    ResetFilter,
    /// Force a mode.
    SetMode(Mode),
    /// Set the χ² gate probability.
    GateProbability(f32),
    /// The ground's magnetometer calibration: `corrected = matrix · (raw − bias)`.
    MagCalibration {
        /// Soft-iron and scale correction, row-major.
        matrix: [[f32; 3]; 3],
        /// Hard-iron bias, T.
        bias_t: [f32; 3],
    },
    /// A vector sensor's mounting (body → sensor, row-major).
    VectorMounting {
        /// Filter slot (0, 1 sun sensors, 2 magnetometer).
        slot: u8,
        /// Body → sensor rotation.
        dcm: [[f32; 3]; 3],
    },
    /// The ground's gyro calibration: the correction `N` of `ω = (I − N)(ω̃ − β)`
    /// by `ekf_core::GYRO_CAL_TERMS`.
    GyroCalibration {
        /// Scale factors x, y, z (fraction), then misalignments `N₁₂, N₁₃, N₂₁, N₂₃,
        /// N₃₁, N₃₂` (rad).
        terms: [f32; 9],
    },
    /// The star tracker's mounting (body → tracker, row-major).
    TrackerMounting {
        /// Body → tracker rotation.
        dcm: [[f32; 3]; 3],
    },
    /// Key management (carried out by [`crate::sdls::Security`]).
    Key(KeyCommand),
    /// A two-line element set for the reference service (its two 69-character lines,
    /// checksums included; checked by the `sgp4` crate's parser and a propagation to
    /// its epoch before it is returned).
    Tle {
        /// Lines 1 and 2, ASCII.
        lines: [[u8; crate::refs::tle::LINE_LEN]; 2],
    },
}

/// A key-management command; `id` is a session-key slot, 1 to
/// [`crate::sdls::params::SESSION_KEYS`].
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum KeyCommand {
    /// Load a key, wrapped (RFC 3394) under the master key, into an empty slot.
    Load {
        /// Slot.
        id: u8,
        /// The wrapped key.
        wrapped: [u8; crate::sdls::params::WRAPPED_KEY_LEN],
    },
    /// A loaded key becomes usable.
    Activate(u8),
    /// Erase a key for good (loaded or active).
    Retire(u8),
    /// Free a retired key's slot.
    Destroy(u8),
    /// The operational association uses this active key from the next command on.
    BindOperational(u8),
}

/// A command with the header fields its verdict must quote.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct Received {
    /// APID of the command packet.
    pub apid: u16,
    /// Its sequence count.
    pub seq: u16,
    /// The command, or why it was refused.
    pub command: Result<Command, Reject>,
}

/// Attitude telemetry (APID 0x100).
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct AttitudeTm {
    /// Filter time, µs.
    pub t_us: u64,
    /// q̂ ECI→body, scalar last.
    pub q: [f32; 4],
    /// ω̂, rad/s.
    pub rate_rad_s: [f32; 3],
    /// β̂, rad/s.
    pub bias_rad_s: [f32; 3],
    /// 1σ: attitude rad ×3 (body axes), bias rad/s ×3. In `GyroLess` the attitude's
    /// is the solution's; the bias is the filter's last estimate, kept for its restart,
    /// with σ 0 (not estimated).
    pub sigma: [f32; 6],
    /// 1σ of `rate_rad_s` per body axis, rad/s: the bias's while the filter runs.
    pub rate_sigma_rad_s: [f32; 3],
    /// dB/dt in body axes, T/s (the magnetometer's, in every mode; 0 until
    /// [`crate::gyroless::BDOT_MIN_SAMPLES`] readings in a row; flag bit 4).
    pub bdot_t_s: [f32; 3],
    /// Mode: which estimator produced `q` (the filter in `Coarse` and `Fine`, the
    /// gyro-less solution in `GyroLess`).
    pub mode: Mode,
    /// Bit 0 filter initialised, bit 1 re-initialisation requested, bit 2 `q` is a
    /// gyro-less solution (in `GyroLess`; clear: attitude unknown), bit 3 the rate is
    /// only its part across the field (from B-dot), bit 4 `bdot_t_s` valid.
    pub flags: u8,
}

/// [`AttitudeTm::flags`] bits.
pub mod attitude_flags {
    /// The filter is initialised.
    pub const INITIALISED: u8 = 1;
    /// The filter asked to be initialised again.
    pub const REINIT_REQUESTED: u8 = 1 << 1;
    /// The attitude is a gyro-less solution.
    pub const GYROLESS_ATTITUDE: u8 = 1 << 2;
    /// The rate is only its part across the field.
    pub const RATE_ACROSS_FIELD: u8 = 1 << 3;
    /// B-dot is valid.
    pub const BDOT_VALID: u8 = 1 << 4;
}

const ATTITUDE_LEN: usize = 8 + 16 + 12 + 12 + 24 + 12 + 12 + 2;

/// Big-endian field writer.
struct Put<'a> {
    buf: &'a mut [u8],
    at: usize,
}

impl Put<'_> {
    fn bytes(&mut self, b: &[u8]) {
        self.buf[self.at..self.at + b.len()].copy_from_slice(b);
        self.at += b.len();
    }
    fn f32s(&mut self, v: &[f32]) {
        for x in v {
            self.bytes(&x.to_be_bytes());
        }
    }
}

/// Big-endian field reader over a slice of known length.
struct Get<'a> {
    buf: &'a [u8],
    at: usize,
}

impl Get<'_> {
    fn take<const N: usize>(&mut self) -> [u8; N] {
        let mut out = [0u8; N];
        out.copy_from_slice(&self.buf[self.at..self.at + N]);
        self.at += N;
        out
    }
    fn f32(&mut self) -> f32 {
        f32::from_be_bytes(self.take())
    }
    fn f64(&mut self) -> f64 {
        f64::from_be_bytes(self.take())
    }
    fn f32s<const N: usize>(&mut self) -> [f32; N] {
        let mut out = [0.0; N];
        for x in &mut out {
            *x = self.f32();
        }
        out
    }
    fn f64s<const N: usize>(&mut self) -> [f64; N] {
        let mut out = [0.0; N];
        for x in &mut out {
            *x = self.f64();
        }
        out
    }
}

impl AttitudeTm {
    fn payload(&self, out: &mut [u8; ATTITUDE_LEN]) {
        let mut p = Put { buf: out, at: 0 };
        p.bytes(&self.t_us.to_be_bytes());
        p.f32s(&self.q);
        p.f32s(&self.rate_rad_s);
        p.f32s(&self.bias_rad_s);
        p.f32s(&self.sigma);
        p.f32s(&self.rate_sigma_rad_s);
        p.f32s(&self.bdot_t_s);
        p.bytes(&[self.mode as u8, self.flags]);
    }

    /// Parse an attitude packet's user data (ground side).
    #[must_use]
    pub fn parse(data: &[u8]) -> Option<AttitudeTm> {
        if data.len() != ATTITUDE_LEN {
            return None;
        }
        let mut g = Get { buf: data, at: 0 };
        let t_us = u64::from_be_bytes(g.take());
        let q = g.f32s();
        let rate_rad_s = g.f32s();
        let bias_rad_s = g.f32s();
        let sigma = g.f32s();
        let rate_sigma_rad_s = g.f32s();
        let bdot_t_s = g.f32s();
        let [mode, flags] = g.take();
        Some(AttitudeTm {
            t_us,
            q,
            rate_rad_s,
            bias_rad_s,
            sigma,
            rate_sigma_rad_s,
            bdot_t_s,
            mode: Mode::from_code(mode)?,
            flags,
        })
    }
}

/// Per-sensor counters of the sensors packet (APID 0x101).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct SensorCounts {
    /// Measurements fused.
    pub fused: u32,
    /// Measurements gated.
    pub gated: u32,
    /// Measurements refused as invalid.
    pub invalid: u32,
    /// Last NIS / gate.
    pub last_test_ratio: f32,
}

/// The sensors packet's payload from the filter's health: star tracker, then vector
/// slots 0–3.
#[must_use]
pub fn sensors_payload(h: &ekf_core::Health) -> [u8; 80] {
    let mut out = [0u8; 80];
    let mut p = Put {
        buf: &mut out,
        at: 0,
    };
    for s in core::iter::once(&h.star).chain(h.vector.iter()) {
        p.bytes(&s.fused.to_be_bytes());
        p.bytes(&s.gated.to_be_bytes());
        p.bytes(&s.invalid.to_be_bytes());
        p.bytes(&s.last_test_ratio.to_be_bytes());
    }
    out
}

/// Parse a sensors packet's user data (ground side).
#[must_use]
pub fn parse_sensors(data: &[u8]) -> Option<[SensorCounts; 5]> {
    if data.len() != 80 {
        return None;
    }
    let mut g = Get { buf: data, at: 0 };
    let mut out = [SensorCounts::default(); 5];
    for s in &mut out {
        s.fused = u32::from_be_bytes(g.take());
        s.gated = u32::from_be_bytes(g.take());
        s.invalid = u32::from_be_bytes(g.take());
        s.last_test_ratio = g.f32();
    }
    Some(out)
}

/// The health packet's payload (APID 0x102).
#[must_use]
pub fn health_payload(h: &ekf_core::Health, mode_transitions: u16, last_tick: u32) -> [u8; 23] {
    let mut out = [0u8; 23];
    let mut p = Put {
        buf: &mut out,
        at: 0,
    };
    for v in [h.propagations, h.resets, h.refused_samples, h.recoveries] {
        p.bytes(&v.to_be_bytes());
    }
    let cause = match h.last_recovery {
        None => 0,
        Some(ekf_core::RecoveryCause::NonFinite) => 1,
        Some(ekf_core::RecoveryCause::NotPositiveDefinite) => 2,
        Some(ekf_core::RecoveryCause::Divergence(_)) => 3,
        Some(ekf_core::RecoveryCause::TimeGap) => 4,
    };
    p.bytes(&[cause]);
    p.bytes(&mode_transitions.to_be_bytes());
    p.bytes(&last_tick.to_be_bytes());
    out
}

#[cfg(feature = "fast-crc")]
type CrcTable = crc::Table<16>;
#[cfg(not(feature = "fast-crc"))]
type CrcTable = crc::Table<1>;

/// CRC-16/CCITT-FALSE (poly 0x1021, init 0xFFFF, no reflection, no final XOR: the
/// CCSDS packet error control), one table in flash: 512 bytes, or the 8 KiB
/// slice-by-16 table with the `fast-crc` feature (the simulator's).
static CRC16: crc::Crc<u16, CrcTable> = crc::Crc::<u16, CrcTable>::new(&crc::CRC_16_IBM_3740);

/// CRC-16/CCITT-FALSE of `data`: the packet error control of every space packet, and
/// the frame check of the processor-in-the-loop link (`pil-protocol`).
pub fn crc16(data: &[u8]) -> u16 {
    CRC16.checksum(data)
}

/// The packet's header and data field, once its length and CRC are checked.
fn read_packet(packet: &[u8]) -> Result<CcsdsPacketReader<'_>, Reject> {
    let reader = CcsdsPacketReader::new(packet, Some(ChecksumType::WithCrc16ButIgnored))
        .map_err(|_| Reject::Truncated)?;
    let n = reader.packet_len();
    // The CRC over the whole packet, its own field included, is zero when intact.
    if n < 8 || crc16(&packet[..n]) != 0 {
        return Err(Reject::Crc);
    }
    // A frame carries one packet and nothing after it.
    if n != packet.len() {
        return Err(Reject::Framing);
    }
    Ok(reader)
}

/// Write `payload` as one space packet of type `ty` and APID `apid` with sequence count
/// `seq` (modulo 2¹⁴) and its CRC, SLIP-framed into `out`; returns the frame length.
/// `None` when `apid` exceeds 11 bits, the payload is empty or too long, or `out` is
/// too small.
pub fn frame_packet(
    ty: PacketType,
    apid: u16,
    seq: u16,
    payload: &[u8],
    out: &mut [u8],
) -> Option<usize> {
    let mut packet = [0u8; MAX_PACKET];
    let n = build_packet(ty, apid, seq, payload, &mut packet)?;
    slip_encode(&packet[..n], out)
}

/// The space packet of [`frame_packet`], unframed, into `packet`: its length.
pub fn build_packet(
    ty: PacketType,
    apid: u16,
    seq: u16,
    payload: &[u8],
    packet: &mut [u8; MAX_PACKET],
) -> Option<usize> {
    // At least one payload octet: the CCSDS data field is never empty here.
    if apid > 0x7FF || payload.is_empty() || payload.len() + 8 > MAX_PACKET {
        return None;
    }
    let header = SpHeader::new_for_unseg_tm(u11::new(apid), u14::new(seq & 0x3FFF), 0);
    // The creator reserves the packet error control field; it is filled here from the
    // one CRC table (see `crc16`).
    let creator =
        CcsdsPacketCreator::new(header, ty, payload, Some(ChecksumType::WithCrc16ButIgnored))
            .ok()?;
    let n = creator.write_to_slice(packet).ok()?;
    set_crc(&mut packet[..n]);
    Some(n)
}

/// Fill a packet's last two octets with the CRC of the rest.
pub fn set_crc(packet: &mut [u8]) {
    if let Some(n) = packet.len().checked_sub(2) {
        let crc = crc16(&packet[..n]);
        packet[n..].copy_from_slice(&crc.to_be_bytes());
    }
}

/// Attitude telemetry as a SLIP frame.
pub fn frame_attitude(tm: &AttitudeTm, seq: u16, out: &mut [u8]) -> Option<usize> {
    let mut p = [0u8; ATTITUDE_LEN];
    tm.payload(&mut p);
    frame_packet(PacketType::Tm, APID_ATTITUDE, seq, &p, out)
}

/// A command verdict as a SLIP frame.
pub fn frame_verdict(r: &Received, seq: u16, out: &mut [u8]) -> Option<usize> {
    let mut p = [0u8; 5];
    p[0..2].copy_from_slice(&r.apid.to_be_bytes());
    p[2..4].copy_from_slice(&r.seq.to_be_bytes());
    p[4] = match &r.command {
        Ok(_) => 0,
        Err(e) => e.code(),
    };
    frame_packet(PacketType::Tm, APID_VERDICT, seq, &p, out)
}

/// The longest command payload, bytes (a TLE's two lines).
pub const MAX_COMMAND: usize = 2 * crate::refs::tle::LINE_LEN;

/// A command in the clear, without the security layer, as a SLIP frame (the ground's
/// check of a command's syntax, and the tests of the parser). The spacecraft takes
/// only authenticated packets ([`crate::sdls::params::Signer::seal`]).
pub fn frame_command(cmd: &Command, seq: u16, out: &mut [u8]) -> Option<usize> {
    let (apid, p, len) = command_payload(cmd);
    frame_packet(PacketType::Tc, apid, seq, &p[..len], out)
}

/// A command's APID and payload (its first `len` bytes).
#[must_use]
pub fn command_payload(cmd: &Command) -> (u16, [u8; MAX_COMMAND], usize) {
    let mut p = [0u8; MAX_COMMAND];
    let (apid, len) = match cmd {
        Command::SetTime { gps_s, leap_s } => {
            p[..8].copy_from_slice(&gps_s.to_be_bytes());
            p[8] = *leap_s;
            (APID_SET_TIME, 9)
        }
        Command::StateVector {
            epoch_gps_s,
            r_m,
            v_m_s,
        } => {
            let mut w = Put { buf: &mut p, at: 0 };
            w.bytes(&epoch_gps_s.to_be_bytes());
            for x in r_m.iter().chain(v_m_s.iter()) {
                w.bytes(&x.to_be_bytes());
            }
            (APID_STATE_VECTOR, 56)
        }
        Command::ResetFilter => {
            p[0] = RESET_KEY;
            (APID_RESET_FILTER, 1)
        }
        Command::SetMode(m) => {
            p[0] = *m as u8;
            (APID_SET_MODE, 1)
        }
        Command::GateProbability(g) => {
            p[..4].copy_from_slice(&g.to_be_bytes());
            (APID_GATE, 4)
        }
        Command::MagCalibration { matrix, bias_t } => {
            let mut w = Put { buf: &mut p, at: 0 };
            for row in matrix {
                w.f32s(row);
            }
            w.f32s(bias_t);
            (APID_MAG_CAL, 48)
        }
        Command::VectorMounting { slot, dcm } => {
            let mut w = Put { buf: &mut p, at: 0 };
            w.bytes(&[*slot]);
            for row in dcm {
                w.f32s(row);
            }
            (APID_MOUNTING, 37)
        }
        Command::GyroCalibration { terms } => {
            let mut w = Put { buf: &mut p, at: 0 };
            w.f32s(terms);
            (APID_GYRO_CAL, 36)
        }
        Command::TrackerMounting { dcm } => {
            let mut w = Put { buf: &mut p, at: 0 };
            for row in dcm {
                w.f32s(row);
            }
            (APID_TRACKER_MOUNTING, 36)
        }
        Command::Key(k) => key_payload(k, &mut p),
        Command::Tle { lines } => {
            let n = crate::refs::tle::LINE_LEN;
            p[..n].copy_from_slice(&lines[0]);
            p[n..2 * n].copy_from_slice(&lines[1]);
            (APID_TLE, 2 * n)
        }
    };
    (apid, p, len)
}

fn key_payload(k: &KeyCommand, p: &mut [u8; MAX_COMMAND]) -> (u16, usize) {
    match k {
        KeyCommand::Load { id, wrapped } => {
            p[0] = *id;
            p[1..1 + wrapped.len()].copy_from_slice(wrapped);
            (APID_KEY_LOAD, 1 + wrapped.len())
        }
        KeyCommand::Activate(id) => {
            p[0] = *id;
            (APID_KEY_ACTIVATE, 1)
        }
        KeyCommand::Retire(id) => {
            p[0] = *id;
            (APID_KEY_RETIRE, 1)
        }
        KeyCommand::Destroy(id) => {
            p[0] = *id;
            (APID_KEY_DESTROY, 1)
        }
        KeyCommand::BindOperational(id) => {
            p[0] = *id;
            (APID_KEY_BIND, 1)
        }
    }
}

/// SLIP-encode `packet` into `out` (the NSP bus's encoder: the same RFC 1055 framing).
pub fn slip_encode(packet: &[u8], out: &mut [u8]) -> Option<usize> {
    let mut e = slip::Encoder::new(out).ok()?;
    e.bytes(packet).ok()?;
    e.finish().ok()
}

/// Check a telecommand space packet in the clear (CRC included, no security layer)
/// and parse its command: the ground's syntax check, and the parser's tests. The
/// spacecraft's own path is [`crate::sdls::Security::receive`].
#[must_use]
pub fn parse_command(packet: &[u8]) -> Received {
    let (apid, seq) = packet_ids(packet);
    let command = telecommand_data(packet).and_then(|data| parse_payload(apid, data));
    Received { apid, seq, command }
}

/// The APID and sequence count of a packet (0, 0 when shorter than them).
#[must_use]
pub fn packet_ids(packet: &[u8]) -> (u16, u16) {
    if packet.len() >= 4 {
        (
            u16::from_be_bytes([packet[0], packet[1]]) & 0x7FF,
            u16::from_be_bytes([packet[2], packet[3]]) & 0x3FFF,
        )
    } else {
        (0, 0)
    }
}

/// A telecommand packet's data field (the CRC excluded), once the length, the CRC and
/// the packet type are checked.
pub fn telecommand_data(packet: &[u8]) -> Result<&[u8], Reject> {
    // The reader checks lengths first (and its header parse cannot fail past that).
    if packet.len() < 8 {
        return Err(Reject::Truncated);
    }
    let reader = read_packet(packet)?;
    if reader.packet_type() != PacketType::Tc {
        return Err(Reject::NotTelecommand);
    }
    let n = reader.user_data().len();
    // The same bytes, borrowed from the packet rather than the reader.
    Ok(&packet[6..6 + n])
}

/// A command's payload checked completely (length, finiteness, range) and parsed.
pub fn parse_payload(apid: u16, data: &[u8]) -> Result<Command, Reject> {
    let need = |n: u8| {
        if data.len() == usize::from(n) {
            Ok(())
        } else {
            Err(Reject::WrongLength {
                expected: n,
                got: data.len() as u16,
            })
        }
    };
    let mut g = Get { buf: data, at: 0 };
    match apid {
        APID_SET_TIME => {
            need(9)?;
            let gps_s = g.f64();
            let [leap_s] = g.take();
            if !gps_s.is_finite() {
                return Err(Reject::NonFinite);
            }
            if !(0.0..=1.1e12).contains(&gps_s) || leap_s > 60 {
                return Err(Reject::OutOfRange);
            }
            Ok(Command::SetTime { gps_s, leap_s })
        }
        APID_STATE_VECTOR => {
            need(56)?;
            let epoch_gps_s = g.f64();
            let r_m: [f64; 3] = g.f64s();
            let v_m_s: [f64; 3] = g.f64s();
            if !(epoch_gps_s.is_finite() && r_m.iter().chain(v_m_s.iter()).all(|c| c.is_finite())) {
                return Err(Reject::NonFinite);
            }
            let rn = libm::sqrt(r_m.iter().map(|c| c * c).sum());
            let vn = libm::sqrt(v_m_s.iter().map(|c| c * c).sum());
            if !(6.3e6..=5e7).contains(&rn) || vn >= 12e3 || !(0.0..=1.1e12).contains(&epoch_gps_s)
            {
                return Err(Reject::OutOfRange);
            }
            Ok(Command::StateVector {
                epoch_gps_s,
                r_m,
                v_m_s,
            })
        }
        APID_RESET_FILTER => {
            need(1)?;
            let [k] = g.take();
            if k == RESET_KEY {
                Ok(Command::ResetFilter)
            } else {
                Err(Reject::OutOfRange)
            }
        }
        APID_SET_MODE => {
            need(1)?;
            let [m] = g.take();
            Mode::from_code(m)
                .filter(|m| *m != Mode::GyroLess)
                .map(Command::SetMode)
                .ok_or(Reject::OutOfRange)
        }
        APID_GATE => {
            need(4)?;
            let p = g.f32();
            if !p.is_finite() {
                return Err(Reject::NonFinite);
            }
            if !(p > 0.0 && p <= 1.0) {
                return Err(Reject::OutOfRange);
            }
            Ok(Command::GateProbability(p))
        }
        APID_MAG_CAL => {
            need(48)?;
            let matrix = [g.f32s::<3>(), g.f32s::<3>(), g.f32s::<3>()];
            let bias_t = g.f32s::<3>();
            if !matrix
                .iter()
                .flatten()
                .chain(bias_t.iter())
                .all(|x| x.is_finite())
            {
                return Err(Reject::NonFinite);
            }
            let det = det3(&matrix);
            if matrix.iter().flatten().any(|x| x.abs() > 2.0)
                || !(0.5..=2.0).contains(&det)
                || bias_t.iter().any(|b| b.abs() > 1e-3)
            {
                return Err(Reject::OutOfRange);
            }
            Ok(Command::MagCalibration { matrix, bias_t })
        }
        APID_MOUNTING => {
            need(37)?;
            let [slot] = g.take();
            let dcm = [g.f32s::<3>(), g.f32s::<3>(), g.f32s::<3>()];
            if !dcm.iter().flatten().all(|x| x.is_finite()) {
                return Err(Reject::NonFinite);
            }
            if slot > 3 || !is_rotation(&dcm) {
                return Err(Reject::OutOfRange);
            }
            Ok(Command::VectorMounting { slot, dcm })
        }
        APID_GYRO_CAL => {
            need(36)?;
            let terms = g.f32s::<9>();
            if !terms.iter().all(|x| x.is_finite()) {
                return Err(Reject::NonFinite);
            }
            // The filter's own limits (ekf_core::Mekf::set_gyro_calibration).
            if !ekf_core::gyro_correction_in_range(&terms) {
                return Err(Reject::OutOfRange);
            }
            Ok(Command::GyroCalibration { terms })
        }
        APID_TRACKER_MOUNTING => {
            need(36)?;
            let dcm = [g.f32s::<3>(), g.f32s::<3>(), g.f32s::<3>()];
            if !dcm.iter().flatten().all(|x| x.is_finite()) {
                return Err(Reject::NonFinite);
            }
            if !is_rotation(&dcm) {
                return Err(Reject::OutOfRange);
            }
            Ok(Command::TrackerMounting { dcm })
        }
        APID_KEY_LOAD..=APID_KEY_BIND => parse_key_command(apid, data),
        APID_TLE => parse_tle(data),
        other => Err(Reject::UnknownApid(other)),
    }
}

fn parse_tle(data: &[u8]) -> Result<Command, Reject> {
    let n = crate::refs::tle::LINE_LEN;
    if data.len() != 2 * n {
        return Err(Reject::WrongLength {
            expected: (2 * n) as u8,
            got: data.len() as u16,
        });
    }
    // The epoch's GPS time is not needed to judge the lines: any leap seconds do.
    crate::refs::tle::Tle::new(&data[..n], &data[n..], 0.0).map_err(|_| Reject::OutOfRange)?;
    let mut lines = [[0u8; crate::refs::tle::LINE_LEN]; 2];
    lines[0].copy_from_slice(&data[..n]);
    lines[1].copy_from_slice(&data[n..]);
    Ok(Command::Tle { lines })
}

fn parse_key_command(apid: u16, data: &[u8]) -> Result<Command, Reject> {
    let want = if apid == APID_KEY_LOAD {
        1 + crate::sdls::params::WRAPPED_KEY_LEN
    } else {
        1
    };
    if data.len() != want {
        return Err(Reject::WrongLength {
            expected: want as u8,
            got: data.len() as u16,
        });
    }
    let id = data[0];
    if id == 0 || usize::from(id) > crate::sdls::params::SESSION_KEYS {
        return Err(Reject::OutOfRange);
    }
    let k = match apid {
        APID_KEY_LOAD => {
            let mut wrapped = [0u8; crate::sdls::params::WRAPPED_KEY_LEN];
            wrapped.copy_from_slice(&data[1..]);
            KeyCommand::Load { id, wrapped }
        }
        APID_KEY_ACTIVATE => KeyCommand::Activate(id),
        APID_KEY_RETIRE => KeyCommand::Retire(id),
        APID_KEY_DESTROY => KeyCommand::Destroy(id),
        _ => KeyCommand::BindOperational(id),
    };
    Ok(Command::Key(k))
}

/// The status packet (APID 0x103).
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct Status {
    /// Mode.
    pub mode: Mode,
    /// Mode changes since boot.
    pub mode_transitions: u16,
    /// On-board GPS time is set (by GPS or command).
    pub time_known: bool,
    /// Where the orbit comes from.
    pub orbit_source: OrbitSource,
    /// GPS time of the fix or uplink the orbit was propagated from, s.
    pub orbit_epoch_gps_s: f64,
    /// The application's counters.
    pub counters: Counters,
    /// What the board reported at boot.
    pub board: BoardInfo,
    /// The command-security layer.
    pub security: SecurityTm,
}

/// The status packet's security fields.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct SecurityTm {
    /// Refusals by cause, and store faults.
    pub counters: crate::sdls::params::SecurityCounters,
    /// Bit 0: no valid security record at boot (factory keys and windows); bit 1: a
    /// stored session key failed its unwrapping at boot; bit 2: no sealed keys (every
    /// command refused).
    pub flags: u8,
    /// The session key the operational association uses (0: none).
    pub operational_key: u8,
    /// Highest sequence number accepted, or reserved before the last reset:
    /// operational, recovery. The ground's next command on an association needs a
    /// higher one.
    pub last_sn: [u32; crate::sdls::params::ASSOCIATIONS],
}

const SECURITY_COUNTERS: usize = 7;
const SECURITY_LEN: usize = SECURITY_COUNTERS * 4 + 2 + crate::sdls::params::ASSOCIATIONS * 4;
const STATUS_LEN: usize = 1 + 2 + 1 + 1 + 8 + COUNTERS * 4 + 1 + 3 * 4 + 3 + 4 + SECURITY_LEN;

impl SecurityTm {
    fn counter_list(&self) -> [u32; SECURITY_COUNTERS] {
        let c = &self.counters;
        [
            c.bad_mac,
            c.replay,
            c.unknown_sa,
            c.key_inactive,
            c.bad_header,
            c.key_unwrap,
            c.store_faults,
        ]
    }

    fn put(&self, p: &mut Put<'_>) {
        for c in self.counter_list() {
            p.bytes(&c.to_be_bytes());
        }
        p.bytes(&[self.flags, self.operational_key]);
        for sn in self.last_sn {
            p.bytes(&sn.to_be_bytes());
        }
    }

    fn get(g: &mut Get<'_>) -> SecurityTm {
        let mut c = [0u32; SECURITY_COUNTERS];
        for x in &mut c {
            *x = u32::from_be_bytes(g.take());
        }
        let [flags, operational_key] = g.take();
        let mut last_sn = [0u32; crate::sdls::params::ASSOCIATIONS];
        for x in &mut last_sn {
            *x = u32::from_be_bytes(g.take());
        }
        SecurityTm {
            counters: crate::sdls::params::SecurityCounters {
                bad_mac: c[0],
                replay: c[1],
                unknown_sa: c[2],
                key_inactive: c[3],
                bad_header: c[4],
                key_unwrap: c[5],
                store_faults: c[6],
            },
            flags,
            operational_key,
            last_sn,
        }
    }
}

/// Counters in the status packet.
const COUNTERS: usize = 22;

impl Status {
    fn counter_list(c: &Counters) -> [u32; COUNTERS] {
        [
            c.imu_faults,
            c.sun_faults,
            c.sun_invalid,
            c.star_faults,
            c.star_invalid,
            c.ref_unavailable,
            c.gps_fixes,
            c.gps_errors,
            c.commands_accepted,
            c.commands_rejected,
            c.inits,
            c.tm_dropped,
            c.star_reinits,
            c.mag_invalid,
            c.imu_stale,
            c.imu_refused,
            c.gps_bytes,
            c.gps_config_attempts,
            c.imu_missing,
            c.false_sun.field_angle,
            c.false_sun.pair,
            c.false_sun.residual,
        ]
    }

    /// The packet's user data.
    #[must_use]
    pub fn payload(&self) -> [u8; STATUS_LEN] {
        let mut out = [0u8; STATUS_LEN];
        let mut p = Put {
            buf: &mut out,
            at: 0,
        };
        let src = match self.orbit_source {
            OrbitSource::None => 0,
            OrbitSource::Gps => 1,
            OrbitSource::Uplink => 2,
            OrbitSource::Tle => 3,
        };
        p.bytes(&[self.mode as u8]);
        p.bytes(&self.mode_transitions.to_be_bytes());
        p.bytes(&[u8::from(self.time_known), src]);
        p.bytes(&self.orbit_epoch_gps_s.to_be_bytes());
        for c in Self::counter_list(&self.counters) {
            p.bytes(&c.to_be_bytes());
        }
        let b = &self.board;
        p.bytes(&[b.reset_cause]);
        for v in [b.boots, b.panic_line, b.panic_file] {
            p.bytes(&v.to_be_bytes());
        }
        p.bytes(&[b.clock_source, b.bor_level, b.flags]);
        p.bytes(&b.worst_tick_us.to_be_bytes());
        self.security.put(&mut p);
        out
    }

    /// Parse a status packet's user data (ground side).
    #[must_use]
    pub fn parse(data: &[u8]) -> Option<Status> {
        if data.len() != STATUS_LEN {
            return None;
        }
        let mut g = Get { buf: data, at: 0 };
        let [mode] = g.take();
        let mode_transitions = u16::from_be_bytes(g.take());
        let [time_known, src] = g.take();
        let orbit_epoch_gps_s = g.f64();
        let mut c = [0u32; COUNTERS];
        for x in &mut c {
            *x = u32::from_be_bytes(g.take());
        }
        let [reset_cause] = g.take();
        let mut b = [0u32; 3];
        for x in &mut b {
            *x = u32::from_be_bytes(g.take());
        }
        let [clock_source, bor_level, flags] = g.take();
        let worst_tick_us = u32::from_be_bytes(g.take());
        let security = SecurityTm::get(&mut g);
        Some(Status {
            security,
            board: BoardInfo {
                reset_cause,
                boots: b[0],
                panic_line: b[1],
                panic_file: b[2],
                clock_source,
                bor_level,
                flags,
                worst_tick_us,
            },
            mode: Mode::from_code(mode)?,
            mode_transitions,
            time_known: match time_known {
                0 => false,
                1 => true,
                _ => return None,
            },
            orbit_source: match src {
                0 => OrbitSource::None,
                1 => OrbitSource::Gps,
                2 => OrbitSource::Uplink,
                3 => OrbitSource::Tle,
                _ => return None,
            },
            orbit_epoch_gps_s,
            counters: Counters {
                imu_faults: c[0],
                sun_faults: c[1],
                sun_invalid: c[2],
                star_faults: c[3],
                star_invalid: c[4],
                ref_unavailable: c[5],
                gps_fixes: c[6],
                gps_errors: c[7],
                commands_accepted: c[8],
                commands_rejected: c[9],
                inits: c[10],
                tm_dropped: c[11],
                star_reinits: c[12],
                mag_invalid: c[13],
                imu_stale: c[14],
                imu_refused: c[15],
                gps_bytes: c[16],
                gps_config_attempts: c[17],
                imu_missing: c[18],
                false_sun: crate::gyroless::FalseSun {
                    field_angle: c[19],
                    pair: c[20],
                    residual: c[21],
                },
            },
        })
    }
}

/// The health packet (APID 0x102) as the ground reads it.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct HealthTm {
    /// Propagations.
    pub propagations: u32,
    /// Measurement resets (updates applied).
    pub resets: u32,
    /// Gyro samples refused.
    pub refused_samples: u32,
    /// Recoveries.
    pub recoveries: u32,
    /// Last recovery cause code (0 none, 1 non-finite, 2 not positive definite, 3
    /// divergence, 4 time gap).
    pub last_recovery: u8,
    /// Mode transitions.
    pub mode_transitions: u16,
    /// Cycles or instructions of the last tick, 0 when not measured.
    pub last_tick: u32,
}

impl HealthTm {
    /// Parse a health packet's user data.
    #[must_use]
    pub fn parse(data: &[u8]) -> Option<HealthTm> {
        if data.len() != 23 {
            return None;
        }
        let mut g = Get { buf: data, at: 0 };
        let mut c = [0u32; 4];
        for x in &mut c {
            *x = u32::from_be_bytes(g.take());
        }
        let [last_recovery] = g.take();
        Some(HealthTm {
            propagations: c[0],
            resets: c[1],
            refused_samples: c[2],
            recoveries: c[3],
            last_recovery,
            mode_transitions: u16::from_be_bytes(g.take()),
            last_tick: u32::from_be_bytes(g.take()),
        })
    }
}

/// A telemetry packet as the ground decodes it.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum Telemetry {
    /// APID 0x100.
    Attitude(AttitudeTm),
    /// APID 0x101: star tracker, then vector slots 0–3.
    Sensors([SensorCounts; 5]),
    /// APID 0x102.
    Health(HealthTm),
    /// APID 0x103.
    Status(Status),
    /// APID 0x1F0: the command's APID and sequence count, and the verdict code.
    Verdict {
        /// Command APID.
        apid: u16,
        /// Command sequence count.
        seq: u16,
        /// 0 accepted, else the [`Reject`] code.
        code: u8,
    },
}

/// Check a telemetry space packet (CRC included) and decode it (ground side); the
/// sequence count comes with it.
pub fn parse_telemetry(packet: &[u8]) -> Result<(u16, Telemetry), Reject> {
    if packet.len() < 8 {
        return Err(Reject::Truncated);
    }
    let reader = read_packet(packet)?;
    if reader.packet_type() != PacketType::Tm {
        return Err(Reject::NotTelecommand);
    }
    let apid = u16::from_be_bytes([packet[0], packet[1]]) & 0x7FF;
    let seq = u16::from_be_bytes([packet[2], packet[3]]) & 0x3FFF;
    let data = reader.user_data();
    let bad = Reject::WrongLength {
        expected: 0,
        got: data.len() as u16,
    };
    let tm = match apid {
        APID_ATTITUDE => Telemetry::Attitude(AttitudeTm::parse(data).ok_or(bad)?),
        APID_SENSORS => Telemetry::Sensors(parse_sensors(data).ok_or(bad)?),
        APID_HEALTH => Telemetry::Health(HealthTm::parse(data).ok_or(bad)?),
        APID_APP => Telemetry::Status(Status::parse(data).ok_or(bad)?),
        APID_VERDICT if data.len() == 5 => Telemetry::Verdict {
            apid: u16::from_be_bytes([data[0], data[1]]),
            seq: u16::from_be_bytes([data[2], data[3]]),
            code: data[4],
        },
        APID_VERDICT => return Err(bad),
        other => return Err(Reject::UnknownApid(other)),
    };
    Ok((seq, tm))
}

fn det3(m: &[[f32; 3]; 3]) -> f32 {
    m[0][0] * (m[1][1] * m[2][2] - m[1][2] * m[2][1])
        - m[0][1] * (m[1][0] * m[2][2] - m[1][2] * m[2][0])
        + m[0][2] * (m[1][0] * m[2][1] - m[1][1] * m[2][0])
}

/// Orthonormal rows to 1e-4 and determinant +1.
fn is_rotation(m: &[[f32; 3]; 3]) -> bool {
    for i in 0..3 {
        for j in 0..3 {
            let d: f32 = (0..3).map(|k| m[i][k] * m[j][k]).sum();
            let want = if i == j { 1.0 } else { 0.0 };
            if (d - want).abs() > 1e-4 {
                return false;
            }
        }
    }
    det3(m) > 0.0
}

/// A SLIP deframer with a bounded buffer: feed the link's bytes, get each complete
/// packet (still to be checked by [`parse_command`] or the ground's parser).
#[derive(Clone, Debug)]
pub struct Deframer {
    buf: [u8; MAX_PACKET],
    len: usize,
    escape: bool,
    bad: bool,
}

impl Default for Deframer {
    fn default() -> Self {
        Deframer::new()
    }
}

impl Deframer {
    /// An empty deframer.
    #[must_use]
    pub fn new() -> Deframer {
        Deframer {
            buf: [0; MAX_PACKET],
            len: 0,
            escape: false,
            bad: false,
        }
    }

    /// Take bytes from the front of `input` up to the end of the next complete frame
    /// (consumed from `input`), and return its packet as [`Deframer::push`] would;
    /// `None` once `input` is used up without completing one. The same as pushing the
    /// bytes one at a time, with a fast path for the plain bytes inside a frame.
    pub fn feed(&mut self, input: &mut &[u8]) -> Option<Result<&[u8], Reject>> {
        let mut done = None;
        while !input.is_empty() {
            if !self.escape && !self.bad {
                // Copy the run of plain bytes up to the next delimiter or escape.
                let rest = *input;
                let run = rest
                    .iter()
                    .position(|&b| b == FEND || b == FESC)
                    .unwrap_or(rest.len());
                let take = run.min(MAX_PACKET - self.len);
                self.buf[self.len..self.len + take].copy_from_slice(&rest[..take]);
                self.len += take;
                *input = &rest[take..];
                if take < run {
                    // Over-long: the frame is refused at its delimiter.
                    self.bad = true;
                }
            }
            let Some((&b, rest)) = input.split_first() else {
                break;
            };
            *input = rest;
            match self.push(b) {
                None => {}
                Some(Ok(p)) => {
                    done = Some(Ok(p.len()));
                    break;
                }
                Some(Err(e)) => {
                    done = Some(Err(e));
                    break;
                }
            }
        }
        // `push` cleared the length at the delimiter; the packet bytes are still in
        // the buffer.
        done.map(|r| r.map(|n| &self.buf[..n]))
    }

    /// Take one byte; a completed frame's packet comes back at its closing `C0`
    /// (`Err(Reject::Framing)` for a bad escape or an over-long frame). Empty frames
    /// (back-to-back delimiters) are skipped.
    pub fn push(&mut self, b: u8) -> Option<Result<&[u8], Reject>> {
        if b == FEND {
            let (len, bad) = (self.len, self.bad || self.escape);
            self.len = 0;
            self.escape = false;
            self.bad = false;
            return match (len, bad) {
                (_, true) => Some(Err(Reject::Framing)),
                (0, false) => None,
                (n, false) => Some(Ok(&self.buf[..n])),
            };
        }
        if self.bad {
            return None;
        }
        let v = if self.escape {
            self.escape = false;
            match b {
                TFEND => FEND,
                TFESC => FESC,
                _ => {
                    self.bad = true;
                    return None;
                }
            }
        } else if b == FESC {
            self.escape = true;
            return None;
        } else {
            b
        };
        if self.len == MAX_PACKET {
            self.bad = true;
            return None;
        }
        self.buf[self.len] = v;
        self.len += 1;
        None
    }
}
