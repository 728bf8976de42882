//! Closed-loop desktop simulator for the attitude determination system.
//!
//! Truth models (orbit with J2, solar ephemeris and Earth shadow, tilted-dipole and
//! WMM2025 magnetic field, rigid-body dynamics with switchable disturbance torques)
//! drive sensor models that speak the sensors' wire protocols ([`wire`]); the
//! production drivers (`sensor-drivers`) decode those bytes and the production filter
//! (`ekf-core`) estimates attitude from what they return. See [`run::run`].

pub mod astro;
pub mod dynamics;
pub mod field;
pub mod math;
pub mod montecarlo;
pub mod orbit;
pub mod output;
pub mod plots;
pub mod run;
pub mod scenario;
pub mod sensors;
pub mod wire;
