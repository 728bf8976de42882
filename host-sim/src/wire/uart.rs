//! Time inside a tick, and a UART transmitter that keeps to it as an STM32 USART does.
//!
//! [`SimTime`] is the board's clock within a tick: the loop sets it to the tick's time
//! stamp, and the drivers' pauses and the bytes on the wire move it on. [`StrictTx`]
//! is a USART transmitter: a shift register and a one-byte data register, each byte
//! 10 bit times (8N1) at the baud, and `write` taking only the bytes that find the
//! data register empty — `Ok(0)` while it is full, as stm32f4xx-hal 0.23's `Tx::write`
//! answers. The flight code reaches it only through the same
//! `sensor_drivers::paced_tx::PacedTx` the board uses.

use std::cell::Cell;
use std::rc::Rc;

use embedded_io::{ErrorType, Read, ReadReady, Write};

/// The board's clock inside a tick, ns (shared by everything on the board).
#[derive(Clone, Debug, Default)]
pub struct SimTime(Rc<Cell<u64>>);

impl SimTime {
    /// Now, ns.
    #[must_use]
    pub fn now_ns(&self) -> u64 {
        self.0.get()
    }

    /// A tick starts at `t_us`: the clock moves there unless the last tick ran past
    /// it (the clock never goes back).
    pub fn start_tick(&self, t_us: u64) {
        self.0.set(self.0.get().max(t_us.saturating_mul(1_000)));
    }

    fn advance_to(&self, ns: u64) {
        self.0.set(self.0.get().max(ns));
    }
}

impl embedded_hal::delay::DelayNs for SimTime {
    fn delay_ns(&mut self, ns: u32) {
        self.0.set(self.0.get() + u64::from(ns));
    }
}

impl sensor_drivers::clock::Clock for SimTime {
    fn now_us(&mut self) -> u64 {
        self.0.get() / 1_000
    }
}

/// One 8N1 byte (10 bits) at `baud`, ns.
fn byte_ns(baud: u32) -> u64 {
    10_000_000_000 / u64::from(baud.max(1))
}

/// A USART transmitter at `baud` in front of `line` (what is on the far end: a device
/// model or a collector); reads pass through to it.
#[derive(Debug)]
pub struct StrictTx<L> {
    /// The far end.
    pub line: L,
    time: SimTime,
    byte_ns: u64,
    /// When the shift register finishes the last byte taken, ns.
    busy_until: u64,
    /// `write` calls that took nothing.
    pub refused: u64,
}

impl<L> StrictTx<L> {
    /// A transmitter at `baud` (8N1) on `time`.
    pub fn new(line: L, time: SimTime, baud: u32) -> StrictTx<L> {
        StrictTx {
            line,
            time,
            byte_ns: byte_ns(baud),
            busy_until: 0,
            refused: 0,
        }
    }

    /// A new baud rate (the USART set up again).
    pub fn set_baud(&mut self, baud: u32) {
        self.byte_ns = byte_ns(baud);
    }

    /// The data register is empty: at most the byte in the shift register is left.
    fn txe(&self) -> bool {
        self.busy_until <= self.time.now_ns() + self.byte_ns
    }
}

impl<L: ErrorType> ErrorType for StrictTx<L> {
    type Error = L::Error;
}

impl<L: Write> Write for StrictTx<L> {
    fn write(&mut self, buf: &[u8]) -> Result<usize, L::Error> {
        let mut n = 0;
        while n < buf.len() && self.txe() {
            self.busy_until = self.busy_until.max(self.time.now_ns()) + self.byte_ns;
            n += 1;
        }
        if n == 0 && !buf.is_empty() {
            self.refused += 1;
            return Ok(0);
        }
        self.line.write_all(&buf[..n])?;
        Ok(n)
    }

    /// Waits for transmission complete (the HAL's blocking flush).
    fn flush(&mut self) -> Result<(), L::Error> {
        self.time.advance_to(self.busy_until);
        self.line.flush()
    }
}

impl<L: Read> Read for StrictTx<L> {
    fn read(&mut self, buf: &mut [u8]) -> Result<usize, L::Error> {
        self.line.read(buf)
    }
}

impl<L: ReadReady> ReadReady for StrictTx<L> {
    fn read_ready(&mut self) -> Result<bool, L::Error> {
        self.line.read_ready()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn two_bytes_fit_then_one_per_byte_time() {
        let time = SimTime::default();
        let mut tx = StrictTx::new(Vec::new(), time.clone(), 115_200);
        assert_eq!(tx.write(&[1, 2, 3]).unwrap(), 2);
        assert_eq!(tx.write(&[3]).unwrap(), 0);
        let mut t = time.clone();
        embedded_hal::delay::DelayNs::delay_ns(&mut t, 86_806);
        assert_eq!(tx.write(&[3, 4]).unwrap(), 1);
        tx.flush().unwrap();
        // Three bytes: three byte times on the wire.
        assert_eq!(time.now_ns(), 3 * 86_805);
        assert_eq!(tx.line, vec![1, 2, 3]);
        assert_eq!(tx.refused, 1);
    }
}
