//! Earth albedo as a sun sensor sees it: sunlight reflected by the sunlit part of the
//! Earth's disc inside the sensor's field of view.
//!
//! Reflectivity model: the Earth is a sphere reflecting diffusely (Lambert) with one
//! reflectivity ρ everywhere (the Earth's mean Bond albedo is about 0.30; clouds,
//! oceans and ice make the real one vary from 0.05 to 0.8 across the disc, which this
//! model does not carry). A surface point with normal n̂ lit from ŝ has radiance
//! `L = ρ E☉ max(0, n̂·ŝ) / π`.
//!
//! Sensor model: a detector behind an aperture whose signal from each source is its
//! irradiance times the cosine of its incidence, and whose reading is the direction of
//! the centroid of those signals: `v = cos θ☉ ŝ + Σ L dΩ cos θ û` over the visible,
//! sunlit, in-view part of the disc (in units of the solar irradiance E☉). The Earth is
//! integrated over its visible cap on a grid of `N_ETA × N_AZ` surface cells.

use crate::truth::math::V3;

/// Grid in central angle from the sub-spacecraft point.
pub const N_ETA: usize = 16;
/// Grid in azimuth about the nadir.
pub const N_AZ: usize = 32;

/// What a sensor collects from the Earth.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct EarthLight {
    /// Σ L dΩ cos θ û: the cosine-weighted irradiance vector, sensor frame, in units of
    /// the solar irradiance.
    pub vector: V3,
    /// Σ L dΩ cos θ: the irradiance on the detector, same units.
    pub irradiance: f64,
}

/// The Earth light a sensor collects, everything in the sensor frame (boresight +z):
/// `nadir` the unit direction to the Earth's centre, `distance_over_radius` the
/// spacecraft's geocentric distance in Earth radii (> 1), `sun` the unit direction to
/// the Sun, `cos_fov` the cosine of the field of view's half angle, `reflectivity` ρ.
/// `radiance` overrides the Lambert model (tests): radiance of a point with outward
/// normal n̂, in units of E☉ per steradian.
pub fn earth_light(
    nadir: &V3,
    distance_over_radius: f64,
    sun: &V3,
    cos_fov: f64,
    reflectivity: f64,
) -> EarthLight {
    earth_light_with(nadir, distance_over_radius, cos_fov, |n| {
        reflectivity * n.dot(sun).max(0.0) / std::f64::consts::PI
    })
}

/// `(sin, cos)` of the azimuth grid's cell centres, `(j + ½) 2π / N_AZ`: the same for
/// every call, worked out once.
fn azimuth_grid() -> &'static [(f64, f64); N_AZ] {
    static GRID: std::sync::OnceLock<[(f64, f64); N_AZ]> = std::sync::OnceLock::new();
    GRID.get_or_init(|| {
        let da = std::f64::consts::TAU / N_AZ as f64;
        core::array::from_fn(|j| ((j as f64 + 0.5) * da).sin_cos())
    })
}

