//! NSP as a device sees it: SLIP frames `[dest][src][MCF][data][CRC lo][CRC hi]`,
//! CRC-16/MCRF4XX by a 256-entry table, replies with the ACK bit.

use std::collections::VecDeque;
use std::convert::Infallible;

const FEND: u8 = 0xC0;
const FESC: u8 = 0xDB;
const TFEND: u8 = 0xDC;
const TFESC: u8 = 0xDD;

/// MCF bits.
pub const MCF_POLL: u8 = 0x80;
/// ACK bit of a reply.
pub const MCF_ACK: u8 = 0x20;

/// CRC-16/MCRF4XX table: reflected CCITT polynomial 0x8408.
const CRC_TABLE: [u16; 256] = {
    let mut t = [0u16; 256];
    let mut i = 0;
    while i < 256 {
        let mut c = i as u16;
        let mut k = 0;
        while k < 8 {
            c = if c & 1 == 1 {
                (c >> 1) ^ 0x8408
            } else {
                c >> 1
            };
            k += 1;
        }
        t[i] = c;
        i += 1;
    }
    t
};

/// CRC-16/MCRF4XX (init 0xFFFF, no final XOR).
pub fn crc(data: &[u8]) -> u16 {
    data.iter().fold(0xFFFF, |c, &b| {
        (c >> 8) ^ CRC_TABLE[usize::from((c ^ u16::from(b)) as u8)]
    })
}

/// Append a SLIP-encoded frame.
pub fn push_frame(out: &mut VecDeque<u8>, dest: u8, src: u8, mcf: u8, data: &[u8]) {
    let head = [dest, src, mcf];
    let c = data.iter().fold(crc(&head), |c, &b| {
        (c >> 8) ^ CRC_TABLE[usize::from((c ^ u16::from(b)) as u8)]
    });
    out.push_back(FEND);
    for &b in head.iter().chain(data).chain(&c.to_le_bytes()) {
        match b {
            FEND => out.extend([FESC, TFEND]),
            FESC => out.extend([FESC, TFESC]),
            _ => out.push_back(b),
        }
    }
    out.push_back(FEND);
}

/// A request as the device received it.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Request {
    /// Destination (the device) address.
    pub dest: u8,
    /// Source (the host) address.
    pub src: u8,
    /// MCF.
    pub mcf: u8,
    /// Data.
    pub data: Vec<u8>,
}

/// What an NSP device does with a request for it: `Some((ack, data))` to reply.
pub trait Responder: std::fmt::Debug {
    /// The device's address.
    fn address(&self) -> u8;
    /// Whether a frame to `addr` is for this device (or one of the devices behind it).
    fn answers(&self, addr: u8) -> bool {
        addr == self.address()
    }
    /// Handle one request.
    fn respond(&mut self, req: &Request) -> Option<(bool, Vec<u8>)>;
}

/// Several NSP devices on one multi-drop bus (the board's RS-485 pair): a frame goes to
/// the device it is addressed to; the others stay silent.
#[derive(Debug, Default)]
pub struct NspBus {
    /// The devices.
    pub devices: Vec<Box<dyn Responder>>,
}

impl Responder for NspBus {
    /// The first device's address (a bus has no address of its own).
    fn address(&self) -> u8 {
        self.devices.first().map_or(0, |d| d.address())
    }

    fn answers(&self, addr: u8) -> bool {
        self.devices.iter().any(|d| d.address() == addr)
    }

    fn respond(&mut self, req: &Request) -> Option<(bool, Vec<u8>)> {
        self.devices
            .iter_mut()
            .find(|d| d.address() == req.dest)?
            .respond(req)
    }
}

/// Bus faults while active ([`crate::scenario::faults::Fault::on_nsp_bus`]): bit errors, lost,
/// duplicated, split and late replies, replies from the wrong address.
#[derive(Debug)]
pub struct BusNoise {
    /// The faults (others are ignored).
    pub faults: Vec<crate::scenario::faults::Fault>,
    /// Simulation time, s, kept by the instruments.
    pub clock: std::rc::Rc<std::cell::Cell<f64>>,
    /// The noise's own random stream.
    pub rng: rand::rngs::StdRng,
    /// Bits flipped so far.
    pub flipped: u64,
    /// Replies lost so far.
    pub dropped: u64,
    /// Bytes of late replies, delivered when the host next writes.
    pub late: Vec<u8>,
}

impl BusNoise {
    /// The largest value `of` gives among the faults active now (0 when none).
    fn active_max(&self, of: impl Fn(&crate::scenario::faults::Fault) -> Option<f64>) -> f64 {
        let t = self.clock.get();
        self.faults
            .iter()
            .filter(|f| f.active(t))
            .filter_map(of)
            .fold(0.0, f64::max)
    }

