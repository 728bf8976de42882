//! Geomagnetic field models: a tilted dipole, the World Magnetic Model (WMM2025, via
//! the `world_magnetic_model` crate, degree 12) and IGRF-14 (degree 13, [`crate::truth::igrf`]).

use world_magnetic_model::GeomagneticField;
use world_magnetic_model::time::Date;
use world_magnetic_model::uom::si::angle::degree;
use world_magnetic_model::uom::si::f32::{Angle, Length};
use world_magnetic_model::uom::si::length::meter;
use world_magnetic_model::uom::si::magnetic_flux_density::tesla;

use crate::truth::astro::{Epoch, eci_to_ecef_with, precession};
use crate::truth::math::{M3, V3};

/// Which model.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum FieldModel {
    /// Tilted dipole.
    Dipole,
    /// World Magnetic Model 2025.
    Wmm,
    /// IGRF-14 to degree 13 with its secular variation (truth only: the flight
    /// software carries the dipole or WMM2025).
    Igrf,
}

impl FieldModel {
    /// The name written to `summary.json`.
    pub fn name(self) -> &'static str {
        match self {
            FieldModel::Dipole => "dipole",
            FieldModel::Wmm => "wmm",
            FieldModel::Igrf => "igrf",
        }
    }
}

/// Tilted dipole in ECEF: `B = B0 (Re/r)³ [3 (m̂·r̂) r̂ − m̂]`, with `m̂` the unit dipole
/// moment (pointing to the southern geomagnetic pole).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Dipole {
    /// Equatorial surface field, T. 29.4 µT ≈ |g₁⁰| of WMM2025 gives 23–46 µT at
    /// 500 km (the thesis's ~500 µT is ten times too strong; docs/thesis-defects.md, item 3).
    pub b0_t: f64,
    /// Unit dipole moment in ECEF.
    pub m_ecef: V3,
}

impl Dipole {
    /// A dipole tilted `tilt_deg` from the rotation axis, its northern geomagnetic pole
    /// at east longitude `pole_lon_deg`.
    pub fn new(b0_t: f64, tilt_deg: f64, pole_lon_deg: f64) -> Dipole {
        let (t, l) = (tilt_deg.to_radians(), pole_lon_deg.to_radians());
        let north_pole = V3::new(t.sin() * l.cos(), t.sin() * l.sin(), t.cos());
        Dipole {
            b0_t,
            m_ecef: -north_pole,
        }
    }

    /// The default dipole (docs/simulator-defaults.md): 11.7° tilt, pole at 72.7° W (IGRF-13 epoch-2020 pole).
    pub fn earth() -> Dipole {
        Dipole::new(29.4e-6, 11.7, -72.7)
    }

    /// Field at an ECEF position, T.
    pub fn field_ecef(&self, r: &V3) -> V3 {
        let rn = r.norm();
        let u = r / rn;
        (u * (3.0 * self.m_ecef.dot(&u)) - self.m_ecef)
            * (self.b0_t * (crate::truth::orbit::RE / rn).powi(3))
    }
}

/// WGS 84 geodetic latitude, longitude (rad) and height (m) of an ECEF position
/// (Bowring's method, two iterations: well under 1 m at LEO).
pub fn geodetic(r: &V3) -> (f64, f64, f64) {
    let a = 6_378_137.0;
    let f = 1.0 / 298.257_223_563;
    let e2 = f * (2.0 - f);
    let b = a * (1.0 - f);
    let ep2 = (a * a - b * b) / (b * b);
    let p = (r.x * r.x + r.y * r.y).sqrt();
    let lon = r.y.atan2(r.x);
    let mut beta = (r.z * a).atan2(p * b);
    let mut lat = 0.0;
    for _ in 0..3 {
        lat = (r.z + ep2 * b * beta.sin().powi(3)).atan2(p - e2 * a * beta.cos().powi(3));
        beta = ((1.0 - f) * lat.tan()).atan();
    }
    let n = a / (1.0 - e2 * lat.sin().powi(2)).sqrt();
    let h = if lat.cos().abs() > 1e-9 {
        p / lat.cos() - n
    } else {
        r.z.abs() - b
    };
    (lat, lon, h)
}

/// North-east-down → ECEF rotation at geodetic latitude/longitude.
pub fn ned_to_ecef(lat: f64, lon: f64) -> M3 {
    let (sl, cl) = lat.sin_cos();
    let (so, co) = lon.sin_cos();
    M3::new(
        -sl * co,
        -so,
        -cl * co,
        -sl * so,
        co,
        -cl * so,
        cl,
        0.0,
        -sl,
    )
}

/// Why a field could not be computed.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct FieldError(pub String);

impl std::fmt::Display for FieldError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "magnetic field model: {}", self.0)
    }
}

impl std::error::Error for FieldError {}

/// WMM field (T) in the local north-east-down frame.
pub fn wmm_ned(lat: f64, lon: f64, h: f64, year: i32, day: u16) -> Result<V3, FieldError> {
    let date = Date::from_ordinal_date(year, day).map_err(|e| FieldError(e.to_string()))?;
    let f = GeomagneticField::new(
        Length::new::<meter>(h as f32),
        Angle::new::<degree>(lat.to_degrees() as f32),
        Angle::new::<degree>(lon.to_degrees() as f32),
        date,
    )
    .map_err(|e| FieldError(format!("{e:?}")))?;
    Ok(V3::new(
        f.x().get::<tesla>() as f64,
        f.y().get::<tesla>() as f64,
        f.z().get::<tesla>() as f64,
    ))
}

