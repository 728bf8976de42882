//! One NSP poll/reply exchange over a UART, with a deadline on a monotonic clock.
//!
//! The reply time-out is a deadline: `now + reply_timeout_us` on the link's
//! [`Clock`]. Until it passes, a frame with a bad CRC or escape, a reply from another
//! device, or a reply to another command is skipped (a bus shared with other hosts and
//! sensors carries them); at the deadline the last one skipped is the error, or
//! [`Error::Timeout`] when nothing came. A NACK from the device polled ends the
//! exchange at once: it is the device's answer.

use embedded_hal::delay::DelayNs;
use embedded_io::{Read, ReadReady, Write};
use heapless::Vec;

use super::{Command, FrameDecoder, FrameError, MAX_BODY, Mcf, encode_frame};
use crate::Error;
use crate::clock::{Clock, PauseClock};

/// Most bytes one exchange reads before giving up (a babbling bus cannot hold it, even
/// on a clock that counts only pauses): four largest frames.
const MAX_BYTES_PER_EXCHANGE: usize = 4 * 2 * MAX_BODY;

/// Largest request data this link sends, bytes.
pub const MAX_REQUEST_DATA: usize = 64;

/// How a link talks on the bus.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct LinkConfig {
    /// Our address (source of requests, destination of replies); 0x11 by convention.
    pub host_address: u8,
    /// How long to wait for a reply, µs.
    pub reply_timeout_us: u32,
    /// Pause between polls of an idle receiver, µs.
    pub poll_interval_us: u32,
}

impl Default for LinkConfig {
    /// Host 0x11, 50 ms reply time-out (a 272-byte frame takes 24 ms at 115200 baud),
    /// 200 µs polling.
    fn default() -> Self {
        LinkConfig {
            host_address: super::HOST_ADDRESS,
            reply_timeout_us: 50_000,
            poll_interval_us: 200,
        }
    }
}

/// A UART (`embedded_io::{Read, ReadReady, Write}`), a delay for the pauses between
/// polls of the receiver, and a clock for the deadline.
#[derive(Debug)]
pub struct Link<U, D, C = PauseClock> {
    uart: U,
    delay: D,
    clock: C,
    cfg: LinkConfig,
    decoder: FrameDecoder,
}

/// The data of a reply frame.
pub type Reply = Vec<u8, MAX_BODY>;

impl<U, D> Link<U, D>
where
    U: Read + ReadReady + Write,
    D: DelayNs,
{
    /// A link on `uart` whose deadlines count only its own pauses ([`PauseClock`]).
    pub fn new(uart: U, delay: D, cfg: LinkConfig) -> Link<U, D> {
        Link::with_clock(uart, delay, PauseClock::default(), cfg)
    }
}