    fn ber(&self) -> f64 {
        self.active_max(|f| match f {
            crate::scenario::faults::Fault::UartBitFlips { ber, .. } => Some(*ber),
            _ => None,
        })
    }

    /// Draw whether the fault `which` picks out hits this reply.
    fn hits(&mut self, which: impl Fn(&crate::scenario::faults::Fault) -> Option<f64>) -> bool {
        let p = self.active_max(which);
        p > 0.0 && rand::Rng::gen_bool(&mut self.rng, p)
    }

    fn split(&self) -> bool {
        self.active_max(|f| {
            matches!(f, crate::scenario::faults::Fault::NspSplit { .. }).then_some(1.0)
        }) > 0.0
    }

    /// Flip each bit of `b` with the active bit-error rate.
    fn corrupt(&mut self, b: u8) -> u8 {
        let ber = self.ber();
        if ber <= 0.0 {
            return b;
        }
        let mut out = b;
        for bit in 0..8 {
            if rand::Rng::gen_bool(&mut self.rng, ber) {
                out ^= 1 << bit;
                self.flipped += 1;
            }
        }
        out
    }
}

/// A UART with one NSP device on the far end.
#[derive(Debug)]
pub struct NspUart<R> {
    /// The device.
    pub device: R,
    /// Bit errors and lost replies, if any faults are set.
    pub noise: Option<BusNoise>,
    rx: VecDeque<u8>,
    frame: Vec<u8>,
    escaped: bool,
    in_frame: bool,
    /// Frames with a bad CRC the device received (should stay 0).
    pub bad_frames: u32,
    /// Where requests no device on the bus implements are recorded.
    pub protocol: super::ProtocolLog,
}

impl<R: Responder> NspUart<R> {
    /// A UART to `device`.
    pub fn new(device: R) -> Self {
        NspUart {
            device,
            noise: None,
            rx: VecDeque::new(),
            frame: Vec::new(),
            escaped: false,
            in_frame: false,
            bad_frames: 0,
            protocol: super::ProtocolLog::default(),
        }
    }

    fn take(&mut self, b: u8) {
        match (b, self.escaped) {
            (FEND, _) => {
                if self.in_frame && !self.frame.is_empty() {
                    let mut f = std::mem::take(&mut self.frame);
                    self.handle(&f);
                    f.clear();
                    self.frame = f;
                }
                self.in_frame = true;
                self.escaped = false;
            }
            (FESC, false) => self.escaped = true,
            (TFEND, true) => {
                self.frame.push(FEND);
                self.escaped = false;
            }
            (TFESC, true) => {
                self.frame.push(FESC);
                self.escaped = false;
            }
            (_, true) => {
                // Bad escape: drop the frame.
                self.frame.clear();
                self.in_frame = false;
                self.escaped = false;
            }
            (_, false) => {
                if self.in_frame {
                    self.frame.push(b);
                }
            }
        }
    }

    /// A request for nobody, or one its device does not implement (it NACKs only
    /// those), is a protocol violation, unless bit errors are being injected (a frame
    /// corrupted into another with a good CRC is then possible, if rare).
    fn handle(&mut self, f: &[u8]) {
        if f.len() < 5 || crc(f) != 0 {
            self.bad_frames += 1;
            return;
        }
        let noisy = self.noise.as_ref().is_some_and(|n| n.ber() > 0.0);
        let strict = |uart: &Self, what: String| {
            if !noisy {
                uart.protocol.violation("NSP bus", what);
            }
        };
        if !self.device.answers(f[0]) {
            strict(self, format!("frame to 0x{:02X}: no device there", f[0]));
            return;
        }
        let req = Request {
            dest: f[0],
            src: f[1],
            mcf: f[2],
            data: f[3..f.len() - 2].to_vec(),
        };
        if req.mcf & MCF_POLL == 0 {
            strict(
                self,
                format!("frame to 0x{:02X} without the poll bit", req.dest),
            );
            return;
        }
        let Some((ack, data)) = self.device.respond(&req) else {
            return;
        };
        if !ack {
            strict(
                self,
                format!(
                    "0x{:02X} refused command 0x{:02X} with data {:02X?}",
                    req.dest,
                    req.mcf & 0x1F,
                    req.data
                ),
            );
        }
        let mcf = (req.mcf & 0x1F) | if ack { MCF_ACK } else { 0 };
        let Some(n) = self.noise.as_mut() else {
            push_frame(&mut self.rx, req.src, req.dest, mcf, &data);
            return;
        };
        use crate::scenario::faults::Fault as F;
        if n.hits(|f| match f {
            F::NspDrop { probability, .. } => Some(*probability),
            _ => None,
        }) {
            n.dropped += 1;
            return;
        }
        let src = if n.hits(|f| match f {
            F::NspWrongAddress { probability, .. } => Some(*probability),
            _ => None,
        }) {
            req.dest.wrapping_add(1)
        } else {
            req.dest
        };
        let copies = if n.hits(|f| match f {
            F::NspDuplicate { probability, .. } => Some(*probability),
            _ => None,
        }) {
            2
        } else {
            1
        };
        let late = n.hits(|f| match f {
            F::NspLate { probability, .. } => Some(*probability),
            _ => None,
        });
        let mut bytes = VecDeque::new();
        for _ in 0..copies {
            push_frame(&mut bytes, req.src, src, mcf, &data);
        }
        for b in bytes.iter_mut() {
            *b = n.corrupt(*b);
        }
        if late {
            n.late.extend(bytes);
        } else {
            self.rx.extend(bytes);
        }
    }
}

