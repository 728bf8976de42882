//! The geomagnetic field the spacecraft believes in: a tilted dipole (the thesis
//! scenarios) or WMM2025 (feature `wmm`, through `world_magnetic_model`), in ECI.

use super::earth::{WGS84_A, eci_to_ecef};
#[cfg(feature = "wmm")]
use super::earth::{geodetic, ned_axes};
use super::{V3, dot, mul, mul_t, norm};

/// Why the field could not be evaluated.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum FieldError {
    /// The position is not finite or is at the Earth's centre.
    BadPosition,
    /// The date or height is outside the model's validity (WMM2025: 2025–2030,
    /// −1 km to 850 km).
    OutOfRange,
}

/// A centred, tilted dipole: `B = B₀ (R/r)³ (3 (m·û) û − m)`, `m` the unit dipole axis
/// (pointing to the southern geomagnetic pole's antipode, i.e. down the north pole).
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct Dipole {
    /// Equatorial surface field, T.
    pub b0_t: f64,
    /// Unit dipole moment in ECEF.
    pub m_ecef: V3,
}

impl Dipole {
    /// A dipole of equatorial strength `b0_t` whose northern geomagnetic pole is tilted
    /// `tilt_deg` from the rotation axis towards east longitude `pole_lon_deg`.
    #[must_use]
    pub fn new(b0_t: f64, tilt_deg: f64, pole_lon_deg: f64) -> Dipole {
        let (t, l) = (tilt_deg.to_radians(), pole_lon_deg.to_radians());
        let (st, ct) = (libm::sin(t), libm::cos(t));
        Dipole {
            b0_t,
            m_ecef: [-st * libm::cos(l), -st * libm::sin(l), -ct],
        }
    }

    /// Field at an ECEF position, T, in ECEF.
    pub fn field_ecef(&self, r: &V3) -> Result<V3, FieldError> {
        let rn = norm(r);
        if !(rn.is_finite() && rn > 1.0) {
            return Err(FieldError::BadPosition);
        }
        let u = [r[0] / rn, r[1] / rn, r[2] / rn];
        let k = self.b0_t * libm::pow(WGS84_A / rn, 3.0);
        let mu = 3.0 * dot(&self.m_ecef, &u);
        Ok([
            (mu * u[0] - self.m_ecef[0]) * k,
            (mu * u[1] - self.m_ecef[1]) * k,
            (mu * u[2] - self.m_ecef[2]) * k,
        ])
    }
}

/// Which model the spacecraft uses.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum FieldModel {
    /// A tilted dipole.
    Dipole(Dipole),
    /// WMM2025.
    #[cfg(feature = "wmm")]
    Wmm,
}

/// WMM2025 field, T, in north-east-down at geodetic `lat`, `lon` (rad), height `h_m`,
/// on decimal year `year`.
#[cfg(feature = "wmm")]
pub fn wmm_ned(lat: f64, lon: f64, h_m: f64, year: f64) -> Result<V3, FieldError> {
    use world_magnetic_model::GeomagneticField;
    use world_magnetic_model::time::Date;
    use world_magnetic_model::uom::si::angle::radian;
    use world_magnetic_model::uom::si::f32::{Angle, Length};
    use world_magnetic_model::uom::si::length::meter;
    use world_magnetic_model::uom::si::magnetic_flux_density::tesla;
    if !(year.is_finite() && (2025.0..2030.0).contains(&year)) {
        return Err(FieldError::OutOfRange);
    }
    let y = libm::floor(year);
    let day = (1.0 + libm::floor((year - y) * 365.0)).clamp(1.0, 365.0);
    let date = Date::from_ordinal_date(y as i32, day as u16).map_err(|_| FieldError::OutOfRange)?;
    let f = GeomagneticField::new(
        Length::new::<meter>(h_m as f32),
        Angle::new::<radian>(lat as f32),
        Angle::new::<radian>(lon as f32),
        date,
    )
    .map_err(|_| FieldError::OutOfRange)?;
    Ok([
        f64::from(f.x().get::<tesla>()),
        f64::from(f.y().get::<tesla>()),
        f64::from(f.z().get::<tesla>()),
    ])
}

/// The model field at ECI position `r_eci` (m), `n` UTC days from J2000, T, in ECI.
pub fn field_eci(model: &FieldModel, r_eci: &V3, n: f64) -> Result<V3, FieldError> {
    if !r_eci.iter().all(|c| c.is_finite()) || !n.is_finite() {
        return Err(FieldError::BadPosition);
    }
    let m = eci_to_ecef(n);
    let r_ecef = mul(&m, r_eci);
    let b_ecef = match model {
        FieldModel::Dipole(d) => d.field_ecef(&r_ecef)?,
        #[cfg(feature = "wmm")]
        FieldModel::Wmm => {
            let (lat, lon, h) = geodetic(&r_ecef);
            let ned = wmm_ned(lat, lon, h, super::time::decimal_year(n))?;
            mul_t(&ned_axes(lat, lon), &ned)
        }
    };
    Ok(mul_t(&m, &b_ecef))
}