impl<U, D, C> Link<U, D, C>
where
    U: Read + ReadReady + Write,
    D: DelayNs,
    C: Clock,
{
    /// A link on `uart` with deadlines on `clock`.
    pub fn with_clock(uart: U, delay: D, clock: C, cfg: LinkConfig) -> Link<U, D, C> {
        Link {
            uart,
            delay,
            clock,
            cfg,
            decoder: FrameDecoder::new(),
        }
    }

    /// Give back the UART and delay.
    pub fn release(self) -> (U, D) {
        (self.uart, self.delay)
    }

    /// The delay, for callers that pace a sequence of exchanges.
    pub fn delay(&mut self) -> &mut D {
        &mut self.delay
    }

    /// Send `cmd` with `data` to `dest` with the poll bit set, and wait for its reply:
    /// a CRC-good frame addressed to us, from `dest`, with the same command, ACK set.
    /// Frames addressed to other hosts on the bus are skipped.
    pub fn transact(
        &mut self,
        dest: u8,
        cmd: Command,
        data: &[u8],
    ) -> Result<Reply, Error<U::Error>> {
        if data.len() > MAX_REQUEST_DATA {
            return Err(Error::RequestTooLong);
        }
        let mut tx = [0u8; 2 * (MAX_REQUEST_DATA + 5) + 2];
        let n = encode_frame(dest, self.cfg.host_address, Mcf::poll(cmd), data, &mut tx)
            .map_err(|_| Error::RequestTooLong)?;
        self.drain()?;
        self.decoder.reset();
        self.send(&tx[..n])?;
        self.uart.flush().map_err(Error::Io)?;
        self.receive(dest, cmd)
    }

    /// Write the whole request. A transmitter that takes nothing (`Ok(0)`, which some
    /// HALs return while their data register is full) is polled again after a pause
    /// until the reply time-out has passed with no progress: [`Error::Timeout`]. Never
    /// `write_all`, whose embedded-io 0.6 default panics on `Ok(0)`.
    fn send(&mut self, mut bytes: &[u8]) -> Result<(), Error<U::Error>> {
        // The clock is read only once the transmitter pushes back.
        let mut deadline = None;
        while !bytes.is_empty() {
            match self.uart.write(bytes).map_err(Error::Io)? {
                0 => {
                    let d = match deadline {
                        Some(d) => d,
                        None => *deadline.insert(self.deadline()),
                    };
                    if self.clock.now_us() >= d {
                        return Err(Error::Timeout);
                    }
                    let step = self.cfg.poll_interval_us.max(1);
                    self.delay.delay_us(step);
                    self.clock.paused(step);
                }
                k => {
                    bytes = bytes.get(k..).unwrap_or(&[]);
                    deadline = None;
                }
            }
        }
        Ok(())
    }

    fn deadline(&mut self) -> u64 {
        self.clock
            .now_us()
            .saturating_add(u64::from(self.cfg.reply_timeout_us))
    }

    /// Throw away whatever is already waiting (at most one buffer's worth per call, so
    /// a babbling bus cannot hold us here).
    fn drain(&mut self) -> Result<(), Error<U::Error>> {
        let mut scratch = [0u8; 64];
        for _ in 0..(MAX_BODY * 2 / scratch.len() + 1) {
            if !self.uart.read_ready().map_err(Error::Io)? {
                break;
            }
            self.uart.read(&mut scratch).map_err(Error::Io)?;
        }
        Ok(())
    }

    fn receive(&mut self, dest: u8, cmd: Command) -> Result<Reply, Error<U::Error>> {
        let deadline = self.deadline();
        let mut skipped: Option<Error<U::Error>> = None;
        let mut read = 0usize;
        let mut chunk = [0u8; 32];
        loop {
            let n = if self.uart.read_ready().map_err(Error::Io)? {
                self.uart.read(&mut chunk).map_err(Error::Io)?
            } else {
                0
            };
            let host = self.cfg.host_address;
            for &b in chunk.iter().take(n) {
                match self.decoder.push(b) {
                    Ok(None) => {}
                    Ok(Some(f)) if f.dest != host => {}
                    Ok(Some(f)) if f.src != dest => {
                        skipped = Some(Error::WrongAddress {
                            expected: dest,
                            got: f.src,
                        });
                    }
                    Ok(Some(f)) if f.mcf.command() != cmd as u8 || f.mcf.is_poll() => {
                        skipped = Some(Error::UnexpectedReply { mcf: f.mcf.0 });
                    }
                    Ok(Some(f)) if !f.mcf.is_ack() => {
                        return Err(Error::Nack { command: cmd as u8 });
                    }
                    Ok(Some(f)) => {
                        // data.len() ≤ MAX_BODY − 5, so this cannot fail.
                        return Vec::from_slice(f.data)
                            .map_err(|_| Error::Frame(FrameError::Overlong));
                    }
                    Err(e) => skipped = Some(Error::Frame(e)),
                }
            }
            read += n;
            let now = self.clock.now_us();
            if now >= deadline || read >= MAX_BYTES_PER_EXCHANGE {
                return Err(skipped.unwrap_or(Error::Timeout));
            }
            if n == 0 {
                let left = u32::try_from(deadline - now).unwrap_or(u32::MAX);
                let step = self.cfg.poll_interval_us.clamp(1, left);
                self.delay.delay_us(step);
                self.clock.paused(step);
            }
        }
    }
}
