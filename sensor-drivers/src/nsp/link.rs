//! One NSP poll/reply exchange over a UART, with a time-out budget.

use embedded_hal::delay::DelayNs;
use embedded_io::{Read, ReadReady, Write};
use heapless::Vec;

use super::{Command, FrameDecoder, FrameError, MAX_BODY, Mcf, encode_frame};
use crate::Error;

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

/// A UART (`embedded_io::{Read, ReadReady, Write}`) and a delay for time-outs.
#[derive(Debug)]
pub struct Link<U, D> {
    uart: U,
    delay: D,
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
    /// A link on `uart`, timing with `delay`.
    pub fn new(uart: U, delay: D, cfg: LinkConfig) -> Link<U, D> {
        Link {
            uart,
            delay,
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
        self.uart.write_all(&tx[..n]).map_err(Error::Io)?;
        self.uart.flush().map_err(Error::Io)?;
        self.receive(dest, cmd)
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
        let mut waited: u32 = 0;
        let mut chunk = [0u8; 32];
        loop {
            let n = if self.uart.read_ready().map_err(Error::Io)? {
                self.uart.read(&mut chunk).map_err(Error::Io)?
            } else {
                0
            };
            if n == 0 {
                if waited >= self.cfg.reply_timeout_us {
                    return Err(Error::Timeout);
                }
                let step = self
                    .cfg
                    .poll_interval_us
                    .clamp(1, self.cfg.reply_timeout_us - waited);
                self.delay.delay_us(step);
                waited += step;
                continue;
            }
            for &b in chunk.iter().take(n) {
                let host = self.cfg.host_address;
                match self.decoder.push(b) {
                    Ok(None) => {}
                    Ok(Some(f)) if f.dest != host => {}
                    Ok(Some(f)) => {
                        if f.src != dest {
                            return Err(Error::WrongAddress {
                                expected: dest,
                                got: f.src,
                            });
                        }
                        if f.mcf.command() != cmd as u8 || f.mcf.is_poll() {
                            return Err(Error::UnexpectedReply { mcf: f.mcf.0 });
                        }
                        if !f.mcf.is_ack() {
                            return Err(Error::Nack { command: cmd as u8 });
                        }
                        // data.len() ≤ MAX_BODY − 5, so this cannot fail.
                        return Vec::from_slice(f.data)
                            .map_err(|_| Error::Frame(FrameError::Overlong));
                    }
                    Err(e) => return Err(Error::Frame(e)),
                }
            }
        }
    }
}
