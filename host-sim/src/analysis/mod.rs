//! Sensor characterisation: Allan deviation and the noise terms fitted to it.

pub mod allan;
pub mod characterize;