impl<R> embedded_io::ErrorType for NspUart<R> {
    type Error = Infallible;
}

impl<R: Responder> embedded_io::Write for NspUart<R> {
    fn write(&mut self, buf: &[u8]) -> Result<usize, Infallible> {
        // A late reply to the last exchange arrives now, after the driver has given up
        // on it and cleared its receiver.
        if let Some(n) = self.noise.as_mut() {
            self.rx.extend(n.late.drain(..));
        }
        for &b in buf {
            let b = match self.noise.as_mut() {
                Some(n) => n.corrupt(b),
                None => b,
            };
            self.take(b);
        }
        Ok(buf.len())
    }

    fn flush(&mut self) -> Result<(), Infallible> {
        Ok(())
    }
}

impl<R: Responder> embedded_io::Read for NspUart<R> {
    fn read(&mut self, buf: &mut [u8]) -> Result<usize, Infallible> {
        let mut n = buf.len().min(self.rx.len());
        // Split replies: each read takes part of what has arrived.
        if n > 1
            && let Some(noise) = self.noise.as_mut()
            && noise.split()
        {
            n = rand::Rng::gen_range(&mut noise.rng, 1..=n);
        }
        for (slot, b) in buf.iter_mut().zip(self.rx.drain(..n)) {
            *slot = b;
        }
        Ok(n)
    }
}

impl<R: Responder> embedded_io::ReadReady for NspUart<R> {
    fn read_ready(&mut self) -> Result<bool, Infallible> {
        Ok(!self.rx.is_empty())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn crc_catalogue_values() {
        assert_eq!(crc(b"123456789"), 0x6F91);
        assert_eq!(crc(&[0x39, 0x11, 0x80]), 0x2BC2);
    }

    /// A device that answers every poll with its own address.
    #[derive(Debug)]
    struct Echo(u8);

    impl Responder for Echo {
        fn address(&self) -> u8 {
            self.0
        }
        fn respond(&mut self, _req: &Request) -> Option<(bool, Vec<u8>)> {
            Some((true, vec![self.0]))
        }
    }

    fn replies(uart: &mut NspUart<NspBus>) -> Vec<Vec<u8>> {
        // Frames between delimiters, unescaped (the test payloads need no escapes).
        let bytes: Vec<u8> = uart.rx.drain(..).collect();
        bytes
            .split(|&b| b == FEND)
            .filter(|f| !f.is_empty())
            .map(<[u8]>::to_vec)
            .collect()
    }

    #[test]
    fn a_bus_routes_each_frame_to_its_device_alone() {
        let mut uart = NspUart::new(NspBus {
            devices: vec![
                Box::new(Echo(0x39)),
                Box::new(Echo(0x3A)),
                Box::new(Echo(0x0E)),
            ],
        });
        for dest in [0x3A, 0x0E, 0x39, 0x44] {
            let mut f = VecDeque::new();
            push_frame(&mut f, dest, 0x11, MCF_POLL | 0x07, &[0]);
            let bytes: Vec<u8> = f.into_iter().collect();
            embedded_io::Write::write_all(&mut uart, &bytes).unwrap();
            let r = replies(&mut uart);
            if dest == 0x44 {
                assert!(r.is_empty(), "nobody at 0x44 answers");
                // …and the frame is a protocol violation the run fails on.
                assert_eq!(uart.protocol.len(), 1);
                continue;
            }
            assert!(uart.protocol.is_empty());
            // One reply, from the device addressed, to the host, carrying its address.
            assert_eq!(r.len(), 1);
            let f = &r[0];
            assert_eq!((f[0], f[1], f[3]), (0x11, dest, dest));
            assert_eq!(crc(f), 0);
        }
    }
}
