//! The return codes: 0 success, negative the reason. Kept apart so the header lists
//! them together.

/// A return code: [`EKF_OK`] or one of the `EKF_E_…` values.
pub type EkfStatus = i32;

/// Success.
pub const EKF_OK: EkfStatus = 0;
/// A pointer argument was null.
pub const EKF_E_NULL: EkfStatus = -1;
/// No filter has this handle.
pub const EKF_E_HANDLE: EkfStatus = -2;
/// The pool of filters is full.
pub const EKF_E_FULL: EkfStatus = -3;
/// The configuration was refused (a reason not listed below).
pub const EKF_E_CONFIG: EkfStatus = -10;
/// Gyro ARW or RRW negative or not finite.
pub const EKF_E_CONFIG_GYRO_NOISE: EkfStatus = -11;
/// A star-tracker accuracy not positive and finite.
pub const EKF_E_CONFIG_STAR_SIGMA: EkfStatus = -12;
/// The star-tracker mounting is not a proper rotation (to 1e-4).
pub const EKF_E_CONFIG_STAR_MOUNTING: EkfStatus = -13;
/// A fitted vector sensor's noise not positive and finite.
pub const EKF_E_CONFIG_VECTOR_SIGMA: EkfStatus = -14;
/// A fitted vector sensor's mounting is not a proper rotation (to 1e-4).
pub const EKF_E_CONFIG_VECTOR_MOUNTING: EkfStatus = -15;
/// A correlated error's σ or time not positive and finite, or too many of them.
pub const EKF_E_CONFIG_CORRELATED: EkfStatus = -16;
/// The initial attitude or bias uncertainty not positive and finite.
pub const EKF_E_CONFIG_INITIAL_SIGMA: EkfStatus = -17;
/// The gyro range or rate not positive and finite.
pub const EKF_E_CONFIG_RATE: EkfStatus = -18;
/// The filter has no estimate yet.
pub const EKF_E_NOT_INITIALISED: EkfStatus = -20;
/// A number was NaN or infinite.
pub const EKF_E_NON_FINITE: EkfStatus = -21;
/// A direction or quaternion of zero length.
pub const EKF_E_ZERO_LENGTH: EkfStatus = -22;
/// A gyro rate beyond the configured range.
pub const EKF_E_RATE_OUT_OF_RANGE: EkfStatus = -23;
/// A time stamp that does not advance, or a step too long.
pub const EKF_E_BAD_TIME_STEP: EkfStatus = -24;
/// A vector measurement for a slot that is not fitted.
pub const EKF_E_UNKNOWN_SENSOR: EkfStatus = -25;
/// A measurement time ahead of the filter or older than its history.
pub const EKF_E_MEASUREMENT_TIME: EkfStatus = -26;
/// More measurements in one set than [`crate::EKF_MAX_SET`].
pub const EKF_E_SET_TOO_LARGE: EkfStatus = -27;
/// A computation that could not be carried out (degenerate geometry, lost precision).
pub const EKF_E_NUMERICAL: EkfStatus = -28;

/// [`crate::EkfFusion::outcome`]: fused into the estimate.
pub const EKF_FUSED: u8 = 0;
/// Refused by the χ² gate; nothing changed.
pub const EKF_GATED: u8 = 1;
/// Refused before any arithmetic; `error` says why.
pub const EKF_INVALID: u8 = 2;
