//! The ground station: decodes the spacecraft's telemetry frames (SLIP, CCSDS, CRC)
//! into what the run files and metrics use, and frames the commands it sends up. It
//! knows only what came down the link.

use flight::link::{
    self, AttitudeTm, Command, Deframer, HealthTm, SensorCounts, Status, Telemetry,
};

/// What the ground has received.
#[derive(Debug, Default, Clone)]
pub struct Ground {
    deframer: Deframer,
    /// The newest attitude packet.
    pub attitude: Option<AttitudeTm>,
    /// The attitude packet before it (the estimate a new measurement is compared with).
    pub previous_attitude: Option<AttitudeTm>,
    /// The newest status packet.
    pub status: Option<Status>,
    /// The newest sensors packet: star tracker, then vector slots 0–3.
    pub sensors: Option<[SensorCounts; 5]>,
    /// The newest health packet.
    pub health: Option<HealthTm>,
    /// Verdicts: (command APID, command sequence count, code).
    pub verdicts: Vec<(u16, u16, u8)>,
    /// Frames decoded.
    pub frames: u64,
    /// Frames refused (framing, CRC, length, unknown APID).
    pub errors: u64,
    /// Attitude packets received.
    pub attitude_packets: u64,
    /// Status packets received.
    pub status_packets: u64,
    /// Packets missing from the sequence counts (each APID counts its own).
    pub lost: u64,
    last_seq: [Option<u16>; 5],
    seq: u16,
}

impl Ground {
    /// A ground station that has heard nothing.
    pub fn new() -> Ground {
        Ground::default()
    }

    /// Take bytes from the downlink.
    pub fn receive(&mut self, bytes: &[u8]) {
        let mut input = bytes;
        while !input.is_empty() {
            let decoded = match self.deframer.feed(&mut input) {
                None => continue,
                Some(Ok(packet)) => link::parse_telemetry(packet),
                Some(Err(e)) => Err(e),
            };
            match decoded {
                Ok((seq, tm)) => {
                    self.frames += 1;
                    let kind = match tm {
                        Telemetry::Attitude(_) => 0,
                        Telemetry::Sensors(_) => 1,
                        Telemetry::Health(_) => 2,
                        Telemetry::Status(_) => 3,
                        Telemetry::Verdict { .. } => 4,
                    };
                    if let Some(prev) = self.last_seq[kind] {
                        self.lost += u64::from(seq.wrapping_sub(prev).wrapping_sub(1) & 0x3FFF);
                    }
                    self.last_seq[kind] = Some(seq);
                    match tm {
                        Telemetry::Attitude(a) => {
                            self.previous_attitude = self.attitude.replace(a);
                            self.attitude_packets += 1;
                        }
                        Telemetry::Status(s) => {
                            self.status = Some(s);
                            self.status_packets += 1;
                        }
                        Telemetry::Sensors(s) => self.sensors = Some(s),
                        Telemetry::Health(h) => self.health = Some(h),
                        Telemetry::Verdict { apid, seq, code } => {
                            self.verdicts.push((apid, seq, code));
                        }
                    }
                }
                Err(_) => self.errors += 1,
            }
        }
    }

    /// A command, framed for the uplink, with the next sequence count.
    pub fn command(&mut self, cmd: &Command) -> Vec<u8> {
        let mut buf = [0u8; link::MAX_FRAME];
        self.seq = self.seq.wrapping_add(1) & 0x3FFF;
        match link::frame_command(cmd, self.seq, &mut buf) {
            Some(n) => buf[..n].to_vec(),
            None => Vec::new(),
        }
    }
}

/// Why a command cannot go up as it is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FrameCheck {
    /// It does not fit one frame.
    TooLong,
    /// The flight software's own deframer and parser refuse it, with this reason.
    Refused(link::Reject),
}

/// `cmd` framed with sequence count `seq`, and put through the flight software's own
/// deframer and command parser before it is handed out: the frame, or why the
/// spacecraft would not take it.
pub fn checked_frame(cmd: &Command, seq: u16) -> Result<Vec<u8>, FrameCheck> {
    let mut frame = [0u8; link::MAX_FRAME];
    let n = link::frame_command(cmd, seq, &mut frame).ok_or(FrameCheck::TooLong)?;
    let mut input = &frame[..n];
    let verdict = match Deframer::new().feed(&mut input) {
        Some(Ok(p)) => link::parse_command(p).command.map(|_| ()),
        Some(Err(e)) => Err(e),
        None => Err(link::Reject::Truncated),
    };
    verdict.map_err(FrameCheck::Refused)?;
    Ok(frame[..n].to_vec())
}
