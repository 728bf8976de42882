//! Simulated sensors at the wire: an ADIS16405 behind an `embedded_hal::spi::SpiDevice`
//! and NSP devices (SS-411, star tracker) behind `embedded_io` UARTs.
//!
//! These are written from the interface facts on their own — their own CRC (table
//! driven), SLIP and register handling — and never call the production drivers'
//! encoders, so a constant misread on one side shows up as a failing closed loop.

pub mod adis;
pub mod gps;
pub mod nsp;
pub mod raw_log;
pub mod ss411;
pub mod star;
pub mod uart;

use std::cell::RefCell;
use std::rc::Rc;

/// What the device models saw that a correct driver never sends: an SPI operation the
/// ADIS16405 protocol has no place for, an NSP command a device does not implement, a
/// frame to an address nobody on the bus has. Shared by every device of a run; the
/// run fails with the first entry ([`crate::error::SimError::Protocol`]), so a driver
/// that starts sending something unexpected fails its tests instead of being ignored.
#[derive(Debug, Clone, Default)]
pub struct ProtocolLog(Rc<RefCell<Vec<String>>>);

impl ProtocolLog {
    /// Record one violation by `device`.
    pub fn violation(&self, device: &str, what: impl std::fmt::Display) {
        self.0.borrow_mut().push(format!("{device}: {what}"));
    }

    /// The first violation recorded, if any.
    pub fn first(&self) -> Option<String> {
        self.0.borrow().first().cloned()
    }

    /// Violations recorded.
    pub fn len(&self) -> usize {
        self.0.borrow().len()
    }

    /// None recorded.
    pub fn is_empty(&self) -> bool {
        self.0.borrow().is_empty()
    }
}

/// A device several owners reach in turn: the ADIS16405 that a flight computer
/// restarted by an MCU reset finds again, in whatever state the last one left it.
#[derive(Debug)]
pub struct Shared<D>(pub Rc<RefCell<D>>);

impl<D> Shared<D> {
    /// `device`, shared.
    pub fn new(device: D) -> Shared<D> {
        Shared(Rc::new(RefCell::new(device)))
    }

    /// Another handle on the same device.
    #[must_use]
    pub fn handle(&self) -> Shared<D> {
        Shared(self.0.clone())
    }
}

impl<D: embedded_hal::spi::ErrorType> embedded_hal::spi::ErrorType for Shared<D> {
    type Error = D::Error;
}

impl<D: embedded_hal::spi::SpiDevice> embedded_hal::spi::SpiDevice for Shared<D> {
    fn transaction(
        &mut self,
        ops: &mut [embedded_hal::spi::Operation<'_, u8>],
    ) -> Result<(), Self::Error> {
        self.0.borrow_mut().transaction(ops)
    }
}

/// A delay that does nothing: the simulated devices answer at once.
#[derive(Debug, Clone, Copy, Default)]
pub struct NoDelay;

impl embedded_hal::delay::DelayNs for NoDelay {
    fn delay_ns(&mut self, _ns: u32) {}
}
