//! Simulated sensors at the wire: an ADIS16405 behind an `embedded_hal::spi::SpiDevice`
//! and NSP devices (SS-411, star tracker) behind `embedded_io` UARTs.
//!
//! These are written from the interface facts on their own — their own CRC (table
//! driven), SLIP and register handling — and never call the production drivers'
//! encoders, so a constant misread on one side shows up as a failing closed loop.

pub mod adis;
pub mod gps;
pub mod nsp;
pub mod ss411;
pub mod star;
