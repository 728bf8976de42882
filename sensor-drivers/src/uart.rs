//! An interrupt-fed UART for the drivers: the receive interrupt hands each byte to an
//! [`RxFeeder`] (one end of a lock-free single-producer single-consumer ring), and the
//! task side reads the other end through `embedded_io` ([`RingUart`]), writing through
//! whatever transmitter the HAL gives.
//!
//! An STM32F4 USART holds one received byte, and at 115 200 baud the next arrives
//! 87 µs later: the interrupt must take it at once, and the NSP exchange, which may run
//! for tens of milliseconds at a lower priority, reads the ring. Nothing is lost
//! silently: a byte that finds the ring full, and a hardware overrun the interrupt
//! reports, are counted in [`RxCounters`], and the next [`embedded_io::Read::read`]
//! returns [`RingError::Overrun`] once, so the exchange that lost bytes fails instead
//! of decoding a damaged frame by luck.

use core::sync::atomic::{AtomicUsize, Ordering};

use embedded_io::{ErrorKind, ErrorType, Read, ReadReady, Write};
use heapless::spsc::{Consumer, Producer};

use crate::paced_tx::WholeWrite;

/// Receive-side counts, written only by the interrupt (so plain loads and stores are
/// enough, also on cores without atomic read-modify-write). They wrap at `usize::MAX`
/// (65 535 on a 16-bit MCU).
#[derive(Debug, Default)]
pub struct RxCounters {
    received: AtomicUsize,
    dropped: AtomicUsize,
    hw_overruns: AtomicUsize,
}

fn bump(c: &AtomicUsize) {
    c.store(c.load(Ordering::Relaxed).wrapping_add(1), Ordering::Relaxed);
}

impl RxCounters {
    /// Zero counts (usable in a `static`).
    #[must_use]
    pub const fn new() -> RxCounters {
        RxCounters {
            received: AtomicUsize::new(0),
            dropped: AtomicUsize::new(0),
            hw_overruns: AtomicUsize::new(0),
        }
    }

    /// Bytes put in the ring.
    #[must_use]
    pub fn received(&self) -> usize {
        self.received.load(Ordering::Relaxed)
    }

    /// Bytes that found the ring full and were dropped.
    #[must_use]
    pub fn dropped(&self) -> usize {
        self.dropped.load(Ordering::Relaxed)
    }

    /// Hardware overruns (a byte lost in the USART before the interrupt read it).
    #[must_use]
    pub fn hw_overruns(&self) -> usize {
        self.hw_overruns.load(Ordering::Relaxed)
    }

    /// Bytes lost, of both kinds.
    #[must_use]
    pub fn lost(&self) -> usize {
        self.dropped().wrapping_add(self.hw_overruns())
    }
}

/// The interrupt's end of the ring.
pub struct RxFeeder<'a> {
    ring: Producer<'a, u8>,
    counters: &'a RxCounters,
}

impl core::fmt::Debug for RxFeeder<'_> {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("RxFeeder")
            .field("queued", &self.ring.len())
            .field("counters", self.counters)
            .finish()
    }
}

impl<'a> RxFeeder<'a> {
    /// The producer end of a ring, and the counters both ends share.
    pub fn new(ring: Producer<'a, u8>, counters: &'a RxCounters) -> RxFeeder<'a> {
        RxFeeder { ring, counters }
    }

    /// A received byte (from the interrupt handler).
    pub fn byte(&mut self, b: u8) {
        if self.ring.enqueue(b).is_ok() {
            bump(&self.counters.received);
        } else {
            bump(&self.counters.dropped);
        }
    }

    /// The USART reported an overrun (ORE): at least one byte was lost before it
    /// could be read.
    pub fn overrun(&mut self) {
        bump(&self.counters.hw_overruns);
    }
}

/// Why a [`RingUart`] operation failed.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum RingError<E> {
    /// Received bytes were lost since the last read (ring full or USART overrun).
    Overrun,
    /// The transmitter's error.
    Tx(E),
}

impl<E: embedded_io::Error> embedded_io::Error for RingError<E> {
    fn kind(&self) -> ErrorKind {
        match self {
            RingError::Overrun => ErrorKind::Other,
            RingError::Tx(e) => e.kind(),
        }
    }
}

/// The task's end: reads the ring, writes through `tx`.
pub struct RingUart<'a, TX> {
    ring: Consumer<'a, u8>,
    tx: TX,
    counters: &'a RxCounters,
    lost_seen: usize,
}

impl<TX> core::fmt::Debug for RingUart<'_, TX> {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("RingUart")
            .field("queued", &self.ring.len())
            .field("counters", self.counters)
            .field("lost_seen", &self.lost_seen)
            .finish()
    }
}

impl<'a, TX> RingUart<'a, TX> {
    /// The consumer end of a ring, the transmitter, and the shared counters.
    pub fn new(ring: Consumer<'a, u8>, tx: TX, counters: &'a RxCounters) -> RingUart<'a, TX> {
        RingUart {
            ring,
            tx,
            counters,
            lost_seen: counters.lost(),
        }
    }

    /// The receive counters.
    #[must_use]
    pub fn counters(&self) -> &RxCounters {
        self.counters
    }
}

impl<TX: ErrorType> ErrorType for RingUart<'_, TX> {
    type Error = RingError<TX::Error>;
}

