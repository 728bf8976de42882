//! A `no_std`, heap-free, f32 multiplicative quaternion extended Kalman filter (MEKF)
//! for small-satellite attitude determination.
//!
//! It fuses a rate gyro with a star tracker and any number (up to
//! [`MAX_VECTOR_SENSORS`]) of vector sensors — sun sensors, magnetometers — each at its
//! own rate, estimating the attitude quaternion and the gyro bias.
//!
//! - Conventions (docs/conventions.md; Markley & Crassidis 2014): quaternions scalar last, `q`
//!   maps ECI to body, `A(q) = (q4² − |q₁:₃|²) I + 2 q₁:₃ q₁:₃ᵀ − 2 q4 [q₁:₃×]`,
//!   `A(p ⊗ q) = A(p) A(q)`. SI units throughout; datasheet figures enter through
//!   [`units`].
//! - Time: absolute µs time stamps on every gyro sample and measurement ([`time`]);
//!   nothing is a sum of f32 steps, so the clock cannot drift and a refused sample
//!   cannot desynchronise it.
//! - Propagation: closed-form quaternion increment (series below 0.5 rad per step, so
//!   the cost is the same at any rate) and the covariance in an ECI-axis error form
//!   whose transition has no rotation block ([`Mekf`] module docs, [`propagate`]).
//! - Updates: each measurement of a set on its own, with a [`FusionStatus`] per
//!   measurement (fused, gated with its test ratio, or invalid with the reason);
//!   χ²(3) gates for the star tracker and χ²(2) for unit-vector sensors at a configured
//!   probability; rank-3 / rank-2 symmetric covariance updates, the star tracker's in a
//!   form that stays positive definite from a 30° prior against a 23″ sensor; one reset
//!   per set ([`Mekf::update`]). The star-tracker residual is multiplicative (Gibbs
//!   form), so nothing is singular when the attitude's `q4` passes zero; the tracker has
//!   a mounting and its own σ per axis ([`StarTrackerConfig`]).
//! - Late measurements (up to [`FilterConfig::max_latency_s`]) are fused at their own
//!   epoch with their exact correlation to the current state, from the gyro history
//!   integrated with the current bias.
//! - Recovery: a non-finite or indefinite covariance, a sensor gated many times in a
//!   row, or a gap in the gyro samples resets P to P₀ and raises
//!   [`Health::reinit_requested`]; P is held below a ceiling in long coasts. Health
//!   never holds NaN.
//! - Initialisation from a star-tracker quaternion or from vector pairs by TRIAD and
//!   QUEST ([`init`]).
//!
//! ```
//! use ekf_core::{FilterConfig, Measurement, Mekf, StarMeasurement};
//!
//! let mut f = Mekf::new(FilterConfig::thesis_default()).unwrap();
//! f.init([0.0, 0.0, 0.0, 1.0], [0.0; 3], 0).unwrap();
//! f.propagate([0.0, -1.1e-3, 0.0], 50_000).unwrap(); // sample at t = 0.05 s
//! let star = StarMeasurement { q_eci_to_tracker: [0.0, -2.8e-5, 0.0, 1.0], t_us: 50_000 };
//! let report = f.update(&[Measurement::Star(star)]).unwrap();
//! assert_eq!(report.fused, 1);
//! assert!(report.statuses()[0].is_fused());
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
pub mod time;
mod types;
pub mod units;

#[cfg(feature = "baseline")]
pub mod baseline;

pub use config::{
    Arw, CorrelatedError, CorrelatedFigures, DatasheetFigures, FilterConfig, GATE_PROBABILITY,
    GyroCalibrationConfig, GyroNoise, InitialSigma, MAX_CORRELATED, MAX_VECTOR_SENSORS, Rrw,
    StarTrackerConfig, VectorNoise, VectorSensorConfig, VectorSensorFigures, chi2_quantile,
};
pub use error::{ConfigError, FilterError};
pub use filter::{
    GYRO_CAL_TERMS, GYRO_CORRECTION_LIMITS, GyroCalibration, HISTORY_LEN, Mekf, RATE_SMOOTHING_S,
    RATE_THRESHOLD_SIGMAS, gyro_correction_in_range, layout,
};
pub use quat::Quat;
pub use types::{
    Estimate, FusionStatus, Health, MAX_SET, Measurement, Outcome, RecoveryCause, SensorHealth,
    SensorId, StarMeasurement, UpdateReport, VectorMeasurement,
};
