//! Earth orientation and shape: IAU 1976 precession, GMST (IAU 1982), ECI ↔ ECEF, and
//! WGS 84 geodetic coordinates.

use super::{M3, V3, mat_mul, mul, mul_t, rot};

/// Earth's rotation rate, rad/s (WGS 84).
pub const EARTH_RATE: f64 = 7.292_115_146_7e-5;
/// WGS 84 equatorial radius, m.
pub const WGS84_A: f64 = 6_378_137.0;
/// WGS 84 flattening.
pub const WGS84_F: f64 = 1.0 / 298.257_223_563;

/// Precession from J2000 to the mean equator and equinox of date, `t` Julian centuries
/// (TT ≈ UTC here) from J2000: `P = R3(−z) R2(θ) R3(−ζ)` with Lieske's (1977) angles.
#[must_use]
pub fn precession(t: f64) -> M3 {
    let arcsec = core::f64::consts::PI / (180.0 * 3600.0);
    let zeta = (2306.2181 + (0.30188 + 0.017998 * t) * t) * t * arcsec;
    let z = (2306.2181 + (1.09468 + 0.018203 * t) * t) * t * arcsec;
    let theta = (2004.3109 - (0.42665 + 0.041833 * t) * t) * t * arcsec;
    mat_mul(&rot(2, -z), &mat_mul(&rot(1, theta), &rot(2, -zeta)))
}

/// Greenwich mean sidereal time, rad in [0, 2π), at `n` UTC days from J2000 (IAU 1982,
/// as in Meeus eq. 12.4).
#[must_use]
pub fn gmst(n: f64) -> f64 {
    let t = n / 36_525.0;
    let deg = 280.460_618_37 + 360.985_647_366_29 * n + t * t * (0.000_387_933 - t / 38_710_000.0);
    let d = libm::fmod(deg, 360.0);
    let d = if d < 0.0 { d + 360.0 } else { d };
    d.to_radians()
}

/// The matrix taking ECI (J2000) components to ECEF at `n` UTC days from J2000.
#[must_use]
pub fn eci_to_ecef(n: f64) -> M3 {
    mat_mul(&rot(2, gmst(n)), &precession(n / 36_525.0))
}

/// ECEF position and velocity (m, m/s; e.g. a GPS fix) to ECI at `n` days from J2000:
/// `r_I = Mᵀ r_E`, `v_I = Mᵀ (v_E + ω × r_E)`.
#[must_use]
pub fn ecef_to_eci_state(r: &V3, v: &V3, n: f64) -> (V3, V3) {
    let m = eci_to_ecef(n);
    let w_x_r = [-EARTH_RATE * r[1], EARTH_RATE * r[0], 0.0];
    let v_inertial = [v[0] + w_x_r[0], v[1] + w_x_r[1], v[2]];
    (mul_t(&m, r), mul_t(&m, &v_inertial))
}

/// ECI to ECEF position.
#[must_use]
pub fn eci_to_ecef_pos(r: &V3, n: f64) -> V3 {
    mul(&eci_to_ecef(n), r)
}

/// WGS 84 geodetic latitude, longitude (rad) and height (m) of an ECEF position, by
/// fixed-point iteration on the latitude (five turns: far below 1 mm in LEO).
#[must_use]
pub fn geodetic(r: &V3) -> (f64, f64, f64) {
    let e2 = WGS84_F * (2.0 - WGS84_F);
    let p = libm::hypot(r[0], r[1]);
    let lon = libm::atan2(r[1], r[0]);
    let mut lat = libm::atan2(r[2], p * (1.0 - e2));
    let mut h = 0.0;
    for _ in 0..5 {
        let s = libm::sin(lat);
        let n = WGS84_A / libm::sqrt(1.0 - e2 * s * s);
        h = p / libm::cos(lat) - n;
        lat = libm::atan2(r[2], p * (1.0 - e2 * n / (n + h)));
    }
    (lat, lon, h)
}

/// Local north-east-down axes at a geodetic latitude and longitude: the matrix whose
/// rows are north, east and down in ECEF.
#[must_use]
pub fn ned_axes(lat: f64, lon: f64) -> M3 {
    let (sl, cl) = (libm::sin(lat), libm::cos(lat));
    let (so, co) = (libm::sin(lon), libm::cos(lon));
    [
        [-sl * co, -sl * so, cl],
        [-so, co, 0.0],
        [-cl * co, -cl * so, -sl],
    ]
}