impl<TX: ErrorType> Read for RingUart<'_, TX> {
    /// At least one byte, waiting for the interrupt if the ring is empty (callers that
    /// must not wait ask [`ReadReady::read_ready`] first); [`RingError::Overrun`] once
    /// after bytes were lost.
    fn read(&mut self, buf: &mut [u8]) -> Result<usize, Self::Error> {
        let lost = self.counters.lost();
        if lost != self.lost_seen {
            self.lost_seen = lost;
            return Err(RingError::Overrun);
        }
        if buf.is_empty() {
            return Ok(0);
        }
        let mut n = 0;
        while n == 0 {
            while n < buf.len() {
                match self.ring.dequeue() {
                    Some(b) => {
                        buf[n] = b;
                        n += 1;
                    }
                    None => break,
                }
            }
            if n == 0 {
                core::hint::spin_loop();
            }
        }
        Ok(n)
    }
}

impl<TX: ErrorType> ReadReady for RingUart<'_, TX> {
    fn read_ready(&mut self) -> Result<bool, Self::Error> {
        Ok(self.ring.ready() || self.counters.lost() != self.lost_seen)
    }
}

impl<TX: Write> Write for RingUart<'_, TX> {
    fn write(&mut self, buf: &[u8]) -> Result<usize, Self::Error> {
        self.tx.write(buf).map_err(RingError::Tx)
    }

    fn flush(&mut self) -> Result<(), Self::Error> {
        self.tx.flush().map_err(RingError::Tx)
    }
}

impl<TX: WholeWrite> WholeWrite for RingUart<'_, TX> {}

/// An RS-485 transmitter: the driver-enable line goes high before the first byte of a
/// request and low once [`Write::flush`] has waited out the last stop bit (the HAL's
/// flush waits for transmission complete), so the bus is released for the reply.
#[derive(Debug)]
pub struct Rs485Tx<TX, DE> {
    tx: TX,
    de: DE,
    driving: bool,
}

impl<TX, DE: embedded_hal::digital::OutputPin> Rs485Tx<TX, DE> {
    /// `tx` with its driver-enable pin `de` (set low now: receiving).
    pub fn new(tx: TX, mut de: DE) -> Rs485Tx<TX, DE> {
        // A GPIO that cannot be set is a board fault the first write reports again.
        let _ = de.set_low();
        Rs485Tx {
            tx,
            de,
            driving: false,
        }
    }
}

impl<TX: ErrorType, DE> ErrorType for Rs485Tx<TX, DE> {
    type Error = TX::Error;
}

impl<TX: Write, DE: embedded_hal::digital::OutputPin> Write for Rs485Tx<TX, DE> {
    fn write(&mut self, buf: &[u8]) -> Result<usize, Self::Error> {
        if !self.driving {
            let _ = self.de.set_high();
            self.driving = true;
        }
        self.tx.write(buf)
    }

    fn flush(&mut self) -> Result<(), Self::Error> {
        let r = self.tx.flush();
        let _ = self.de.set_low();
        self.driving = false;
        r
    }
}

impl<TX: WholeWrite, DE: embedded_hal::digital::OutputPin> WholeWrite for Rs485Tx<TX, DE> {}

/// One UART shared by several drivers on the same multi-drop bus (the NSP sensors on
/// one RS-485 pair): each call borrows it for its own duration. The exchanges of one
/// task run one after another, so a borrow never finds the bus taken; if one ever does,
/// the call fails with [`SharedError::Busy`] instead of panicking.
#[derive(Debug)]
pub struct SharedUart<'a, U> {
    bus: &'a core::cell::RefCell<U>,
}

impl<'a, U> SharedUart<'a, U> {
    /// A handle on `bus`.
    pub fn new(bus: &'a core::cell::RefCell<U>) -> SharedUart<'a, U> {
        SharedUart { bus }
    }
}

/// Why a [`SharedUart`] call failed.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum SharedError<E> {
    /// Another handle held the bus.
    Busy,
    /// The UART's own error.
    Uart(E),
}

impl<E: embedded_io::Error> embedded_io::Error for SharedError<E> {
    fn kind(&self) -> ErrorKind {
        match self {
            SharedError::Busy => ErrorKind::Other,
            SharedError::Uart(e) => e.kind(),
        }
    }
}

impl<U: ErrorType> ErrorType for SharedUart<'_, U> {
    type Error = SharedError<U::Error>;
}

impl<U: Read> Read for SharedUart<'_, U> {
    fn read(&mut self, buf: &mut [u8]) -> Result<usize, Self::Error> {
        let mut u = self.bus.try_borrow_mut().map_err(|_| SharedError::Busy)?;
        u.read(buf).map_err(SharedError::Uart)
    }
}

impl<U: ReadReady> ReadReady for SharedUart<'_, U> {
    fn read_ready(&mut self) -> Result<bool, Self::Error> {
        let mut u = self.bus.try_borrow_mut().map_err(|_| SharedError::Busy)?;
        u.read_ready().map_err(SharedError::Uart)
    }
}

impl<U: Write> Write for SharedUart<'_, U> {
    fn write(&mut self, buf: &[u8]) -> Result<usize, Self::Error> {
        let mut u = self.bus.try_borrow_mut().map_err(|_| SharedError::Busy)?;
        u.write(buf).map_err(SharedError::Uart)
    }

    fn flush(&mut self) -> Result<(), Self::Error> {
        let mut u = self.bus.try_borrow_mut().map_err(|_| SharedError::Busy)?;
        u.flush().map_err(SharedError::Uart)
    }
}

impl<U: WholeWrite> WholeWrite for SharedUart<'_, U> {}
