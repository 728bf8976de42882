//! `no_std` drivers for the attitude sensors of the flight board: bytes in, SI units
//! out, every malformed input a typed [`Error`].
//!
//! | device | bus | module | output |
//! |---|---|---|---|
//! | Analog Devices ADIS16405 IMU | SPI ([`embedded_hal::spi::SpiDevice`]) | [`adis16405`] | gyro rad/s, accel m/s², magnetic field T, temperature °C, supply V |
//! | Sinclair SS-411 sun sensor | RS-485 UART ([`embedded_io`]) | [`ss411`] | unit sun vector in the sensor frame, with a validity verdict |
//! | ST-16-class star tracker | RS-485 UART ([`embedded_io`]) | [`star_tracker`] | unit quaternion ECI→body, rate, time tag |
//! | NovAtel OEMV-1G GPS receiver | UART bytes | [`novatel`] | BESTXYZ: ECEF position m, velocity m/s, GPS week and ms |
//!
//! The two UART devices speak Sinclair's NSP ([`nsp`]): SLIP framing, CRC-16/MCRF4XX,
//! addressed poll/reply. Facts whose source is uncertain (marked *uncertain* in the
//! docs) are configuration values with a documented default.
//!
//! UART traits are `embedded-io` 0.6, the version `stm32f4xx-hal` 0.23 implements.
#![no_std]
#![forbid(unsafe_code)]
#![deny(missing_docs)]

#[cfg(feature = "alloc")]
extern crate alloc;

pub mod adis16405;
pub mod clock;
mod error;
pub mod novatel;
pub mod nsp;
pub mod paced_tx;
pub mod ss411;
pub mod star_tracker;
// The ring needs word-sized atomic loads and stores, which msp430-none-elf lacks (the
// MSP430 build leaves it out).
#[cfg(not(target_arch = "msp430"))]
pub mod uart;

pub use error::Error;
