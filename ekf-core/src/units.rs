//! Datasheet units to SI, each conversion named once.
//!
//! Everything inside the filter is SI: rad, rad/s, s. These functions are the only
//! place datasheet units (°/√hr, °/√s, arcsec 3σ, degrees rms) appear.

use core::f32::consts::PI;

/// Degrees to radians.
pub const DEG: f32 = PI / 180.0;
/// Arcseconds to radians.
pub const ARCSEC: f32 = PI / (180.0 * 3600.0);

/// Angle random walk in °/√hr to σv in rad/√s: `N · (π/180) / √3600`.
#[must_use]
pub fn arw_deg_per_sqrt_hr(n: f32) -> f32 {
    n * DEG / 60.0
}

/// Angle random walk in °/√s (the thesis's Allan-variance figure) to σv in rad/√s.
#[must_use]
pub fn arw_deg_per_sqrt_s(n: f32) -> f32 {
    n * DEG
}

/// Rate random walk K in °/s/√s (= °/√s³) to σu in rad/s^{3/2}.
///
/// σu is the IEEE Std 952 coefficient K itself — not K/√3, the error the thesis made
/// by taking the variance as K²/3 (docs/thesis-defects.md, item 5).
#[must_use]
pub fn rrw_deg_per_s_sqrt_s(k: f32) -> f32 {
    k * DEG
}

/// Rate random walk K in °/hr/√hr to σu in rad/s^{3/2}: `K · (π/180) / 3600 / 60`.
#[must_use]
pub fn rrw_deg_per_hr_sqrt_hr(k: f32) -> f32 {
    k * DEG / (3600.0 * 60.0)
}

/// A per-axis 3σ figure in arcseconds (star-tracker datasheets) to 1σ in rad.
/// `70″ 3σ → 1.131e-4 rad` (docs/simulator-defaults.md).
#[must_use]
pub fn arcsec_3sigma(a: f32) -> f32 {
    a / 3.0 * ARCSEC
}

/// A 1σ (rms) figure in degrees to rad.
#[must_use]
pub fn deg_rms(d: f32) -> f32 {
    d * DEG
}

/// Rate in °/s to rad/s.
#[must_use]
pub fn deg_per_s(d: f32) -> f32 {
    d * DEG
}

/// The direction error (rad, 1σ) of a vector sensor with noise `sigma` on each axis
/// and field magnitude `magnitude` in the same unit (e.g. a magnetometer: 1.25e-7 T
/// on a 30 µT field gives 4.2e-3 rad).
#[must_use]
pub fn vector_noise_to_angle(sigma: f32, magnitude: f32) -> f32 {
    sigma / magnitude
}
