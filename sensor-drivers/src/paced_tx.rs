//! A transmitter that waits for the UART with a deadline, so nothing above it ever
//! sees `Ok(0)`.
//!
//! `embedded_io::Write::write` may not return `Ok(0)` for a non-empty buffer, and
//! embedded-io 0.6's default `write_all` panics when it does. A HAL need not keep that
//! contract: stm32f4xx-hal 0.23's `Tx::write` returns the bytes that found the data
//! register empty, and `Ok(0)` while it is still full — at 115 200 baud the third byte
//! of a frame already finds it full. [`PacedTx`] sits between such a transmitter and
//! the flight code: each `write` polls the transmitter until it takes at least one
//! byte, pausing between polls, and fails with [`TxError::Timeout`] when it has taken
//! none for [`TxConfig::stall_timeout_us`] on the caller's clock.
//!
//! [`WholeWrite`] marks the transmitters that keep the contract (this adapter, and the
//! wrappers in [`crate::uart`] around one); the flight application takes its
//! telemetry link only as a `WholeWrite`, so a raw HAL transmitter cannot reach it.

use embedded_hal::delay::DelayNs;
use embedded_io::{ErrorKind, ErrorType, Read, ReadReady, Write};

use crate::clock::Clock;

/// A transmitter whose [`Write::write`] never returns `Ok(0)` for a non-empty buffer:
/// it waits for room or fails. `write_all` on it cannot panic.
pub trait WholeWrite: Write {}

/// How long [`PacedTx`] waits.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct TxConfig {
    /// Longest wait for the transmitter to take one byte, µs, before
    /// [`TxError::Timeout`].
    pub stall_timeout_us: u32,
    /// Pause between polls of a full transmitter, µs.
    pub poll_us: u32,
}

impl TxConfig {
    /// Polls at a quarter byte time at `baud` (8N1: 10 bits a byte) and gives up
    /// after 16 byte times without progress (at least 1 ms).
    #[must_use]
    pub fn for_baud(baud: u32) -> TxConfig {
        let byte_us = 10_000_000u32.div_ceil(baud.max(1));
        TxConfig {
            stall_timeout_us: (16 * byte_us).max(1_000),
            poll_us: (byte_us / 4).max(1),
        }
    }
}

/// Why a [`PacedTx`] write failed.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum TxError<E> {
    /// The transmitter took no byte within [`TxConfig::stall_timeout_us`].
    Timeout,
    /// The transmitter's own error.
    Tx(E),
}

impl<E: embedded_io::Error> embedded_io::Error for TxError<E> {
    fn kind(&self) -> ErrorKind {
        match self {
            TxError::Timeout => ErrorKind::TimedOut,
            TxError::Tx(e) => e.kind(),
        }
    }
}

/// `tx` paced: every write waits (pausing on `delay`, timed on `clock`) until `tx`
/// takes at least one byte. Reads, where `tx` has them, pass straight through.
#[derive(Debug)]
pub struct PacedTx<TX, D, C> {
    tx: TX,
    delay: D,
    clock: C,
    cfg: TxConfig,
    timeouts: u32,
}

impl<TX, D, C> PacedTx<TX, D, C> {
    /// `tx` with its pause and its clock.
    pub fn new(tx: TX, delay: D, clock: C, cfg: TxConfig) -> PacedTx<TX, D, C> {
        PacedTx {
            tx,
            delay,
            clock,
            cfg,
            timeouts: 0,
        }
    }

    /// Writes that failed with [`TxError::Timeout`] so far (wrapping).
    #[must_use]
    pub fn timeouts(&self) -> u32 {
        self.timeouts
    }

    /// Give back the transmitter.
    pub fn into_inner(self) -> TX {
        self.tx
    }

    /// The transmitter.
    pub fn inner_ref(&self) -> &TX {
        &self.tx
    }

    /// The transmitter.
    pub fn inner_mut(&mut self) -> &mut TX {
        &mut self.tx
    }

    /// The waiting rule.
    pub fn set_config(&mut self, cfg: TxConfig) {
        self.cfg = cfg;
    }
}

impl<TX: ErrorType, D, C> ErrorType for PacedTx<TX, D, C> {
    type Error = TxError<TX::Error>;
}

impl<TX: Write, D: DelayNs, C: Clock> Write for PacedTx<TX, D, C> {
    fn write(&mut self, buf: &[u8]) -> Result<usize, Self::Error> {
        if buf.is_empty() {
            return Ok(0);
        }
        let deadline = self
            .clock
            .now_us()
            .saturating_add(u64::from(self.cfg.stall_timeout_us));
        loop {
            match self.tx.write(buf) {
                Ok(0) => {}
                Ok(n) => return Ok(n.min(buf.len())),
                Err(e) => return Err(TxError::Tx(e)),
            }
            if self.clock.now_us() >= deadline {
                self.timeouts = self.timeouts.wrapping_add(1);
                return Err(TxError::Timeout);
            }
            let step = self.cfg.poll_us.max(1);
            self.delay.delay_us(step);
            self.clock.paused(step);
        }
    }

    fn flush(&mut self) -> Result<(), Self::Error> {
        self.tx.flush().map_err(TxError::Tx)
    }
}

impl<TX: Write, D: DelayNs, C: Clock> WholeWrite for PacedTx<TX, D, C> {}

impl<TX: Read, D, C> Read for PacedTx<TX, D, C> {
    fn read(&mut self, buf: &mut [u8]) -> Result<usize, Self::Error> {
        self.tx.read(buf).map_err(TxError::Tx)
    }
}

impl<TX: ReadReady, D, C> ReadReady for PacedTx<TX, D, C> {
    fn read_ready(&mut self) -> Result<bool, Self::Error> {
        self.tx.read_ready().map_err(TxError::Tx)
    }
}

impl<W: WholeWrite + ?Sized> WholeWrite for &mut W {}

/// A `Vec` takes every byte at once (host tests and the simulator's collectors).
#[cfg(feature = "alloc")]
impl WholeWrite for alloc::vec::Vec<u8> {}
