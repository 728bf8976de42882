//! A `no_std`, heap-free, f32 multiplicative quaternion extended Kalman filter (MEKF)
//! for small-satellite attitude determination.
//!
//! It fuses a rate gyro with a star tracker and any number (up to
//! [`MAX_VECTOR_SENSORS`]) of vector sensors — sun sensors, magnetometers — each at its
//! own rate, estimating the attitude quaternion and the gyro bias.
//!
//! - Conventions (SPEC §2; Markley & Crassidis 2014): quaternions scalar last, `q`
//!   maps ECI to body, `A(q) = (q4² − |q₁:₃|²) I + 2 q₁:₃ q₁:₃ᵀ − 2 q4 [q₁:₃×]`,
//!   `A(p ⊗ q) = A(p) A(q)`. SI units throughout; datasheet figures enter through
//!   [`units`].
//! - Propagation: closed-form quaternion increment, transition matrix and discrete
//!   process noise ([`propagate`]).
//! - Updates: Murrell's sequential form, one 3×3 inversion per measurement, Joseph
//!   covariance update, χ²(3) innovation gate, one reset per measurement set
//!   ([`Mekf::update`]). The star-tracker residual is multiplicative, `2·vec(δq)/δq4`
//!   with `δq = q_meas ⊗ q̂⁻¹` and `H = [I 0]`, so nothing is singular when the
//!   attitude's `q4` passes zero; vector sensors use unit vectors, `H = [M [A(q̂)r×] 0]`
//!   and a linearisation term in R that matters only while the attitude is poorly known.
//! - Initialisation from a star-tracker quaternion or from vector pairs by TRIAD and
//!   QUEST ([`init`]).
//! - Time-tagged measurements up to [`FilterConfig::max_latency_s`] old are carried
//!   forward by the gyro-integrated rotation since their epoch, and observe the bias
//!   error through `H_β = H_α·age`.
//!
//! ```
//! use ekf_core::{FilterConfig, Measurement, Mekf, StarMeasurement};
//!
//! let mut f = Mekf::new(FilterConfig::thesis_default()).unwrap();
//! f.init([0.0, 0.0, 0.0, 1.0], [0.0; 3], 0.0).unwrap();
//! f.propagate([0.0, -1.1e-3, 0.0], 0.05).unwrap();
//! let star = StarMeasurement { q_eci_to_body: [0.0, -2.8e-5, 0.0, 1.0], t_s: 0.05 };
//! let report = f.update(&[Measurement::Star(star)]).unwrap();
//! assert_eq!(report.used, 1);
//! ```
#![cfg_attr(not(test), no_std)]
#![forbid(unsafe_code)]
#![deny(missing_docs)]

pub mod config;
mod error;
mod filter;
pub mod init;
pub mod math;
pub mod propagate;
pub mod quat;
mod types;
pub mod units;

pub use config::{
    Arw, DatasheetFigures, FilterConfig, GyroNoise, InitialSigma, MAX_VECTOR_SENSORS, Rrw,
    VectorNoise, VectorSensorConfig, VectorSensorFigures,
};
pub use error::{ConfigError, FilterError};
pub use filter::{HISTORY_LEN, Mekf, layout};
pub use quat::Quat;
pub use types::{
    Estimate, Health, Measurement, SensorHealth, StarMeasurement, UpdateReport, VectorMeasurement,
};