/// Field at an ECI position and time, T, in ECI.
pub fn field_eci(
    model: FieldModel,
    dipole: &Dipole,
    r_eci: &V3,
    epoch: &Epoch,
) -> Result<V3, FieldError> {
    field_eci_with(model, dipole, r_eci, epoch, &precession(epoch.centuries()))
}

/// [`field_eci`] with a precomputed precession matrix.
pub fn field_eci_with(
    model: FieldModel,
    dipole: &Dipole,
    r_eci: &V3,
    epoch: &Epoch,
    prec: &M3,
) -> Result<V3, FieldError> {
    let m = eci_to_ecef_with(prec, epoch);
    let r_ecef = m * r_eci;
    let b_ecef = match model {
        FieldModel::Dipole => dipole.field_ecef(&r_ecef),
        FieldModel::Wmm => {
            let (lat, lon, h) = geodetic(&r_ecef);
            let (y, d) = epoch.year_and_day();
            ned_to_ecef(lat, lon) * wmm_ned(lat, lon, h, y, d)?
        }
        FieldModel::Igrf => crate::truth::igrf::Igrf::get()
            .field_ecef(&r_ecef, crate::truth::igrf::decimal_year(epoch.jd()))
            .map_err(|e| FieldError(e.to_string()))?,
    };
    Ok(m.transpose() * b_ecef)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn wmm_matches_official_test_values() {
        // NOAA WMM2025 test values (WMM2025 report): year, height km, lat, lon, X, Y, Z nT.
        // (year, day of year, height km, lat, lon, X, Y, Z).
        type Row = (i32, u16, f64, f64, f64, f64, f64, f64);
        let rows: [Row; 6] = [
            (2025, 1, 0.0, 80.0, 0.0, 6521.6, 145.9, 54791.5),
            (2025, 1, 0.0, 0.0, 120.0, 39677.8, -109.6, -10580.2),
            (2025, 1, 0.0, -80.0, 240.0, 6117.5, 15751.9, -52022.5),
            (2025, 1, 100.0, 80.0, 0.0, 6216.0, 92.4, 52598.8),
            (2025, 1, 100.0, 0.0, 120.0, 37688.6, -96.2, -10152.1),
            (2025, 1, 100.0, -80.0, 240.0, 5907.6, 14780.3, -49540.7),
        ];
        for (y, d, h, lat, lon, x, yy, z) in rows {
            let lon = if lon > 180.0 { lon - 360.0 } else { lon };
            let b = wmm_ned(lat.to_radians(), lon.to_radians(), h * 1000.0, y, d).unwrap() * 1e9;
            // Published to 0.1 nT; the crate computes in f32 (~0.01 nT at 55 µT).
            for (got, want) in [(b.x, x), (b.y, yy), (b.z, z)] {
                assert!((got - want).abs() < 0.5, "{lat} {lon} {h}: {got} vs {want}");
            }
        }
    }

    #[test]
    fn dipole_is_20_to_50_microtesla_at_500_km() {
        let d = Dipole::earth();
        let r = crate::truth::orbit::RE + 500e3;
        let (mut lo, mut hi) = (f64::MAX, 0.0f64);
        for i in 0..=36 {
            for j in 0..36 {
                let (th, ph) = (
                    (i as f64 * 5.0).to_radians(),
                    (j as f64 * 10.0).to_radians(),
                );
                let p = V3::new(th.sin() * ph.cos(), th.sin() * ph.sin(), th.cos()) * r;
                let b = d.field_ecef(&p).norm();
                lo = lo.min(b);
                hi = hi.max(b);
            }
        }
        // Equator B0 (Re/r)³ = 23.2 µT, poles twice that.
        assert!(lo > 20e-6 && hi < 50e-6, "{lo} .. {hi}");
        assert!((lo - 29.4e-6 * (crate::truth::orbit::RE / r).powi(3)).abs() < 0.1e-6);
    }

    #[test]
    fn geodetic_round_trip() {
        let a = 6_378_137.0f64;
        let f = 1.0 / 298.257_223_563;
        let e2 = f * (2.0 - f);
        for (lat, lon, h) in [
            (0.0f64, 0.0f64, 500e3),
            (45.0, -120.0, 500e3),
            (-89.0, 10.0, 600e3),
            (80.0, 170.0, 0.0),
        ] {
            let (la, lo) = (lat.to_radians(), lon.to_radians());
            let n = a / (1.0 - e2 * la.sin().powi(2)).sqrt();
            let r = V3::new(
                (n + h) * la.cos() * lo.cos(),
                (n + h) * la.cos() * lo.sin(),
                (n * (1.0 - e2) + h) * la.sin(),
            );
            let (la2, lo2, h2) = geodetic(&r);
            assert!(
                (la2 - la).abs() < 1e-9 && (lo2 - lo).abs() < 1e-9 && (h2 - h).abs() < 1e-3,
                "{lat} {lon} {h}"
            );
        }
    }
}
