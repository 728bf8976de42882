//! The Sun's direction and the Earth's shadow, from the Astronomical Almanac's
//! low-precision formulas (section C, "Low precision formulas for the Sun": 0.01°
//! between 1950 and 2050) — cheaper than `host-sim`'s Meeus chapter 25 truth — rotated
//! from the equinox of date to J2000 by IAU 1976 precession ([`super::earth::precession`]).

use super::earth::precession;
use super::{V3, dot, mul_t};

/// Astronomical unit, m.
pub const AU_M: f64 = 1.495_978_707e11;

/// Unit Sun direction in the mean equator and equinox of date, and the distance in AU,
/// at `n` UTC days from J2000.
#[must_use]
pub fn sun_of_date(n: f64) -> (V3, f64) {
    let deg = core::f64::consts::PI / 180.0;
    let l = (280.460 + 0.985_647_4 * n) * deg; // mean longitude
    let g = (357.528 + 0.985_600_3 * n) * deg; // mean anomaly
    let lambda = l + (1.915 * libm::sin(g) + 0.020 * libm::sin(2.0 * g)) * deg;
    let eps = (23.439 - 0.000_000_4 * n) * deg;
    let r_au = 1.000_14 - 0.016_71 * libm::cos(g) - 0.000_14 * libm::cos(2.0 * g);
    let (sl, cl) = (libm::sin(lambda), libm::cos(lambda));
    ([cl, libm::cos(eps) * sl, libm::sin(eps) * sl], r_au)
}

/// Unit Sun direction in ECI (J2000) and the distance in AU at `n` UTC days from J2000.
#[must_use]
pub fn sun_eci(n: f64) -> (V3, f64) {
    let (s, r) = sun_of_date(n);
    (mul_t(&precession(n / 36_525.0), &s), r)
}

/// True when the ECI position `r_m` is in the Earth's cylindrical shadow for the unit
/// Sun direction `sun`: behind the Earth and within `radius_m` of the shadow axis.
#[must_use]
pub fn in_shadow(r_m: &V3, sun: &V3, radius_m: f64) -> bool {
    let along = dot(r_m, sun);
    if along >= 0.0 {
        return false;
    }
    let perp2 = dot(r_m, r_m) - along * along;
    perp2 < radius_m * radius_m
}
