//! Closed-loop desktop simulator for the attitude determination system.
//!
//! Truth models (orbit with J2, solar ephemeris and Earth shadow, tilted-dipole and
//! WMM2025 magnetic field, rigid-body dynamics with switchable disturbance torques)
//! drive sensor models that speak the sensors' wire protocols ([`wire`]); the flight
//! application (`flight`: the production drivers, on-board reference models, modes,
//! filter and telemetry) flies on those devices, and its telemetry is decoded on the
//! ground ([`ground`]) and scored against the truth. See [`run::run`].

pub mod aem;
pub mod albedo;
pub mod allan;
pub mod astro;
pub mod campaign;
pub mod characterize;
pub mod devices;
pub mod dynamics;
pub mod faults;
pub mod field;
pub mod folder;
pub mod ground;
pub mod igrf;
pub mod math;
pub mod metrics;
pub mod montecarlo;
pub mod onboard;
pub mod orbit;
pub mod output;
pub mod pil;
pub mod plots;
pub mod raw;
pub mod record;
pub mod replay;
pub mod run;
pub mod scenario;
pub mod sensors;
pub mod soak;
pub mod spacecraft;
pub mod wire;
pub mod world;