/// [`earth_light`] with any radiance law `radiance(n̂)`.
pub fn earth_light_with(
    nadir: &V3,
    distance_over_radius: f64,
    cos_fov: f64,
    radiance: impl Fn(&V3) -> f64,
) -> EarthLight {
    let mut out = EarthLight {
        vector: V3::zeros(),
        irradiance: 0.0,
    };
    let d = distance_over_radius;
    if !(d > 1.0 && d.is_finite()) {
        return out;
    }
    let c = nadir.normalize();
    // Nothing of the disc inside the field of view: the boresight is further from the
    // nadir than the half-angle plus the disc's angular radius.
    let fov = cos_fov.clamp(-1.0, 1.0).acos();
    let disc = (1.0 / d).asin();
    if c.z.clamp(-1.0, 1.0).acos() >= fov + disc {
        return out;
    }
    // Two axes across the nadir.
    let helper = if c.x.abs() < 0.9 { V3::x() } else { V3::y() };
    let e1 = c.cross(&helper).normalize();
    let e2 = c.cross(&e1);
    // The visible cap of the surface, central angle β from the sub-spacecraft point
    // up to the horizon at acos(1/d), on a midpoint grid in x = √(β/β_max) and
    // azimuth (cells denser under the spacecraft, where the range is short); each
    // cell subtends dΩ = cos ε dA / ρ² (ε the emission angle, ρ the range; radii of
    // 1). Gridding the surface rather than the view keeps the limb smooth (cos ε → 0).
    let beta_max = (1.0 / d).acos();
    let (dx, da) = (1.0 / N_ETA as f64, std::f64::consts::TAU / N_AZ as f64);
    let az: [V3; N_AZ] = core::array::from_fn(|j| {
        let (sa, ca) = azimuth_grid()[j];
        e1 * ca + e2 * sa
    });
    for i in 0..N_ETA {
        let x = (i as f64 + 0.5) * dx;
        let db = 2.0 * beta_max * x * dx;
        let (sb, cb) = (beta_max * x * x).sin_cos();
        for a in &az {
            let n = -c * cb + a * sb;
            let w = n + c * d;
            let range = w.norm();
            let u = w / range;
            let cos_in = u.z;
            let cos_e = -n.dot(&u);
            if cos_in < cos_fov || cos_in <= 0.0 || cos_e <= 0.0 {
                continue;
            }
            let l = radiance(&n);
            if l <= 0.0 {
                continue;
            }
            let x = l * cos_e * sb * db * da / (range * range) * cos_in;
            out.vector += u * x;
            out.irradiance += x;
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Seen from far away, a Lambert sphere of reflectivity ρ returns the irradiance
    /// `(2/3) ρ (R/d)² Φ(α)` with the Lambert phase law `Φ(α) = (sin α + (π − α) cos α)/π`
    /// (geometric albedo 2ρ/3), α the Sun–Earth–observer angle.
    #[test]
    fn far_away_it_is_a_lambert_sphere() {
        let d = 200.0;
        let rho = 0.3;
        let nadir = V3::z(); // the sensor looks at the Earth
        for alpha_deg in [0.0f64, 30.0, 60.0, 90.0, 120.0, 150.0] {
            let a = alpha_deg.to_radians();
            // The Sun seen from the Earth is at α from the observer's direction
            // (−nadir); from the spacecraft the Sun's direction is the same.
            let sun = V3::new(a.sin(), 0.0, -a.cos());
            let got = earth_light(&nadir, d, &sun, 0.0, rho).irradiance;
            let phi = (a.sin() + (std::f64::consts::PI - a) * a.cos()) / std::f64::consts::PI;
            let want = 2.0 / 3.0 * rho * phi / (d * d);
            // 16 × 32 cells: the terminator's steps cost up to ~2 % where half the
            // disc is dark.
            assert!(
                (got / want - 1.0).abs() < 0.03,
                "α {alpha_deg}°: {got:e} vs {want:e}"
            );
        }
    }

    /// With a uniform radiance L the irradiance on a detector facing the Earth's centre
    /// is π L (R/d)², the view factor of a sphere to a facing plate: the quadrature
    /// over the disc, exact near the Earth too (500 km: the disc 68° wide).
    #[test]
    fn near_the_earth_the_view_factor_is_closed_form() {
        let d = (6378.137 + 500.0) / 6378.137;
        let e = earth_light_with(&V3::z(), d, 0.0, |_| 1.0);
        let want = std::f64::consts::PI / (d * d);
        assert!(
            (e.irradiance / want - 1.0).abs() < 1e-3,
            "{} vs {want}",
            e.irradiance
        );
        // Symmetric about the boresight.
        assert!(e.vector.x.abs() < 1e-9 && e.vector.y.abs() < 1e-9);
    }

    /// The Sun behind the Earth: nothing lit faces the spacecraft. An Earth outside
    /// the field of view: nothing collected.
    #[test]
    fn no_light_from_the_night_side_or_outside_the_field_of_view() {
        let d = 1.08;
        let e = earth_light(&V3::z(), d, &V3::z(), 0.0, 0.3);
        assert_eq!(e.irradiance, 0.0);
        let e = earth_light(&-V3::z(), d, &V3::z(), 0.0, 0.3);
        assert_eq!(e.irradiance, 0.0);
        // At 500 km, full phase, looking straight down: about ρ (R/d)² × 2/3 … ρ (R/d)².
        let e = earth_light(&V3::z(), d, &-V3::z(), 0.0, 0.3);
        assert!(e.irradiance > 0.3 * 2.0 / 3.0 / (d * d) && e.irradiance < 0.3 / (d * d));
    }
}
