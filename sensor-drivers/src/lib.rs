//! `no_std` drivers for the attitude sensors of the flight board.
//!
//! - [`crc`]: CRC-16/MCRF4XX, the checksum of Sinclair's NSP frames.
#![no_std]
#![forbid(unsafe_code)]
#![deny(missing_docs)]

pub mod crc;
