//! The flight application: everything that is flight logic and not a peripheral.
//!
//! - [`app`]: the 20 Hz tick driven by the IMU's data-ready sample, the modes, the
//!   sensor scheduling, the filter's start and restart, the GPS and command links and
//!   the telemetry.
//! - [`gyroless`]: attitude, rate and B-dot without the gyro (QUEST with its
//!   covariance on each set of directions, false-Sun checks that need no attitude).
//! - [`gps_setup`]: the GPS receiver taken from its factory state (9 600 baud, no
//!   logs) to the flight baud and its 1 Hz BESTXYZB log, again whenever the logs stop.
//! - [`ports`]: what the application needs of its sensors, implemented for the
//!   `sensor-drivers` drivers over embedded-hal 1.0 SPI and embedded-io UARTs.
//! - [`refs`]: the spacecraft's own reference models — on-board time, the Sun and the
//!   Earth's shadow, Earth orientation, the geomagnetic field and an orbit propagator
//!   for GPS outages — written separately from `host-sim`'s truth models (different
//!   formulas where a cheaper one is good enough), so model error is real in the
//!   closed loop. All f64 (an f32 Julian date resolves only a quarter of a day).
//! - [`link`]: CCSDS telemetry and telecommands (the packet tables are in its docs and
//!   the crate's README).
//! - [`sdls`]: telecommand authentication (security header, MAC, anti-replay windows,
//!   session keys loaded wrapped under a sealed master key) and the record it keeps
//!   across resets.
//!
//! No heap, no `unsafe`, no panic on any input.
#![cfg_attr(not(test), no_std)]
#![forbid(unsafe_code)]
#![deny(missing_docs)]

pub mod app;
pub mod gps_setup;
pub mod gyroless;
pub mod health;
pub mod link;
pub mod ports;
pub mod refs;
pub mod sdls;
