//! The flight application's hardware-independent parts.
//!
//! So far: the spacecraft's own reference models ([`refs`]) — on-board time, the Sun
//! and the Earth's shadow, Earth orientation, the geomagnetic field and an orbit
//! propagator for GPS outages. They are the spacecraft's beliefs, written separately
//! from `host-sim`'s truth models (different formulas where a cheaper one is good
//! enough), so model error is real in the closed loop. All f64 (an f32 Julian date
//! resolves only a quarter of a day), no heap, no panic on any input.
#![cfg_attr(not(test), no_std)]
#![forbid(unsafe_code)]
#![deny(missing_docs)]

pub mod app;
pub mod link;
pub mod ports;
pub mod refs;
